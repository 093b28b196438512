# Template planner of seed 004 (Herzog et al. 2014): grasp heightmaps on convex-hull facets,
# distances A / B, matching cost with negative feedback (eq. 6).
# `config` holds jaxgrasp.planners.templates.TemplateConfig fields, `params` TemplateParams
# (one block per distance: the paper's k1, k2 differ between A and B).
planner: templates
config:
  num_tiles: 30              # paper n: heightmaps are n x n tiles
  template_width: null       # metres; null = GripperSpec.template_width (0.15 PR2, 0.25 Barrett)
  num_rotations: 16          # paper r: rotations about each height axis
  max_facets: 16             # hull facets per object (largest first, near-duplicates merged)
  max_objects: 4             # object clusters planned on
  num_object_points: 256     # padded object subsample per cluster
  occlusion_threshold: 0.5   # tiles: a sight line this close to a tile centre occludes it
  height_range: null         # metres; null = (-template_width, template_width / 2)
  distance: B                # "A" (eq. 4) or "B" (eq. 5); the paper prefers B
  max_approach_up: 0.2       # approach . table normal above this = from below: infeasible
  min_grasp_height: 0.0      # metres above the table for the grasp origin
  table_clearance: 0.002     # metres: the open hand (grasp and pre-grasp) stays this far above the table
  max_retreat: 0.03          # metres: a grasp may move back along its approach this far to clear the table
  workspace_min: [-0.6, -0.6, -0.05]
  workspace_max: [0.6, 0.6, 0.8]
  chunk_size: null           # candidates per chunk of the |C| x |L| matrix (null = auto)
  finger_clearance: 0.01     # metres: the rollout protocol's extra opening per side (SimConfig)
  pregrasp_offset: 0.05      # metres: the rollout protocol's pre-grasp, along -z (SimConfig)
  num_grasps: 16             # K, grasps per scene
params:
  A:
    w1: 50.0                 # eq. 1: weight of surface-surface tiles
    w2: 12.0                 # eq. 1: weight of every other tile pair
    k1: 417.0                # eq. 6: shape of f(beta); the paper's 3, here B's 1 moved to
    k2: 417.0                #   A's scale; f(gamma), the paper's 10 (TemplateParams docstring)
  B:
    k_surface: 2.0           # eq. 5: k_s
    k_void: 1.0              # k_v
    k_occlusion: 0.0         # k_o: occluded regions carry no information
    k_background: 1.0        # k_b
    k0: 500.0                # shape weight
    k1: 1.0                  # eq. 6 with B: the paper's k1 = k2 = 1 (TemplateParams
    k2: 1.0                  #   docstring: measured against 0.011, 0.0755, 0.302)
library:
  path: null                 # null = the packaged jaxgrasp/data/templates/{gripper}.npz (python -m jaxgrasp.data.build)
  failure_capacity: 128      # slots of the failure pool (ring buffer)
