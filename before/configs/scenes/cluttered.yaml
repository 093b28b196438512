# 3-6 household and industrial objects at random non-overlapping spots.
format_version: 1
name: cluttered
layout: cluttered
seed: 1
families: [box, cube, cylinder, can, mug, cup, bowl, bottle, rock, banana, marker, l_bracket,
           flat_plate, foam_block, sphere, capsule]
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
