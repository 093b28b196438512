# Seed 002 planner (Klingbeil et al. 2011, section III-A): planar grasps in rotated
# depth-map slices, 6-DoF grasps from pairs. PR2-like parallel-plate gripper defaults.
# Lengths in metres, angles in degrees. The same values are the dataclass defaults of
# jaxgrasp.planners.planar_slices.PlanarSlicesConfig / PlanarSlicesParams.
format_version: 1
config:
  angles: [0.0, 45.0, 90.0, 135.0]   # search angles (paper: 0, 45, 90, 135); eight (22.5-degree steps) measured as an option in session 7: README seed 002
  view: top                # virtual top-down depth map of the scene ("camera": the camera's own)
  view_tilt: 35.0          # degrees off world down of the tilted views (issue 13: oblique approaches)
  view_azimuths: []        # one tilted view per azimuth (degrees); [] = the top view alone
  canvas: auto             # rotated slices' canvas: top view "inscribed" (max(h, w): the central disc at every angle), camera view "full" (ceil(hypot(h, w)))
  approach: vertical       # +z = world down; "contacts": normal of the contacts' plane (u)
  grid_size: 160           # top view: cells per side
  grid_resolution: 0.006   # top view: metres per cell (prepare chooses it per scene, as an array)
  min_grid_resolution: 0.003  # top view: finest cell; the grid follows the camera's pixel footprint down to it
  band: 32                 # B_max: static bucket of the band B (prepare chooses B <= B_max per scene)
  downsample: 0            # camera view block size; 0 = round(W / 160) from the image width
  fill_iterations: 16      # hole filling by neighbour averaging
  smooth_sigma: 1.0        # Gaussian smoothing (pixels)
  smooth_radius: 2
  max_spread: 0.09         # s_max = PR2 max opening (gripper.max_width)
  min_spread: 0.005
  desired_spread: 0.05     # s_des
  max_grasp_depth: 0.045   # delta_max = fingertip to palm (gripper.finger_depth)
  min_grasp_depth: 0.005
  desired_grasp_depth: 0.03  # delta_des
  min_normal_alignment: 0.5  # contact normals within 60 degrees of c (our addition; 0.75 tried in session 6: README seed 002)
  max_hole_fraction: 0.25
  planar_per_angle: 128    # n planar grasps kept per angle (256 / 1024 / 256 measured no better on seed-99 scenes, 2.7x slower)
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
  pad_standoff: 0.015      # origin this far behind the fingertips (PR2 pad_height / 2)
  placement: wrap          # fingertips delta_des past the top and below the widest point, above the floor ("enclose": not the widest point; "contacts": at the contacts)
  deep_contacts: wall      # contacts deeper than delta_max below the top: a wall, delta = delta_max ("reject": the paper's delta <= delta_max)
  top_contacts: filled     # top view: contacts also on unseen cells filled from the lowest neighbour ("measured")
  top_fill: lowest         # top view: unseen cells take their lowest seen neighbour ("shadow", "average")
  shadow_steps: 48         # top_fill shadow: cells towards the camera the shadow test looks
  width_margin: 0.005      # width = spread + 2 x this (measured contacts lie inside the edge)
  finger_gap: 0.0075       # floor under a finger: canvas pixels finger_gap..finger_reach
  finger_reach: 0.02       #   outside each contact (sim clearance + finger thickness)
  palm_reach: 0.04         # palm: pixels up to this far outside each contact stay finger_depth below it
  finger_pixels: 12        # static number of pixels scanned outside each contact
  floor_margin: 0.005      # fingertips stay this far above the floor
  palm_margin: 0.005       # the palm (finger_depth behind the tips) stays this far above the object's top
  wrap_fraction: 0.5       # placement wrap: tips at least half-way from the top to the support beside the object (a lying cylinder's axis; 0 = off)
  wrap_margin: 0.005       # placement wrap: fingertips this far below the widest point seen from above
  min_enclosed: 0.005      # a grasp must enclose at least this much of the object (tip - top)
  shortfall_scale: 0.0     # J_G / (1 + shortfall / this): fingertips stopped above their target by the object's own flank, a handle or the palm (our addition, session 7; 0 = off; 0.01: +1 cup, -2 domes of 16 on dev seeds 7 and 99)
  overwidth_scale: 0.0     # J_G / (1 + overwidth / this), overwidth = spread + 2 width_margin - s_max (our addition, session 7; 0 = off)
  surrogate_temperature: 0.1
params:
  theta: [1.0, 1.0, 1.0]   # the paper's theta (weights of f); not given in the paper
  discount_scale: 0.01     # metres; discount = 1 / (1 + Delta / discount_scale)
