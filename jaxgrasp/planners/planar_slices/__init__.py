"""Seed 002 planner: planar grasps in rotated depth-map slices, 6-DoF grasps from pairs.

Klingbeil, Rao, Carpenter, Ganapathi, Ng, Khatib, "Grasping with Application to an
Autonomous Checkout Robot", ICRA 2011, section III-A. The planner is a value
(:func:`make_planar_slices`, the protocol of :mod:`jaxgrasp.planners.protocol`): ``prepare``
is the one host-side step (validation, support frame, the sizes as arrays), ``plan`` is
written for one scene and batched by ``protocol.batched``. One module per stage, each
written for one depth map:

1. Dense depth (:func:`jaxgrasp.perception.depth_fill.dense_depth`, ``views.py``): downsample
   by ``config.downsample``, fill holes by neighbour averaging, Gaussian smoothing. The mask of
   measured pixels is kept; contacts are only ever placed on measured pixels.
2. Rotated slices (:func:`rotate_maps`, ``views.py``): for each search angle the dense depth,
   its 3D points and normals (camera frame, computed once on the unrotated map) are resampled
   (nearest neighbour) on a square canvas: in the top view of side ``max(h, w)``
   (``canvas="inscribed"``: every rotation of the central disc of that diameter, half the
   pixels of the full canvas; the grid's corners outside the disc, table at the edge of the
   top view, are searched at 0 and 90 degrees only), in the camera view of side
   ``ceil(hypot(h, w))`` (``canvas="full"``), which holds any rotation of the whole image.
   Canvas column direction at angle a is (cos a, sin a) in (row, column) of the image, so 0
   degrees searches down the image columns and 90 degrees along the rows, as in Fig. 5.
3. Planar grasps (:func:`planar_search`, ``planar.py``): along every canvas column, every
   pixel pair (i, j = i + k), 1 <= k <= B (the band, an array chosen per scene in
   ``prepare``, at most the static bucket ``config.band``), is scored with the paper's
   f = [min(-n_i.c, n_j.c), min(delta/delta_des, delta_des/delta), min(s/s_des, s_des/s)] and
   J_g = theta.f subject to delta <= delta_max and s <= s_max. The search is a loop over
   the B offsets (a traced trip count) of whole [A, D, D] canvases and keeps, for every start
   pixel i, its best partner j. The top ``planar_per_angle`` start pixels per angle are kept
   (fixed n, mask).
4. Robust grasps (:func:`sample_pairs`, :func:`score_pairs`, ``pairs.py``): ``num_samples`` pairs
   (g^mu, g^eta) are drawn with ``jax.random.categorical``: g^mu from all planar grasps with
   probability proportional to J_g, g^eta from the planar grasps of the same search angle that
   are similar (|delta difference|, |s difference| within tolerances) and whose centre is
   pad_width + pad_margin (+- separation_tolerance) away, again proportional to J_g. Each pair
   is scored by J_G over S_int and S_ext with the paper's discounts, turned into a pose, and
   the top ``num_grasps`` distinct grasps survive a greedy non-maximum suppression.

Reconstructions (the paper gives the quantities in words and figures only):

* grasp-depth delta of the planar grasp (i, j): the part of the column's profile between the
  two contacts that both fingers enclose, measured along the optical axis (the planar grasp's
  approach is the viewing direction): ``delta = min(z_i, z_j) - min_{i<m<j} z_m``. A pair with
  nothing between the fingers (delta < ``min_grasp_depth``) is not a planar grasp; neither is
  k = 1 (no interior). Interior pixels that were holes are allowed up to
  ``max_hole_fraction`` of the interior (their depth comes from the filled map).
* spread s = |p_j - p_i| (3D, camera frame); s >= ``min_spread`` as well as s <= s_max.
* normals are oriented towards the camera (outwards from the visible surface); the smoothing
  turns depth discontinuities at silhouettes into slopes whose normals face outwards, which
  is what the first feature rewards. ``min_normal_alignment`` (default 0.75, our addition;
  0.5 before issue 13) drops pairs whose contact normals are more than 41 degrees off the
  closing axis (chords on an upright mug's near wall, whose contacts slide off; chords
  that cut the corner of a wide object otherwise pass the paper's constraints).
* S_int: planar grasps on the line between g^mu and g^eta, S_ext: on the line extending
  ``exterior_length`` metres past each end. Both are sampled at ``num_interior`` (t in [0, 1],
  the pair itself included) and 2 x ``num_exterior`` positions of the pair model: at
  parameter t the model planar grasp lies on canvas column round(lerp(col_mu, col_eta, t))
  between rows round(lerp(i_mu, i_eta, t)) and round(lerp(j_mu, j_eta, t)). The planar grasp
  evaluated there "exists" when both contacts are measured, in the band, delta >= min and
  s >= min; it breaks the constraints when it exists and delta > delta_max or s > s_max.
* Delta of a neighbour g: the sum of the differences between g and the pair model (linear
  interpolation of the pair's values at t) in the two contact depths, the grasp-depth and the
  spread, divided by ``params.discount_scale`` (metres; a differentiable parameter):
  ``Delta = (|z_i - z^_i| + |z_j - z^_j| + |delta - delta^| + |s - s^|) / discount_scale``.
  discount = 0 when g does not exist, 1/(1 + Delta) otherwise; an S_int member that breaks the
  constraints makes J_G = -inf (the pair is invalid) instead of multiplying by -inf.
* Orientation: the paper's c (contact i to contact j) is the grasp frame's +x (closing axis,
  the mean of the two pairs' c); its u (normal of the plane of the four contacts,
  cross(c, v)) is +z (the approach), oriented away from the camera; its v (p^eta - p^mu,
  along the pads) is +y up to orthogonalisation. s = mean spread.
* Walls (``deep_contacts="wall"``, the default): a planar grasp whose contacts lie more
  than delta_max below the highest point between them (a box or cup taller than the fingers
  seen from above) takes the top delta_max of the wall: delta = min(delta, delta_max) instead
  of the paper's rejection (``"reject"``). In the top view contacts may also lie on unseen
  cells filled from their lowest seen neighbour (``top_contacts="filled"``): the table in the
  shadow of an object's far wall, where the finger closing on that wall goes down.
* Wrap (``placement="wrap"``, the default): as ``"enclose"`` below, and the fingertips go at
  least ``wrap_margin`` below the deeper of the interior pixels next to the contacts (the
  widest point seen from above), capped so that the palm (delta_max behind the tips) stays
  above the top. It takes a lying cylinder whose contacts are at its silhouette below its
  axis; where the contacts sit on the upper chord (large lying cylinders) the tips stay above.
* Shortfall (``shortfall_scale``, built in session 7, off by default: on the development
  seeds 7 and 99 a 1 cm scale lifted one more cup and two fewer domes, 16 trials each): J_G
  is divided by
  1 + shortfall / shortfall_scale, where the shortfall is how far the fingertips stop above
  their target (the wrap target, at most the support seen beside the pair less
  floor_margin) because the object's own flank, a mug's handle, a neighbour or the palm cap
  holds them up. The paper's J_G scores the profile between the contacts only; the fingers'
  depth decides whether a lying mug or cup is held below its axis or dropped.
  ``overwidth_scale`` (off by default) likewise discounts pairs whose spread plus the width
  margins exceeds s_max (measured no better on dev seed 99).
* Search angles: eight (22.5-degree steps) by default since session 7 instead of the
  paper's four, so that a lying cylinder is cut within 11 degrees of its cross-section (an
  oblique chord is 1 / cos of the angle longer than the diameter, and near s_max only chords
  above the axis fit).
* Position (``placement="enclose"``): the paper's grasp-depth is "the length of
  the portion of the object that the gripper would grab along the grasp orientation", so the
  fingers must enclose about delta_des of the object below its top, not end at the measured
  contacts (which, on a smoothed silhouette, lie wherever the slope's normal turns outwards,
  often just under the rim). Along the view axis (depth z):
  ``top = min over {mu, eta} of (min(z_i, z_j) - delta)`` (the highest point between the
  contacts); ``floor_f`` = the nearest surface under the fingers (column pixels
  ``finger_gap .. finger_reach`` outside each contact of both planar grasps: where the
  opened fingers descend); ``floor_p`` = the nearest surface within ``palm_reach`` outside the
  contacts (the palm is delta_max = finger_depth behind the fingertips);
  ``tip = min(top + delta_des, floor_f - floor_margin, floor_p + delta_max - floor_margin,
  top + delta_max - palm_margin)``.
  The pair is invalid when ``tip - top < min_enclosed``. The fingertips go to the pair centre
  moved along the view axis to depth ``tip``; the origin (pad centre) is ``pad_standoff`` =
  pad_height / 2 back along the approach. ``width = spread + 2 width_margin`` (the measured
  contacts lie inside the true edge after smoothing; the simulator adds its own clearance
  when opening). ``placement="contacts"`` is the previous rule: origin = pair centre moved
  back by ``pad_standoff`` (fingertips at the contacts).
* Top view (``view="top"``, the default): the camera's world points binned on a grid, height
  = highest point per cell. Unseen cells (inside cavities, behind silhouettes, between sparse
  points) take the lowest height among their seen 3x3 neighbours, repeated
  ``fill_iterations`` times (``top_fill="lowest"``), instead of the average that bridged a
  mug's wall top and the table into a smooth ghost slope (``top_fill="average"``).

Defaults (why they differ from the paper's camera-view search): the PR2 searched its own
camera image and approached along u; here the camera looks 32 degrees off vertical, so u
(ill-conditioned when the four contacts are nearly coplanar with the ray) tilted the grasps
along the line of sight and the fingers met the table or the object's flank. The defaults
search a virtual top-down map (``view="top"``), whose view axis is the approach
(``approach="vertical"``: +z = world down, +x the horizontal part of c, width the horizontal
contact distance), so delta, the fingertip depth and the approach are measured along the
same axis, as in the paper's planar grasp. ``view="camera", approach="contacts"`` is the
paper's literal setting.

Deviations: planar grasps are kept per start pixel (its best partner) before the top-n
selection, so the n grasps of an angle are n different start pixels; grasp pairs are taken
within one search angle.
"""
from jaxgrasp.planners import protocol
from jaxgrasp.planners.planar_slices.config import (
    FORMAT_VERSION,
    PlanarSlicesConfig,
    PlanarSlicesParams,
    Sizes,
    auto_band,
    default_config,
    load_config,
)
from jaxgrasp.planners.planar_slices.pairs import nms, sample_pairs, score_pairs
from jaxgrasp.planners.planar_slices.plan import (
    PlanarSlicesInputs,
    inputs_of_config,
    make_planar_slices,
    plan,
    plan_from_depth,
    plan_one,
    prepare_inputs,
    surrogate_one,
    surrogate_score,
)
from jaxgrasp.planners.planar_slices.planar import (
    PlanarGrasp,
    evaluate_planar,
    planar_search,
    top_planar,
)
from jaxgrasp.planners.planar_slices.views import (
    Canvas,
    camera_view,
    canvas_size,
    downsample_factor,
    rotate_maps,
    top_view,
)

__all__ = [
    "FORMAT_VERSION",
    "Canvas",
    "PlanarGrasp",
    "PlanarSlicesConfig",
    "PlanarSlicesInputs",
    "PlanarSlicesParams",
    "Sizes",
    "auto_band",
    "camera_view",
    "canvas_size",
    "default_config",
    "downsample_factor",
    "evaluate_planar",
    "inputs_of_config",
    "load_config",
    "make_planar_slices",
    "nms",
    "plan",
    "plan_from_depth",
    "plan_one",
    "planar_search",
    "prepare_inputs",
    "rotate_maps",
    "sample_pairs",
    "score_pairs",
    "surrogate_one",
    "surrogate_score",
    "top_planar",
    "top_view",
]

ENTRY = protocol.register(protocol.PlannerEntry(
    name="planar_slices", make=make_planar_slices, default_config=default_config,
    input_kind=protocol.InputKind.DEPTH, gripper_kinds=("parallel_jaw",),
    paper="Klingbeil et al., Grasping with Application to an Autonomous Checkout Robot, "
          "ICRA 2011 (seed 002)"))
