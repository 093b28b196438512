# Seed 003's case-study part alone (Dini & Failli 2000, Fig. 8): the valve housing at the
# origin, yaw 0, resting on its bottom face (surface 6) on the table at z = 0. The world frame
# is then the part frame of configs/objects/valve_housing.yaml (origin at the bottom centre on
# the bore's axis, z up), in which `jaxgrasp industrial` writes its poses.
format_version: 1
name: valve_housing
objects:
  - {family: valve_housing, seed: 0, xy: [0.0, 0.0], yaw: 0.0, pose_index: 0}
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.04]}
