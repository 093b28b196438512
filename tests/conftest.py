"""Shared pytest set-up: strict rank promotion, CPU only, small shared fixtures."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")
# Tests never use JAX's persistent compilation cache (jaxgrasp.runtime), not even through the
# CLI's main(), which turns it on for real commands: results must not depend on a warm cache.
os.environ["JAXGRASP_NO_COMPILE_CACHE"] = "1"

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture(scope="session")
def rng_key():
    return jax.random.key(0)
