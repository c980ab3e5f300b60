"""Fitting: counts to probabilities, smoothing, pooled recordings, the fit command."""

from __future__ import annotations

import json
import math

import jsonschema
import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.errors import InputError
from usdgaze.model.fit import (
    ClassSpec,
    fit_model,
    fitted_edges,
    smoothed_rows,
    within_class_survival,
)
from usdgaze.model.markov import BLINK, FIXATION, SACCADE
from usdgaze.resources import schemas_dir

needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(),
                                reason=f"real recordings not found at {SHARED_DATA}")


def a_segment(n=40, direction_cycle=(0.0, 0.0, 180.0)):
    seg = []
    for k in range(n):
        seg.append((SACCADE, {"duration_s": 0.5, "magnitude_deg": 5.0,
                              "direction_deg": direction_cycle[k % len(direction_cycle)]}))
        seg.append((FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}))
        if k % 4 == 3:
            seg.append((BLINK, {"duration_s": 0.1, "interval_s": 3.0 if k > 3 else float("nan")}))
    return seg


def test_counts_become_the_transition_probabilities_they_describe():
    model, counts = fit_model([a_segment()], "m", "test", alpha=1e-6)
    t = model.transitions
    assert t[SACCADE, FIXATION] == pytest.approx(1.0, abs=1e-6)
    # after every fourth fixation a blink, then a saccade
    assert t[FIXATION, BLINK] == pytest.approx(10 / 40, abs=1e-3)
    assert t[BLINK, SACCADE] == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.diag(t) == 0)
    d = model.element("saccade", "direction_deg")
    k0, k180 = d.class_of(0.0), d.class_of(180.0)
    assert d.transitions[k0, k180] == pytest.approx(0.5, abs=0.02)  # 0,0,180 repeating
    assert d.transitions[k180, k0] == pytest.approx(1.0, abs=0.02)
    assert counts.n_sequences["saccade"] == 40


def test_an_unseen_row_falls_back_to_the_marginal():
    counts = np.array([[3.0, 1.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    marginal = np.array([0.5, 0.25, 0.25])
    rows = smoothed_rows(counts, marginal, 0.5)
    np.testing.assert_allclose(rows[1], marginal)
    np.testing.assert_allclose(rows.sum(axis=1), 1.0)
    assert rows[0, 0] == pytest.approx((3 + 0.25) / 4.5)


def _blinks():
    from usdgaze.model.builtin import load_builtin

    return load_builtin("neutral").elements["blink"]


def _stationary(chain) -> np.ndarray:
    w, v = np.linalg.eig(chain.transitions.T)
    s = np.real(v[:, np.argmin(np.abs(w - 1))])
    return s / s.sum()


def _sticky_chain(rng, n):
    """Aversion durations of a chain whose long class (4-16 s) follows itself with 0.7,
    and mutual gaze of 0.3-1.2 s: what real speakers' long aversions look like."""
    edges = np.array([0.1, 0.4, 1.6, 4.0, 16.0])
    rows = np.array([[0.4, 0.4, 0.15, 0.05], [0.3, 0.45, 0.2, 0.05],
                     [0.2, 0.4, 0.3, 0.1], [0.05, 0.1, 0.15, 0.7]])
    k, classes = 0, np.empty(n, int)
    for i in range(n):
        classes[i] = k
        k = rng.choice(4, p=rows[k])
    lo, hi = np.log(edges[classes]), np.log(edges[classes + 1])
    w, v = np.linalg.eig(rows.T)
    truth = np.real(v[:, np.argmin(np.abs(w - 1))])
    return np.exp(rng.uniform(lo, hi)), truth / truth.sum()


def _watched_segments(rng, aversions, mutual, lengths):
    """Alternating aversion / mutual sequences watched through segments of the given lengths
    placed at random, as a tracker's losses cut a conversation: each segment's sequences as
    fitting sees them (the first and last only as far as the segment shows them)."""
    d = np.empty(2 * aversions.size)
    d[0::2], d[1::2] = aversions, mutual
    ends = np.cumsum(d)
    segments = []
    for length in lengths:
        t0 = rng.uniform(0, ends[-1] - length - 1)
        t1 = t0 + length
        i0, i1 = np.searchsorted(ends, [t0, t1], side="right")
        seg = []
        for i in range(i0, i1 + 1):
            seen = min(ends[i], t1) - max(ends[i] - d[i], t0)
            if i % 2 == 0:
                seg.append((SACCADE, {"duration_s": seen, "magnitude_deg": 5.0,
                                      "direction_deg": 0.0}))
            else:
                seg.append((FIXATION, {"duration_s": seen, "magnitude_deg": 0.7}))
        segments.append(seg)
    return segments


def test_sequences_cut_by_short_segments_give_back_the_chain_that_made_them():
    # decision 042: short segments see long aversions only cut; the fit must neither lose
    # them (counting the cut ones as complete) nor inflate them (the Kaplan-Meier class
    # weights of decision 009 made this long class of 0.17 into 0.31). 5,000 segments: the
    # fitted share's standard error is about 0.004 (over 900, 0.01)
    rng = np.random.default_rng(11)
    aversions, truth = _sticky_chain(rng, 200_000)
    mutual = np.exp(rng.uniform(np.log(0.3), np.log(1.2), aversions.size))
    lengths = rng.lognormal(np.log(4.0), 1.0, 5000)  # the lists' stretches: median 3-4 s
    segments = _watched_segments(rng, aversions, mutual, lengths)
    classes = {("saccade", "duration_s"): ClassSpec((0.1, 0.4, 1.6, 4.0, 16.0), "log")}
    from usdgaze.model.fit import DEFAULT_CLASSES

    classes = {**DEFAULT_CLASSES, **classes}
    model, _ = fit_model(segments, "m", "x", classes=classes, blink_chains=_blinks())
    fitted = _stationary(model.element("saccade", "duration_s"))
    np.testing.assert_allclose(fitted, truth, atol=0.02)
    assert model.element("saccade", "duration_s").transitions[3, 3] == pytest.approx(0.7, abs=0.05)
    # the bias that is undone: the sequences the segments show whole are mostly short ones
    whole = [v["duration_s"] for seg in segments for s, v in seg[1:-1] if s == SACCADE]
    naive = np.histogram(whole, [0.1, 0.4, 1.6, 4.0, 16.0])[0] / len(whole)
    assert truth[3] - naive[3] > 0.05


def test_a_cut_past_every_class_lands_in_the_top_one_and_a_short_cut_tells_nothing():
    edges = np.array([0.1, 0.2, 0.4, 0.8])
    s = within_class_survival(edges, "log", np.array([0.05, 0.3, 0.8, 5.0]))
    np.testing.assert_allclose(s[0], 1.0)
    np.testing.assert_allclose(s[1], [0.0, np.log(0.4 / 0.3) / np.log(2), 1.0])
    np.testing.assert_allclose(s[2:], 0.0)
    lin = within_class_survival(np.array([0.0, 10.0, 20.0]), "linear", np.array([15.0]))
    np.testing.assert_allclose(lin, [[0.0, 0.5]])
    # a sequence cut after longer than anything seen whole goes to the top class
    segments = [[(SACCADE, {"duration_s": 9.0, "magnitude_deg": 5.0, "direction_deg": 0.0}),
                 (FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}),
                 (SACCADE, {"duration_s": d, "magnitude_deg": 5.0, "direction_deg": 0.0}),
                 (FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}),
                 (SACCADE, {"duration_s": 60.0, "magnitude_deg": 5.0, "direction_deg": 0.0})]
                for d in (0.15, 0.3, 0.5, 0.25)]
    chain = fit_model(segments, "m", "x", blink_chains=_blinks())[0].element(
        "saccade", "duration_s")
    top = chain.n_classes - 1
    uncut = fit_model([seg[:-1] for seg in segments], "m", "x", blink_chains=_blinks())[0].element(
        "saccade", "duration_s")
    assert chain.transitions[:, top].min() > uncut.transitions[:, top].max()


def test_a_segments_first_sequence_is_left_out_of_the_duration_chains():
    # it began before the segment (a loss, the recording's start): its length is unknown,
    # so a 30 s first aversion does not stretch the open top class (to 12.8 s) toward it
    seg = [(SACCADE, {"duration_s": 30.0, "magnitude_deg": 5.0, "direction_deg": 0.0})]
    for _ in range(30):
        seg += [(FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}),
                (SACCADE, {"duration_s": 0.3, "magnitude_deg": 5.0, "direction_deg": 0.0})]
    seg.append((FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}))
    model = fit_model([seg], "m", "x", alpha=1e-6, blink_chains=_blinks())[0]
    chain = model.element("saccade", "duration_s")
    assert chain.edges[-1] < 30.0
    assert _stationary(chain)[chain.class_of(0.3)] == pytest.approx(1.0, abs=1e-4)


def test_a_blink_bridged_inside_the_first_sequence_is_kept_and_the_sequence_left_out():
    # the recordings' view (fitting.bridge_blinks) puts a bridged blink before the sequence
    # it was merged into; the first gaze sequence is still the one left out
    seg = [(BLINK, {"duration_s": 0.12, "interval_s": float("nan"), "chain": 0.0}),
           (SACCADE, {"duration_s": 30.0, "magnitude_deg": 5.0, "direction_deg": 0.0})]
    for k in range(20):
        seg += [(FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}),
                (SACCADE, {"duration_s": 0.3, "magnitude_deg": 5.0, "direction_deg": 0.0})]
        if k % 5 == 4:
            seg.append((BLINK, {"duration_s": 0.15, "interval_s": 6.0}))
    seg.append((FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.7}))
    model = fit_model([seg], "m", "x")[0]
    assert model.element("saccade", "duration_s").edges[-1] < 30.0
    assert model.element("blink", "duration_s").edges[0] <= 0.12


def test_segments_too_short_to_show_a_whole_sequence_still_fit_from_their_bounds():
    # two sequences a segment: the first began before it, the last is cut by its end, so
    # nothing is seen whole; what they show is "at least this long"
    segments = [[(FIXATION, {"duration_s": 2.0, "magnitude_deg": 0.7}),
                 (SACCADE, {"duration_s": d, "magnitude_deg": 5.0, "direction_deg": 0.0})]
                for d in (1.5, 2.0, 2.5)]
    model = fit_model(segments, "m", "x", blink_chains=_blinks())[0]
    for state in ("saccade", "fixation"):
        chain = model.element(state, "duration_s")
        assert chain.edges[-1] >= 1.5  # its mass where the bounds are


def test_the_open_top_class_keeps_the_mean_of_what_it_holds():
    spec_edges = (0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4, 12.8)
    from usdgaze.model.fit import ClassSpec

    values = np.r_[np.full(50, 0.5), [7.0, 8.0, 9.0, 60.0]]
    edges = fitted_edges(ClassSpec(spec_edges, "log"), values)
    lo, top = edges[-2], edges[-1]
    log_uniform_mean = (top - lo) / np.log(top / lo)
    assert log_uniform_mean == pytest.approx(np.mean([7.0, 8.0, 9.0, 60.0]), rel=1e-6)
    assert top < 60.0


def test_recordings_without_saccades_cannot_be_fitted():
    with pytest.raises(InputError, match="no saccade sequences"):
        fit_model([[(FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.5})]], "m", "x")


def test_recordings_without_blinks_need_blink_chains_from_elsewhere():
    seg = [s for s in a_segment() if s[0] != BLINK]
    with pytest.raises(InputError, match="blinks_from MODEL"):
        fit_model([seg], "m", "x")


def test_the_fit_command_writes_a_model_that_validates_and_generates(run_usdgaze, tmp_path):
    from tests.synthetic import a_fittable_recording

    # aversions of 0.4-1.2 s between fixations of 0.6-2 s, a blink now and then
    rec = a_fittable_recording(tmp_path / "rec.csv", seed=4, seconds=120)
    out = tmp_path / "mine.json"
    r = run_usdgaze("fit", rec, "--emotion", "calm", "-o", out, "--reference", "fixed")
    assert r.code == 0, r.err
    data = json.loads(out.read_text())
    jsonschema.Draft202012Validator(json.loads((schemas_dir() / "model.schema.json")
                                               .read_text())).validate(data)
    assert data["emotion"] == "calm" and data["provenance"]["recordings"][0]["file"] == "rec.csv"
    r = run_usdgaze("generate", "--model", out, "--seed", "2", "--frames", "1-96", "--fps", "24",
                    "-o", tmp_path / "calm.usda")
    assert r.code == 0, r.err
    r = run_usdgaze("inspect", out)
    assert r.code == 0 and "saccade.direction_deg" in r.out and "from saccade" in r.out


def test_inspect_draws_the_tables_to_png(tmp_path, run_usdgaze):
    r = run_usdgaze("inspect", "sad", "--plots", tmp_path)
    assert r.code == 0, r.err
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "sad_states.png" in pngs and "sad_direction_rose.png" in pngs and len(pngs) == 6
    assert all((tmp_path / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)


def test_analyze_writes_the_documented_csvs(run_usdgaze, tmp_path):
    rec = tmp_path / "r.csv"
    t = np.arange(0, 6, 1 / 250)
    x = np.where((t > 2) & (t < 3), 8.0, 0.0)
    rec.write_text("t,x,y,valid\n" + "\n".join(f"{a:.4f},{b},0,1" for a, b in zip(t, x)) + "\n")
    ev, nodes = tmp_path / "ev.csv", tmp_path / "nodes.csv"
    r = run_usdgaze("analyze", rec, "--reference", "fixed", "--events-csv", ev,
                    "--nodes-csv", nodes)
    assert r.code == 0, r.err
    lines = ev.read_text().splitlines()
    assert lines[0] == "state,t_start,t_end,magnitude_deg,direction_deg"
    assert [line.split(",")[0] for line in lines[1:]] == ["fixation", "saccade", "fixation"]
    start, end = (float(v) for v in lines[2].split(",")[1:3])
    assert start == pytest.approx(2.0, abs=0.01) and end == pytest.approx(3.0, abs=0.01)
    assert nodes.read_text().splitlines()[0] == "t_start,t_end,state,theta_deg"


@pytest.mark.parametrize("content,expected", [
    ("", "empty"), ("t,x,y,valid\n", "header only"), ("t,x,y,valid\n0,1,1,1\n0.01,x,1,1\n", "line 3")])
def test_analyze_refuses_a_bad_recording_and_writes_nothing(run_usdgaze, tmp_path, content,
                                                             expected):
    rec = tmp_path / "bad.csv"
    rec.write_text(content)
    out = tmp_path / "ev.csv"
    r = run_usdgaze("analyze", rec, "--format", "generic", "--events-csv", out)
    assert r.code == 2 and expected in r.err and len(r.err.splitlines()) == 1
    assert not out.exists()


@needs_data
def test_fitting_the_conversation_data_recovers_its_time_near_the_partner():
    # Shots as long as the real turns, generated from their start, spend as much time near
    # the partner as the people did (analysed the same way: 60 Hz, 100 ms nodes).
    from usdgaze.analysis.builtin_models import CONVERSATION, CONVERSATION_GEOMETRY
    from usdgaze.analysis.evaluate import (
        observation_windows,
        sequence_statistics,
        synthetic_turns,
    )
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions, analyze, analyze_all
    from usdgaze.io.trackers import read_recordings
    from usdgaze.model.builtin import load_builtin

    # (speaking 0.362 since the lists' pauses are read onset to onset, decision 033)
    for label, expected in (("SPEAK", 0.362), ("LISTEN", 0.630)):
        recs = read_recordings(SHARED_DATA / CONVERSATION, "fixations", CONVERSATION_GEOMETRY,
                               label=label)
        real = sequence_statistics(analyze_all(recs))["share_near_reference"]
        assert real == pytest.approx(expected, abs=0.005)  # what the data says, measured
        model = fit_recordings(recs, label, label, blinks_from=load_builtin("talking"))
        turns = synthetic_turns(model, observation_windows(recs), 1.0, 1, label)
        options = AnalysisOptions(reference="fixed")
        synth = sequence_statistics([analyze(t, options) for t in turns])
        assert synth["share_near_reference"] == pytest.approx(real, abs=0.05), label


PIXELS = ["--screen-px", "1920", "1080", "--screen-mm", "533", "301", "--distance-mm", "565"]


def test_fitted_edges_stay_inside_what_a_model_file_may_hold():
    from usdgaze.model.markov import edge_limits

    seg = a_segment()
    seg[0] = (SACCADE, {"duration_s": 0.00999, "magnitude_deg": 5.0, "direction_deg": 0.0})
    model, _ = fit_model([seg], "m", "x")
    edges = model.element("saccade", "duration_s").edges
    assert edges[0] >= edge_limits("duration_s")[0] == 0.01
    assert model.element("saccade", "duration_s").class_of(0.00999) == 0


@pytest.mark.parametrize("reference", ["median", "node"])
def test_a_300_hz_recording_fits_with_default_options(run_usdgaze, tmp_path, reference):
    from tests.synthetic import a_fast_tracker_recording

    rec = a_fast_tracker_recording(tmp_path / "fast.csv", rate=300.0, seconds=40.0)
    out = tmp_path / "m.json"
    r = run_usdgaze("fit", rec, "--emotion", "x", "--reference", reference, "-o", out)
    assert r.code == 0, r.err
    data = json.loads(out.read_text())
    assert min(data["elements"]["saccade"]["duration_s"]["edges"]) >= 0.01


@pytest.mark.parametrize("reference", ["median", "node"])
def test_blinks_coded_as_zero_pixels_and_pupil_zero_are_fitted(run_usdgaze, tmp_path,
                                                               reference):
    from tests.synthetic import a_fast_tracker_recording

    rec = a_fast_tracker_recording(tmp_path / "el.csv", rate=1000.0, seconds=40.0,
                                   pixels=True)
    out = tmp_path / "m.json"
    r = run_usdgaze("fit", rec, "--format", "pixels", *PIXELS, "--emotion", "x",
                    "--reference", reference, "-o", out)
    assert r.code == 0, r.err
    prov = json.loads(out.read_text())["provenance"]
    assert "blink_chains_from" not in prov  # the recording's own blinks, not a fallback
    from usdgaze.model.builtin import load_model
    from usdgaze.model.literature import mean_value

    chain = load_model(out).element("blink", "interval_s")
    assert mean_value(chain) == pytest.approx(4.0, rel=0.2)  # one blink every 4 s


def test_blink_intervals_cut_by_the_recordings_ends_count_at_the_observed_rate():
    from usdgaze.model.literature import mean_value

    def blinking(n, every):
        seg = []
        for k in range(n):
            seg.append((SACCADE, {"duration_s": 0.5, "magnitude_deg": 5.0, "direction_deg": 0.0}))
            seg.append((FIXATION, {"duration_s": every - 0.6, "magnitude_deg": 0.7}))
            seg.append((BLINK, {"duration_s": 0.1, "interval_s": every if k else float("nan")}))
        return seg

    # one subject blinks every 3 s for 60 s; another, 80 s without a blink
    segments = [blinking(20, 3.0), [(SACCADE, {"duration_s": 40.0, "magnitude_deg": 5.0,
                                               "direction_deg": 0.0}),
                                    (FIXATION, {"duration_s": 40.0, "magnitude_deg": 0.5})]]
    naive, _ = fit_model(segments, "m", "x")
    cut, _ = fit_model(segments, "m", "x", blink_interval_censored=[1.5, 1.5, 80.0])
    observed_per_blink = (19 * 3.0 + 1.5 + 1.5 + 80.0) / 20
    assert mean_value(naive.element("blink", "interval_s")) < 4.0  # the 80 s are lost
    assert mean_value(cut.element("blink", "interval_s")) == pytest.approx(
        observed_per_blink, rel=0.02)


def test_a_single_blink_still_fits_its_chains_and_none_takes_them_from_neutral():
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.io.recording import finish
    from usdgaze.model.builtin import load_builtin

    rng = np.random.default_rng(2)
    t = np.arange(0, 20, 0.002)
    x = np.where(t % 1.0 < 0.6, 0.0, 6.0) + rng.normal(0, 0.02, t.size)
    y = rng.normal(0, 0.02, t.size)
    one = (t < 7.0) | (t >= 7.12)
    model = fit_recordings([finish("one", "generic", t, x, y, one, first_line=None)],
                           "m", "x")
    assert "blink_chains_from" not in model.provenance
    assert model.element("blink", "interval_s").edges[-1] >= 7.0
    none = fit_recordings([finish("none", "generic", t, x, y, np.ones(t.size, bool),
                                  first_line=None)], "m", "x")
    assert none.provenance["blink_chains_from"]["model"] == "neutral"
    assert none.elements["blink"] == load_builtin("neutral").elements["blink"]


@needs_data
def test_a_model_fitted_on_the_irf_recordings_blinks_at_their_rate():
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions, analyze_all
    from usdgaze.io.trackers import read_recordings
    from usdgaze.synth.curves import synthesize
    from usdgaze.synth.rng import Streams

    recs = [r for k in range(1, 7) for r in read_recordings(
        SHARED_DATA / "irf_lookAtPoint_EL" / f"lookAtPoint_EL_S{k}.npy")]
    opts = AnalysisOptions(reference="node")
    real = sum(s.state == BLINK for a in analyze_all(recs, opts) for s in a.sequences)
    real_per_min = real / (sum(r.duration_s for r in recs) / 60)
    model = fit_recordings(recs, "irf", "free-viewing", opts)
    generated = len(synthesize(model, 7200.0, Streams(1, "rate", "irf")).timeline.blinks) / 120
    assert generated == pytest.approx(real_per_min, rel=0.2)
    naive = fit_recordings(recs, "irf", "free-viewing", opts, censor_blink_intervals=False)
    assert len(synthesize(naive, 7200.0, Streams(1, "rate", "irf")).timeline.blinks) / 120 \
        > 2 * real_per_min  # what the uncensored intervals made of it (issue 16)


def test_fitting_sample_recordings_writes_the_fixation_level_too(tmp_path):
    # issue 15 item 1: fixation-level chains (model format 2) from sample recordings, through
    # the plain I-VT the real lists were made with; what they give back is what made them
    from usdgaze.analysis.evaluate import motion_recording
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.io.model_file import read_model, write_model
    from usdgaze.model.builtin import load_builtin
    from usdgaze.model.literature import mean_value

    talking = load_builtin("talking")
    rec = motion_recording(talking, 0.25, seed=3, rate_hz=250.0)
    model = fit_recordings([rec], "mine", "talking", AnalysisOptions(reference="fixed"))
    assert model.fixation_level is not None and "fixation_level_why" not in model.provenance
    path = tmp_path / "mine.json"
    write_model(model, path)
    data = json.loads(path.read_text())
    assert data["version"] == 2
    jsonschema.Draft202012Validator(json.loads((schemas_dir() / "model.schema.json")
                                               .read_text())).validate(data)
    again = read_model(path).fixation_level
    for group in ("mutual", "aversion"):
        fitted = mean_value(again.chain(group, "duration_s"))
        shipped = mean_value(talking.fixation_level.chain(group, "duration_s"))
        assert abs(fitted / shipped - 1) < 0.25, group


def test_the_fixation_level_reads_a_fast_recording_as_a_tracker_of_the_lists_rate_would():
    # A plain sample-to-sample I-VT at 1000 Hz sees tracker noise as movement; the real lists'
    # tracker sampled at 90 Hz. A 1000 Hz recording is read at 125 Hz: the same fixation
    # level as the 125 Hz recording made from it (and a fit of an hour stays in its budget).
    from dataclasses import replace

    import numpy as np

    from usdgaze.analysis.evaluate import motion_recording
    from usdgaze.analysis.fitting import LEVEL_MAX_RATE_HZ, fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.model.builtin import load_builtin
    from usdgaze.model.markov import model_to_dict

    fast = motion_recording(load_builtin("talking"), 0.25, seed=5, rate_hz=1000.0)
    assert fast.t.size % 8 == 0 and LEVEL_MAX_RATE_HZ < 125.0 <= 2 * LEVEL_MAX_RATE_HZ
    # the slow tracker loses a sample when the eye was lost at any moment of its interval
    seen = fast.valid.reshape(-1, 8).all(axis=1)
    slow = replace(fast, t=fast.t[::8], x=fast.x[::8], y=fast.y[::8], valid=seen,
                   sample_rate_hz=125.0, events=None, pupil=None)
    levels = []
    for rec in (fast, slow):
        model = fit_recordings([rec], "m", "talking", AnalysisOptions(reference="fixed"))
        assert model.fixation_level is not None
        levels.append(model_to_dict(model)["fixation_level"])
    assert levels[0] == levels[1]
    assert np.median(np.diff(fast.t)) < 0.0011  # it was read at 1000 Hz, not resampled


def test_a_node_reference_fits_no_fixation_level_and_says_why():
    from usdgaze.analysis.evaluate import motion_recording
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.model.builtin import load_builtin

    rec = motion_recording(load_builtin("talking"), 0.1, seed=3, rate_hz=250.0)
    model = fit_recordings([rec], "free", "free", AnalysisOptions(reference="node"))
    assert model.fixation_level is None
    assert "no partner" in model.provenance["fixation_level_why"]


@needs_data
def test_fitting_the_conversation_lists_gives_the_built_in_fixation_level():
    from usdgaze.analysis.builtin_models import CONVERSATION, CONVERSATION_GEOMETRY
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.io.trackers import read_recordings
    from usdgaze.model.builtin import load_builtin

    recs = read_recordings(SHARED_DATA / CONVERSATION, "fixations", CONVERSATION_GEOMETRY,
                           label="LISTEN")
    level = fit_recordings(recs, "l", "listening").fixation_level
    shipped = load_builtin("listening").fixation_level
    for group, name in (("mutual", "duration_s"), ("aversion", "arc_deg")):
        a, b = level.chain(group, name), shipped.chain(group, name)
        assert np.abs(a.initial - b.initial).max() < 0.03


@needs_data
def test_the_built_in_fixation_level_is_fitted_on_the_lists_merged_as_the_detector_merges():
    # decision 034: the lists split a quarter to a third of their fixations under 0.5 deg;
    # the detector on a layer would not, so the fixation level learns the merged ones
    from usdgaze.analysis import realism as rl
    from usdgaze.analysis.builtin_models import CONVERSATION
    from usdgaze.model.builtin import load_builtin
    from usdgaze.model.fixation_level import fit_fixation_level

    def level(pieces):  # positions from each participant's median gaze, as the built-ins
        centre = {g: (np.median(np.concatenate([p.x_deg for p in pieces if p.group == g])),
                      np.median(np.concatenate([p.y_deg for p in pieces if p.group == g])))
                  for g in {p.group for p in pieces}}
        return fit_fixation_level([(p.duration_s, -(p.x_deg - centre[p.group][0]),
                                    p.y_deg - centre[p.group][1]) for p in pieces], 2.0, "t")

    lists = SHARED_DATA / CONVERSATION
    merged = level(rl.detected_real_fixations(lists, "LISTEN"))
    listed = level(rl.real_fixations(lists, "LISTEN"))
    shipped = load_builtin("listening").fixation_level
    for group in ("mutual", "aversion"):
        ours = shipped.chain(group, "duration_s").initial
        near = np.abs(ours - merged.chain(group, "duration_s").initial).sum()
        far = np.abs(ours - listed.chain(group, "duration_s").initial).sum()
        assert near < 0.5 * far, (group, near, far)


def test_a_blink_gap_cut_by_a_segments_end_follows_the_last_blinks_interval():
    # blink intervals (median 3 s) watched through segments of about 8 s: the gaps cut by
    # the segments' ends hold the long intervals. The gap after a segment's last blink
    # follows that blink's interval in the chain; the gaps before the first blink began
    # before the segment and count only in the rate (decision 042)
    rng = np.random.default_rng(4)
    intervals = rng.lognormal(np.log(3.0), 1.0, 200_000)
    onsets = np.cumsum(intervals)
    segments, cuts = [], []
    for length in rng.lognormal(np.log(8.0), 0.8, 600):
        t0 = rng.uniform(0, onsets[-1] - length - 1)
        t1 = t0 + length
        inside = onsets[(onsets >= t0) & (onsets < t1)]
        seg, t = [], t0
        for k, onset in enumerate(inside):
            seg += [(SACCADE, {"duration_s": 0.2, "magnitude_deg": 5.0, "direction_deg": 0.0}),
                    (FIXATION, {"duration_s": max(onset - t - 0.2, 0.01), "magnitude_deg": 0.7}),
                    (BLINK, {"duration_s": 0.1,
                             "interval_s": float(onset - inside[k - 1]) if k else math.nan})]
            t = onset + 0.1
        seg.append((FIXATION, {"duration_s": max(t1 - t, 0.01), "magnitude_deg": 0.7}))
        i = len(segments)
        segments.append(seg)
        if inside.size:
            cuts += [(inside[0] - t0, i, "start"), (t1 - inside[-1], i, "end")]
        else:
            cuts.append((length, i, "whole"))
    fitted = fit_model(segments, "m", "x", blink_interval_censored=cuts)[0]
    bare = fit_model(segments, "m", "x",
                     blink_interval_censored=[(v, None, "end") for v, _, _ in cuts])[0]

    def distance(model):
        chain = model.element("blink", "interval_s")
        inner = np.clip(intervals, chain.edges[0], chain.edges[-1] * (1 - 1e-9))
        truth = np.histogram(inner, chain.edges)[0] / intervals.size
        return 0.5 * np.abs(_stationary(chain) - truth).sum()

    assert distance(fitted) < 0.08
    assert distance(bare) > distance(fitted) + 0.02  # (seeds 4-9: 0.03-0.07 apart)
