"""Series of checkout trials (Table II: items x orientations; Table III: clutter scenes)."""

from __future__ import annotations

import time
from collections.abc import Iterator

from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.items import ITEMS
from jaxgrasp.checkout.pipeline import SceneResult, run_scene
from jaxgrasp.checkout.scenes import CheckoutScene, clutter_scene, single_scene

__all__ = ["SCENE_KINDS", "open_pool", "run_trials", "trial_scene"]

SCENE_KINDS = ("single", "cluttered", "very_cluttered")


def trial_scene(kind: str, index: int, *, seed: int = 0) -> CheckoutScene:
    """Trial ``index`` of a series: ``single`` walks the ten items, five orientations each
    (index 0-4 the first item, ...); the clutter kinds draw scene ``index``."""
    if kind not in SCENE_KINDS:
        raise ValueError(f"scene must be one of {SCENE_KINDS}, got {kind!r}")
    if not isinstance(index, int) or index < 0:
        raise ValueError(f"index must be an int >= 0, got {index!r}")
    if kind == "single":
        return single_scene(ITEMS[(index // 5) % len(ITEMS)], index % 5, seed=seed)
    return clutter_scene(kind, index, seed=seed)


def open_pool(config: CheckoutConfig):
    """The decoding pool of ``config`` (a context manager; its workers start on entry)."""
    from jaxgrasp.checkout.barcodes import DecodePool

    return DecodePool(workers=config.workers, step_degrees=config.rotation_step,
                      decoders=config.decoders)


def run_trials(kind: str, trials: int, *, seed: int = 0, config: CheckoutConfig,
               start: int = 0, pool=None) -> Iterator[tuple[SceneResult, float]]:
    """Runs trials ``start .. start + trials - 1`` of ``kind``; yields (result, wall seconds)
    as each finishes. One decoding pool (``config.workers`` processes) serves them all:
    ``pool`` (an open one, reused across series) or one opened here."""
    import contextlib

    import jax

    if not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be a positive int, got {trials!r}")
    key = jax.random.key(seed)
    with (contextlib.nullcontext(pool) if pool is not None else open_pool(config)) as pool:
        for index in range(start, start + trials):
            t0 = time.perf_counter()
            scene = trial_scene(kind, index, seed=seed)
            result = run_scene(scene, config=config, pool=pool,
                               key=jax.random.fold_in(key, index))
            yield result, time.perf_counter() - t0
