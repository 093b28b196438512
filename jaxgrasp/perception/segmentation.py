"""Tabletop segmentation for seed 004: table plane by RANSAC, object points, clustering.

The paper (Herzog et al. 2014, section 3.1.3) "fits a plane into the point cloud and
subtracts points that are close to it", then clusters the rest. Here:

- :func:`fit_plane_ransac`: the one support-plane RANSAC
  (:func:`jaxgrasp.perception.plane.fit_plane`: fixed iterations, explicit key,
  least-squares refits on the inliers) with seed 004's defaults, oriented towards the
  viewpoint. The hypotheses are scored on a fixed stride of about
  :data:`RANSAC_SCORE_POINTS` points (an engineering choice, not the paper's: scoring 128
  hypotheses over every pixel of a 640x480 image was most of the template planner's CPU
  time); the winner's inliers and the least-squares refits use every point.
- :func:`object_mask`: points above the plane by more than ``min_height``.
- :func:`cluster_points`: label propagation over a radius graph on a padded subsample
  (``lax.while_loop`` to convergence, bounded by ``max_steps``), clusters ranked by size.

Every function is pure and jit-able; shapes are fixed (padding plus ``valid`` masks).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.perception.plane import Plane, fit_plane, least_squares_plane
from jaxgrasp.types import pytree_dataclass

__all__ = [
    "Plane",
    "Segmentation",
    "cluster_points",
    "fit_plane_ransac",
    "object_mask",
    "refine_plane",
    "segment_scene",
    "subsample",
    "RANSAC_SCORE_POINTS",
]

# About this many points score the RANSAC hypotheses (a fixed stride over the cloud; see
# jaxgrasp.perception.plane.score_stride): 16384 of 307,200 pixels at 640x480 (stride 19),
# every point of a cloud of at most 16384 (160x120). The stride only estimates each
# hypothesis' inlier count; the winner is refitted on every point, so the table plane is the
# full scoring's whenever both pick a hypothesis on the table (tests/test_segmentation.py,
# tests/test_templates_speed.py).
RANSAC_SCORE_POINTS = 16384


@pytree_dataclass
class Segmentation:
    """A segmented tabletop cloud, subsampled to fixed sizes.

    Attributes:
      table: the fitted table plane.
      points: subsampled scene points ``[M, 3]`` (object points first choice).
      valid: ``[M]`` mask of real points.
      labels: cluster of each point ``[M]`` in ``[0, max_clusters)``, -1 for none.
      cluster_valid: ``[max_clusters]`` clusters that have at least ``min_cluster_size``
        points, largest first.
      cluster_size: ``[max_clusters]`` number of points of each cluster.
      num_table_inliers: ``[]`` RANSAC inlier count of the final plane.
    """

    table: Plane
    points: Float[Array, "M 3"]
    valid: Bool[Array, " M"]
    labels: Int[Array, " M"]
    cluster_valid: Bool[Array, " K"]
    cluster_size: Int[Array, " K"]
    num_table_inliers: Int[Array, ""]


def refine_plane(points: Array, weights: Array, up_hint: Array) -> Plane:
    """Least-squares plane through weighted points, normal towards the point ``up_hint``.

    A thin wrapper of :func:`jaxgrasp.perception.plane.least_squares_plane`, kept for
    experiments that call it.
    """
    normal, offset, centroid = least_squares_plane(points, weights)
    flip = jnp.sum(normal * (up_hint - centroid)) < 0
    normal = jnp.where(flip, -normal, normal)
    return Plane(normal=normal, offset=jnp.where(flip, -offset, offset))


def fit_plane_ransac(
    key: Array,
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    *,
    up_hint: Float[Array, " 3"],
    num_iterations: int = 128,
    inlier_threshold: float = 0.008,
    refine_iterations: int = 2,
    score_points: int | None = RANSAC_SCORE_POINTS,
) -> tuple[Plane, Bool[Array, " N"]]:
    """The table plane: :func:`jaxgrasp.perception.plane.fit_plane` with seed 004's defaults.

    Args:
      key: PRNG key for the hypotheses.
      points: ``[N, 3]`` points; valid: ``[N]`` mask.
      up_hint: ``[3]`` a point on the positive side (the viewpoint).
      num_iterations, inlier_threshold, refine_iterations, score_points: as in
        ``fit_plane`` (``score_points``: :data:`RANSAC_SCORE_POINTS`; None scores on every
        point).
    Returns:
      (plane, inliers ``[N]``).
    """
    return fit_plane(key, points, valid, num_iterations=num_iterations,
                     inlier_threshold=inlier_threshold, refine_iterations=refine_iterations,
                     viewpoint=up_hint, score_points=score_points)


def object_mask(
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    table: Plane,
    *,
    min_height: float = 0.008,
    max_height: float = 0.6,
) -> Bool[Array, " N"]:
    """Points above the table by more than ``min_height`` (and below ``max_height``)."""
    h = table.signed_distance(points)
    return valid & (h > min_height) & (h < max_height)


def subsample(key: Array, mask: Bool[Array, " N"], size: int) -> tuple[Int[Array, " S"], Array]:
    """``size`` distinct indices drawn uniformly among ``mask`` (padded; returns idx, valid)."""
    n = mask.shape[0]
    noise = jax.random.uniform(key, (n,))
    score = jnp.where(mask, noise, -1.0)
    k = min(size, n)
    _, idx = jax.lax.top_k(score, k)
    ok = mask[idx]
    if k < size:
        idx = jnp.concatenate([idx, jnp.zeros((size - k,), idx.dtype)])
        ok = jnp.concatenate([ok, jnp.zeros((size - k,), bool)])
    return idx, ok


def cluster_points(
    points: Float[Array, "M 3"],
    valid: Bool[Array, " M"],
    *,
    radius: float = 0.015,
    max_clusters: int = 4,
    min_cluster_size: int = 20,
    max_steps: int = 256,
) -> tuple[Int[Array, " M"], Bool[Array, " K"], Int[Array, " K"]]:
    """Connected components of the radius graph by min-label propagation.

    Each point starts with its own index as label and repeatedly takes the smallest label
    among its neighbours (distance < ``radius``) with pointer jumping, until nothing
    changes (bounded by ``max_steps``). Clusters are then ranked by size.

    Args:
      points: ``[M, 3]``; valid: ``[M]``.
      radius: neighbour distance (metres).
      max_clusters: K, the number of clusters kept (static).
      min_cluster_size: smaller clusters are marked invalid.
      max_steps: bound on propagation rounds.
    Returns:
      (labels ``[M]`` in ``[0, K)`` or -1, cluster_valid ``[K]``, cluster_size ``[K]``).
    """
    m = points.shape[0]
    sq = jnp.sum(points * points, -1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * points @ points.T
    adj = (d2 < radius * radius) & valid[:, None] & valid[None, :]
    init = jnp.where(valid, jnp.arange(m), m)

    def step(state):
        labels, _, i = state
        neigh = jnp.min(jnp.where(adj, labels[None, :], m), axis=1)
        new = jnp.minimum(labels, neigh)
        new = jnp.where(valid, jnp.minimum(new, new[jnp.clip(new, 0, m - 1)]), m)
        return new, jnp.any(new != labels), i + 1

    labels, _, _ = jax.lax.while_loop(
        lambda s: s[1] & (s[2] < max_steps), step, (init, jnp.array(True), jnp.array(0))
    )
    roots = jnp.clip(labels, 0, m - 1)
    sizes = jnp.zeros((m,), jnp.int32).at[roots].add(valid.astype(jnp.int32))
    k = min(max_clusters, m)
    top_size, top_root = jax.lax.top_k(sizes, k)
    match = (roots[:, None] == top_root[None, :]) & valid[:, None]  # [M, K]
    cluster_valid = top_size >= min_cluster_size
    match = match & cluster_valid[None, :]
    out = jnp.where(jnp.any(match, 1), jnp.argmax(match, 1), -1).astype(jnp.int32)
    if k < max_clusters:
        pad = max_clusters - k
        cluster_valid = jnp.concatenate([cluster_valid, jnp.zeros((pad,), bool)])
        top_size = jnp.concatenate([top_size, jnp.zeros((pad,), top_size.dtype)])
    return out, cluster_valid, top_size.astype(jnp.int32)


def segment_scene(
    key: Array,
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    viewpoint: Float[Array, " 3"],
    *,
    num_points: int = 1024,
    max_clusters: int = 4,
    ransac_iterations: int = 128,
    inlier_threshold: float = 0.008,
    min_height: float = 0.008,
    cluster_radius: float = 0.015,
    min_cluster_size: int = 20,
    ransac_score_points: int | None = RANSAC_SCORE_POINTS,
) -> Segmentation:
    """Table plane, object points (subsampled to ``num_points``) and their clusters.

    Args:
      key: PRNG key (RANSAC hypotheses and the subsample).
      points: ``[N, 3]`` world points of a depth image; valid: ``[N]``.
      viewpoint: ``[3]`` camera centre in the world.
      num_points: M, size of the padded object subsample (static).
      max_clusters: K (static).
      ransac_score_points: points scoring the RANSAC hypotheses (static; see
        :func:`fit_plane_ransac`).
    Returns:
      :class:`Segmentation`.
    """
    k_plane, k_sub = jax.random.split(key)
    table, inliers = fit_plane_ransac(
        k_plane, points, valid, up_hint=viewpoint, num_iterations=ransac_iterations,
        inlier_threshold=inlier_threshold, score_points=ransac_score_points,
    )
    objects = object_mask(points, valid, table, min_height=min_height) & ~inliers
    idx, ok = subsample(k_sub, objects, num_points)
    sub = points[idx]
    labels, cluster_valid, sizes = cluster_points(
        sub, ok, radius=cluster_radius, max_clusters=max_clusters,
        min_cluster_size=min_cluster_size,
    )
    return Segmentation(
        table=table, points=sub, valid=ok, labels=labels, cluster_valid=cluster_valid,
        cluster_size=sizes, num_table_inliers=jnp.sum(inliers).astype(jnp.int32),
    )
