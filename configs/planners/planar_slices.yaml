# Seed 002 planner (Klingbeil et al. 2011, section III-A): planar grasps in rotated
# depth-map slices, 6-DoF grasps from pairs. PR2-like parallel-plate gripper defaults.
# Lengths in metres, angles in degrees. The same values are the dataclass defaults of
# jaxgrasp.planners.planar_slices.PlanarSlicesConfig / PlanarSlicesParams.
format_version: 1
config:
  angles: [0.0, 45.0, 90.0, 135.0]   # search angles (paper: 0, 45, 90, 135)
  view: camera             # search the camera's depth map ("top": a virtual top-down one)
  approach: contacts       # +z = normal of the contacts' plane (paper); "vertical": world down
  grid_size: 128           # top view: cells per side
  grid_resolution: 0.006   # top view: metres per cell (plan_from_depth derives it)
  band: 32                 # B: largest pixel separation along a column (plan_from_depth derives it)
  downsample: 1            # block size before searching (plan_from_depth: ~160 px wide)
  fill_iterations: 16      # hole filling by neighbour averaging
  smooth_sigma: 1.0        # Gaussian smoothing (pixels)
  smooth_radius: 2
  max_spread: 0.09         # s_max = PR2 max opening (gripper.max_width)
  min_spread: 0.005
  desired_spread: 0.05     # s_des
  max_grasp_depth: 0.045   # delta_max = fingertip to palm (gripper.finger_depth)
  min_grasp_depth: 0.005
  desired_grasp_depth: 0.03  # delta_des
  min_normal_alignment: 0.5   # contact normals within 60 degrees of c (our addition)
  max_hole_fraction: 0.25
  planar_per_angle: 128    # n planar grasps kept per angle
  num_samples: 256         # sampled planar-grasp pairs (RANSAC-like iterations)
  pad_width: 0.022         # PR2 fingertip pad width
  pad_margin: 0.008        # pairs are pad_width + pad_margin apart
  separation_tolerance: 0.008
  similar_grasp_depth: 0.01
  similar_spread: 0.01
  max_pair_cosine: 0.5
  num_interior: 7          # samples of S_int (pair included)
  num_exterior: 4          # samples of S_ext past each end
  exterior_length: 0.03
  num_grasps: 16           # top n distinct grasps
  nms_pool: 64
  nms_distance: 0.02
  nms_angle: 30.0
  pad_standoff: 0.015      # origin this far behind the contacts (PR2 pad_height / 2)
  surrogate_temperature: 0.1
params:
  theta: [1.0, 1.0, 1.0]   # the paper's theta (weights of f); not given in the paper
  discount_scale: 0.01     # metres; discount = 1 / (1 + Delta / discount_scale)
