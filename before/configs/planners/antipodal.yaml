# Antipodal sampler in the style of Dex-Net 2.0 / gqcnn's AntipodalDepthImageGraspSampler.
# `config` holds jaxgrasp.planners.baselines.AntipodalConfig fields, `params` AntipodalParams.
planner: antipodal
config:
  num_grasps: 16             # K
  samples_per_grasp: 8       # M: K * M candidates are sampled, scored and culled with top_k
  friction_coef: 0.5         # mu: friction cone half-angle atan(mu) (gqcnn friction_coef)
  depth_jump_threshold: 0.01 # metres; depth step that makes an edge pixel (gqcnn depth_grad_thresh)
  max_march_steps: 64        # pixels marched inwards to the opposite edge
  min_march_pixels: 2
  normal_window: 2           # pixels; edge normals averaged over a 5x5 window (gqcnn smooths the depth)
  grasp_depth: 0.015         # metres below the deeper contact for the grasp origin
  min_grasp_depth: 0.005
  finger_clearance: 0.003    # metres kept between the fingertips and the surface beside a contact
  line_radius: 0.004         # point-cloud path: distance of the opposite point from the line
  approach: [0.0, 0.0, -1.0] # point-cloud path: preferred approach (straight down)
  width_margin: 0.02         # metres of extra opening at the approach: 1 cm each side (sim finger_clearance)
params:
  antipodality_weight: 1.0
  width_weight: 0.0
