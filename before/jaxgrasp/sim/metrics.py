"""Analytic grasp metrics in JAX: antipodal force closure and the Ferrari-Canny epsilon.

Every function is pure and broadcasts over leading batch axes (or is written for one grasp
and meant for ``jax.vmap``, as stated); normalisations use the double ``jnp.where``.

Force closure follows graspnetAPI / Dex-Net (``PointGraspMetrics3D.force_closure``): with
inward normals n_k = -normal_k, for each contact the line to the other contact must lie
inside the friction cone: arccos(|n_k . (p_other - p_k)| / (|n_k| |p_other - p_k|)) <=
arctan(mu) (``use_abs_value=True``, their default; without it a negative projection fails).
Coincident contacts fail. Unlike the reference, a zero normal fails too (the reference's NaN
comparison would pass it).

Ferrari-Canny epsilon (L1 / "epsilon" quality): each contact's friction cone is linearised
with ``num_edges`` edges f_j = n + mu (cos(2 pi j / m) t1 + sin(2 pi j / m) t2) (as Dex-Net's
``friction_cone``, not renormalised); primitive wrenches w = (f, torque_scaling (p - c) x f);
epsilon = distance from the origin to the boundary of the convex hull of all w when the origin
is inside, else 0. Two ways to get it:
  - :func:`epsilon_support` (pure JAX, jit/vmap): epsilon = min over unit directions u of the
    support function h(u) = max_i u . w_i. A fixed set of directions is refined by projected
    subgradient steps on the sphere; any direction gives h(u) >= epsilon, so the result is an
    upper bound that converges to epsilon (and is 0 when some direction has h(u) < 0).
  - :func:`hull_facets` (scipy Qhull, outside jit, padded to a fixed facet count) then
    :func:`epsilon_from_facets` (JAX): exact.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxgrasp.geometry import safe_norm, safe_normalize

__all__ = [
    "epsilon_from_facets",
    "epsilon_support",
    "ferrari_canny",
    "force_closure",
    "friction_cone_edges",
    "hull_facets",
    "primitive_wrenches",
    "tangent_basis",
    "wrench_directions",
]


def force_closure(
    p1: Float[Array, "*b 3"],
    n1: Float[Array, "*b 3"],
    p2: Float[Array, "*b 3"],
    n2: Float[Array, "*b 3"],
    *,
    mu: float | Array,
    use_abs_value: bool = True,
) -> Bool[Array, "*b"]:
    """Antipodal force-closure test of two contacts (graspnetAPI's rule).

    Args:
      p1, p2: contact points ``[*b, 3]``.
      n1, n2: OUTWARD surface normals at the contacts ``[*b, 3]`` (any length).
      mu: friction coefficient (scalar or broadcastable to ``[*b]``).
      use_abs_value: ignore the normals' orientation (graspnetAPI's default).
    Returns:
      ``[*b]`` bool, True when both contact lines lie inside the friction cones.
    """
    half_angle = jnp.arctan(jnp.asarray(mu, jnp.float32))

    def inside(normal_out, contact, other):
        normal = -normal_out
        diff = other - contact
        n_len = safe_norm(normal)
        d_len = safe_norm(diff)
        ok_len = (n_len > 0) & (d_len > 0)
        proj = jnp.sum(normal * diff, -1) / jnp.where(ok_len, n_len, 1.0)
        if use_abs_value:
            proj = jnp.abs(proj)
        cos_alpha = jnp.clip(proj / jnp.where(ok_len, d_len, 1.0), -1.0, 1.0)
        alpha = jnp.arccos(cos_alpha)
        return ok_len & (proj >= 0) & (alpha <= half_angle)

    same = jnp.all(p1 == p2, -1)
    return ~same & inside(n1, p1, p2) & inside(n2, p2, p1)


def tangent_basis(normal: Float[Array, "*b 3"]) -> tuple[Array, Array]:
    """Two unit tangents (t1, t2) orthogonal to ``normal``: t1 = n x e_k with e_k the axis
    least aligned with n, t2 = n x t1 (n normalised first)."""
    n = safe_normalize(normal)
    k = jnp.argmin(jnp.abs(n), axis=-1)
    axis = jax.nn.one_hot(k, 3, dtype=n.dtype)
    t1 = safe_normalize(jnp.cross(n, axis))
    t2 = jnp.cross(n, t1)
    return t1, t2


def friction_cone_edges(
    normal_in: Float[Array, "*b 3"], *, mu: float | Array, num_edges: int = 8
) -> Float[Array, "*b m 3"]:
    """Edges of the linearised friction cone about an inward normal (Dex-Net's form).

    Args:
      normal_in: inward contact normal ``[*b, 3]`` (normalised here).
      mu: friction coefficient.
      num_edges: m, the number of cone edges.
    Returns:
      ``[*b, m, 3]`` edges n + mu (cos a_j t1 + sin a_j t2), a_j = 2 pi j / m.
    """
    n = safe_normalize(normal_in)
    t1, t2 = tangent_basis(n)
    a = jnp.arange(num_edges, dtype=n.dtype) * (2 * jnp.pi / num_edges)
    mu = jnp.broadcast_to(jnp.asarray(mu, n.dtype), n.shape[:-1])[..., None, None]
    shape = n.shape[:-1] + (num_edges, 1)
    cos, sin = (jnp.broadcast_to(f(a)[:, None], shape) for f in (jnp.cos, jnp.sin))
    tang = cos * t1[..., None, :] + sin * t2[..., None, :]
    return n[..., None, :] + mu * tang


def primitive_wrenches(
    points: Float[Array, "*b C 3"],
    normals_in: Float[Array, "*b C 3"],
    *,
    mu: float | Array,
    center: Float[Array, "*b 3"],
    num_edges: int = 8,
    torque_scaling: float = 1.0,
) -> Float[Array, "*b N 6"]:
    """Primitive contact wrenches of C contacts, N = C * num_edges.

    Args:
      points: contact points ``[*b, C, 3]``.
      normals_in: inward normals ``[*b, C, 3]``.
      mu: friction coefficient.
      center: the object's reference point for torques ``[*b, 3]`` (e.g. its centre of mass).
      num_edges: friction cone edges per contact.
      torque_scaling: multiplies the torques (Dex-Net uses 1 / object radius).
    Returns:
      ``[*b, C * num_edges, 6]`` wrenches (force, scaled torque).
    """
    edges = friction_cone_edges(normals_in, mu=mu, num_edges=num_edges)  # [*b, C, m, 3]
    arm = points - center[..., None, :]
    torques = jnp.cross(arm[..., None, :], edges) * torque_scaling
    w = jnp.concatenate([edges, torques], -1)
    return w.reshape(*w.shape[:-3], w.shape[-3] * w.shape[-2], 6)


def wrench_directions(num: int, *, seed: int = 0) -> Float[Array, "D 6"]:
    """``num`` fixed unit directions in R^6 (Gaussian, seeded) plus the 12 axis directions."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(num, 6))
    d = np.concatenate([np.eye(6), -np.eye(6), d])
    return jnp.asarray(d / np.linalg.norm(d, axis=-1, keepdims=True), jnp.float32)


def epsilon_support(
    wrenches: Float[Array, "N 6"],
    *,
    directions: Float[Array, "D 6"],
    refine_steps: int = 100,
    step_size: float = 0.2,
) -> Float[Array, ""]:
    """Ferrari-Canny epsilon of one wrench set from the support function (pure JAX).

    epsilon = min over unit u of h(u) = max_i u . w_i (clipped at 0). Each start direction
    is refined by ``refine_steps`` projected gradient steps on the sphere of the smoothed
    support tau log sum exp(u . w / tau), with tau and the step annealed geometrically
    (from 0.1 to 0.001 and from ``step_size`` to 0.01 ``step_size``, relative to the largest
    wrench norm); the best true h(u) met along the way is kept. Every u gives h(u) >=
    epsilon, so the result is an upper bound of the exact value. Written for one grasp.

    Args:
      wrenches: ``[N, 6]`` primitive wrenches.
      directions: ``[D, 6]`` unit start directions (:func:`wrench_directions`).
      refine_steps: gradient iterations.
      step_size: initial step on the unit sphere.
    Returns:
      ``[]`` epsilon >= 0.
    """
    scale = jnp.max(safe_norm(wrenches))
    w = wrenches / jnp.where(scale > 0, scale, 1.0)

    def support(u):
        return jnp.max(u @ w.T, axis=-1)  # [D]

    def step(carry, frac):
        u, best = carry
        tau = 0.1 * (0.01 ** frac)
        eta = step_size * (0.01 ** frac)
        weights = jax.nn.softmax((u @ w.T) / tau, axis=-1)  # [D, N]
        grad = weights @ w  # [D, 6]
        tangential = grad - jnp.sum(grad * u, -1, keepdims=True) * u
        u = safe_normalize(u - eta * tangential)
        return (u, jnp.minimum(best, support(u))), None

    fracs = jnp.arange(refine_steps, dtype=jnp.float32) / max(refine_steps - 1, 1)
    (_, best), _ = jax.lax.scan(step, (directions, support(directions)), fracs)
    return jnp.maximum(jnp.min(best), 0.0) * scale


def hull_facets(wrenches: np.ndarray, *, max_facets: int = 4096):
    """Facets of the wrench hull with scipy (host side, outside jit), padded.

    Args:
      wrenches: ``[N, 6]`` NumPy wrenches (N >= 7, full rank).
      max_facets: padding size F.
    Returns:
      (offsets ``[F]`` of the facet planes u . x + offset = 0 with unit normals u pointing
      out, valid ``[F]``); a degenerate (flat) hull gives no valid facet.
    """
    from scipy.spatial import ConvexHull, QhullError

    offsets = np.zeros(max_facets, np.float32)
    valid = np.zeros(max_facets, bool)
    try:
        eq = ConvexHull(np.asarray(wrenches, np.float64)).equations
    except (QhullError, ValueError):
        return offsets, valid
    if eq.shape[0] > max_facets:
        raise ValueError(f"hull_facets: {eq.shape[0]} facets exceed max_facets={max_facets}")
    offsets[: eq.shape[0]] = eq[:, -1]
    valid[: eq.shape[0]] = True
    return offsets, valid


def epsilon_from_facets(offsets: Float[Array, "*b F"], valid: Bool[Array, "*b F"]) -> Array:
    """Exact epsilon from hull facet offsets: min(-offset) if the origin is inside (all
    offsets <= 0), else 0; 0 for a hull without facets. ``[*b]``."""
    dist = jnp.where(valid, -offsets, jnp.inf)
    inside = jnp.all(jnp.where(valid, offsets <= 0, True), -1) & jnp.any(valid, -1)
    return jnp.where(inside, jnp.min(dist, -1), 0.0)


def ferrari_canny(
    points: Float[Array, "C 3"],
    normals_in: Float[Array, "C 3"],
    *,
    mu: float | Array,
    center: Float[Array, "3"],
    num_edges: int = 8,
    torque_scaling: float = 1.0,
    directions: Float[Array, "D 6"] | None = None,
) -> Float[Array, ""]:
    """Ferrari-Canny epsilon of one contact set, pure JAX (support-function approximation).

    Args:
      points: ``[C, 3]`` contact points.
      normals_in: ``[C, 3]`` inward normals.
      mu: friction coefficient.
      center: torque reference point ``[3]``.
      num_edges: friction cone edges.
      torque_scaling: torque scale (1 / object radius in Dex-Net).
      directions: start directions (default :func:`wrench_directions` of 512).
    Returns:
      ``[]`` epsilon (an upper bound converging to the exact value; see module docstring).
    """
    w = primitive_wrenches(points, normals_in, mu=mu, center=center, num_edges=num_edges,
                           torque_scaling=torque_scaling)
    dirs = wrench_directions(512) if directions is None else directions
    return epsilon_support(w, directions=dirs)
