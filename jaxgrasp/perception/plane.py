"""The one support-plane fit: fixed-iteration RANSAC with an explicit key, least-squares refit.

Every depth planner that needs the table (the templates segmentation, the PCA baseline, the
planning frame built when no camera pose is given) goes through :func:`fit_plane`:

1. ``num_iterations`` point triples drawn uniformly among the valid points
   (:func:`ransac_samples`: one uniform number per draw, located among the valid points by a
   cumulative-sum search, O(N + I log N));
2. each triple's plane scores its inliers (distance < ``inlier_threshold``; collinear triples
   score 0) among the scoring points, the best one wins (the first on a tie). The scoring
   points are every point, or with ``score_points`` a fixed stride of about that many
   (every ``ceil(N / score_points)``-th point of the flat order: a regular grid of a depth
   image; the hypotheses are still drawn among all valid points). Scoring is one
   ``[S, I]`` product when it is small (``_SCORE_PRODUCT_MAX`` entries), else one pass per
   hypothesis (``lax.map``);
3. on every point: the winner's inliers, then ``refine_iterations`` rounds of:
   least-squares plane through the inliers
   (:func:`least_squares_plane`, smallest eigenvector of their covariance), inliers again;
   then a last least-squares fit on the final inliers;
4. the normal is oriented towards ``viewpoint`` (a point on the positive side, the camera
   centre) or, without one, to have a positive dot product with ``up_hint`` (a direction);
5. ``found`` when at least ``min_inliers`` points and a fraction ``min_inlier_fraction`` of
   the valid points are inliers and the plane is finite.

Pure, jit-able and vmappable (written for one cloud; ``jax.vmap`` for batches).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.geometry import safe_normalize
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import pytree_dataclass

__all__ = ["Plane", "fit_plane", "least_squares_plane", "ransac_samples", "score_stride"]

# largest [scoring points, hypotheses] product computed at once (16 MiB of float32); larger
# scorings go one hypothesis at a time
_SCORE_PRODUCT_MAX = 1 << 22


@pytree_dataclass
class Plane:
    """A plane ``normal . x = offset`` with its fit quality.

    Attributes:
      normal: unit normal ``[*batch, 3]`` (towards the viewpoint for a table).
      offset: ``[*batch]``.
      inlier_fraction: ``[*batch]`` fraction of the valid points within the inlier
        threshold (1 for a plane built without a fit).
      found: ``[*batch]`` bool, whether the fit met its acceptance criteria.
    """

    normal: Float[HostOrDeviceArray, "*batch 3"]
    offset: Float[HostOrDeviceArray, "*batch"]
    inlier_fraction: Float[HostOrDeviceArray, "*batch"] | None = None
    found: Bool[HostOrDeviceArray, "*batch"] | None = None

    def signed_distance(self, points: Float[Array, "*batch N 3"]) -> Float[Array, "*batch N"]:
        """Height of each point above the plane (along the normal)."""
        return jnp.sum(points * self.normal[..., None, :], -1) - self.offset[..., None]


def least_squares_plane(
    points: Float[Array, "N 3"], weights: Float[Array, " N"]
) -> tuple[Float[Array, " 3"], Float[Array, ""], Float[Array, " 3"]]:
    """Least-squares plane through weighted points (0 weight ignores a point).

    Returns:
      (unit normal ``[3]`` (sign arbitrary), offset, weighted centroid ``[3]``).
    """
    # The centroid and the six second moments about it as two matrix-vector products
    # (weights @ [N, 3], weights @ [N, 6]): XLA's CPU dot for ``centred.T @ centred``
    # ([3, N] x [N, 3]) took 3.3 ms at N = 640 x 480, these about 1.3 ms, batched or not
    # (elementwise reductions were faster alone but 5-7x slower under vmap, and their sums
    # changed with the batch size). Full float32 precision: a GPU's default (TF32) would move
    # the centroid by millimetres.
    dot = functools.partial(jnp.matmul, precision=jax.lax.Precision.HIGHEST)
    total = jnp.sum(weights)
    safe_total = jnp.where(total > 0, total, 1.0)
    centroid = dot(weights, points) / safe_total
    d = points - centroid[None, :]
    products = d[:, jnp.array([0, 0, 0, 1, 1, 2])] * d[:, jnp.array([0, 1, 2, 1, 2, 2])]
    xx, xy, xz, yy, yz, zz = dot(weights, products) / safe_total
    cov = jnp.stack([jnp.stack([xx, xy, xz]), jnp.stack([xy, yy, yz]),
                     jnp.stack([xz, yz, zz])])
    _, vecs = jnp.linalg.eigh(cov)
    normal = vecs[:, 0]
    return normal, jnp.dot(normal, centroid), centroid


def ransac_samples(key: Array, valid: Bool[Array, " N"], *, iterations: int) -> Int[Array, "I 3"]:
    """Indices ``[iterations, 3]`` of RANSAC point triples, uniform among the valid points.

    Draws u ~ U[0, 1) and takes the floor(u * count)-th valid point (cumulative-sum search).
    """
    count = jnp.sum(valid)
    rank = jnp.floor(jax.random.uniform(key, (iterations, 3)) * count).astype(jnp.int32)
    cumulative = jnp.cumsum(valid.astype(jnp.int32))
    idx = jnp.searchsorted(cumulative, rank + 1, side="left")
    return jnp.clip(idx, 0, valid.shape[0] - 1)


def score_stride(num_points: int, score_points: int | None) -> int:
    """The stride of the RANSAC scoring points: ``ceil(num_points / score_points)`` (1 for
    ``None``, every point)."""
    if score_points is None:
        return 1
    if score_points < 1:
        raise ValueError(f"score_points must be >= 1 or None, got {score_points!r}")
    return max(1, -(-num_points // score_points))


def fit_plane(
    key: Array,
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    *,
    num_iterations: int = 128,
    inlier_threshold: float = 0.008,
    refine_iterations: int = 2,
    viewpoint: Float[Array, " 3"] | None = None,
    up_hint: Float[Array, " 3"] | None = None,
    min_inlier_fraction: float = 0.0,
    min_inliers: int = 3,
    score_points: int | None = None,
) -> tuple[Plane, Bool[Array, " N"]]:
    """Dominant plane of one cloud by fixed-iteration RANSAC plus least-squares refits.

    Args:
      key: PRNG key for the hypotheses.
      points: ``[N, 3]`` (anything where ``valid`` is False, NaN included).
      valid: ``[N]`` mask.
      num_iterations: RANSAC hypotheses I (static).
      inlier_threshold: inlier distance in metres.
      refine_iterations: rounds of least-squares refit and inlier update (static).
      viewpoint: ``[3]`` a point on the positive side of the plane (the camera centre).
      up_hint: ``[3]`` direction the normal should agree with when no ``viewpoint`` is
        given (default +z).
      min_inlier_fraction: ``found`` needs at least this fraction of the valid points.
      min_inliers: ``found`` needs at least this many inliers.
      score_points: about how many points score the hypotheses (static; a fixed stride,
        :func:`score_stride`); None: every point. The winner's inliers and the refits
        always use every point.
    Returns:
      (:class:`Plane` with unit normal, inlier mask ``[N]``).
    """
    dtype = points.dtype if jnp.issubdtype(points.dtype, jnp.floating) else jnp.float32
    pts = jnp.where(valid[:, None], points, 0.0).astype(dtype)
    triples = ransac_samples(key, valid, iterations=num_iterations)
    a, b, c = pts[triples[:, 0]], pts[triples[:, 1]], pts[triples[:, 2]]
    normals = safe_normalize(jnp.cross(b - a, c - a))
    offsets = jnp.sum(normals * a, -1)

    stride = score_stride(pts.shape[0], score_points)
    score_pts, score_valid = pts[::stride], valid[::stride]

    def count(plane):
        """Inliers of one hypothesis (one fused pass over the scoring points)."""
        n, o = plane
        return jnp.sum((jnp.abs(score_pts @ n - o) < inlier_threshold) & score_valid)

    if score_pts.shape[0] * num_iterations <= _SCORE_PRODUCT_MAX:
        # full float32 precision: a GPU's default (TF32) would move the distances by ~1 mm
        dist = jnp.matmul(score_pts, normals.T, precision=jax.lax.Precision.HIGHEST)
        near = jnp.abs(dist - offsets[None, :]) < inlier_threshold
        counts = jnp.sum(near & score_valid[:, None], 0)
    else:
        counts = jax.lax.map(count, (normals, offsets))
    counts = counts * (jnp.sum(normals * normals, -1) > 0.5)
    best = jnp.argmax(counts)
    inliers = valid & (jnp.abs(pts @ normals[best] - offsets[best]) < inlier_threshold)
    for _ in range(refine_iterations):
        normal, offset, _ = least_squares_plane(pts, inliers.astype(dtype))
        inliers = valid & (jnp.abs(pts @ normal - offset) < inlier_threshold)
    normal, offset, _ = least_squares_plane(pts, inliers.astype(dtype))
    if viewpoint is not None:
        flip = jnp.dot(normal, jnp.asarray(viewpoint, dtype)) - offset < 0
    else:
        hint = jnp.array([0.0, 0.0, 1.0], dtype) if up_hint is None else up_hint
        flip = jnp.dot(normal, jnp.asarray(hint, dtype)) < 0
    normal = jnp.where(flip, -normal, normal)
    offset = jnp.where(flip, -offset, offset)
    num_valid = jnp.sum(valid)
    num_inliers = jnp.sum(inliers)
    fraction = num_inliers / jnp.maximum(num_valid, 1).astype(dtype)
    found = ((num_inliers >= min_inliers) & (fraction >= min_inlier_fraction)
             & jnp.all(jnp.isfinite(normal)) & jnp.isfinite(offset))
    return Plane(normal=normal, offset=offset, inlier_fraction=fraction.astype(dtype),
                 found=found), inliers
