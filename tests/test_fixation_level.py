"""Fixations inside sequences (issue 15, decisions 017 and 045): model formats 2 and 3 and
their synthesis."""

from __future__ import annotations

import copy
import json
from dataclasses import replace

import jsonschema
import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.errors import ModelError
from usdgaze.io.model_file import read_model, write_model
from usdgaze.model import model_from_dict, model_to_dict
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin
from usdgaze.model.fixation_level import CHAINS, fit_fixation_level
from usdgaze.model.markov import FIXATION, SACCADE
from usdgaze.resources import schemas_dir
from usdgaze.synth.curves import synthesize
from usdgaze.synth.rng import Streams


def the_schema():
    return json.loads((schemas_dir() / "model.schema.json").read_text())


def a_version_1(model):
    return replace(model, fixation_level=None)


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_builtin_has_fixation_level_chains_and_listening_the_runs_ends_too(name):
    data = model_to_dict(load_builtin(name))
    # decision 045: listening lays its fixations out as whole runs (version 3)
    assert data["version"] == (3 if name == "listening" else 2)
    assert ("run_end" in data["fixation_level"]["mutual"]) == (name == "listening")
    jsonschema.validate(data, the_schema())
    for group, names in CHAINS.items():
        for element in names:
            chain = load_builtin(name).fixation_level.chain(group, element)
            np.testing.assert_allclose(chain.transitions.sum(axis=1), 1.0, atol=1e-9)


def test_a_version_1_file_still_loads_keeps_its_digest_and_generates_one_point_per_sequence(
        tmp_path):
    old = a_version_1(load_builtin("talking"))
    data = model_to_dict(old)
    assert data["version"] == 1 and "fixation_level" not in data
    jsonschema.validate(data, the_schema())
    write_model(old, tmp_path / "v1.json")
    back = read_model(tmp_path / "v1.json")
    assert back.fixation_level is None and back.sha256 == old.sha256
    motion = synthesize(back, 120.0, Streams(1, "sh", "C"))
    assert all(s.fixations == () for s in motion.timeline.sequences)
    # the moves are the sequence saccades and microsaccades only: one target per sequence
    gaze_moves = int(motion._move_is_gaze.sum())
    assert gaze_moves == len(motion.timeline.sequences) - 1


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("fixation_level"), "fixation_level' is missing"),
    (lambda d: d.update(version=1), "needs model version 2"),
    (lambda d: d["fixation_level"]["aversion"].pop("arc_deg"), "fixation_level.aversion.arc_deg"),
    (lambda d: d["fixation_level"]["mutual"].update(extra={}), "fixation_level.mutual.extra"),
    (lambda d: d["fixation_level"]["mutual"]["duration_s"].update(scale="linear"), "must be 'log'"),
    (lambda d: d["fixation_level"]["aversion"]["duration_s"]["initial"].__setitem__(0, 5.0),
     "fixation_level.aversion.duration_s.initial"),
])
def test_a_broken_fixation_level_is_refused_naming_the_field(edit, words):
    data = copy.deepcopy(model_to_dict(load_builtin("listening")))
    edit(data)
    with pytest.raises(ModelError, match=words.replace(".", r"\.").replace("'", "'")):
        model_from_dict(data)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["fixation_level"]["mutual"].pop("run_end"),
     "fixation_level.mutual.run_end' is missing"),
    (lambda d: d.update(version=2), "fixation_level.mutual.run_end' needs model version 3"),
    (lambda d: d["fixation_level"]["aversion"]["run_end"].pop(), "classes"),
    (lambda d: d["fixation_level"]["aversion"]["run_end"].__setitem__(0, 0.0),
     "probabilities above 0"),
    (lambda d: d["fixation_level"]["mutual"].update(run_end="often"), "list of numbers"),
])
def test_a_broken_run_end_table_is_refused_naming_the_field(edit, words):
    data = copy.deepcopy(model_to_dict(load_builtin("listening")))
    edit(data)
    with pytest.raises(ModelError, match=words.replace(".", r"\.")):
        model_from_dict(data)


@pytest.mark.parametrize("name, version", [("sad", 2), ("listening", 3)])
def test_a_model_round_trips_with_the_same_digest_and_version(tmp_path, name, version):
    model = load_builtin(name)
    write_model(model, tmp_path / "m.json")
    back = read_model(tmp_path / "m.json")
    assert back.sha256 == model.sha256
    assert json.loads((tmp_path / "m.json").read_text())["version"] == version


def test_fitting_counts_where_runs_of_fixations_end():
    # near 0.2, near 0.5, away 0.2, near 0.5, away 0.2, away 0.2: a run ends after the 2nd,
    # 3rd and 4th, goes on after the 1st and 5th; the stretch's last fixation is cut by its
    # end and counts neither way
    stretch = (np.array([0.2, 0.5, 0.2, 0.5, 0.2, 0.2]), np.array([0.0, 0.5, 5.0, 0.0, 5.0, 6.0]),
               np.zeros(6))
    level = fit_fixation_level([stretch] * 50, 2.0, "test", run_end=True)
    mutual, aversion = level.chain("mutual", "duration_s"), level.chain("aversion", "duration_s")
    ends_m, ends_a = level.run_end["mutual"], level.run_end["aversion"]
    assert ends_m[mutual.class_of(0.5)] > 0.95  # every 0.5 s mutual fixation ended its run
    assert ends_m[mutual.class_of(0.2)] < 0.05  # no 0.2 s one did
    assert ends_a[aversion.class_of(0.2)] == pytest.approx((50 + 0.5) / (100 + 1))
    assert fit_fixation_level([stretch], 2.0, "test").run_end is None  # version 2 by default


def fixation_durations(motion):
    out = []
    for seq in motion.timeline.sequences:
        starts = [f[0] for f in seq.fixations] + [seq.t_end]
        out += list(np.diff(starts))
    return np.asarray(out)


def test_whole_runs_keep_the_long_fixations_that_filling_the_sequence_cut_up():
    # decision 045: drawn until they fill it, a 1.5 s look at the partner held five short
    # fixations where real listeners often hold one; whole runs chosen by their length
    # bring the listening layers' median fixation from 245 to ~268 ms (real 266)
    runs = load_builtin("listening")
    filled = replace(runs, fixation_level=replace(runs.fixation_level, run_end=None))
    a = fixation_durations(synthesize(runs, 600.0, Streams(5, "sh", "C")))
    b = fixation_durations(synthesize(filled, 600.0, Streams(5, "sh", "C")))
    assert np.median(a) > np.median(b) + 0.01
    assert np.mean(a > 1.0) > 1.3 * np.mean(b > 1.0)


def test_a_kept_run_fits_its_sequence_before_any_scaling():
    from usdgaze.synth.timeline import RUN_HOP_S, _FixationWalk, _run_fitted_to, fixation_level_walkers

    model = load_builtin("listening")
    walkers = fixation_level_walkers(Streams(2, "sh", "C"))
    rng = np.random.default_rng(0)
    ratios = []
    for free in np.exp(rng.uniform(np.log(0.3), np.log(3.0), 300)):
        walk = _FixationWalk(True, 1.0, model, walkers)
        run = _run_fitted_to(walk, model.fixation_level.run_end["mutual"],
                             walkers[("mutual", "run")], float(free), 100)
        ratios.append((sum(run) + (len(run) - 1) * RUN_HOP_S) / free)
    ratios = np.log(np.asarray(ratios))
    assert np.mean(np.abs(ratios) < 0.3) > 0.8
    assert abs(float(np.median(ratios))) < 0.1


def test_fitting_finds_mutual_runs_and_aversions_and_their_durations():
    # 3 fixations near the partner, 4 away wandering counter-clockwise at 10 deg, 2 near
    d = np.array([0.2, 0.3, 0.2, 0.4, 0.5, 0.4, 0.5, 0.25, 0.25])
    ang = np.radians([0, 0, 0, 90, 100, 110, 120, 0, 0])
    r = np.array([1.0, 1.0, 0.5, 10, 10, 10, 10, 0.5, 1.0])
    x, y = r * np.cos(ang), r * np.sin(ang)
    x[:3] = [1.0, -1.0, 0.0]
    y[:3] = [0.0, 0.0, -0.5]
    level = fit_fixation_level([(d, x, y)] * 50, 2.0, "test", alpha=0.01)
    arc = level.chain("aversion", "arc_deg")
    # every arc is +10 deg x 0.1745 rad = +1.75 deg: the class holding 1.75 dominates
    assert arc.initial[arc.class_of(1.745)] > 0.9
    dur = level.chain("aversion", "duration_s")
    assert dur.initial[dur.class_of(0.4)] > 0.9  # each aversion starts with a 0.4 s fixation
    mutual = level.chain("mutual", "direction_deg")
    assert mutual.initial[mutual.class_of(0.0)] > 0.9  # mutual runs start at 0 deg (x > 0)


def test_no_fitted_duration_class_draws_below_the_shortest_fixation_seen():
    d = np.array([0.12, 0.13, 0.2, 0.3, 0.25, 0.3])
    x, y = np.array([0.5, -0.5, 0.5, -0.5, 5.0, 6.0]), np.array([0, 0, 0, 0, 5.0, 4.0])
    level = fit_fixation_level([(d, x, y)] * 20, 2.0, "test", alpha=0.01)
    dur = level.chain("mutual", "duration_s")
    low = int(np.flatnonzero(dur.initial > 0)[0])
    assert dur.edges[low] == pytest.approx(0.12)
    assert min(dur.value_in_class(low, u) for u in np.linspace(0, 1, 11)) >= 0.12 - 1e-12


@pytest.mark.parametrize("name", ["talking", "listening"])
def test_hops_inside_a_sequence_are_resolvable_and_leave_their_fixations_their_time(name):
    from usdgaze.synth.curves import saccade_duration_s
    from usdgaze.synth.timeline import MIN_HOP_DEG, MIN_HOP_S, MIN_MUTUAL_RADIUS_DEG

    model = load_builtin(name)
    motion = synthesize(model, 300.0, Streams(5, "sh", "C"))
    shortest = min(float(model.fixation_level.chain(g, "duration_s").edges[
        np.flatnonzero(model.fixation_level.chain(g, "duration_s").initial > 0)[0]])
        for g in ("mutual", "aversion"))
    hops, own = 0, []
    for s in motion.timeline.sequences:
        r = max(s.magnitude_deg, MIN_MUTUAL_RADIUS_DEG) if s.state == FIXATION else s.magnitude_deg
        f = s.fixations
        for j in range(1, len(f)):
            # a fixation's own distance (an aversion hopping outward and back) or the sequence's
            r0, r1 = (f[k][2] if len(f[k]) > 2 else r for k in (j - 1, j))
            da = np.radians(f[j][1] - f[j - 1][1])
            chord = np.sqrt(max(r0 * r0 + r1 * r1 - 2 * r0 * r1 * np.cos(da), 0.0))
            assert chord >= MIN_HOP_DEG - 1e-9  # (an aversion's angles are re-centred alike)
            if len(f[j]) > 2:
                assert s.state == SACCADE and f[j][2] > r
            # each window holds the hop into it, and what is left is a fixation's time
            end = f[j + 1][0] if j + 1 < len(f) else s.t_end
            own.append(end - f[j][0] - max(MIN_HOP_S, float(saccade_duration_s(chord))))
            hops += 1
    own = np.asarray(own)
    assert hops > 200 and own.min() > 0
    # fitted to the sequence, not cut by its end: hardly any shorter than the shortest drawn
    assert np.mean(own < 0.8 * shortest) < 0.005


@pytest.mark.parametrize("name", ["talking", "listening"])
def test_inside_a_sequence_fixations_hop_and_keep_the_state_the_sequence_chose(name):
    motion = synthesize(load_builtin(name), 300.0, Streams(4, "sh", "C"))
    seqs = motion.timeline.sequences
    inner = [s for s in seqs if len(s.fixations) > 1]
    assert len(inner) > 0.2 * len(seqs)
    t = np.arange(0.0, 300.0, 0.005)
    off = motion.offset(t)
    r = np.hypot(*off)
    k = np.clip(np.searchsorted([s.t_start for s in seqs], t, side="right") - 1, 0, None)
    landed = t >= motion._landed[k]
    state = np.array([s.state for s in seqs])[k]
    threshold = load_builtin(name).threshold_deg
    assert np.all(r[landed & (state == FIXATION)] < threshold)
    assert np.all(r[landed & (state == SACCADE)] > threshold)
    for s in inner:
        starts = [f[0] for f in s.fixations]
        assert starts[0] == s.t_start and all(np.diff(starts) > 0) and starts[-1] < s.t_end


def test_the_fixation_level_is_kept_through_intensity_and_individuality():
    from usdgaze.model.control import combine, individualize
    from usdgaze.synth.rng import Streams as S

    sad, neutral = load_builtin("sad"), load_builtin("neutral")
    mixed = combine([neutral, sad], [0.5, 0.5], "sad@0.5", "sad")
    assert mixed.fixation_level is not None
    own = individualize(sad, 0.15, S(1, "ind", "Ann")["individuality"])
    assert own.fixation_level is sad.fixation_level


@pytest.mark.skipif(not (SHARED_DATA / "conversation_dembinsky2024").is_dir(),
                    reason=f"conversation lists not found under {SHARED_DATA}")
def test_the_fitted_durations_are_the_real_lists_median():
    from usdgaze.model.literature import mean_value  # noqa: F401  (the module exists)

    talking = load_builtin("talking").fixation_level.chain("mutual", "duration_s")
    # the 0.14-0.24 s classes hold most starts, as the real median (178 ms) says
    lo, hi = talking.class_of(0.141), talking.class_of(0.239)
    assert talking.initial[lo:hi + 1].sum() > 0.4


@pytest.mark.parametrize("magnitude", [2.02, 2.06, 2.3])
def test_a_long_aversion_just_outside_the_threshold_still_hops(magnitude):
    # 0.2.0 held such an aversion as one point for its whole length (no hop along a circle
    # that close to the threshold resolves): the outsider's I-VT saw fixations of 5-9 s
    from usdgaze.synth.timeline import MIN_HOP_DEG, fixation_level_walkers, inner_fixations

    model = load_builtin("talking")
    walkers = fixation_level_walkers(Streams(3, "sh", "C"))
    fixations = inner_fixations(SACCADE, 10.0, 18.0, magnitude, 250.0, model, walkers)
    starts = np.array([f[0] for f in fixations] + [18.0])
    assert len(fixations) >= 8 and np.diff(starts).max() < 2.5
    points = [(f[2] if len(f) > 2 else magnitude, np.radians(f[1])) for f in fixations]
    xy = np.array([(r * np.cos(a), r * np.sin(a)) for r, a in points])
    assert np.all(np.hypot(*np.diff(xy, axis=0).T) >= MIN_HOP_DEG - 1e-9)
    assert np.all(np.hypot(*xy.T) >= magnitude - 1e-9)


def test_a_short_sequence_is_moved_up_inside_its_class_to_hold_a_fixation_a_tracker_keeps():
    # decision 043: a 0.1-0.2 s aversion whose gaze shift takes 40 ms held a fixation of
    # 60-160 ms, and a detector keeping fixations from 105.5 ms lost it
    from usdgaze.synth.timeline import MIN_SEEN_FIXATION_S, _long_enough_to_be_seen

    chain = load_builtin("listening").element("saccade", "duration_s")
    k = chain.class_of(0.15)
    lo, hi = float(chain.edges[k]), float(chain.edges[k + 1])
    hop = 0.04
    values = [chain.value_in_class(k, u) for u in np.linspace(0.0, 0.999, 50)]
    moved = [_long_enough_to_be_seen(chain, k, v, hop) for v in values]
    assert min(moved) == pytest.approx(hop + MIN_SEEN_FIXATION_S)
    assert max(moved) < hi and all(chain.class_of(v) == k for v in moved)
    assert np.all(np.diff(moved) > 0)  # the same draw keeps its rank: monotone
    # a class already long enough keeps its values; one too short for its gaze shift (a
    # 25 deg aversion in 0.1-0.2 s) gets the shortest seen duration, past its class
    assert _long_enough_to_be_seen(chain, k, 0.15, lo - MIN_SEEN_FIXATION_S) == 0.15
    assert _long_enough_to_be_seen(chain, k, 0.15, hi) == pytest.approx(hi + MIN_SEEN_FIXATION_S)


def test_every_aversion_of_a_shot_is_seen_by_an_outside_fixation_detector():
    # 0.6.0 lost 3-4 % of the listening aversions this way (and merged as many pairs whose
    # look back in between was lost): the measured direction persistence fell by 0.02
    from usdgaze.analysis import realism as rl
    from usdgaze.shot import FrameRate, ShotSpec, synthesize_shot
    from usdgaze.synth.curves import SynthOptions

    model = load_builtin("listening")
    spec = ShotSpec(shot="sh", character="C", seed=2, emotion=model.emotion, model=model,
                    frame_start=1, frame_end=36000, fps=FrameRate.parse("60"),
                    options=SynthOptions(blink_scale=0.0))  # lids open: nothing hides one
    shot = synthesize_shot(spec)
    t = (shot.time_codes - 1) / 60.0
    c = shot.curves
    f = rl.detect_fixations(t, c.yaw_deg.mean(axis=0), c.pitch_deg.mean(axis=0),
                            np.zeros(t.size, bool), 0.1055)
    away = np.hypot(f.x_deg, f.y_deg) >= model.threshold_deg
    every = shot.motion.timeline.sequences
    seqs = [s for s in every if s.state == SACCADE and s.t_end < spec.duration_s]
    seen = [np.any(away & (f.start_s < s.t_end) & (f.end_s > s.t_start)) for s in seqs]
    assert len(seqs) > 200 and np.mean(seen) > 0.995
    # and the look back at the partner between two aversions
    back = [s for a, s, b in zip(every, every[1:], every[2:])
            if s.state == FIXATION and a.state == b.state == SACCADE and b.t_end < spec.duration_s]
    seen = [np.any(~away & (f.start_s < s.t_end) & (f.end_s > s.t_start)) for s in back]
    assert len(back) > 200 and np.mean(seen) > 0.995


def test_a_window_too_short_for_its_fixations_holds_fewer_that_last():
    # decision 043: two drawn fixations squeezed into 0.2 s would each last under 120 ms
    from usdgaze.synth.timeline import MIN_SEEN_FIXATION_S, _fitted_starts

    hops, owns = [0.03, 0.03, 0.03], [0.15, 0.15, 0.15]
    starts = _fitted_starts(10.0, 0.2, hops, owns)
    assert starts == [10.0]  # one fixation of 170 ms, not two of 70
    starts = _fitted_starts(10.0, 0.6, hops, owns)  # room for three of 170 ms: kept
    assert len(starts) == 3 and np.diff(starts + [10.6]).min() - 0.03 >= MIN_SEEN_FIXATION_S


def test_a_linear_duration_class_is_moved_up_the_same_way():
    from usdgaze.synth.timeline import MIN_SEEN_FIXATION_S, _long_enough_to_be_seen

    chain = replace(load_builtin("talking").element("saccade", "duration_s"), scale="linear")
    k = chain.class_of(0.15)
    lo, hi = float(chain.edges[k]), float(chain.edges[k + 1])
    floor = 0.03 + MIN_SEEN_FIXATION_S
    assert _long_enough_to_be_seen(chain, k, lo, 0.03) == pytest.approx(floor)
    mid = _long_enough_to_be_seen(chain, k, 0.5 * (lo + hi), 0.03)
    assert mid == pytest.approx(0.5 * (floor + hi))  # linear in the draw


def test_inspect_shows_the_fixation_level_and_where_runs_end(run_usdgaze):
    r = run_usdgaze("inspect", "listening")
    assert r.code == 0 and "whole runs chosen by their fit" in r.out
    lines = r.out.splitlines()
    at = lines.index(next(line for line in lines
                          if line.startswith("fixation_level.aversion.duration_s")))
    ends = next(line for line in lines[at:] if line.startswith("run ends after"))
    n = load_builtin("listening").fixation_level.chain("aversion", "duration_s").n_classes
    values = [float(v) for v in ends.split()[3:]]
    assert values == pytest.approx(load_builtin("listening").fixation_level.run_end["aversion"],
                                   abs=1e-3) and len(values) == n
    r = run_usdgaze("inspect", "talking")
    assert "drawn until they fill the sequence (version 2)" in r.out
    assert "run ends after" not in r.out


@pytest.mark.parametrize("edit", [
    lambda d: d["fixation_level"]["aversion"].pop("run_end"),  # version 3 without its ends
    lambda d: d.update(version=2),  # run ends in a version-2 file
])
def test_the_schema_holds_run_ends_to_version_3_as_the_reader_does(edit):
    data = copy.deepcopy(model_to_dict(load_builtin("listening")))
    jsonschema.validate(data, the_schema())
    edit(data)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, the_schema())
    with pytest.raises(ModelError):
        model_from_dict(data)
