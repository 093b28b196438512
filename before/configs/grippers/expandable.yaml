# internal expandable gripper (seed 003; jaws move outwards in a bore)
# Lengths in metres, forces in newtons, masses in kg, angles in radians.
name: expandable
kind: expandable
max_width: 0.06
min_width: 0.015
finger_depth: 0.04
pad_width: 0.01
pad_height: 0.03
finger_thickness: 0.005
palm_size:
- 0.06
- 0.06
- 0.04
max_force: 40.0
mass: 0.4
friction: 1.0
num_fingers: 3
finger_length: 0.0
max_spread: 0.0
cup_radius: 0.0
max_holding_force: 0.0
max_seal_inclination: 0.0
max_seal_roughness: 0.0
template_width: 0.1
