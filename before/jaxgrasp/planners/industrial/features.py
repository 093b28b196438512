"""Grasp parameters p1..p12: the inputs of the neural networks (seed 003, section 5, Table 2).

The paper lists, for a two-jaw grasp (Fig. 6), twelve parameters; its case study names p8 and
p10 the orientations with respect to the gravity and the assembly axes, which fixes the
numbering (the issue text says "p1..p11" but lists the same twelve):

====  ======================================================================================
p1    surface combination: index of Table 1's combination / (number of combinations - 1)
p2    available area A / A_max (A: area of S12 = S1* n S2*; A_max: the largest A among the
      object's potential grasps of the same gripper class)
p3    slenderness of the available area 4 pi A / P^2 (P: perimeter of S12)
p4    distance between surfaces u / u_max (u = |G1 G2|; u_max as A_max)
p5    mutual orientation |n1 . n2|
p6    external (1) or internal (0) grasp
p7    distance from the gravity axis: 0.1 sqrt(A) / v if v >= 0.1 sqrt(A), else 1 (v: distance
      of the grasp centre point GCP from the line of action of gravity through the centre of
      gravity)
p8    orientation with respect to the gravity axis |q . r| (q: unit G1 -> G2; r: unit vector
      orthogonal to the gravity axis from the axis to the GCP)
p9    distance from the assembly axis (as p7, about the assembly axis)
p10   orientation with respect to the assembly axis (as p8)
p11   surface roughness in [0, 1]
p12   surface regularity p_shp * p_dstr
====  ======================================================================================

Reconstructions (the paper's text does not give these; written here and in the report):

* p8/p10 when the GCP lies on the axis (v = 0, r undefined): the largest |q . r| over all r
  orthogonal to the axis, i.e. |q - (q . a) a| (1 when the jaws close across the axis).
* p8/p10 for magnetic and vacuum grasps (one surface, no G1 G2 segment): |q . a| with q the
  approach direction -n, i.e. 1 when the plate or cup pulls along the axis.
* p4 for single-surface grasps (magnetic, vacuum): 0. p2/p4 when a class has one grasp: 1.
* Table 3 (the functions of p_shp and p_dstr were lost in extraction). With r = A_irr / A:
  f1(r) = 1 - r (linear), f2(r) = (1 - r)^2 (steeper), f3(r) = exp(-10 r) (the strong
  distinction the text describes for a vacuum cup on centred/intermediate holes: r = 0.01
  keeps 0.90, r = 0.3 keeps 0.05). p_shp = f_k(r) with k from ``SHAPE_FUNCTION``
  [gripper, kind, distribution]:

  ==========  ===========================  ===========================
  gripper     holes (centr./periph./int.)  protrusions (c./p./i.)
  ==========  ===========================  ===========================
  two-jaw     f1 f2 f1                     f2 f2 f2
  three-jaw   f1 f2 f1                     f2 f2 f2
  magnetic    f2 f1 f1                     f3 f3 f3
  vacuum      f3 f2 f3                     f3 f3 f3
  expandable  f1 f1 f1                     f2 f2 f2
  ==========  ===========================  ===========================

  p_dstr = 1 / (1 + w (n - 1)) for n >= 1 irregularities (1 for none), with w = 0.05 for
  jaw and expandable grippers, 0.1 magnetic, 0.2 vacuum (every extra hole is a leak path).
* Table 2's marks (which inputs each network takes) were lost: ``INPUT_MASK`` keeps all
  twelve for two-jaw; drops p5 for three-jaw; p4, p5, p6 for magnetic and vacuum; p1, p5, p6
  for expandable (one combination, always internal). Masked inputs are set to 0.

The numeric part, :func:`grasp_parameters`, is a pure jittable function of arrays
(:class:`GraspArrays`), vmapped over grasps; :func:`pack_grasps` turns the rules' potential
grasps into those arrays (padded to a fixed K with a ``valid`` mask).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.geometry import safe_norm
from jaxgrasp.planners.industrial.rules import COMBINATIONS, GRIPPER_CLASSES, PotentialGrasp
from jaxgrasp.planners.industrial.surfaces import DISTRIBUTIONS, ObjectDescription

__all__ = [
    "DSTR_WEIGHT",
    "INPUT_MASK",
    "NUM_PARAMETERS",
    "PARAMETER_NAMES",
    "SHAPE_FUNCTION",
    "GraspArrays",
    "ObjectContext",
    "grasp_parameters",
    "object_context",
    "pack_grasps",
    "padded_size",
    "parameters_of",
    "regularity_parameter",
]

NUM_PARAMETERS = 12
PARAMETER_NAMES = (
    "surface_combination", "available_area", "slenderness", "distance_between_surfaces",
    "mutual_orientation", "external", "distance_gravity_axis", "orientation_gravity_axis",
    "distance_assembly_axis", "orientation_assembly_axis", "roughness", "regularity",
)
# Table 2 reconstruction: which inputs each class's network takes (GRIPPER_CLASSES order).
INPUT_MASK = np.array([
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],  # two-jaw
    [1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1],  # three-jaw
    [1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1, 1],  # magnetic
    [1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1, 1],  # vacuum
    [0, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1],  # expandable
], dtype=np.float32)
# Table 3 reconstruction: function index (1, 2, 3) per [gripper, kind(holes, protrusions),
# distribution(centred, peripheral, intermediate)].
SHAPE_FUNCTION = np.array([
    [[1, 2, 1], [2, 2, 2]],
    [[1, 2, 1], [2, 2, 2]],
    [[2, 1, 1], [3, 3, 3]],
    [[3, 2, 3], [3, 3, 3]],
    [[1, 1, 1], [2, 2, 2]],
], dtype=np.int32)
DSTR_WEIGHT = np.array([0.05, 0.05, 0.1, 0.2, 0.05], dtype=np.float32)
_SINGLE_SURFACE = np.array([0, 0, 1, 1, 0], dtype=bool)  # magnetic, vacuum


class GraspArrays(NamedTuple):
    """Potential grasps as arrays (one row per grasp, padded to K).

    Fields (shapes for K grasps):
      gripper: int32 [K], index into ``GRIPPER_CLASSES``.
      combination: int32 [K], index into ``COMBINATIONS``.
      external: float32 [K], 1 external, 0 internal.
      area: float32 [K], available area A (m^2).
      perimeter: float32 [K], its perimeter P (m).
      contact_1, contact_2: float32 [K, 3], G1 and G2.
      normal_1, normal_2: float32 [K, 3], contact normals.
      closing: float32 [K, 3], unit q (G1 -> G2, or the approach for one-surface grasps).
      approach: float32 [K, 3], unit approach direction of the gripper (grasp frame +z).
      roughness: float32 [K].
      irregularity_kind: int32 [K], 0 none, 1 holes, 2 protrusions.
      irregularity_ratio: float32 [K], r = A_irr / A.
      irregularity_count: float32 [K].
      irregularity_distribution: int32 [K], index into ``DISTRIBUTIONS``.
      valid: bool [K].
    """

    gripper: jax.Array
    combination: jax.Array
    external: jax.Array
    area: jax.Array
    perimeter: jax.Array
    contact_1: jax.Array
    contact_2: jax.Array
    normal_1: jax.Array
    normal_2: jax.Array
    closing: jax.Array
    approach: jax.Array
    roughness: jax.Array
    irregularity_kind: jax.Array
    irregularity_ratio: jax.Array
    irregularity_count: jax.Array
    irregularity_distribution: jax.Array
    valid: jax.Array


class ObjectContext(NamedTuple):
    """Task context of an object: gravity and assembly axes (float32 [3] each)."""

    centre_of_gravity: jax.Array
    gravity: jax.Array
    assembly_point: jax.Array
    assembly_direction: jax.Array


def object_context(obj: ObjectDescription) -> ObjectContext:
    """The :class:`ObjectContext` of an object description."""
    f = lambda v: jnp.asarray(v, jnp.float32)
    return ObjectContext(f(obj.centre_of_gravity), f(obj.gravity), f(obj.assembly_point),
                         f(obj.assembly_direction))


def pack_grasps(grasps: list[PotentialGrasp], *, num_grasps: int | None = None
                ) -> GraspArrays:
    """Potential grasps as :class:`GraspArrays`, padded to ``num_grasps`` rows.

    Args:
      grasps: from :func:`rules.potential_grasps`.
      num_grasps: K (default: ``len(grasps)``, at least 1); must be >= ``len(grasps)``.
    Returns:
      The arrays; rows past ``len(grasps)`` have ``valid = False``.
    """
    k = max(len(grasps), 1) if num_grasps is None else int(num_grasps)
    if k < len(grasps):
        raise ValueError(f"num_grasps={k} is smaller than the {len(grasps)} grasps given")
    kinds = {"none": 0, "holes": 1, "protrusions": 2}

    def col(fn, dtype, shape=()):
        out = np.zeros((k, *shape), dtype)
        for i, g in enumerate(grasps):
            out[i] = fn(g)
        return jnp.asarray(out)

    return GraspArrays(
        gripper=col(lambda g: GRIPPER_CLASSES.index(g.gripper), np.int32),
        combination=col(lambda g: COMBINATIONS.index(g.combination), np.int32),
        external=col(lambda g: float(g.external), np.float32),
        area=col(lambda g: g.area, np.float32),
        perimeter=col(lambda g: g.perimeter, np.float32),
        contact_1=col(lambda g: g.contact_1, np.float32, (3,)),
        contact_2=col(lambda g: g.contact_2, np.float32, (3,)),
        normal_1=col(lambda g: g.normal_1, np.float32, (3,)),
        normal_2=col(lambda g: g.normal_2, np.float32, (3,)),
        closing=col(lambda g: g.closing, np.float32, (3,)),
        approach=col(lambda g: g.approach, np.float32, (3,)),
        roughness=col(lambda g: g.roughness, np.float32),
        irregularity_kind=col(lambda g: kinds[g.regularity.kind], np.int32),
        irregularity_ratio=col(lambda g: g.regularity.area_ratio, np.float32),
        irregularity_count=col(lambda g: g.regularity.count, np.float32),
        irregularity_distribution=col(
            lambda g: DISTRIBUTIONS.index(g.regularity.distribution), np.int32),
        valid=col(lambda g: True, bool),
    )


def _safe_sqrt(x: jax.Array) -> jax.Array:
    """sqrt with a finite gradient at 0 (double where)."""
    ok = x > 1e-12
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def _safe_div(num: jax.Array, den: jax.Array, fallback: float) -> jax.Array:
    """num / den where den > 0, else ``fallback`` (double where)."""
    ok = den > 1e-12
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), fallback)


def _axis_terms(point, closing, axis_point, axis_dir, area, along_axis):
    """(distance parameter, orientation parameter) of one grasp about one axis."""
    rel = point - axis_point
    radial = rel - jnp.dot(rel, axis_dir) * axis_dir
    v_sq = jnp.dot(radial, radial)
    on_axis = v_sq < 1e-12
    v = jnp.sqrt(jnp.where(on_axis, 1.0, v_sq))
    threshold = 0.1 * _safe_sqrt(area)
    distance = jnp.where(on_axis | (v < threshold), 1.0, threshold / v)
    r = radial / v
    q_perp = closing - jnp.dot(closing, axis_dir) * axis_dir
    perp_sq = jnp.dot(q_perp, q_perp)
    perp_norm = jnp.where(perp_sq > 1e-12, jnp.sqrt(jnp.where(perp_sq > 1e-12, perp_sq, 1.0)),
                          0.0)
    jaw_orientation = jnp.where(on_axis, perp_norm, jnp.abs(jnp.dot(closing, r)))
    orientation = jnp.where(along_axis, jnp.abs(jnp.dot(closing, axis_dir)), jaw_orientation)
    return distance, orientation


def regularity_parameter(gripper, kind, ratio, count, distribution) -> jax.Array:
    """p12 = p_shp * p_dstr (Table 3 reconstruction, see the module docstring); scalars."""
    table = jnp.asarray(SHAPE_FUNCTION)
    which = table[gripper, jnp.clip(kind - 1, 0, 1), distribution]
    f = jnp.stack([1.0 - ratio, (1.0 - ratio) ** 2, jnp.exp(-10.0 * ratio)])
    p_shp = f[which - 1]
    w = jnp.asarray(DSTR_WEIGHT)[gripper]
    p_dstr = 1.0 / (1.0 + w * jnp.maximum(count - 1.0, 0.0))
    return jnp.where(kind == 0, 1.0, jnp.clip(p_shp * p_dstr, 0.0, 1.0))


def _one_grasp(g: GraspArrays, context: ObjectContext, area_max, dist_max) -> jax.Array:
    """p1..p12 of one grasp (un-batched fields), masked per gripper class."""
    single = jnp.asarray(_SINGLE_SURFACE)[g.gripper]
    centre = 0.5 * (g.contact_1 + g.contact_2)
    u_vec = g.contact_2 - g.contact_1
    u = _safe_sqrt(jnp.dot(u_vec, u_vec))
    p1 = g.combination.astype(jnp.float32) / (len(COMBINATIONS) - 1)
    p2 = _safe_div(g.area, area_max[g.gripper], 1.0)
    p3 = _safe_div(4.0 * jnp.pi * g.area, g.perimeter ** 2, 0.0)
    p4 = jnp.where(single, 0.0, _safe_div(u, dist_max[g.gripper], 1.0))
    p5 = jnp.abs(jnp.dot(g.normal_1, g.normal_2))
    p6 = g.external
    p7, p8 = _axis_terms(centre, g.closing, context.centre_of_gravity, context.gravity,
                         g.area, single)
    p9, p10 = _axis_terms(centre, g.closing, context.assembly_point,
                          context.assembly_direction, g.area, single)
    p11 = g.roughness
    p12 = regularity_parameter(g.gripper, g.irregularity_kind, g.irregularity_ratio,
                               g.irregularity_count, g.irregularity_distribution)
    params = jnp.stack([p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12]).astype(jnp.float32)
    params = params * jnp.asarray(INPUT_MASK)[g.gripper]
    return jnp.where(g.valid, params, 0.0)


def grasp_parameters(grasps: GraspArrays, context: ObjectContext) -> jax.Array:
    """The twelve grasp parameters of every grasp (pure, jittable).

    A_max and u_max are the largest available area and distance among the valid grasps of
    the same gripper class (section 5).

    Args:
      grasps: K potential grasps (:func:`pack_grasps`).
      context: the object's gravity and assembly axes.
    Returns:
      float32 ``[K, 12]``; rows of invalid grasps are 0; inputs a class's network does not
      take (``INPUT_MASK``) are 0.
    """
    classes = jnp.arange(len(GRIPPER_CLASSES))
    member = (grasps.gripper[None, :] == classes[:, None]) & grasps.valid[None, :]
    u = safe_norm(grasps.contact_2 - grasps.contact_1)
    area_max = jnp.max(jnp.where(member, grasps.area[None, :], 0.0), axis=1)
    dist_max = jnp.max(jnp.where(member, u[None, :], 0.0), axis=1)
    return jax.vmap(_one_grasp, in_axes=(0, None, None, None))(grasps, context, area_max,
                                                               dist_max)


_grasp_parameters_jit = jax.jit(grasp_parameters)


def parameters_of(obj: ObjectDescription, grasps: list[PotentialGrasp]) -> np.ndarray:
    """Un-jitted convenience: ``[len(grasps), 12]`` parameters of an object's grasps."""
    if not grasps:
        return np.zeros((0, NUM_PARAMETERS), np.float32)
    padded = pack_grasps(grasps, num_grasps=padded_size(len(grasps)))
    return np.asarray(_grasp_parameters_jit(padded, object_context(obj)))[: len(grasps)]


def padded_size(count: int) -> int:
    """The next power of two >= count (at least 8): few distinct shapes, few compiles."""
    return max(8, 1 << max(count - 1, 0).bit_length())
