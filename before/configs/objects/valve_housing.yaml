# Valve housing of seed 003's case study (Dini & Failli 2000, Fig. 8, Table 6), as the
# paper's manual input: one entry per surface. Fig. 8 itself is not in the extracted text;
# surfaces 1..16 play the roles Table 6 gives them, 17..22 are the extra faces of our part
# (port ends, port undersides, body undersides). The mesh of the same part is
# jaxgrasp.planners.industrial.examples.valve_housing_mesh().
# Units: mm (scaled to metres on load); arc_angle in degrees; roughness a level name or 0..1.
name: valve_housing
units: mm
mass: 1.7                      # kg, cast iron (7200 kg/m^3 x 218 cm^3)
centre_of_gravity: [0.0, 0.0, 38.0]
gravity: [0, 0, -1]
assembly_point: [0.0, 0.0, 0.0]   # the assembly axis coincides with the gravity axis
assembly_direction: [0, 0, -1]
defaults:
  ferromagnetic: true
  roughness: machined
surfaces:
  - {id: 1, kind: cylindrical, centroid: [0, 0, 46], centre: [0, 0, 46], axis: [0, 0, 1],
     radius: 30, length: 68, convex: true}
  - id: 2                      # top face, the bore's big hole in its centre
    kind: flat
    centroid: [0, 0, 80]
    normal: [0, 0, 1]
    boundary: [[30, 0, 80], [21.2, 21.2, 80], [0, 30, 80], [-21.2, 21.2, 80], [-30, 0, 80],
               [-21.2, -21.2, 80], [0, -30, 80], [21.2, -21.2, 80]]
    holes: [[[12, 0, 80], [8.5, -8.5, 80], [0, -12, 80], [-8.5, -8.5, 80], [-12, 0, 80],
             [-8.5, 8.5, 80], [0, 12, 80], [8.5, 8.5, 80]]]
    regularity: {kind: holes, area_ratio: 0.16, count: 1, distribution: centred}
  - {id: 3, kind: curved, centroid: [49, 0, 6], centre: [35, 0, 6], axis: [0, 0, 1],
     normal: [1, 0, 0], radius: 22, length: 12, arc_angle: 180, convex: true}
  - id: 4                      # top of the +y port
    kind: flat
    centroid: [0, 35.2, 60]
    normal: [0, 0, 1]
    boundary: [[-10, 28.3, 60], [10, 28.3, 60], [10, 42, 60], [-10, 42, 60]]
  - {id: 5, kind: cylindrical, centroid: [0, 0, 40], centre: [0, 0, 40], axis: [0, 0, 1],
     radius: 12, length: 80, convex: false, roughness: finished}
  - id: 6                      # bottom, resting on the workbench
    kind: flat
    centroid: [0, 0, 0]
    normal: [0, 0, -1]
    boundary: [[-35, -22, 0], [35, -22, 0], [57, 0, 0], [35, 22, 0], [-35, 22, 0], [-57, 0, 0]]
    holes: [[[12, 0, 0], [0, 12, 0], [-12, 0, 0], [0, -12, 0]]]
    accessible: false
  - id: 7                      # +x side of the +y port
    kind: flat
    centroid: [10, 35.2, 52.5]
    normal: [1, 0, 0]
    boundary: [[10, 28.3, 45], [10, 42, 45], [10, 42, 60], [10, 28.3, 60]]
  - id: 8                      # +y side of the flange
    kind: flat
    centroid: [0, 22, 6]
    normal: [0, 1, 0]
    boundary: [[35, 22, 0], [-35, 22, 0], [-35, 22, 12], [35, 22, 12]]
  - id: 9                      # -x side of the +y port
    kind: flat
    centroid: [-10, 35.2, 52.5]
    normal: [-1, 0, 0]
    boundary: [[-10, 42, 45], [-10, 28.3, 45], [-10, 28.3, 60], [-10, 42, 60]]
  - id: 10                     # flange top, +x side of the body
    kind: flat
    centroid: [40, 0, 12]
    normal: [0, 0, 1]
    boundary: [[20.4, 22, 12], [25.9, 15, 12], [30, 0, 12], [25.9, -15, 12], [20.4, -22, 12],
               [35, -22, 12], [50.6, -15.6, 12], [57, 0, 12], [50.6, 15.6, 12], [35, 22, 12]]
  - id: 11                     # +x side of the -y port
    kind: flat
    centroid: [10, -35.2, 52.5]
    normal: [1, 0, 0]
    boundary: [[10, -42, 45], [10, -28.3, 45], [10, -28.3, 60], [10, -42, 60]]
  - id: 12                     # -y side of the flange
    kind: flat
    centroid: [0, -22, 6]
    normal: [0, -1, 0]
    boundary: [[-35, -22, 0], [35, -22, 0], [35, -22, 12], [-35, -22, 12]]
  - id: 13                     # -x side of the -y port
    kind: flat
    centroid: [-10, -35.2, 52.5]
    normal: [-1, 0, 0]
    boundary: [[-10, -28.3, 45], [-10, -42, 45], [-10, -42, 60], [-10, -28.3, 60]]
  - id: 14                     # flange top, -x side of the body
    kind: flat
    centroid: [-40, 0, 12]
    normal: [0, 0, 1]
    boundary: [[-20.4, -22, 12], [-25.9, -15, 12], [-30, 0, 12], [-25.9, 15, 12],
               [-20.4, 22, 12], [-35, 22, 12], [-50.6, 15.6, 12], [-57, 0, 12],
               [-50.6, -15.6, 12], [-35, -22, 12]]
  - {id: 15, kind: curved, centroid: [-49, 0, 6], centre: [-35, 0, 6], axis: [0, 0, 1],
     normal: [-1, 0, 0], radius: 22, length: 12, arc_angle: 180, convex: true}
  - id: 16                     # top of the -y port
    kind: flat
    centroid: [0, -35.2, 60]
    normal: [0, 0, 1]
    boundary: [[-10, -42, 60], [10, -42, 60], [10, -28.3, 60], [-10, -28.3, 60]]
  - id: 17                     # end of the +y port
    kind: flat
    centroid: [0, 42, 52.5]
    normal: [0, 1, 0]
    boundary: [[10, 42, 45], [-10, 42, 45], [-10, 42, 60], [10, 42, 60]]
  - id: 18                     # end of the -y port
    kind: flat
    centroid: [0, -42, 52.5]
    normal: [0, -1, 0]
    boundary: [[-10, -42, 45], [10, -42, 45], [10, -42, 60], [-10, -42, 60]]
  - id: 19                     # underside of the +y port
    kind: flat
    centroid: [0, 35.2, 45]
    normal: [0, 0, -1]
    boundary: [[-10, 42, 45], [10, 42, 45], [10, 28.3, 45], [-10, 28.3, 45]]
  - id: 20                     # underside of the -y port
    kind: flat
    centroid: [0, -35.2, 45]
    normal: [0, 0, -1]
    boundary: [[-10, -28.3, 45], [10, -28.3, 45], [10, -42, 45], [-10, -42, 45]]
  - id: 21                     # underside of the body over the flange, +y
    kind: flat
    centroid: [0, 25.2, 12]
    normal: [0, 0, -1]
    boundary: [[-20.4, 22, 12], [-15, 26, 12], [0, 30, 12], [15, 26, 12], [20.4, 22, 12]]
  - id: 22                     # underside of the body over the flange, -y
    kind: flat
    centroid: [0, -25.2, 12]
    normal: [0, 0, -1]
    boundary: [[20.4, -22, 12], [15, -26, 12], [0, -30, 12], [-15, -26, 12], [-20.4, -22, 12]]
