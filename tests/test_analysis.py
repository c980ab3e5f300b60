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
    from usdgaze.analysis.evaluate import evaluate_detection

    refined = evaluate_detection(SHARED_DATA)
    plain = evaluate_detection(SHARED_DATA, refine=False)
    assert refined["saccade_f1"] >= 0.92 and refined["blink_f1"] >= 0.97
    assert plain["saccade_f1"] < refined["saccade_f1"]  # the edges are what the refinement buys
    for row in refined["files"]:
        assert row["saccade"]["overlap"]["f1"] >= 0.9, row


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
