"""Fitting: counts to probabilities, smoothing, pooled recordings, the fit command."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.errors import InputError
from usdgaze.model.fit import fit_model, smoothed_rows, window_weight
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


def test_long_sequences_seen_whole_weigh_more():
    assert window_weight(1.0, 10.0) == pytest.approx(10 / 9)
    assert window_weight(9.0, 10.0) == pytest.approx(10.0)
    assert window_weight(0.5, float("inf")) == 1.0


def test_recordings_without_saccades_cannot_be_fitted():
    with pytest.raises(InputError, match="no saccade sequences"):
        fit_model([[(FIXATION, {"duration_s": 1.0, "magnitude_deg": 0.5})]], "m", "x")


def test_recordings_without_blinks_need_blink_chains_from_elsewhere():
    seg = [s for s in a_segment() if s[0] != BLINK]
    with pytest.raises(InputError, match="--blinks-from"):
        fit_model([seg], "m", "x")


def test_the_fit_command_writes_a_model_that_validates_and_generates(run_usdgaze, tmp_path):
    rec = tmp_path / "rec.csv"
    rng = np.random.default_rng(4)
    t = np.arange(0, 120, 1 / 60)
    x = np.zeros_like(t)
    y = np.zeros_like(t)
    valid = np.ones(t.size, dtype=int)
    k = 0
    while k < t.size:  # aversions of 0.4-1.2 s between fixations of 0.6-2 s, a blink now and then
        k += int(rng.uniform(36, 120))
        n = int(rng.uniform(24, 72))
        x[k:k + n] = rng.uniform(3, 10) * rng.choice([-1, 1])
        y[k:k + n] = rng.uniform(-5, 5)
        if rng.random() < 0.3:
            valid[k + n:k + n + 9] = 0
        k += n + 9
    rows = "\n".join(f"{a:.5f},{b:.3f},{c:.3f},{v}" for a, b, c, v in zip(t, x, y, valid))
    rec.write_text("t,x,y,valid\n" + rows + "\n")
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
    from usdgaze.analysis.builtin_models import CONVERSATION, CONVERSATION_GEOMETRY
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.io.trackers import read_recordings
    from usdgaze.model.builtin import load_builtin
    from usdgaze.synth.rng import Streams
    from usdgaze.synth.timeline import sample_timeline

    shares = {}
    for label in ("SPEAK", "LISTEN"):
        recs = read_recordings(SHARED_DATA / CONVERSATION, "fixations", CONVERSATION_GEOMETRY,
                               label=label)
        model = fit_recordings(recs, label, label, blinks_from=load_builtin("talking"))
        tl = sample_timeline(model, 20000.0, Streams(1, "fit", label))
        near = sum(s.t_end - s.t_start for s in tl.sequences if s.state == FIXATION)
        shares[label] = near / sum(s.t_end - s.t_start for s in tl.sequences)
    # the data README measures 0.41 speaking, 0.67 listening (fixation time only)
    assert shares["SPEAK"] == pytest.approx(0.41, abs=0.05)
    assert 0.55 < shares["LISTEN"] < 0.7
