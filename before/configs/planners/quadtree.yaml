# Seed 000: quadtree planar grasp planner on binary images (jaxgrasp.planners.quadtree).
# The paper gives no numeric values; these defaults (also the QuadtreeConfig / default_params
# defaults) fit a PR2-like gripper (9 cm stroke, 1 cm fingers, 2.2 cm pads) at 0.35 mm/pixel
# or coarser.
format_version: 1
config:
  threshold: 127            # uint8 object pixels: value > threshold
  max_levels: 10            # quadtree levels (level l: 2^l x 2^l windows of the bounding box)
  max_nodes: 1024           # nodes kept per level (padding + mask)
  num_grasps: 1             # K grasps returned
  max_cost: 0.3             # the paper's user-specified maximum cost (stop criterion)
  mu: 0.5                   # friction coefficient: cone half-angle atan(mu)
  cone_margin: 0.05         # b = (1 + cone_margin) / atan(mu)
  # The gripper's sizes come from its geometry and the pixel size (arrays, no recompile);
  # these maxima size the static loops (a PR2's 9 cm stroke down to 0.35 mm per pixel).
  max_stroke_px: 256        # longest stroke (the paper's maximum grip length), pixels
  max_finger_thickness_px: 32  # thickest finger along the closing axis, pixels
  max_pad_width_px: 64      # widest pad across the closing axis, pixels
  finger_clearance_px: 6    # gap between contact and finger rectangle (shell, pad tilt)
  collision_candidates: 64  # cheapest feasible candidates per level checked for collision
  probe_steps: 6            # one-pixel probe steps deciding the inward sense of a normal
  cc_max_iterations: 256    # bound on connected-component label propagation
params:
  a: 0.5                    # the paper's a: weight of the curvature sigma_g
  c: 0.5                    # the paper's c: weight of d_cm (distance to the centre of area)
  # b (weight of the parallelism theta_n) defaults to (1 + cone_margin) / atan(mu) = 2.265
