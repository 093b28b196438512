# Seed 002, Table I (Klingbeil et al. 2011) as a batch spec: the six object kinds of the
# paper's table, 20 single-object scenes each at random stable poses, plus 20 cluttered
# scenes (3-6 objects of those kinds), rendered with sensor noise; the top grasp of each
# planner is simulated (MuJoCo C) with the PR2-like gripper. Success under both rules.
# (experiments/seed002_table1.py is the loop this replaces; the scenes here are drawn from
# the batch seed, so the numbers are a fresh sample of the same protocol.)
format_version: 1
name: seed002_table1
description: "Seed 002 Table I: planar_slices vs PCA vs antipodal, top grasp, PR2 gripper"
seed: 2011
chunk_size: 8
render: egl
scenes:
  - {name: mug, layout: single, families: [mug], count: 20, noise: {}}
  - {name: helmet, layout: single, families: [dome], count: 20, noise: {}}
  - {name: robot_arm, layout: single, families: [link], count: 20, noise: {}}
  - {name: foam, layout: single, families: [foam_block], count: 20, noise: {}}
  - {name: cup, layout: single, families: [cup], count: 20, noise: {}}
  - {name: bowl, layout: single, families: [bowl], count: 20, noise: {}}
  - {name: clutter, layout: cluttered, families: [mug, dome, link, foam_block, cup, bowl],
     count: 20, noise: {}}
planners:
  - {name: planar_slices, num_grasps: 16}
  - {name: pca, num_grasps: 16}
  - {name: antipodal, num_grasps: 16}
grippers: [pr2]
simulate: {top_k: 1, backend: mujoco}
