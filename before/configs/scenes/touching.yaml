# 2-4 objects pushed together until they touch.
format_version: 1
name: touching
layout: touching
seed: 4
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
