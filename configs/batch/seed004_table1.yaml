# Seed 004, Table 1 (Herzog et al. 2014) open-loop rows as a batch spec: the template planner
# with distance A and distance B on single objects of the 43 test families (every family but
# the 7 of the packaged PR2 library's demonstrations, jaxgrasp.compose.demos.PR2_TRAINING), the parallel-jaw PR2-like gripper and the
# 3-finger Barrett-like hand (packaged libraries), against the antipodal and PCA baselines
# (parallel jaw only: the spec pairs a planner with the grippers it plans for). Rows a-d and
# g of the table; the feedback rows e-f (a library updated after each failure) are a
# sequential protocol and stay in experiments/seed004_table1.py.
format_version: 1
name: seed004_table1
description: "Seed 004 Table 1: templates (distance A / B) vs baselines, best grasp"
seed: 2014
chunk_size: 8
render: egl
scenes:
  - name: test_objects
    layout: single
    families: [banana, bar, bolt, book, bowl, can, capsule, cone, cross, cube, dish, dome,
               dumbbell, egg, flat_box, flat_plate, gear, h_beam, hammer, hex_prism,
               l_bracket, large_cylinder, marker, metal_box, mug, peg, pipe_elbow, pyramid,
               remote, rock, screwdriver, small_cylinder, spatula, sphere, step_block,
               t_shape, torus, tray, tri_prism, tube, u_bracket, valve_housing, wedge]
    count: 95
    noise: {}
planners:
  - {name: templates, label: templates_A, num_grasps: 16, options: {distance: A}}
  - {name: templates, label: templates_B, num_grasps: 16, options: {distance: B}}
  - {name: antipodal, num_grasps: 16}
  - {name: pca, num_grasps: 16}
grippers: [pr2, barrett]
simulate: {top_k: 1, backend: mujoco}
