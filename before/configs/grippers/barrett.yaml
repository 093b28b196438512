# Barrett-like 3-finger hand (seed 004: template width 0.25 m)
# Lengths in metres, forces in newtons, masses in kg, angles in radians.
name: barrett
kind: three_finger
max_width: 0.2
min_width: 0.0
finger_depth: 0.1
pad_width: 0.025
pad_height: 0.05
finger_thickness: 0.02
palm_size:
- 0.12
- 0.12
- 0.06
max_force: 20.0
mass: 1.2
friction: 1.0
num_fingers: 3
finger_length: 0.12
max_spread: 1.570796325
cup_radius: 0.0
max_holding_force: 0.0
max_seal_inclination: 0.0
max_seal_roughness: 0.0
template_width: 0.25
