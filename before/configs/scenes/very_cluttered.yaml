# 7-10 objects from every family; objects that find no free spot are dropped onto the pile.
format_version: 1
name: very_cluttered
layout: very_cluttered
seed: 2
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
