"""The analysis pipeline on recordings with known answers, and on the real data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.analysis.pipeline import AnalysisOptions, analyze, theta_deg
from usdgaze.io.recording import finish
from usdgaze.model.markov import BLINK, FIXATION, SACCADE

needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(),
                                reason=f"real recordings not found at {SHARED_DATA}")


def a_scripted_recording(rate=500.0):
    """Fixation at the reference, an aversion 6 deg to the subject's left (x < 0) for 0.8 s,
    back, a 150 ms blink, an aversion 4 deg down, back: edges known to the sample."""
    plan = [(1.0, (0.0, 0.0), True), (0.8, (-6.0, 0.0), True), (1.2, (0.0, 0.0), True),
            (0.15, (0.0, 0.0), False), (0.9, (0.0, 0.0), True), (0.7, (0.0, -4.0), True),
            (1.0, (0.0, 0.0), True)]
    t, x, y, v, edges = [], [], [], [], [0.0]
    start = 0.0
    for dur, (px, py), valid in plan:
        n = int(round(dur * rate))
        t.append(start + np.arange(n) / rate)
        x.append(np.full(n, px))
        y.append(np.full(n, py))
        v.append(np.full(n, valid))
        start += n / rate
        edges.append(start)
    return finish("scripted", "generic", np.concatenate(t), np.concatenate(x),
                  np.concatenate(y), np.concatenate(v), first_line=None), edges


def test_theta_is_the_angle_between_gaze_vectors():
    assert theta_deg(10.0, 0.0, 0.0, 0.0) == pytest.approx(10.0)
    assert theta_deg(3.0, 4.0, 0.0, 0.0) == pytest.approx(5.0, abs=0.01)
    assert theta_deg(0.0, 89.0, 180.0, 89.0) == pytest.approx(2.0, abs=1e-6)  # not |dyaw|


def test_node_level_states_follow_the_papers_rules():
    rec, _ = a_scripted_recording()
    a = analyze(rec, AnalysisOptions(reference="fixed", refine=False))
    states = [s.state for s in a.sequences]
    assert states == [FIXATION, SACCADE, FIXATION, BLINK, FIXATION, SACCADE, FIXATION]
    for s in a.sequences:
        assert s.duration_s == pytest.approx(round(s.duration_s / 0.1) * 0.1)  # whole nodes


def test_refined_edges_land_within_a_few_samples_of_the_truth():
    rec, edges = a_scripted_recording()
    a = analyze(rec, AnalysisOptions(reference="fixed"))
    assert a.refined
    got = [s.t_start for s in a.sequences] + [a.sequences[-1].t_end]
    assert len(got) == len(edges)
    assert np.max(np.abs(np.array(got) - np.array(edges))) <= 0.006


def test_element_values_follow_method_section_2():
    rec, _ = a_scripted_recording()
    seqs = analyze(rec, AnalysisOptions(reference="fixed")).sequences
    left, down = seqs[1], seqs[5]
    assert left.magnitude_deg == pytest.approx(6.0, abs=0.01)
    assert left.direction_deg == pytest.approx(0.0, abs=0.5)  # x < 0 is the subject's left
    assert down.direction_deg == pytest.approx(270.0, abs=0.5)
    assert seqs[3].state == BLINK and seqs[3].duration_s == pytest.approx(0.15, abs=0.005)
    assert seqs[0].magnitude_deg == pytest.approx(0.0, abs=1e-6)


def test_the_median_reference_is_the_recordings_median_gaze():
    rec, _ = a_scripted_recording()
    a = analyze(rec, AnalysisOptions(reference="median"))
    assert a.reference_yaw_pitch == pytest.approx((0.0, 0.0))
    shifted = finish("s", "generic", rec.t, rec.x + 5, rec.y, rec.valid, first_line=None)
    b = analyze(shifted, AnalysisOptions(reference="median"))
    assert [s.state for s in b.sequences] == [s.state for s in a.sequences]


def test_a_slow_tracker_is_analysed_at_node_level_only():
    rec, _ = a_scripted_recording(rate=50.0)
    a = analyze(rec, AnalysisOptions(reference="fixed"))
    assert not a.refined
    assert [s.state for s in a.sequences][:3] == [FIXATION, SACCADE, FIXATION]


@needs_data
def test_event_detection_meets_its_targets_on_the_hand_labelled_recordings():
    """Issue 16's targets, pooled over the six IRF files."""
    from usdgaze.analysis.evaluate import evaluate_detection

    refined = evaluate_detection(SHARED_DATA)
    plain = evaluate_detection(SHARED_DATA, refine=False)
    pooled = refined["pooled"]
    sacc, blink, pso = pooled["saccade"], pooled["blink"], pooled["pso"]
    assert sacc["iou"]["f1"] >= 0.90 and blink["iou"]["f1"] >= 0.85
    assert sacc["overlap"]["f1"] >= 0.95 and blink["overlap"]["f1"] >= 0.97
    assert sacc["median_abs_onset_error_ms"] <= 4 and sacc["median_abs_offset_error_ms"] <= 4
    assert 0.75 <= blink["duration_ratio"] <= 1.25
    assert pso["overlap"]["f1"] >= 0.8 and pso["median_abs_offset_error_ms"] <= 4
    assert plain["saccade_f1"] < refined["saccade_f1"]  # the edges are what the refinement buys
    for row in refined["files"]:
        assert row["saccade"]["overlap"]["f1"] >= 0.9, row
        assert row["saccade"]["iou"]["f1"] >= 0.85, row


@needs_data
def test_the_original_detector_misses_the_edges_the_new_one_finds():
    from usdgaze.analysis import evaluate as ev
    from usdgaze.analysis.pipeline import AnalysisOptions as Options
    from usdgaze.io.trackers import read_irf_npy

    files = []
    for rel in ev.IRF_FILES:
        rec = read_irf_npy(SHARED_DATA / rel)
        a = analyze(rec, Options(reference="node", detector="ek2003"))
        files.append((ev.detected_events(a), ev.human_events(rec)))
    sacc, blink = ev.kind_report(files, SACCADE), ev.kind_report(files, BLINK)
    assert sacc["iou"]["f1"] < 0.85 and sacc["median_offset_error_ms"] >= 10
    assert blink["iou"]["f1"] < 0.7 and blink["duration_ratio"] < 0.6


def test_event_matching_pairs_each_event_once():
    from usdgaze.analysis.evaluate import Interval, match

    human = [Interval(SACCADE, 0.0, 0.05), Interval(SACCADE, 1.0, 1.05)]
    detected = [Interval(SACCADE, 0.01, 0.04), Interval(SACCADE, 0.02, 0.06),
                Interval(SACCADE, 2.0, 2.1)]
    score = match(detected, human, SACCADE)
    assert (score.tp, score.fp, score.fn) == (1, 2, 1)
    assert score.f1 == pytest.approx(2 / (2 + 2 + 1))
    assert math.isclose(match([], [], BLINK).f1, 1.0)


def test_the_iou_rule_matches_only_events_whose_edges_agree():
    from usdgaze.analysis.evaluate import Interval, iou, match

    human = [Interval(SACCADE, 0.0, 0.04), Interval(SACCADE, 1.0, 1.04)]
    # the first ends 20 ms late (IoU 40/60 = 0.67), the second ends 60 ms late (0.4)
    detected = [Interval(SACCADE, 0.0, 0.06), Interval(SACCADE, 1.0, 1.1)]
    assert iou(detected[0], human[0]) == pytest.approx(2 / 3)
    assert iou(detected[1], human[1]) == pytest.approx(0.4)
    assert iou(detected[0], human[1]) == 0.0
    overlap, strict = match(detected, human, SACCADE), match(detected, human, SACCADE, "iou")
    assert (overlap.tp, overlap.fp, overlap.fn) == (2, 0, 0)
    assert (strict.tp, strict.fp, strict.fn) == (1, 1, 1)


def test_the_iou_rule_pairs_each_event_once_by_the_best_agreement():
    from usdgaze.analysis.evaluate import Interval, matched_pairs

    human = [Interval(BLINK, 0.0, 0.2)]
    detected = [Interval(BLINK, 0.0, 0.12), Interval(BLINK, 0.02, 0.2)]  # IoU 0.6 and 0.9
    pairs = matched_pairs(detected, human, BLINK, "iou")
    assert pairs == [(detected[1], human[0])]


def test_the_detection_report_gives_onset_offset_errors_and_the_duration_ratio():
    from usdgaze.analysis.evaluate import Interval, kind_report

    human = [Interval(BLINK, 1.0, 1.3), Interval(BLINK, 5.0, 5.2), Interval(BLINK, 9.0, 9.4)]
    detected = [Interval(BLINK, 1.05, 1.25), Interval(BLINK, 5.01, 5.19),
                Interval(BLINK, 9.1, 9.3), Interval(BLINK, 20.0, 20.1)]
    r = kind_report([(detected, human)], BLINK)
    assert r["overlap"]["tp"] == 3 and r["overlap"]["fp"] == 1
    assert r["median_abs_onset_error_ms"] == pytest.approx(50.0)
    assert r["median_offset_error_ms"] == pytest.approx(-50.0)
    assert r["duration_ratio"] == pytest.approx(0.2 / 0.3)


def a_saccade_with_pso_and_a_blink_with_lid_phases(rate=1000.0, seed=3):
    """1000 Hz, fixation noise 0.01 deg: a 10 deg saccade to the subject's right (x > 0),
    minimum-jerk over 40 ms to an overshoot of 0.6 deg, then a damped oscillation (the PSO)
    back to the target; later a blink: 40 ms of the lid closing (gaze dips 6 deg, valid),
    120 ms lost, 70 ms of reopening (gaze returns from 8 deg down, valid).
    Returns the recording and the true times."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 3.0, 1 / rate)
    x = rng.normal(0.0, 0.01, t.size)
    y = rng.normal(0.0, 0.01, t.size)
    valid = np.ones(t.size, bool)
    s0, dur, over = 0.8, 0.04, 0.6
    s = np.clip((t - s0) / dur, 0, 1)
    x += (10.0 + over) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    after = t >= s0 + dur
    u = t[after] - (s0 + dur)
    x[after] += -over + over * np.exp(-u / 0.006) * np.cos(2 * np.pi * 45 * u)
    b0, close, lost, reopen = 2.0, 0.04, 0.12, 0.07
    closing = (t >= b0) & (t < b0 + close)
    y[closing] -= 6.0 * ((t[closing] - b0) / close) ** 2
    valid[(t >= b0 + close) & (t < b0 + close + lost)] = False
    r0 = b0 + close + lost
    opening = (t >= r0) & (t < r0 + reopen)
    y[opening] -= 8.0 * (1 - (t[opening] - r0) / reopen) ** 2
    rec = finish("lids", "generic", t, x, y, valid, first_line=None)
    return rec, {"saccade": (s0, s0 + dur), "blink": (b0, r0 + reopen),
                 "lost": (b0 + close, r0)}


def test_the_saccade_ends_where_the_pso_starts_and_the_pso_is_an_event_of_its_own():
    from usdgaze.analysis.events import PSO, sample_events

    rec, truth = a_saccade_with_pso_and_a_blink_with_lid_phases()
    events = sample_events(rec, AnalysisOptions(reference="node"))
    saccades = [e for e in events if e.state == SACCADE]
    psos = [e for e in events if e.state == PSO]
    assert len(saccades) == 1 and len(psos) == 1, events
    s0, s1 = truth["saccade"]
    assert abs(saccades[0].t_start - s0) <= 0.004 and abs(saccades[0].t_end - s1) <= 0.004
    assert saccades[0].amplitude_deg == pytest.approx(10.6, abs=0.3)
    assert psos[0].t_start == saccades[0].t_end
    assert 0.01 <= psos[0].t_end - psos[0].t_start <= 0.06
    # the original detector absorbs the oscillation into the saccade
    old = [e for e in sample_events(rec, AnalysisOptions(reference="node", detector="ek2003"))
           if e.state == SACCADE]
    assert old[0].t_end - s1 >= 0.006


def test_a_blink_includes_the_lid_phases_around_the_lost_samples():
    from usdgaze.analysis.events import sample_events

    rec, truth = a_saccade_with_pso_and_a_blink_with_lid_phases()
    a = analyze(rec, AnalysisOptions(reference="node"))
    blinks = [s for s in a.sequences if s.state == BLINK]
    assert len(blinks) == 1, a.sequences
    b0, b1 = truth["blink"]
    assert abs(blinks[0].t_start - b0) <= 0.008 and abs(blinks[0].t_end - b1) <= 0.01
    # a model's blink duration stays the time the pupil was covered (decision 006)
    lost = truth["lost"][1] - truth["lost"][0]
    assert blinks[0].blink_duration_s == pytest.approx(lost, abs=0.002)
    # the aversion timeline of a fixed reference cuts in the lost samples only
    fixed = [s for s in analyze(rec, AnalysisOptions(reference="fixed")).sequences
             if s.state == BLINK]
    assert fixed[0].duration_s == pytest.approx(lost, abs=0.002)
    old = [e for e in sample_events(rec, AnalysisOptions(reference="node", detector="ek2003"))
           if e.state == BLINK]
    assert old[0].t_start == pytest.approx(truth["lost"][0], abs=0.002)


def test_the_events_csv_has_pso_rows_between_saccades_and_fixations(run_usdgaze, tmp_path):
    rec, _ = a_saccade_with_pso_and_a_blink_with_lid_phases()
    path = tmp_path / "rec.csv"
    rows = "\n".join(f"{a:.4f},{b:.5f},{c:.5f},{int(v)}" for a, b, c, v in
                     zip(rec.t, np.nan_to_num(rec.x), np.nan_to_num(rec.y), rec.valid))
    path.write_text("t,x,y,valid\n" + rows + "\n")
    out = tmp_path / "events.csv"
    r = run_usdgaze("analyze", path, "--reference", "node", "--events-csv", out)
    assert r.code == 0, r.err
    lines = out.read_text().splitlines()
    states = [line.split(",")[0] for line in lines[1:]]
    k = states.index("pso")
    assert states[k - 1:k + 2] == ["saccade", "pso", "fixation"]
    ends = [float(line.split(",")[2]) for line in lines[1:]]
    starts = [float(line.split(",")[1]) for line in lines[1:]]
    assert all(abs(a - b) < 1e-9 for a, b in zip(ends, starts[1:]))  # rows tile the time


def test_where_the_reader_has_the_pupil_its_drop_widens_the_blink():
    from dataclasses import replace

    from usdgaze.analysis.events import sample_events

    rng = np.random.default_rng(5)
    t = np.arange(0.0, 2.0, 0.001)
    x, y = rng.normal(0, 0.01, t.size), rng.normal(0, 0.01, t.size)
    valid = (t < 1.0) | (t >= 1.1)
    # the pupil shrinks over 30 ms as the lid comes down and regrows over 60 ms after it;
    # the gaze stays calm, so only the pupil shows the lid phases
    pupil = np.full(t.size, 1000.0)
    pupil[(t >= 0.97) & (t < 1.0)] = 500.0
    pupil[(t >= 1.1) & (t < 1.16)] = 600.0
    rec = finish("pupil", "generic", t, x, y, valid, first_line=None, pupil=pupil)
    with_pupil = [e for e in sample_events(rec, AnalysisOptions(reference="node"))
                  if e.state == BLINK]
    without = [e for e in sample_events(replace(rec, pupil=None),
                                        AnalysisOptions(reference="node")) if e.state == BLINK]
    assert with_pupil[0].t_start == pytest.approx(0.97, abs=0.002)
    assert with_pupil[0].t_end == pytest.approx(1.16, abs=0.002)
    assert without[0].t_start > 0.99 and without[0].t_end < 1.11
    assert with_pupil[0].covered_s == pytest.approx(0.1, abs=0.002)


def test_an_unknown_detector_is_refused_in_one_line(run_usdgaze, tmp_path):
    from tests.synthetic import a_fittable_recording

    rec = a_fittable_recording(tmp_path / "rec.csv", seconds=20)
    out = tmp_path / "e.csv"
    r = run_usdgaze("analyze", rec, "--detector", "magic", "--events-csv", out)
    assert r.code == 2 and r.err.count("\n") == 1
    assert "--detector: 'magic' is not one of pso, ek2003" in r.err
    assert not out.exists()
