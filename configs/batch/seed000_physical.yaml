# Seed 000's physical check as a batch spec: the quadtree planner (on the top view of the
# depth map) on flat, prismatic parts lying on the table, seen from straight above at the
# paper's 640 x 480, the best grasp simulated with the PR2-like parallel jaw (MuJoCo C).
# experiments/seed000_results.py keeps Fig. 4 and Table 1 (image-only timings).
format_version: 1
name: seed000_physical
description: "Seed 000 physical check: quadtree grasps on planar parts, simulated"
seed: 2000
chunk_size: 8
render: egl
scenes:
  - name: planar_parts
    layout: single
    families: [l_bracket, u_bracket, t_shape, cross, hex_prism, tri_prism, flat_plate, gear]
    count: 48
    camera: {height: 480, width: 640, fovy: 45.0, pos: [0.0, 0.0, 0.5], lookat: [0.0, 0.0, 0.0],
             up: [0.0, 1.0, 0.0]}
    noise: {}
planners:
  - {name: quadtree, num_grasps: 16}
grippers: [pr2]
simulate: {top_k: 1, backend: mujoco}
