# PCA planner, the baseline of seed 004 (Herzog et al. 2014, Sec. 4, Table 1 g):
# principal axis of the object's points, gripper enclosing it at its centre,
# 32 grasps rotated about the axis, poses clear of the table ranked higher.
# `config` holds jaxgrasp.planners.baselines.PCAConfig fields, `params` PCAParams.
planner: pca
config:
  num_rotations: 32          # seed 004: "We generate 32 grasps by rotating the grasp pose around the axis"
  num_grasps: 32
  width_margin: 0.02         # metres of extra opening around the extent: 1 cm each side (sim finger_clearance)
  min_points: 10
  complete_to_table: true    # visible points extend down to the table (single-view assumption)
  table_clearance: 0.005     # metres between fingertips and table for approaches from above
  reject_table_collisions: false   # seed 004 ranks colliding poses lower, it does not drop them
  angle_jitter: false
params:
  top_down_weight: 0.1       # tie-breaker (reconstruction): prefer approaching from above among clear poses
