"""The evaluations on real data: temporal coherency, parameter recovery, realism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.analysis.evaluate import ks_distance, total_variation

needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(),
                                reason=f"real recordings not found at {SHARED_DATA}")


def test_ks_and_total_variation_measure_what_they_say():
    assert ks_distance([1, 2, 3], [1, 2, 3]) == 0.0
    assert ks_distance([1, 2], [3, 4]) == 1.0
    assert ks_distance(np.arange(100), np.arange(50, 150)) == pytest.approx(0.5)
    assert total_variation([0.5, 0.5], [1.0, 0.0]) == pytest.approx(0.5)


@needs_data
def test_first_order_chains_predict_held_out_participants_better_than_order_0():
    from usdgaze.analysis.evaluate import evaluate_coherency

    result = evaluate_coherency(SHARED_DATA)
    for label, row in result["labels"].items():
        lo, hi = row["gain_95ci"]
        assert 0 < lo <= row["gain_per_event"] <= hi, label
        assert row["events"] > 1000


@pytest.mark.parametrize("name", ["talking", "listening"])
def test_parameters_are_recovered_from_10_hours_of_generated_motion(name):
    # The README's figure, on its own length and targets. At 2 h the state rows' distance
    # sat on its bound with the seed (talking 0.0246-0.0303 over seeds 1-3, for 0.4.0's
    # built-ins as for 0.5.0's), so the test runs what the README claims. Refits that count
    # element classes order-0 or two apart, or that pool the blink-bridged sequences into
    # the state chain, fail it (0.13-0.25).
    from usdgaze.analysis.evaluate import evaluate_recovery
    from usdgaze.model.builtin import load_builtin

    r = evaluate_recovery(load_builtin(name), hours=10.0)
    assert r["max_state_row_tv"] <= 0.03
    assert r["element_rows_weighted_mean_tv"] <= 0.05


@pytest.fixture(scope="module")
def realism():
    from usdgaze.analysis.evaluate import evaluate_realism

    return evaluate_realism(SHARED_DATA)


@needs_data
@pytest.mark.parametrize("label", ["SPEAK", "LISTEN"])
def test_synthetic_people_match_real_ones_as_well_as_real_halves_match_each_other(
        label, realism):
    row = realism["labels"][label]
    for key in ("fixation_duration_s", "aversion_duration_s", "aversion_magnitude_deg"):
        assert row[key]["ks_synthetic_vs_real"] <= row[key]["ks_between_halves"], key
    share = row["share_near_reference"]
    assert abs(share["synthetic"] - share["real"]) <= 0.05


@needs_data
def test_the_evaluate_command_reports_and_writes_json(run_usdgaze, tmp_path):
    out = tmp_path / "e.json"
    r = run_usdgaze("evaluate", "detection", "--data", SHARED_DATA, "--json", out)
    assert r.code == 0, r.err
    assert "saccade F1" in r.out and "IoU >= 0.5" in r.out
    lines = r.out.splitlines()
    assert sum(line.startswith("lookAtPoint_EL_S") for line in lines) == 6  # per file
    assert any(line.startswith("pooled: ") and "duration ratio" in line for line in lines)
    data = json.loads(out.read_text())
    det = data["detection"]["refined"]
    assert det["saccade_f1"] >= 0.95 and det["saccade_iou_f1"] >= 0.90
    assert len(det["files"]) == 6
    pooled = det["pooled"]["saccade"]
    assert pooled["iou"]["tp"] <= pooled["overlap"]["tp"]  # the strict rule matches fewer


def test_evaluate_without_the_data_exits_4(run_usdgaze, tmp_path):
    r = run_usdgaze("evaluate", "coherency", "--data", tmp_path / "nope")
    assert r.code == 4 and "not found" in r.err


@needs_data
def test_free_viewing_models_are_measured_against_their_recordings(run_usdgaze, tmp_path):
    out = tmp_path / "f.json"
    r = run_usdgaze("evaluate", "freeviewing", "--data", SHARED_DATA, "--json", out)
    assert r.code == 0, r.err
    assert r.out.count("free viewing, fitted with --reference") == 2
    data = json.loads(out.read_text())["freeviewing"]
    real = data["real"]
    # the IRF look-at-point task and GazeBase video viewing: gaze all over the screen
    assert 0.03 < real["share_within_2deg"] < 0.1
    assert 45 < real["saccades_per_min"] < 75 and 4 < real["blinks_per_min"] < 8
    median = data["references"]["median"]
    # blinks at the recordings' rate (censored intervals); the time near the reference too
    assert median["meets"]["blinks_per_min"] and median["meets"]["share_within_2deg"]
    # issue 16: a model fitted on free viewing generates free viewing, with either reference
    # (node: the gaze moves from where it landed, decision 029; median: the fixation level)
    for reference in ("node", "median"):
        assert all(data["references"][reference]["meets"].values()), reference
