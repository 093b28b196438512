# single suction cup (seed 003 vacuum class)
# Lengths in metres, forces in newtons, masses in kg, angles in radians.
name: vacuum
kind: vacuum
max_width: 0.04
min_width: 0.0
finger_depth: 0.02
pad_width: 0.04
pad_height: 0.02
finger_thickness: 0.04
palm_size:
- 0.05
- 0.05
- 0.04
max_force: 15.0
mass: 0.3
friction: 0.8
num_fingers: 0
finger_length: 0.0
max_spread: 0.0
cup_radius: 0.02
max_holding_force: 15.0
max_seal_inclination: 0.35
max_seal_roughness: 0.002
template_width: 0.1
