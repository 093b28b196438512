# The embedded demo scene of `jaxgrasp demo` (jaxgrasp.scene.sampler.DEFAULT_SCENE_CONFIG
# holds the same; a test checks that both give the same scene).
format_version: 1
name: default
objects:
  - {family: mug, seed: 0, xy: [-0.07, 0.03], yaw: 0.4, pose_index: 0}
  - {family: box, seed: 1, xy: [0.06, 0.05], yaw: 1.1, pose_index: 0}
  - {family: cylinder, seed: 2, xy: [0.02, -0.07], yaw: 0.0, pose_index: 0}
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
settle_time: 0.8
