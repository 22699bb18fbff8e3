"""Tests of rowlib.study.tuning: the folds, the cross-validated choice, the threshold, the search's bound."""

import numpy as np
import pytest

from rowlib.study import tuning


def test_folds_partition_the_images_by_number():
    numbers = np.array([1, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144])
    folds = tuning.fold_of(numbers, 5)
    assert folds.shape == numbers.shape          # each image in exactly one fold
    assert set(folds) <= set(range(5))
    shuffled = numbers[::-1]
    assert dict(zip(shuffled, tuning.fold_of(shuffled, 5))) == dict(zip(numbers, folds))   # fixed by number
    with pytest.raises(ValueError, match="k"):
        tuning.fold_of(numbers, 1)


def test_cross_validation_never_chooses_on_the_held_out_fold():
    rng = np.random.default_rng(0)
    numbers = np.arange(1, 57)
    folds = tuning.fold_of(numbers, 7)
    table = rng.uniform(0.5, 0.9, (56, 4))
    rows = tuning.cross_validate(table, folds)
    for r in rows:
        f = r["fold"]
        changed = table.copy()
        # make another candidate perfect on the held-out fold only: the choice must not move
        other = (r["chosen"] + 1) % 4
        changed[folds == f, other] = 1.0
        again = {q["fold"]: q for q in tuning.cross_validate(changed, folds)}[f]
        assert again["chosen"] == r["chosen"]
        assert again["held_out_crda"] == pytest.approx(table[folds == f, r["chosen"]].mean())
        assert r["train_crda"] == pytest.approx(table[folds != f].mean(axis=0).max())
    assert sum(r["n_images"] for r in rows) == 56


def test_cross_validate_bad_shapes():
    with pytest.raises(ValueError, match="one fold per image"):
        tuning.cross_validate(np.zeros((4, 2)), [0, 1, 0])
    with pytest.raises(ValueError, match="two folds"):
        tuning.cross_validate(np.zeros((3, 2)), [0, 0, 0])


def test_threshold_rejects_the_failures_it_can_tell():
    conf = np.array([0.1, 0.2, 0.3, 0.6, 0.7, 0.8, 0.9])
    crda = np.array([0.0, 0.1, 0.2, 0.9, 0.3, 0.95, 1.0])
    assert tuning.choose_threshold(conf, crda) == 0.6
    assert tuning.choose_threshold(conf, np.full(7, 0.9)) == 0.0      # nothing to gain: keep all
    rep = tuning.confidence_report(conf, crda, 0.6)
    assert rep["rejected_share"] == pytest.approx(3 / 7) and rep["failures_kept"] == 1
    # a stricter failure level: keeping 0.9 and 0.3 (confidence 0.6, 0.7) no longer pays
    assert tuning.choose_threshold(conf, crda, fail_crda=0.8) == 0.8
    assert rep["spearman_rho"] > 0.8


def test_coordinate_search_is_bounded_and_finds_a_separable_optimum(monkeypatch):
    grid = {"a": (0, 1, 2, 3), "b": (0.0, 0.5, 1.0), "c": (1, 2)}
    target = dict(a=2, b=0.5, c=1)
    calls = []

    def fake(images, cfg):
        calls.append(cfg)
        return np.array([-sum((cfg[k] - target[k]) ** 2 for k in grid)]), np.zeros(1)

    monkeypatch.setattr(tuning, "score_config", fake)
    best, visited = tuning.coordinate_search(None, grid=grid, start=dict(a=0, b=0.0, c=2), n_passes=3)
    assert best == target
    assert len(visited) == len(calls) <= 1 + 3 * sum(len(v) for v in grid.values())
    assert len({tuple(sorted(c.items())) for c in calls}) == len(calls)        # nothing scored twice


def test_the_start_and_the_defaults_cover_the_grid():
    assert set(tuning.defaults()) == set(tuning.GRID) == set(tuning.START)
    for name, values in tuning.GRID.items():
        assert tuning.START[name] in values and tuning.defaults()[name] in values


def test_the_defaults_are_the_committed_tunings_best_configuration():
    # segment_crbd's and fit_rows' defaults must be the scenes' best of the last `make tune`
    # (rank 1 of tuning_search.csv, chosen without any real image), not an older tuning's
    import ast

    search = tuning.read_tables()["search"]
    best = search.loc[search["rank"] == 1].iloc[0]
    for name, value in tuning.defaults().items():
        committed = best[name]
        if isinstance(committed, str):
            committed = ast.literal_eval(committed)
        assert committed == pytest.approx(value), f"{name}: default {value!r}, tuned {committed!r}"
