# One object drawn from all families, in a random stable pose near the table centre.
format_version: 1
name: single
layout: single
seed: 0
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
