"""The physics labels' cache (written per chunk, so a stopped run resumes where it was) and
networks read back from files keeping their held-out split."""

import pytest

from jaxgrasp.compose import labels
from jaxgrasp.compose.labels import build_examples, example_objects, load_labels_csv
from jaxgrasp.compose.networks import train_networks


def test_cache_is_written_per_chunk_and_resumed(tmp_path, monkeypatch):
    objects = example_objects(families=("box",))[:3]
    exs = build_examples(objects)[:7]
    calls = []

    def fake(part, objs, **options):  # the simulator's stand-in: level = position in run
        calls.append([e.example_id for e in part])
        if len(calls) == 3:
            raise RuntimeError("stopped")
        return ({(e.example_id, e.gripper): 2 * (len(calls) % 5) for e in part},
                {(e.example_id, e.gripper): 0.5 for e in part})

    monkeypatch.setattr(labels, "simulate_labels", fake)
    path = tmp_path / "labels.csv"
    with pytest.raises(RuntimeError, match="stopped"):
        labels.cached_labels(exs, objects, path=path, chunk=3, num_perturbations=2)
    kept = load_labels_csv(path)
    assert len(kept) == 6  # the two finished chunks survived the stop
    assert [len(c) for c in calls] == [3, 3, 1]
    monkeypatch.setattr(labels, "simulate_labels", lambda part, objs, **o: (
        {(e.example_id, e.gripper): 8 for e in part}, {(e.example_id, e.gripper): 1.0
                                                       for e in part}))
    levels, rates = labels.cached_labels(exs, objects, path=path, chunk=3, with_rates=True,
                                         num_perturbations=2)
    assert len(levels) == 7 and sum(v == 8 for v in levels.values()) == 1
    assert {k: v for k, v in levels.items() if v != 8} == kept
    assert sorted(rates.values()) == [0.5] * 6 + [1.0]


def test_networks_from_files_rebuild_the_same_heldout_split():
    options = dict(seed=2, labels="rubric", grippers=("magnetic", "expandable"),
                   max_examples=12, choose_spread=False)
    first = train_networks(**options)
    files = {g: (first.networks[g], {"table5": first.table5[g], "heldout": first.heldout[g]})
             for g in first.networks}
    again = train_networks(**options, trained=files)
    for g in first.networks:
        test, pool = first.splits[g]
        assert list(again.splits[g][0]) == list(test) and len(test) > 0
        assert again.heldout[g]["exact"] == first.heldout[g]["exact"]
        assert again.heldout[g]["majority_baseline"] == first.heldout[g]["majority_baseline"]
        assert again.table5[g]["neurons"] == first.table5[g]["neurons"]
        assert again.networks[g] is first.networks[g]  # nothing was trained


def test_select_spread_goal_first_or_accuracy_alone():
    # two clusters per label far apart plus label noise near a boundary: a narrow spread
    # interpolates (reaches the goal), a wide one does not
    import jax
    import numpy as np

    from jaxgrasp.compose.networks import select_spread
    from jaxgrasp.planners.industrial import rbf

    rng = np.random.default_rng(3)
    x = rng.uniform(size=(60, 2)).astype(np.float32)
    y = np.where(x[:, 0] > 0.5, 8, 0)
    cfg = rbf.TrainConfig(max_neurons=60, error_goal=0.5, refine_steps=0)
    kw = dict(config=cfg, spreads=(0.05, 3.0), fraction=0.25)
    chosen, scores = select_spread(jax.random.key(0), x, y, np.arange(60), **kw)
    goal = {float(s): v[2] for s, v in scores.items()}
    exact = {float(s): v[0] for s, v in scores.items()}
    assert goal[0.05] and not goal[3.0]
    assert chosen.spread == 0.05  # goal first
    free, _ = select_spread(jax.random.key(0), x, y, np.arange(60), require_goal=False, **kw)
    assert free.spread == max(exact, key=lambda s: (exact[s], -scores[str(s)][1]))
