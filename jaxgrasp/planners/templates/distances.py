"""Distances A (eqs. 1-4) and B (eq. 5), the matching cost (eq. 6) and the batched
|C| x |L| matching with failure feedback (paper sections 2.5, 2.6)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxgrasp.planners.templates.config import TemplateParams
from jaxgrasp.planners.templates.heightmap import Heightmap, TileType, apply_envelope

__all__ = [
    "ACCELERATOR_CHUNK_PAIRS",
    "CPU_CHUNK_PAIRS",
    "auto_chunk_size",
    "distance_a",
    "distance_b",
    "failure_gamma",
    "match_costs",
    "matching_cost",
    "pair_distance",
]


def distance_a(c: Heightmap, l: Heightmap, params: TemplateParams) -> Float[Array, "*b"]:
    """Distance A, sigma = o_sigma * s_sigma (eqs. 1-4) of masked heightmaps (broadcasts).

    s_sigma = (1/n^2) sum_i W_i |c_i - l_i| with W = w1 where both tiles are surface, else w2;
    o_sigma = max(#s(c), #s(l)) / #s(c, l), capped at 1000.
    """
    t = c.heights.shape[-1]
    cs = c.types == TileType.SURFACE
    ls = l.types == TileType.SURFACE
    both = cs & ls
    diff = jnp.abs(c.heights - l.heights)
    s_sigma = jnp.sum(jnp.where(both, params.w1, params.w2) * diff, -1) / t
    n_c = jnp.sum(cs, -1).astype(jnp.float32)
    n_l = jnp.sum(ls, -1).astype(jnp.float32)
    n_cl = jnp.sum(both, -1).astype(jnp.float32)
    most = jnp.maximum(n_c, n_l)
    ratio = jnp.where(most > 0, n_cl / jnp.where(most > 0, most, 1.0), 0.0)
    o_sigma = 1.0 / jnp.clip(ratio, 1e-3, 1.0)
    return o_sigma * s_sigma


def distance_b(c: Heightmap, l: Heightmap, params: TemplateParams) -> Float[Array, "*b"]:
    """Distance B, kappa = k0 s_kappa + o_kappa (eq. 5) of masked heightmaps (broadcasts).

    o_kappa = (1/n^2) sum_j k_j (max{#j(c), #j(l)} - #j(c, l)); s_kappa = (1/n^2) sum |c - l|.
    """
    t = c.heights.shape[-1]
    weights = (params.k_surface, params.k_void, params.k_occlusion, params.k_background)
    o_kappa = 0.0
    for tile_type, k in zip(TileType, weights):
        cj = c.types == tile_type
        lj = l.types == tile_type
        n_c = jnp.sum(cj, -1).astype(jnp.float32)
        n_l = jnp.sum(lj, -1).astype(jnp.float32)
        n_cl = jnp.sum(cj & lj, -1).astype(jnp.float32)
        o_kappa = o_kappa + k * (jnp.maximum(n_c, n_l) - n_cl)
    s_kappa = jnp.sum(jnp.abs(c.heights - l.heights), -1) / t
    return params.k0 * s_kappa + o_kappa / t


def pair_distance(
    c: Heightmap, l: Heightmap, envelope: Array, params: TemplateParams, *, distance: str
) -> Array:
    """Distance of c and l after both are masked with the hand envelope (broadcasts)."""
    fn = distance_a if distance == "A" else distance_b
    return fn(apply_envelope(c, envelope), apply_envelope(l, envelope), params)


def _feedback_factor(x: Array | float, k: Array | float) -> Array:
    """1 - exp(-k x^2), floored at 1e-4; 1 for x = inf (no failures)."""
    finite = jnp.isfinite(x)
    xs = jnp.where(finite, x, 0.0)
    return jnp.where(finite, jnp.maximum(1.0 - jnp.exp(-k * xs * xs), 1e-4), 1.0)


def matching_cost(sigma: Array | float, beta: Array | float, gamma: Array | float,
                  params: TemplateParams) -> Array:
    """m = sigma / ([1 - exp(-k1 beta^2)] [1 - exp(-k2 gamma^2)]) (eq. 6)."""
    return sigma / (_feedback_factor(beta, params.k1) * _feedback_factor(gamma, params.k2))


_CODE_SHIFT = {TileType.SURFACE: 0, TileType.OCCLUSION: 10, TileType.BACKGROUND: 20}


def _candidate_terms(hm: Heightmap) -> tuple[Array, Array, Array]:
    """Void heights pushed to -1e9 (so max(h, envelope) masks them) and packed type codes."""
    void = hm.types == TileType.VOID
    heights = jnp.where(void, -1e9, hm.heights)
    code = jnp.zeros(hm.types.shape, jnp.int32)
    for tile_type, shift in _CODE_SHIFT.items():
        code = jnp.where(hm.types == tile_type, jnp.int32(1 << shift), code)
    return heights, hm.types, code


def _type_counts(types: Array) -> Array:
    """``[..., 4]`` number of tiles of each TileType."""
    return jnp.stack([jnp.sum(types == t, -1) for t in TileType], -1).astype(jnp.float32)


def _unpack(packed: Array) -> list[Array]:
    """Three 10-bit counts (surface, occlusion, background) from a packed int32 sum."""
    return [((packed >> shift) & 1023).astype(jnp.float32) for shift in (0, 10, 20)]


def _fast_distance(
    c: tuple[Array, Array, Array], envelope: Array, lib: Heightmap, lib_counts: Array,
    params: TemplateParams, distance: str,
) -> Array:
    """Distance of candidate terms c against masked templates ``lib`` (broadcasting).

    Equal to ``pair_distance`` where both masked maps have a surface tile (inf otherwise:
    a hand region without object surface cannot hold a grasp), written as a few fused
    reductions over the tiles: masked type counts and overlaps are packed three 10-bit counts
    per int32.
    """
    ch, ct, code = c
    t = ch.shape[-1]
    keep = ch >= envelope  # candidate tile survives the hand mask (void tiles never do)
    same = keep & (ct == lib.types)
    diff = jnp.abs(jnp.maximum(ch, envelope) - lib.heights)
    n_c = _unpack(jnp.sum(jnp.where(keep, code, 0), -1))
    n_cl = _unpack(jnp.sum(jnp.where(same, code, 0), -1))
    n_l = [lib_counts[..., int(j)] for j in (TileType.SURFACE, TileType.OCCLUSION,
                                             TileType.BACKGROUND)]
    # A hand region without object surface (in either map) is no grasp: distance inf.
    has_surface = (n_c[0] > 0) & (n_l[0] > 0)
    if distance == "A":
        both = jnp.sum(jnp.where(same & (ct == TileType.SURFACE), diff, 0.0), -1)
        s_sigma = (params.w2 * jnp.sum(diff, -1) + (params.w1 - params.w2) * both) / t
        most = jnp.maximum(n_c[0], n_l[0])
        ratio = jnp.where(most > 0, n_cl[0] / jnp.where(most > 0, most, 1.0), 0.0)
        return jnp.where(has_surface, s_sigma / jnp.clip(ratio, 1e-3, 1.0), jnp.inf)
    void_cl = jnp.sum(((~keep) & (lib.types == TileType.VOID)).astype(jnp.int32), -1)
    n_c_void = t - (n_c[0] + n_c[1] + n_c[2])
    o_kappa = (
        params.k_surface * (jnp.maximum(n_c[0], n_l[0]) - n_cl[0])
        + params.k_occlusion * (jnp.maximum(n_c[1], n_l[1]) - n_cl[1])
        + params.k_background * (jnp.maximum(n_c[2], n_l[2]) - n_cl[2])
        + params.k_void * (jnp.maximum(n_c_void, lib_counts[..., int(TileType.VOID)])
                           - void_cl.astype(jnp.float32))
    )
    return jnp.where(has_surface, params.k0 * jnp.sum(diff, -1) / t + o_kappa / t, jnp.inf)


CPU_CHUNK_PAIRS = 1 << 18
"""Tile pairs per chunk of the |C| x |L| matching on a CPU backend (the auto chunk size).

The pairs of a chunk are materialised several times over (the masked heights, the packed
type codes: about five ``[B, L, T]`` arrays), so a chunk that fits a CPU's caches runs
several times faster than one that streams through memory. Measured on the 2-core CPU
(C = 512 candidates, L = 16 entries, one failure, n = 30; process CPU time, load 17):
one chunk (the old 2^25 rule) 143 ms, 256 candidates per chunk 90 ms, 64: 33 ms, 16 (this
rule): 22 ms, 4: 20 ms. Results agree to 1 ulp (XLA sums a chunk's tiles in an order that
depends on its shape).
"""
ACCELERATOR_CHUNK_PAIRS = 1 << 25
"""Tile pairs per chunk on a GPU or TPU, where larger chunks keep the device busy (the
H100 row of README's speed table: 10^4 x 10^3 x 64 at 6.2 TFLOP/s)."""


def auto_chunk_size(num_candidates: int, num_tiles: int, num_maps: int) -> int:
    """Candidates per chunk when ``chunk_size`` is None: the largest power of two whose
    chunk holds at most :data:`CPU_CHUNK_PAIRS` tile pairs on a CPU backend
    (:data:`ACCELERATOR_CHUNK_PAIRS` elsewhere), at least 1 and at most the candidates.
    ``num_maps`` is the templates plus the failure slots each candidate is compared with.
    A static choice made at trace time (the backend is known then; the result is the same
    up to the summation order of a chunk)."""
    budget = CPU_CHUNK_PAIRS if jax.default_backend() == "cpu" else ACCELERATOR_CHUNK_PAIRS
    most = max(1, budget // max(1, num_tiles * num_maps))
    return max(1, min(num_candidates, 1 << (most.bit_length() - 1)))


def match_costs(
    candidates: Heightmap,
    library: Any,
    params: TemplateParams,
    *,
    distance: str = "B",
    chunk_size: int | None = None,
) -> tuple[Array, Array, Array, Array]:
    """The |C| x |L| matching costs with feedback, batched.

    sigma is one ``[C, L]`` computation, beta one ``[C, P]`` computation over the whole
    failure pool reduced per owning entry (scatter-min), gamma one ``[P]`` computation.

    Args:
      candidates: ``[C, T]`` heightmaps.
      library: a :class:`~jaxgrasp.planners.templates.library.TemplateLibrary` with L entries
        and a failure pool of P slots (``failure_entry`` names the owning entry).
      params: weights; distance: "A" or "B" (static); chunk_size: candidates per chunk
        (static; None: :func:`auto_chunk_size`).
    Returns:
      (m ``[C, L]``, sigma ``[C, L]``, beta ``[C, L]``, gamma ``[L]``); beta/gamma are inf
      for an entry without failures.
    """
    env = library.envelope  # [L, T]
    lib = apply_envelope(Heightmap(library.heights, library.types), env)
    lib_counts = _type_counts(lib.types)
    owner = library.failure_entry
    fvalid = library.failure_valid
    fail_env = env[owner]  # [P, T]
    fails = apply_envelope(Heightmap(library.failure_heights, library.failure_types), fail_env)
    fail_counts = _type_counts(fails.types)
    num_entries = env.shape[0]

    def per_chunk(c: Heightmap):
        terms = tuple(a[:, None, :] for a in _candidate_terms(c))  # [B, 1, T]
        sigma = _fast_distance(terms, env[None], Heightmap(lib.heights[None], lib.types[None]),
                               lib_counts[None], params, distance)  # [B, L]
        dist_f = _fast_distance(terms, fail_env[None],
                                Heightmap(fails.heights[None], fails.types[None]),
                                fail_counts[None], params, distance)  # [B, P]
        dist_f = jnp.where(fvalid[None, :], dist_f, jnp.inf)
        beta = jnp.full((c.heights.shape[0], num_entries), jnp.inf).at[:, owner].min(dist_f)
        return sigma, beta

    num, t = candidates.heights.shape
    if chunk_size is None:
        chunk_size = auto_chunk_size(num, t, num_entries + owner.shape[0])
    pad = (-num) % chunk_size
    padded = jax.tree_util.tree_map(
        lambda a: jnp.concatenate([a, jnp.repeat(a[:1], pad, 0)]), candidates
    )
    chunks = jax.tree_util.tree_map(
        lambda a: a.reshape(-1, chunk_size, a.shape[-1]), padded
    )
    sigma, beta = jax.lax.map(per_chunk, chunks)
    sigma = sigma.reshape(-1, num_entries)[:num]
    beta = beta.reshape(-1, num_entries)[:num]
    gamma = failure_gamma(library, params, distance=distance)
    m = matching_cost(sigma, beta, gamma[None, :], params)
    return m, sigma, beta, gamma


def failure_gamma(library: Any, params: TemplateParams, *, distance: str) -> Array:
    """gamma(l, F_l) = min over the failures of entry l of the distance to l, ``[L]``."""
    env = library.envelope
    num_entries = env.shape[0]
    owner = jnp.clip(library.failure_entry, 0, max(num_entries - 1, 0))
    fail_env = env[owner]
    fails = apply_envelope(Heightmap(library.failure_heights, library.failure_types), fail_env)
    lib_of_fail = apply_envelope(Heightmap(library.heights[owner], library.types[owner]),
                                 fail_env)
    gamma_f = _fast_distance(_candidate_terms(lib_of_fail), fail_env, fails,
                             _type_counts(fails.types), params, distance)
    gamma_f = jnp.where(library.failure_valid, gamma_f, jnp.inf)
    return jnp.full((num_entries,), jnp.inf).at[owner].min(gamma_f)


