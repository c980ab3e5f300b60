"""Realism at the fixation level (issue 15): the outsider's detector and the table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.analysis import realism as rl

LISTS = SHARED_DATA / "conversation_dembinsky2024" / "fixations_all.csv"
needs_data = pytest.mark.skipif(not LISTS.is_file(),
                                reason=f"conversation fixation lists not found at {LISTS}")


def _steps(points, durations_s, rate_hz=60.0, move_s=0.02):
    """Gaze holding each point for its duration, with a straight move of ``move_s`` between."""
    t, x, y, now = [], [], [], 0.0
    for k, ((px, py), d) in enumerate(zip(points, durations_s)):
        n = int(round(d * rate_hz))
        ts = now + np.arange(n) / rate_hz
        t.append(ts), x.append(np.full(n, px)), y.append(np.full(n, py))
        now = ts[-1] + move_s
    return np.concatenate(t), np.concatenate(x), np.concatenate(y)


def test_the_detector_finds_each_held_point_as_one_fixation_of_its_length():
    points = [(0, 0), (5, 0), (5, 5), (-3, 2)]
    durations = [0.3, 0.2, 0.5, 0.25]
    t, x, y = _steps(points, durations)
    f = rl.detect_fixations(t, x, y, np.zeros(t.size, bool))
    assert f.start_s.size == 4
    np.testing.assert_allclose(f.x_deg, [p[0] for p in points], atol=1e-9)
    np.testing.assert_allclose(f.duration_s, np.array(durations) - 1 / 60, atol=1e-9)


def test_fixations_closer_than_half_a_degree_merge_and_short_ones_are_dropped():
    # 0.3 deg apart (merged across the 20 ms move), then a 50 ms glance (dropped)
    t, x, y = _steps([(0, 0), (0.3, 0), (8, 0), (0, 0)], [0.2, 0.2, 0.05, 0.3])
    f = rl.detect_fixations(t, x, y, np.zeros(t.size, bool))
    assert f.start_s.size == 2
    assert f.duration_s[0] == pytest.approx(2 * (0.2 - 1 / 60) + 0.02)


def test_the_shortest_fixation_kept_is_the_detectors_floor_and_a_shot_takes_the_lists_own():
    # 60 ms (issue 15's detector) keeps a 90 ms glance; the real lists' 111 ms drops it
    t, x, y = _steps([(0, 0), (8, 0), (0, 0)], [0.3, 0.1, 0.3])
    lost = np.zeros(t.size, bool)
    assert rl.detect_fixations(t, x, y, lost).start_s.size == 3
    assert rl.detect_fixations(t, x, y, lost, min_fixation_s=0.111).start_s.size == 2
    samples = {"t": t, "yaw": np.stack([x, x]), "pitch": np.stack([y, y]),
               "blink": np.zeros((2, t.size))}
    real = {"durations_s": np.array([0.2, 0.3]), "shortest_fixation_s": 0.111}
    m = rl.compare_shot(samples, real)
    assert m["fixations"] == 2 and m["min_fixation_s"] == 0.111
    assert rl.compare_shot(samples, real, min_fixation_s=0.06)["fixations"] == 3
    assert rl.compare_shot(samples, {"durations_s": real["durations_s"]})["fixations"] == 3


def test_the_same_durations_on_two_clocks_differ_by_plain_ks_and_agree_smoothed():
    # one set of true durations: counted by a 90 Hz tracker (at a random phase) and as a
    # layer's detector sees them, nearly continuous
    rng = np.random.default_rng(4)
    true = np.exp(rng.normal(np.log(0.25), 0.5, 20000)) + 0.1
    on90 = np.floor(true * 90.0 + rng.uniform(size=true.size)) / 90.0
    plain = rl.ks_distance(on90, true)
    smoothed = rl.smoothed_ks_distance(on90, 1 / 90.0, true, 0.0)
    assert plain > 0.02 and smoothed < 0.01 and smoothed < 0.5 * plain
    assert rl.smoothed_ks_distance(on90, 1 / 90.0, on90, 1 / 90.0) == 0.0
    # step 0 on both is the plain KS; a real difference stays (20 % longer)
    assert rl.smoothed_ks_distance(on90, 0.0, true, 0.0) == pytest.approx(plain)
    assert rl.smoothed_ks_distance(on90, 1 / 90.0, 1.2 * true, 0.0) > 0.1
    # exact at any length: no grid to run off (all at 7 s against all at 8 s)
    assert rl.smoothed_ks_distance([7.0] * 5, 1 / 90.0, [8.0] * 5, 0.0) == pytest.approx(1.0)
    assert np.isnan(rl.smoothed_ks_distance([], 0.01, on90, 0.01))


def test_a_perfect_model_of_a_list_is_its_durations_made_continuous_and_reproducible():
    step = 1 / 90.0
    d = np.round(np.linspace(0.111, 1.0, 5000) * 90.0) / 90.0
    a = rl.made_continuous(d, step, 0.0)
    assert np.array_equal(a, rl.made_continuous(d, step, 0.0))
    assert abs(a.mean() - d.mean()) < 0.0005  # centred on the count: samples x step
    assert np.all(np.abs(a - d) <= step / 2)
    assert np.mean(np.isclose(a * 90.0, np.round(a * 90.0))) < 0.01  # off the grid
    assert rl.made_continuous(d, step, 0.2).min() >= 0.2


def test_the_lists_floor_is_their_shortest_less_half_a_sample():
    # a tracker counting 10 samples at a random phase keeps fixations from 9 samples on,
    # half of them at 9.5: a hard floor on a layer's continuous durations sits there
    assert rl.lists_floor_s({"shortest_fixation_s": 0.111, "sample_step_s": 0.011}) == \
        pytest.approx(0.1055)
    assert rl.lists_floor_s({}) == rl.MIN_FIXATION_S


def test_a_shot_is_compared_with_the_lists_spread_over_their_sample():
    t, x, y = _steps([(0, 0), (8, 0), (0, 0), (8, 0)], [0.3, 0.2, 0.4, 0.25])
    samples = {"t": t, "yaw": np.stack([x, x]), "pitch": np.stack([y, y]),
               "blink": np.zeros((2, t.size))}
    real = {"durations_s": np.array([0.2, 0.3, 0.4, 0.25]), "shortest_fixation_s": 0.111,
            "sample_step_s": 0.05}
    m = rl.compare_shot(samples, real)
    assert m["ks_fixation_duration_smoothed"] == rl.smoothed_ks_distance(
        m["durations_s"], 0.0, real["durations_s"], 0.05)
    assert m["ks_fixation_duration_smoothed"] != rl.smoothed_ks_distance(
        m["durations_s"], 0.05, real["durations_s"], 0.0)  # the layer is not the one spread
    assert m["min_fixation_s"] == pytest.approx(0.111 - 0.025)
    del real["sample_step_s"]
    assert np.isnan(rl.compare_shot(samples, real)["ks_fixation_duration_smoothed"])


def test_a_layer_is_cut_as_the_lists_are_so_runs_end_where_their_stretches_do():
    # 40 s of fixations, 0.3 s each, alternating 10 s near the partner and 10 s away
    start = np.arange(0.0, 40.0, 0.3)
    away = (start // 10.0) % 2 == 1
    x = np.where(away, 6.0 + 1.5 * (np.arange(start.size) % 3), 0.0)
    f = rl.Fixations(start, start + 0.25, x, np.zeros(start.size), 40.0)
    pieces = rl.cut_like_the_lists(f, np.array([4.0]), gap_s=1.0)
    again = rl.cut_like_the_lists(f, np.array([4.0]), gap_s=1.0)
    assert [list(a.start_s) for a in again] == [list(a.start_s) for a in pieces]
    for piece in pieces:  # whole fixations inside 4 s pieces, a second lost between
        assert piece.end_s[-1] - piece.start_s[0] <= 4.0 and piece.span_s <= 4.0 + 1e-9
    assert sum(p.start_s.size for p in pieces) < start.size
    whole = rl.fixation_measures([f], reference="zero")
    cut = rl.fixation_measures(pieces, reference="zero")
    assert whole["aversions_per_min"] == pytest.approx(2 / (40 / 60))
    assert cut["aversions_per_min"] > 2 * whole["aversions_per_min"]  # cut runs count anew
    assert cut["positions_per_aversion"] < whole["positions_per_aversion"]


def test_a_shot_reports_its_run_figures_cut_as_the_lists_are_when_it_knows_their_lengths():
    t, x, y = _steps([(0, 0), (8, 0), (0, 0), (8, 0)] * 5, [0.3, 0.2, 0.4, 0.25] * 5)
    samples = {"t": t, "yaw": np.stack([x, x]), "pitch": np.stack([y, y]),
               "blink": np.zeros((2, t.size))}
    real = {"durations_s": np.array([0.2, 0.3])}
    assert "cut_like_the_lists" not in rl.compare_shot(samples, real)
    m = rl.compare_shot(samples, dict(real, stretch_lengths_s=np.array([1.5])))
    assert set(m["cut_like_the_lists"]) == set(rl.CUT_KEYS)


def test_lost_samples_split_fixations_and_never_join_one():
    t, x, y = _steps([(0, 0)], [1.0])
    lost = np.zeros(t.size, bool)
    lost[20:30] = True
    f = rl.detect_fixations(t, x, y, lost)
    assert f.start_s.size == 2 and f.end_s[0] <= t[20] < t[29] <= f.start_s[1]


def test_observed_time_leaves_out_the_intervals_a_tracker_loses():
    t, x, y = _steps([(0, 0), (6, 0)], [1.0, 1.0])
    lost = np.zeros(t.size, bool)
    f = rl.detect_fixations(t, x, y, lost)
    assert f.span_s == pytest.approx(t[-1] - t[0])
    lost[20:30] = True  # 10 samples lost: the 11 intervals touching them are not seen
    assert rl.detect_fixations(t, x, y, lost).span_s == pytest.approx(t[-1] - t[0] - 11 / 60)


def test_a_channel_held_still_while_the_eye_is_open_is_measured_and_blinks_are_not_counted():
    t = np.arange(0, 10, 0.1)
    c = np.sin(t)
    c[10:40] = 1.0  # 3 s constant: samples 10..39
    blink = np.zeros(t.size)
    assert rl.longest_constant_open_s(t, [c], blink) == pytest.approx(2.9)
    blink[20] = 0.5
    assert rl.longest_constant_open_s(t, [c], blink) == pytest.approx(1.8)


@needs_data
@pytest.mark.parametrize("label, median_ms, merged_ms, near",
                         [("SPEAK", 178, 200, 0.35), ("LISTEN", 211, 266, 0.64)])
def test_the_real_lists_give_the_published_medians_and_time_near_the_partner(
        label, median_ms, merged_ms, near):
    r = rl.real_reference(LISTS, label)
    # the lists' own median, and the reference: the lists merged as the detector merges
    assert r["listed"]["median_fixation_ms"] == pytest.approx(median_ms, abs=1.5)
    assert r["median_fixation_ms"] == pytest.approx(merged_ms, abs=1.5)
    assert r["share_time_near_partner"] == pytest.approx(near, abs=0.01)
    assert 0.0 < r["ks_halves_fixation_duration"] < 0.15
    assert r["same_sector_next_aversion"] > 1.5 * r["same_sector_chance"]


@needs_data
@pytest.mark.parametrize("label", ["SPEAK", "LISTEN"])
def test_the_real_lists_are_counted_on_their_sample_clock(label):
    """Decision 024: fixations per minute of tracked time (start_idx gaps inside a
    segment), on which a person fixates most of the time, as a clean signal does. Decision
    033: inside a segment the stretches' times follow start_idx too (the pause runs onset to
    onset); read as the gap before a fixation it counted every duration twice and left
    more than half of the time between fixations."""
    stretches = rl.real_fixations(LISTS, label)
    tracked = sum(f.span_s for f in stretches)
    fixating = sum(float(f.duration_s.sum()) for f in stretches)
    assert 0.8 <= fixating / tracked <= 0.95
    paused = sum(float(f.end_s[-1] - f.start_s[0]) for f in stretches)
    assert 0.55 < fixating / paused < 0.8  # segment gaps (other labels' turns) remain
    gaps = np.concatenate([f.start_s[1:] - f.end_s[:-1] for f in stretches])
    # (read as the gap before, the median gap was the median fixation: 178 / 211 ms)
    assert gaps.min() >= -1e-6 and np.median(gaps) < 0.06
    r = rl.real_reference(LISTS, label)
    assert r["fixations_per_min"] == pytest.approx(60 * r["fixations"] / tracked)


@needs_data
@pytest.mark.parametrize("label", ["SPEAK", "LISTEN"])
def test_real_ten_minute_stretches_are_whole_participants_and_bracket_the_pooled_figures(label):
    every = rl.real_fixations(LISTS, label)
    parts = rl.real_stretches(every, 10.0)
    assert len(parts) >= 4
    assert all(sum(f.span_s for f in c) >= 600.0 for c in parts)
    assert sorted(id(f) for c in parts for f in c) == sorted(id(f) for f in every)
    groups = [{f.group for f in c} for c in parts]
    assert all(not (a & b) for i, a in enumerate(groups) for b in groups[i + 1:])
    r = rl.real_reference(LISTS, label)
    # the lists were not merged as the detector merges: the reference (merged) holds fewer
    # and longer fixations than the lists as listed (decision 034)
    assert r["fixations_per_min"] < 0.9 * r["listed"]["fixations_per_min"]
    assert r["median_fixation_ms"] > r["listed"]["median_fixation_ms"]
    for key in ("share_time_near_partner", "same_sector_next_aversion", "fixations_per_min"):
        lo, hi = r["stretch_ranges"][key]
        assert lo <= r[key] <= hi and hi - lo > 0.0


def test_real_fixations_can_be_merged_as_the_detector_merges_its_runs():
    f = rl.Fixations(np.array([0.0, 0.21, 0.50, 0.90]), np.array([0.2, 0.45, 0.80, 1.1]),
                     np.array([0.0, 0.3, 0.35, 2.0]), np.zeros(4), 1.1)
    m = rl.merged_like_the_detector(f)
    # 10 ms and 0.3 deg apart: one fixation spanning the gap, centred by duration; the
    # third is 50 ms later and 0.19 deg from the merged centre's 0.16: merged too; the
    # last 100 ms later: kept apart
    assert m.start_s.tolist() == [0.0, 0.9] and m.end_s.tolist() == pytest.approx([0.8, 1.1])
    assert m.x_deg[0] == pytest.approx((0.2 * 0.0 + 0.24 * 0.3 + 0.3 * 0.35) / 0.74)
    assert m.span_s == f.span_s


def test_large_shifts_and_the_shifts_inside_an_aversion_are_measured():
    # partner at the origin (reference zero): near, away 5 deg right, 17 deg right (a 12 deg
    # shift inside the aversion), 17 deg right and 1 deg up, back near the partner
    x = np.array([0.0, 5.0, 17.0, 17.0, 0.5])
    y = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    start = np.arange(5) * 0.3
    m = rl.fixation_measures([rl.Fixations(start, start + 0.25, x, y, 1.5)], reference="zero")
    assert m["share_large_shifts"] == pytest.approx(2 / 4)  # 12 deg and the 16.5 deg back
    assert m["median_aversion_shift_deg"] == pytest.approx(np.median([12.0, 1.0]))
    # one aversion (three fixations away) in 1.5 s of tracked time
    assert m["aversions_per_min"] == pytest.approx(60.0 / 1.5)
    two = rl.Fixations(start, start + 0.25, np.array([0.0, 5.0, 0.0, 17.0, 0.5]), y, 1.5)
    assert rl.fixation_measures([two], reference="zero")["aversions_per_min"] == pytest.approx(80.0)


@needs_data
def test_real_speakers_shift_gaze_far_and_within_their_aversions():
    # the outside review's figures: a third of real speakers' shifts exceed 10 deg, and
    # inside an aversion they move several degrees at a time (usdgaze 0.5.0's talking
    # layers: 8-15 % and 2.7 deg; the gap README's "Not met yet" names)
    r = rl.real_reference(LISTS, "SPEAK")
    assert 0.25 <= r["share_large_shifts"] <= 0.45
    assert 4.0 <= r["median_aversion_shift_deg"] <= 10.0
    lo, hi = r["stretch_ranges"]["share_large_shifts"]
    assert lo <= r["share_large_shifts"] <= hi
    # and they look away about 31 times a minute (talking layers of 0.5.0: 15-20)
    assert 25.0 <= r["aversions_per_min"] <= 36.0


def test_target_verdicts_name_the_seeds_that_miss_a_target():
    real = {"fixations_per_min": 200.0, "share_time_near_partner": 0.35,
            "same_sector_next_aversion": 0.32}
    seeds = [{"seed": 1, "fixations_per_min": 210.0, "share_time_near_partner": 0.30,
              "same_sector_next_aversion": 0.40, "same_sector_chance": 0.15},
             {"seed": 2, "fixations_per_min": 300.0, "share_time_near_partner": 0.20,
              "same_sector_next_aversion": 0.20, "same_sector_chance": 0.15}]
    v = rl.target_verdicts({"talking": {"label": "SPEAK", "real": real, "seeds": seeds}})["talking"]
    assert v["fixations per minute 0.8-1.25x real"] == {"met": [1], "missed": [2]}
    assert v["time near the partner within 0.07 of real"] == {"met": [1], "missed": [2]}
    assert v["persistence >= 0.9x real and > 1.5x chance"] == {"met": [1], "missed": [2]}
    assert "median fixation within 20 % of real" not in v  # nothing measured: left out
    lines = rl.verdict_lines({"talking": {"label": "SPEAK", "real": real, "seeds": seeds}})
    assert "| fixations per minute 0.8-1.25x real | 1 of 2 (missed: seed 2) | - |" in lines
    assert lines[0] == "| target | talking | real SPEAK stretches |"


def test_a_target_measured_nan_is_neither_met_nor_missed():
    real = {"same_sector_next_aversion": 0.32, "share_time_near_partner": 0.35}
    seeds = [{"seed": 1, "same_sector_next_aversion": float("nan"), "same_sector_chance": 0.1,
              "share_time_near_partner": 0.36},
             {"seed": 2, "same_sector_next_aversion": 0.40, "same_sector_chance": 0.1,
              "share_time_near_partner": 0.36}]
    v = rl.target_verdicts({"talking": {"label": "SPEAK", "real": real, "seeds": seeds}})["talking"]
    assert v["persistence >= 0.9x real and > 1.5x chance"] == {"met": [2], "missed": []}
    assert v["time near the partner within 0.07 of real"] == {"met": [1, 2], "missed": []}


def test_the_targets_are_also_applied_to_real_stretches_of_the_shot_length():
    real = {"fixations_per_min": 200.0, "share_time_near_partner": 0.35,
            "stretch_measures": [{"fixations_per_min": 190.0, "share_time_near_partner": 0.12},
                                 {"fixations_per_min": 300.0, "share_time_near_partner": 0.40},
                                 {"fixations_per_min": 205.0}]}
    seeds = [{"seed": 1, "fixations_per_min": 210.0, "share_time_near_partner": 0.30}]
    v = rl.target_verdicts({"talking": {"label": "SPEAK", "real": real, "seeds": seeds}})["talking"]
    assert v["fixations per minute 0.8-1.25x real"]["real_stretches"] == {"met": 2, "of": 3}
    # a stretch the target cannot be measured on is left out of the count
    assert v["time near the partner within 0.07 of real"]["real_stretches"] == {"met": 1, "of": 2}
    lines = rl.verdict_lines({"talking": {"label": "SPEAK", "real": real, "seeds": seeds}})
    assert "| time near the partner within 0.07 of real | 1 of 1 | 1 of 2 |" in lines


@needs_data
@pytest.mark.parametrize("label", ["SPEAK", "LISTEN"])
def test_the_real_lists_hold_no_fixation_under_ten_samples_of_their_90_hz_tracker(label):
    # the floor layers are detected with by default (decision 039), not issue 15's 60 ms
    r = rl.real_reference(LISTS, label)
    assert r["shortest_fixation_s"] == pytest.approx(10 / 90.07, abs=0.001)
    assert r["listed"]["fixations_per_min"] > r["fixations_per_min"]  # merging only joins
    assert r["sample_step_s"] == pytest.approx(1 / 90.06, rel=0.002)
    # both halves on one clock: spreading over it changes their KS, but little
    assert r["ks_halves_smoothed"] != r["ks_halves_fixation_duration"]
    assert abs(r["ks_halves_smoothed"] - r["ks_halves_fixation_duration"]) < 0.01
    # a perfect model (the lists made continuous) scores 0.02-0.04 by plain KS: the clock
    assert 0.015 < r["ks_perfect_model"] < 0.05 and r["ks_perfect_model_smoothed"] < 0.01


@needs_data
def test_real_people_over_ten_minutes_miss_the_near_partner_and_persistence_targets_often():
    # why usdgaze does not squeeze its seeds to meet these two on every seed (decision 038):
    # real 10-minute stretches of whole participants spread 0.12-0.57 near the partner
    # while speaking, and their persistence spreads 0.17-0.49
    for label in ("SPEAK", "LISTEN"):
        r = rl.real_reference(LISTS, label)
        parts = r["stretch_measures"]
        assert len(parts) == r["stretches"] >= 5
        near = [abs(p["share_time_near_partner"] - r["share_time_near_partner"]) <= 0.07
                for p in parts]
        persist = [p["same_sector_next_aversion"] >= 0.9 * r["same_sector_next_aversion"]
                   for p in parts]
        assert sum(near) <= len(parts) - 2 and sum(persist) <= len(parts) - 2
        assert all("durations_s" not in p for p in parts)  # scalars only: JSON stays small
        # each stretch against the lists without itself
        chunks = rl.real_stretches(rl.detected_real_fixations(LISTS, label), 10.0)
        rest = np.concatenate([f.duration_s for c in chunks[1:] for f in c])
        first = np.concatenate([f.duration_s for f in chunks[0]])
        assert parts[0]["ks_fixation_duration"] == rl.ks_distance(first, rest)


@needs_data
def test_evaluate_realism_prints_the_table_and_writes_json_and_a_picture(run_usdgaze, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.json"
    r = run_usdgaze("evaluate", "realism", "--data", SHARED_DATA, "--models", "listening",
                    "--seeds", "2", "--minutes", "1", "--plots", tmp_path, "--json", out)
    assert r.code == 0, r.err
    assert "| fixations per minute |" in r.out and "real LISTEN" in r.out
    assert (tmp_path / "realism.png").stat().st_size > 10_000
    seed = json.loads(out.read_text())["realism"]["listening"]["seeds"][0]
    assert seed["seed"] == 2 and seed["fixations"] > 10
    assert seed["samples_per_channel"] >= 3600


@needs_data
def test_evaluate_realism_measures_given_layers_and_names_them(run_usdgaze, tmp_path):
    layer = tmp_path / "sh010_gaze.usdc"
    r = run_usdgaze("generate", "--emotion", "happy", "--seed", "3", "--frames", "1-1440",
                    "--fps", "24", "-o", layer, "--quiet")
    assert r.code == 0, r.err
    out = tmp_path / "r.json"
    r = run_usdgaze("evaluate", "realism", "--data", SHARED_DATA, "--layers", layer,
                    "--label", "SPEAK", "--json", out)
    assert r.code == 0, r.err
    assert "| layers | real SPEAK |" in r.out
    seed = json.loads(out.read_text())["realism"]["layers"]["seeds"][0]
    assert seed["seed"] == str(layer) and seed["fixations"] > 50  # named as given
    assert seed["ks_fixation_duration_smoothed"] < seed["ks_fixation_duration"]


@needs_data
@pytest.mark.parametrize("args, code, words", [
    (["--seeds", "x"], 2, "--seeds"),
    (["--minutes", "0"], 2, "--minutes"),
    (["--models", "nosuch"], 2, "nosuch"),
    (["--glissade", "2"], 2, "--glissade"),
    (["--glissade", "nan"], 2, "--glissade"),
    (["--min-fixation-ms", "0"], 2, "--min-fixation-ms"),
    (["--min-fixation-ms", "nan"], 2, "--min-fixation-ms"),
])
def test_evaluate_realism_refuses_bad_values_in_one_line(run_usdgaze, args, code, words):
    r = run_usdgaze("evaluate", "realism", "--data", SHARED_DATA, *args)
    assert r.code == code and words in r.err and "Traceback" not in r.err


def test_the_microsaccade_detector_counts_small_quick_moves_inside_fixations_only():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.001)
    x = np.cumsum(rng.normal(0, 0.002, t.size))  # drift, a few deg/s
    y = np.cumsum(rng.normal(0, 0.002, t.size))
    onsets = np.arange(0.5, 19.5, 0.7)  # 28 steps of 0.2 deg over 15 ms (under 30 deg/s)
    for k, t0 in enumerate(onsets):
        u = np.clip((t - t0) / 0.015, 0.0, 1.0)
        (x if k % 2 else y)[:] += 0.2 * u * u * (3 - 2 * u)
    lost = np.zeros(t.size, bool)
    r = rl.microsaccade_rate(t, x, y, lost)
    assert r["microsaccades"] == onsets.size
    assert r["microsaccades_per_s"] == pytest.approx(onsets.size / r["fixation_s"])
    # near a blink they are the lids' doing, and are left out
    lost[(t > 10.0) & (t < 10.2)] = True
    assert rl.microsaccade_rate(t, x, y, lost)["microsaccades"] < onsets.size


def test_the_microsaccade_count_leaves_out_the_whole_margin_around_a_long_blink():
    # the margin was a convolution in int8: past 127 lost samples in its window it wrapped
    # round, and parts of the 0.15 s either side of a 200 ms blink counted as fixation
    t = np.arange(0.0, 4.0, 0.001)
    x = np.cumsum(np.random.default_rng(5).normal(0, 0.002, t.size))
    y = np.zeros(t.size)
    lost = (t >= 2.0) & (t < 2.2)
    with_blink = rl.microsaccade_rate(t, x, y, lost)["fixation_s"]
    still = rl.microsaccade_rate(t, x, y, np.zeros(t.size, bool))["fixation_s"]
    assert still - with_blink == pytest.approx(0.2 + 2 * rl.MICROSACCADE_BLINK_S, abs=0.01)


@pytest.fixture(scope="module")
def measured_shots():
    """10-minute shots at 60 fps of talking and listening (seed 1), written, read back and
    measured against the real lists, as `evaluate realism` does."""
    import tempfile
    from pathlib import Path

    from usdgaze.cli.evaluate import layer_samples
    from usdgaze.generate import generate_to_file
    from usdgaze.model.builtin import load_builtin
    from usdgaze.shot import FrameRate, ShotSpec

    out = {}
    for name, label in (("talking", "SPEAK"), ("listening", "LISTEN")):
        spec = ShotSpec(shot=f"realism_{name}", character="Character", seed=1, emotion=name,
                        model=load_builtin(name), frame_start=1, frame_end=36000,
                        fps=FrameRate.parse("60"))
        with tempfile.TemporaryDirectory() as tmp:
            shot = generate_to_file(spec, Path(tmp) / "shot.usdc")
            samples = layer_samples(Path(tmp) / "shot.usdc")
        t = np.arange(0.0, spec.duration_s, 0.001)
        c = shot.motion.evaluate(t)
        dense = {"t": t, "yaw": c.yaw_deg, "pitch": c.pitch_deg,
                 "blink": c.blink_eyes}
        real = rl.real_reference(LISTS, label)
        out[name] = (rl.compare_shot(samples, real, dense), real)
    return out


@needs_data
@pytest.mark.parametrize("name", ["talking", "listening"])
def test_generated_fixations_meet_the_issue_15_targets_that_usdgaze_claims(name, measured_shots):
    m, real = measured_shots[name]
    assert 0.8 <= m["fixations_per_min"] / real["fixations_per_min"] <= 1.25
    assert abs(m["median_fixation_ms"] / real["median_fixation_ms"] - 1) <= 0.2
    assert m["share_small_shifts"] >= 0.6 * real["share_small_shifts"]
    assert m["positions_per_aversion"] >= 1 + 0.6 * (real["positions_per_aversion"] - 1)
    assert abs(m["share_time_near_partner"] - real["share_time_near_partner"]) <= 0.07
    assert m["same_sector_next_aversion"] > 1.5 * m["same_sector_chance"]
    assert m["longest_constant_open_s"] < 1.0
    assert m["blink_duration_cv"] >= 0.2 and 0.05 <= m["incomplete_blink_share"] <= 0.25
    assert not m["left_right_identical"]
    k = m["kinematics"]
    assert k["profile_correlation_median"] <= 0.985 and k["peak_velocity_max"] < 700
    v, _ = k["main_sequence_v_c"]
    assert 450 <= v <= 650
    # microsaccades at the option's rate per second of fixation time, measured (decisions
    # 030, 047; 0.8.0 measured 1.39 / 1.48 on these shots, 1.40 / 1.44 over seeds 1-20)
    assert 0.9 * 1.5 <= k["microsaccades_per_s"] <= 1.1 * 1.5
    # against the lists merged as the detector merges (decision 034; 0.4.0's listening,
    # fitted on the lists unmerged, gave 1.5x the fixations and a KS of 0.21)
    assert m["ks_fixation_duration"] <= 2 * real["ks_halves_fixation_duration"]
    if name == "talking":
        assert 20 <= m["blinks_per_min"] <= 32
    else:
        assert m["share_time_in_long_fixations"] <= max(3 * real["share_time_in_long_fixations"], 0.06)


needs_recordings = pytest.mark.skipif(
    not all((SHARED_DATA / rel).is_file() for rel in rl.KINEMATICS_RECORDINGS),
    reason="the real 1 kHz recordings (../shared/data/irf_lookAtPoint_EL, gazebase_vd1) are "
           "not there")


@needs_recordings
def test_the_real_recordings_main_sequence_on_the_realism_measure():
    # decision 031: EyeLink / GazeBase saccades measured as the synthetic curves are
    k = rl.real_kinematics(SHARED_DATA)
    assert k["saccades"] > 500
    v, c = k["main_sequence_v_c"]
    assert 500 <= v <= 620 and 3.0 <= c <= 7.0
    assert 2.2 <= k["duration_slope_ms_per_deg"] <= 2.9
    assert 13.0 <= k["duration_intercept_ms"] <= 19.0  # not the literature's 22: I-VT cuts tails


@needs_data
@needs_recordings
@pytest.mark.parametrize("name", ["talking", "listening"])
def test_generated_saccades_are_as_fast_as_the_real_recordings_size_for_size(name, measured_shots):
    # 0.3.0's saccades were 25-35 % slower than the recordings at 3-10 deg (decision 031)
    m, _ = measured_shots[name]
    real = rl.real_kinematics(SHARED_DATA)["main_sequence_bins"]
    for ours, theirs in zip(m["kinematics"]["main_sequence_bins"], real):
        if ours["saccades"] < 20 or ours["bin_deg"][1] > 16:
            continue  # a 10-minute listening shot holds few large saccades
        assert abs(ours["peak_velocity"] / theirs["peak_velocity"] - 1) <= 0.15, (ours, theirs)


def test_the_outsider_check_reads_a_layer_with_pxr_alone(tmp_path):
    """docs/figures/outsider_check.py is the yardstick for usdgaze's own detector: it must run
    on a written layer, know nothing of usdgaze, and report fixations and saccades as the
    layer plays them."""
    import ast
    import re
    import subprocess
    import sys
    from pathlib import Path

    from usdgaze.cli import main

    script = Path(__file__).resolve().parents[1] / "docs" / "figures" / "outsider_check.py"
    imported = {n.split(".")[0] for node in ast.walk(ast.parse(script.read_text()))
                for n in ([a.name for a in node.names] if isinstance(node, ast.Import) else
                          [node.module or ""] if isinstance(node, ast.ImportFrom) else [])}
    assert imported <= {"__future__", "sys", "numpy", "pxr"}, imported
    layer = tmp_path / "t.usdc"
    assert main(["generate", "--emotion", "talking", "--seed", "3", "--frames", "1-7200",
                 "--fps", "60", "-o", str(layer), "--quiet"]) == 0
    out = subprocess.run([sys.executable, str(script), str(layer), "--saccades"],
                         capture_output=True, text=True, check=True).stdout
    rate = float(re.search(r"(\d+) per minute of tracked time", out).group(1))
    v = float(re.search(r"main sequence V (\d+) deg/s", out).group(1))
    peak = float(re.search(r"largest peak (\d+) deg/s", out).group(1))
    assert 150 <= rate <= 350, out  # real SPEAK: 233 a minute
    assert 300 <= v <= 800 and peak < 700, out
    # the lists' floor drops the short pieces: fewer fixations, none under 105.5 ms
    floor = subprocess.run([sys.executable, str(script), str(layer), "--min-fixation-ms", "105.5"],
                           capture_output=True, text=True, check=True).stdout
    counted = int(re.search(r": (\d+) fixations", floor).group(1))
    assert 0 < counted < int(re.search(r": (\d+) fixations", out).group(1)), (out, floor)


def test_the_outsider_check_and_usdgaze_agree_on_aversions_and_their_persistence(tmp_path):
    """The persistence the built-ins are calibrated on (decision 044) is what a plain outside
    measure finds on the written layer too, not only usdgaze's own detector."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    from usdgaze.cli import main
    from usdgaze.cli.evaluate import layer_samples

    script = Path(__file__).resolve().parents[1] / "docs" / "figures" / "outsider_check.py"
    layer = tmp_path / "l.usdc"
    assert main(["generate", "--emotion", "listening", "--seed", "5", "--frames", "1-18000",
                 "--fps", "60", "-o", str(layer), "--quiet"]) == 0
    out = subprocess.run([sys.executable, str(script), str(layer), "--aversions",
                          "--min-fixation-ms", "105.5"],
                         capture_output=True, text=True, check=True).stdout
    near = float(re.search(r"median centre ([\d.]+)", out).group(1))
    per_min = float(re.search(r"([\d.]+) aversions per minute", out).group(1))
    same = float(re.search(r"same 45 deg sector ([\d.]+)", out).group(1))
    s = layer_samples(layer)
    fix = rl.detect_fixations(s["t"], s["yaw"].mean(axis=0), s["pitch"].mean(axis=0),
                              s["blink"].max(axis=0) >= 0.5, 0.1055)
    ours = rl.fixation_measures([fix])
    # the same definitions, written twice (the outsider's 2 deg test is flat, ours on the
    # sphere: a fixation right at 2 deg could fall either way)
    assert abs(near - ours["share_time_near_partner"]) < 2e-3, (out, ours)
    assert abs(per_min / ours["aversions_per_min"] - 1.0) < 0.01, (out, ours)
    assert abs(same - ours["same_sector_next_aversion"]) < 5e-3, (out, ours)
    assert 0.30 < same < 0.50, out  # the real LISTEN lists: 0.376


def test_the_outsider_check_counts_microsaccades_on_the_layer_as_usdgaze_does_on_the_curves(
        tmp_path):
    """The microsaccade rate is a realism claim (decision 047): a plain Engbert-Kliegl
    detector on what the layer holds, played as a DCC plays it, finds what usdgaze's own
    measure finds on the curves at 1 kHz, and near the option's 1.5 a second."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    from usdgaze.generate import generate_to_file
    from usdgaze.model.builtin import load_builtin
    from usdgaze.shot import FrameRate, ShotSpec

    spec = ShotSpec(shot="ms", character="Character", seed=4, emotion="listening",
                    model=load_builtin("listening"), frame_start=1, frame_end=18000,
                    fps=FrameRate.parse("60"))
    layer = tmp_path / "ms.usdc"
    shot = generate_to_file(spec, layer)
    t = np.arange(0.0, spec.duration_s, 0.001)
    c = shot.motion.evaluate(t)
    ours = rl.microsaccade_rate(t, c.yaw_deg.mean(axis=0), c.pitch_deg.mean(axis=0),
                                c.blink_eyes.max(axis=0) >= 0.5)["microsaccades_per_s"]
    script = Path(__file__).resolve().parents[1] / "docs" / "figures" / "outsider_check.py"
    out = subprocess.run([sys.executable, str(script), str(layer), "--microsaccades"],
                         capture_output=True, text=True, check=True).stdout
    theirs = float(re.search(r"([\d.]+) per second", out).group(1))
    assert abs(theirs / ours - 1.0) < 0.06, (out, ours)
    assert abs(theirs / 1.5 - 1.0) <= 0.15, out
