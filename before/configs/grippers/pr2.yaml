# PR2-like parallel-plate gripper (seed 002: s_max = max_width, delta_max = finger_depth)
# Lengths in metres, forces in newtons, masses in kg, angles in radians.
name: pr2
kind: parallel_jaw
max_width: 0.09
min_width: 0.0
finger_depth: 0.045
pad_width: 0.022
pad_height: 0.03
finger_thickness: 0.01
palm_size:
- 0.12
- 0.05
- 0.04
max_force: 30.0
mass: 0.5
friction: 1.0
num_fingers: 2
finger_length: 0.0
max_spread: 0.0
cup_radius: 0.0
max_holding_force: 0.0
max_seal_inclination: 0.0
max_seal_roughness: 0.0
template_width: 0.15
