# Seed 002's checkout robot (Klingbeil et al. 2011, section III-B and IV). The same values are
# the dataclass defaults of jaxgrasp.checkout.CheckoutConfig. Lengths in metres, angles in
# degrees. Paper values: a 2 MP colour camera, wrist steps of 30 degrees, images rotated in
# 45-degree steps before decoding, planar-slices grasps; the rest is ours.
format_version: 1
scan_width: 1600
scan_height: 1200
scan_fovy: 30.0
scan_distance: 0.25
scan_point: [0.0, 0.2, 0.45]
scan_samples: 0         # MSAA off (was 4): llvmpipe renders a 2 MP view ~1.5x faster, same reads
scan_region: true       # render only the held item's projected box (what the decoders search)
scan_shadows: false     # no shadow maps in the scan views: ~90 of 95 ms CPU per view, same reads
wrist_step: 30.0
expose_pitches: [90.0, 45.0]
rotation_step: 45.0
decoders: [zxing, opencv]
workers: 2
depth_width: 320
depth_height: 240
num_grasps: 16
max_attempts: 6
move_time: 0.6
turn_time: 0.2
settle_time: 0.12
bag_center: [0.8, 0.0, -0.1]
bag_half_size: [0.16, 0.16, 0.1]
rolling_friction: 0.0003   # m; items and table top, condim 6 (ours: without it a nudged lying cylinder rolled off the table)
planner: planar_slices
# The planar_slices settings the checkout robot plans with, pinned here in full (the
# resolved default_config(16) of configs/planners/planar_slices.yaml as of this commit),
# so that the checkout tables do not move when the planner's defaults change. Two values
# differ from the planner's defaults (marked): the checkout robot's choice, measured on the
# development seeds 7 and 11 (top-ranked grasp lifted its item in 43/50 single-item scenes
# of seed 11 with the defaults, 45/50 with these; one of the top three in 46/50 vs 49/50).
# num_grasps is the one above (K); every other field of PlanarSlicesConfig is listed.
# Session 6: eight search angles (22.5 degree steps) instead of the paper's four (marked):
# a lying item whose short axis lies between two 45-degree slices got only grasps that
# stopped on contact and lifted nothing; on dev seed 11 the top-ranked grasp lifted its item
# in 44/50 single-item scenes with four angles and 47/50 with eight (no item worse).
planner_settings:
  config:
    angles: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5]  # paper: 0, 45, 90, 135
    view: top
    view_tilt: 35.0         # top view alone (issue 13's tilted views off), as Tables II/III were measured
    view_azimuths: []
    canvas: full            # the canvas Tables II and III were measured with (planner default: auto)
    approach: vertical
    grid_size: 160
    grid_resolution: 0.006
    min_grid_resolution: 0.003
    band: 32
    downsample: 0
    fill_iterations: 16
    smooth_sigma: 1.0
    smooth_radius: 2
    max_spread: 0.09
    min_spread: 0.005
    desired_spread: 0.05
    max_grasp_depth: 0.045
    min_grasp_depth: 0.005
    desired_grasp_depth: 0.03
    min_normal_alignment: 0.5
    max_hole_fraction: 0.25
    planar_per_angle: 128
    num_samples: 1024
    pad_width: 0.022
    pad_margin: 0.008
    separation_tolerance: 0.008
    similar_grasp_depth: 0.01
    similar_spread: 0.01
    max_pair_cosine: 0.5
    num_interior: 7
    num_exterior: 4
    exterior_length: 0.03
    nms_pool: 256
    nms_distance: 0.02
    nms_angle: 30.0
    pad_standoff: 0.015
    placement: wrap
    deep_contacts: wall
    top_contacts: filled
    top_fill: shadow        # planner default: lowest; session 8: shadows of the oblique depth camera are not free space
    shadow_steps: 48
    width_margin: 0.005
    finger_gap: 0.0075
    finger_reach: 0.02
    palm_reach: 0.04
    finger_pixels: 12
    floor_margin: 0.005
    palm_margin: 0.005
    wrap_fraction: 0.0      # planner default 0.5 since issue 13; off as Tables II/III were measured
    wrap_margin: 0.02       # planner default 0.005: lying bottles were gripped above their widest point (dev seeds 7, 11)
    min_enclosed: 0.015     # planner default 0.005: grasps holding a bottle's top 5 mm lifted nothing (dev seeds 7, 11)
    shortfall_scale: 0.0    # session 7 (off in the planner too), as Tables II/III were measured
    overwidth_scale: 0.0
    surrogate_temperature: 0.1
  params:
    theta: [1.0, 1.0, 1.0]
    discount_scale: 0.01
