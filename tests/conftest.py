"""Shared pytest set-up: strict rank promotion, CPU only, small shared fixtures."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")
# Tests never use JAX's persistent compilation cache (jaxgrasp.runtime), not even through the
# CLI's main(), which turns it on for real commands: results must not depend on a warm cache.
os.environ["JAXGRASP_NO_COMPILE_CACHE"] = "1"

# jaxtyping's runtime checks (STYLE.md: checked at runtime under pytest only): the functions
# and types of the modules below are checked by beartype on each call, their jaxtyping shapes
# included. Installed here, before any test module imports jaxgrasp, so it works under
# `pytest` and `python -m pytest`. The list holds the modules whose annotations have been
# brought in line with what they are called with (NumPy and jax arrays alike); the others
# still annotate host-side NumPy values as jax arrays and tuples where lists arrive, and join
# the list as they are fixed (run with JAXGRASP_JAXTYPING=all to see what fails, or
# JAXGRASP_JAXTYPING=jaxgrasp.scene,jaxgrasp.geometry to check just those).
# JAXGRASP_NO_JAXTYPING=1 turns the checks off.
CHECKED_MODULES = (
    "jaxgrasp.compose",
    "jaxgrasp.config",
    "jaxgrasp.geometry",
    "jaxgrasp.grippers",
    "jaxgrasp.io",
    "jaxgrasp.perception",
    "jaxgrasp.planners.baselines",
    "jaxgrasp.planners.protocol",
    "jaxgrasp.planners.planar_slices",
    "jaxgrasp.planners.quadtree",
    "jaxgrasp.planners.templates",
    "jaxgrasp.sim",
    "jaxgrasp.types",
)
# jaxgrasp.types joined after test_baselines' bad-input test was made to accept DepthBatch's
# own shape check rejecting a bad depth first (a TypeError naming the field).
# jaxgrasp.sim, .compose and .planners.quadtree joined in session 6 (sim's Plan / Summary
# annotated with a leading *b and the host-or-device Array).
# jaxgrasp.planners.templates joined in session 7 (Heightmap / LibraryArrays fields host or
# device, heightmap sizes float or 0-d array, frame_from_facet takes sequences).
# Not yet: jaxgrasp.planners.industrial (tried in session 6: e.g. Surface.axis annotated
# tuple[float, float, float] is given lists and arrays);
# jaxgrasp.scene.noise (apply_noise's "*b H W" shape
# would raise a TypeCheckError where test_render expects its ValueError naming the depth);
# jaxgrasp.scene (not tried; e.g. GeomSpec annotates as tuples what its __post_init__ converts).
if os.environ.get("JAXGRASP_NO_JAXTYPING") != "1":
    from jaxtyping import install_import_hook  # noqa: E402

    _choice = os.environ.get("JAXGRASP_JAXTYPING", "")
    # "all": every module; "a,b": these modules (to try one before it joins the list)
    _modules = ("jaxgrasp",) if _choice == "all" else \
        tuple(m.strip() for m in _choice.split(",") if m.strip()) or CHECKED_MODULES
    # is_pep484_tower: an int is a float, a float a complex (PEP 484), as the code assumes.
    _JAXTYPING_HOOK = install_import_hook(
        _modules, "beartype.beartype(conf=beartype.BeartypeConf(is_pep484_tower=True))")

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture(scope="session")
def rng_key():
    return jax.random.key(0)


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_programs():
    """Drops JAX's compiled programs after each test module.

    A whole-suite run otherwise keeps every executable of ~800 tests alive (the process grew
    past 5 GB, and one CI run died in an XLA compile late in the suite); module fixtures
    compile again where a later module needs the same function.
    """
    yield
    import gc

    jax.clear_caches()
    gc.collect()
