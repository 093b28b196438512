# magnetic plate (seed 003; holds ferromagnetic parts only)
# Lengths in metres, forces in newtons, masses in kg, angles in radians.
name: magnetic
kind: magnetic
max_width: 0.06
min_width: 0.0
finger_depth: 0.02
pad_width: 0.06
pad_height: 0.02
finger_thickness: 0.06
palm_size:
- 0.07
- 0.07
- 0.04
max_force: 40.0
mass: 0.5
friction: 0.5
num_fingers: 0
finger_length: 0.0
max_spread: 0.0
cup_radius: 0.03
max_holding_force: 40.0
max_seal_inclination: 0.5
max_seal_roughness: 0.003
template_width: 0.1
