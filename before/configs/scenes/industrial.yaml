# Metal parts for the magnetic and industrial grippers, placed explicitly.
format_version: 1
name: industrial
objects:
  - {family: l_bracket, seed: 10, xy: [-0.08, 0.0], yaw: 0.3}
  - {family: flat_plate, seed: 11, xy: [0.07, 0.04], yaw: 1.0, pose_index: 0}
  - {family: h_beam, seed: 12, xy: [0.0, -0.07], yaw: 0.1, pose_index: 0}
  - {family: hex_prism, seed: 13, xy: [0.03, 0.09], pose_index: 0}
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
