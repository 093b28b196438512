"""Failure feedback of seed 004 (paper section 2.6) on the packaged 3-finger library.

A failed grasp adds its candidate to F_l of the entry used (``record_failure``); eq. 6 must
then change the ranking: a retry of the same pose (the protocol of Table 1 rows e and f)
does not choose the same candidate again, and on a new pose of the same object the entry
that failed costs sigma / (f(beta) f(gamma)) (the Fig. 8 protocol). The objects are
development families, none of the paper's test objects.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from jaxgrasp.compose.demos import render_depth
from jaxgrasp.grippers import barrett_hand
from jaxgrasp.planners import templates as tp
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.scene.sampler import sample_scene


def _plan(library, scene, distance):
    return tp.plan_from_depth(render_depth(scene), gripper=barrett_hand(),
                              key=jax.random.key(0), library=library, distance=distance,
                              num_grasps=8)


def _failed(library, res):
    info = res.info
    entry = int(np.asarray(info["entry"])[0])
    candidate = tp.Heightmap(info["candidate_heights"][0], info["candidate_types"][0])
    return tl.record_failure(library, candidate, entry), entry


@pytest.mark.parametrize("distance", ["A", "B"])
def test_failure_feedback_changes_the_ranking(distance):
    library = tl.load_library(tp.DEFAULT_LIBRARY_DIR / "barrett.npz")
    scene = sample_scene(jax.random.key(900), layout="single", families=["hex_prism"])
    first = _plan(library, scene, distance)
    assert bool(np.asarray(first.grasps.valid)[0])
    fed, entry = _failed(library, first)
    # The same pose again: the failed candidate is now beta = 0 from F_l (m -> sigma / 1e-4).
    retry = _plan(fed, scene, distance)
    same = (int(np.asarray(retry.info["entry"])[0]) == entry
            and np.allclose(np.asarray(retry.grasps.position)[0],
                            np.asarray(first.grasps.position)[0], atol=1e-4))
    assert not same, "a retry of the failed pose chose the failed grasp again"
    # A new pose of the same object: the failed entry's candidates cost sigma / (f(beta)
    # f(gamma)) with the default k1, k2 (eq. 6), the other entries' exactly sigma. With the
    # paper's B shapes (and A's at A's scale) a view of another pose lies far enough from the
    # failure that its candidates are demoted by a few per cent at most: a retry of the same
    # view is what feedback changes.
    other = sample_scene(jax.random.key(906), layout="single", families=["hex_prism"])
    res = _plan(fed, other, distance)
    info = res.info
    entries = np.asarray(info["entry"])
    ratio = np.asarray(info["matching_cost"]) / np.asarray(info["sigma"])
    valid = np.asarray(res.grasps.valid)
    params = tp.default_params(distance)
    f = lambda x, k: 1.0 - np.exp(-float(k) * np.asarray(x, np.float64) ** 2)
    hit = valid & (entries == entry)
    if hit.any():  # (else the failed entry left the top K altogether)
        want = 1.0 / (f(np.asarray(info["beta"])[hit], params.k1)
                      * f(np.asarray(info["gamma"])[hit], params.k2))
        np.testing.assert_allclose(ratio[hit], want, rtol=1e-3)
        assert ratio[hit].max() < 1.1, (ratio, entries, entry)
    assert np.allclose(ratio[valid & (entries != entry)], 1.0, rtol=1e-5)
