"""The built-ins' chains by indirect inference: the direction chain's persistence (decision
044) and the mutual-gaze durations' time near the partner (decision 046)."""

from __future__ import annotations

import numpy as np
import pytest

from usdgaze.analysis import indirect
from usdgaze.model.builtin import load_builtin


def stationary(rows: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eig(rows.T)
    p = np.real(v[:, np.argmin(np.abs(w - 1.0))])
    return p / p.sum()


def test_sharpening_keeps_the_directions_long_run_shares_and_raises_only_persistence():
    chain = load_builtin("listening").element("saccade", "direction_deg")
    rows = chain.transitions / chain.transitions.sum(axis=1, keepdims=True)
    sharp = indirect.sharpened(chain, 0.1)
    np.testing.assert_allclose(sharp.transitions.sum(axis=1), 1.0)
    pi = stationary(rows)
    np.testing.assert_allclose(stationary(sharp.transitions), pi, atol=1e-9)
    before, after = pi @ np.diag(rows), pi @ np.diag(sharp.transitions)
    assert after == pytest.approx(before + 0.1 * (1.0 - before))
    np.testing.assert_array_equal(sharp.edges, chain.edges)
    assert indirect.sharpened(chain, 0.0).transitions == pytest.approx(rows)


@pytest.mark.parametrize("measured, target, lam", [
    ([0.33], 0.32, 0.0),  # the fitted chain shows enough already: left as fitted
    ([0.30, 0.34], 0.32, 0.025),  # halfway between 0 and 0.05
    ([0.30, 0.32, 0.36], 0.341, 0.075),  # 0.07625, rounded to the grid's 0.005
    ([0.30, 0.31, 0.32, 0.33], 0.40, 0.15),  # never reached: the grid's end
])
def test_the_sharpening_is_read_off_the_grid_and_rounded(measured, target, lam):
    assert indirect._crossing(indirect.GRID[:len(measured)], measured, target) == lam


def unsharpened(model):
    """The shipped model with its direction chain as the counting fit gave it."""
    from dataclasses import replace

    record = model.provenance["direction_persistence"]
    chain = model.element("saccade", "direction_deg")
    lam = record["lam"]
    rows = (chain.transitions - lam * np.eye(chain.transitions.shape[0])) / (1.0 - lam)
    return indirect.with_direction(model, replace(chain, transitions=rows))


@pytest.mark.parametrize("name, label", [("listening", "LISTEN"), ("talking", "SPEAK")])
def test_layers_of_unseen_seeds_keep_the_sector_as_often_as_the_lists(name, label):
    # 0.6.0's listening layers kept it 0.32-0.33 of the time against the lists' 0.376 (the
    # counted chain, blurred by a layer's drift and blinks); 40 further seeds: 0.378
    model = load_builtin(name)
    record = model.provenance["direction_persistence"]
    assert label in record["target_from"] and record["reached"]
    assert 0.0 < record["lam"] <= indirect.GRID[-1] and record["lam_se"] < 0.02
    # fixations from the lists' floor (decision 039), on seeds the calibration did not use
    seeds = (201, 202, 203, 204)
    same, pairs = indirect.layer_pairs(model, 0.1055, seeds=seeds)
    before, before_pairs = indirect.layer_pairs(unsharpened(model), 0.1055, seeds=seeds)
    assert pairs > 400
    assert same / pairs >= 0.9 * record["target"]
    assert same / pairs > before / before_pairs  # the same shots, the counted chain


def test_a_tilt_keeps_the_classes_and_moves_mutual_gaze_toward_its_short_or_long_ones():
    from usdgaze.model.literature import mean_value

    model = load_builtin("talking")
    chain = model.element("fixation", "duration_s")
    for tilt in (-0.2, 0.2):
        tilted = indirect.with_mutual_tilted(model, tilt).element("fixation", "duration_s")
        np.testing.assert_array_equal(tilted.edges, chain.edges)  # on the nodes' multiples
        np.testing.assert_allclose(tilted.transitions.sum(axis=1), 1.0)
        assert (mean_value(tilted) < mean_value(chain)) == (tilt < 0)
    untouched = indirect.with_mutual_tilted(model, 0.0).element("fixation", "duration_s")
    np.testing.assert_allclose(untouched.transitions, chain.transitions / chain.transitions.sum(
        axis=1, keepdims=True))
    # the aversions are not touched
    assert indirect.with_mutual_tilted(model, -0.2).element("saccade", "duration_s") is \
        model.element("saccade", "duration_s")


@pytest.mark.parametrize("name, label", [("talking", "SPEAK"), ("listening", "LISTEN")])
def test_layers_of_unseen_seeds_spend_the_lists_time_near_the_partner(name, label):
    # 0.7.0's talking layers spent 0.390 of their fixation time near the partner against the
    # lists' 0.348 (decision 046): the calibrated chain's are nearer on shots it never saw
    model = load_builtin(name)
    record = model.provenance["time_near_partner"]
    assert label in record["target_from"] and record["reached"]
    seeds = tuple(range(201, 221))  # a 10-minute shot's share spreads by +- 0.05 (talking)
    tilted = indirect.layer_near_share(model, 0.1055, seeds=seeds)
    untilted = indirect.layer_near_share(indirect.with_mutual_tilted(model, -record["tilt"]),
                                         0.1055, seeds=seeds)
    target = record["target"]
    assert abs(tilted - target) < 0.025
    assert abs(tilted - target) < abs(untilted - target)
