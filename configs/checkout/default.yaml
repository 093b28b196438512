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
wrist_step: 30.0
expose_pitches: [90.0, 45.0]
rotation_step: 45.0
decoders: [zxing, opencv]
workers: 2
depth_width: 320
depth_height: 240
num_grasps: 16
max_attempts: 4
move_time: 0.6
turn_time: 0.2
settle_time: 0.12
bag_center: [0.8, 0.0, -0.1]
bag_half_size: [0.16, 0.16, 0.1]
planner: planar_slices
