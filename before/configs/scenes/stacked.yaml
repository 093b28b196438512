# A small object resting on top of a flat-topped one.
format_version: 1
name: stacked
layout: stacked
seed: 3
camera: {height: 120, width: 160, fovy: 45.0, pos: [0.0, -0.35, 0.55], lookat: [0.0, 0.0, 0.0]}
