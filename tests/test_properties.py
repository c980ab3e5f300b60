"""Property tests (hypothesis): round trips, zero-probability transitions, curve limits, and a
validator that never crashes on mutated layers.

CI runs a few examples of each (``DEFAULT_EXAMPLES``); a large run sets
``USDGAZE_HYPOTHESIS_EXAMPLES``, e.g.::

    USDGAZE_HYPOTHESIS_EXAMPLES=2000 python -m pytest -q tests/test_properties.py

(docs/reliability.md records the figures of the last large run.)
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import tempfile
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from usdgaze.errors import UsageError
from usdgaze.io.model_file import read_model, write_model
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin
from usdgaze.model.markov import (
    BLINK,
    ELEMENTS,
    STATES,
    canonical_json,
    model_from_dict,
    model_to_dict,
)

EXAMPLES = int(os.environ.get("USDGAZE_HYPOTHESIS_EXAMPLES", "0"))


def examples(default: int) -> settings:
    """``default`` examples in CI (derandomized: the same ones each run); the large run's
    count, with fresh random data, when ``USDGAZE_HYPOTHESIS_EXAMPLES`` is set."""
    n = EXAMPLES or default
    return settings(max_examples=n, deadline=None, derandomize=not EXAMPLES,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --- random valid models --------------------------------------------------------------------------


def _row(rng: np.random.Generator, n: int, zero_share: float, forbidden: int | None = None,
         must: int | None = None) -> list[float]:
    w = rng.random(n) * (rng.random(n) >= zero_share)
    if forbidden is not None:
        w[forbidden] = 0.0
    if must is not None and w[must] == 0.0:
        w[must] = rng.random() + 1e-3
    if w.sum() == 0.0:
        allowed = [k for k in range(n) if k != forbidden]
        w[allowed[int(rng.integers(len(allowed)))]] = 1.0
    return list(w / w.sum())


@st.composite
def random_models(draw):
    """A built-in model's structure (classes, edges) with random probabilities, many of them
    exactly zero; always a valid model."""
    base = model_to_dict(load_builtin(draw(st.sampled_from(BUILTIN_NAMES))))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    zero_share = draw(st.sampled_from([0.0, 0.3, 0.6, 0.9]))
    base["initial"] = _row(rng, 3, zero_share)
    # saccade <-> fixation must happen at all; a state never follows itself
    s_row = _row(rng, 3, zero_share, forbidden=0, must=1)
    f_row = _row(rng, 3, zero_share, forbidden=1)
    b_row = _row(rng, 3, zero_share, forbidden=2)
    base["transitions"] = [s_row, f_row, b_row]
    for state, names in base["elements"].items():
        for name, chain in names.items():
            n = len(chain["initial"])
            chain["initial"] = _row(rng, n, zero_share)
            chain["transitions"] = [_row(rng, n, zero_share) for _ in range(n)]
    if draw(st.booleans()):  # a version-1 model: one resting point per sequence
        base.pop("fixation_level")
        base["version"] = 1
    else:  # fixations inside sequences with random chains (decision 017)
        runs = draw(st.booleans())  # and whole runs with random end chances (decision 045)
        base["version"] = 3 if runs else 2
        for group in ("mutual", "aversion"):
            level = base["fixation_level"][group]
            level.pop("run_end", None)
            for chain in level.values():
                n = len(chain["initial"])
                chain["initial"] = _row(rng, n, zero_share)
                chain["transitions"] = [_row(rng, n, zero_share) for _ in range(n)]
            if runs:
                n = len(level["duration_s"]["initial"])
                level["run_end"] = list(np.where(rng.random(n) < zero_share, 1.0,
                                                 rng.uniform(1e-3, 1.0, n)))
    base["name"] = base["emotion"] = "random"
    return model_from_dict(base)


# --- fit -> save -> load ---------------------------------------------------------------------------


@examples(50)
@given(model=random_models())
def test_a_model_saved_and_loaded_is_the_same_model(model):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.json"
        write_model(model, path)
        first = path.read_bytes()
        again = read_model(path)
        assert again.sha256 == model.sha256
        assert canonical_json(again) == canonical_json(model)
        write_model(again, path)
        assert path.read_bytes() == first  # a second save changes no byte


@examples(10)
@given(seed=st.integers(0, 2**16), seconds=st.sampled_from([40.0, 60.0, 90.0]),
       reference=st.sampled_from(["fixed", "median"]))
def test_a_fitted_model_saved_and_loaded_is_the_same_model(seed, seconds, reference):
    from tests.synthetic import a_fittable_recording
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.io.trackers import read_recordings

    with tempfile.TemporaryDirectory() as d:
        rec = a_fittable_recording(Path(d) / "rec.csv", seed=seed, seconds=seconds)
        opts = AnalysisOptions(reference=reference)
        model = fit_recordings(read_recordings(rec), "fitted", "calm", opts,
                               blinks_from=load_builtin("neutral"))
        path = Path(d) / "m.json"
        write_model(model, path)
        again = read_model(path)
        assert again.sha256 == model.sha256
        assert model_to_dict(again) == model_to_dict(model)


# --- sampling never takes a zero-probability step -----------------------------------------------


@examples(100)
@given(model=random_models(), seed=st.integers(0, 2**31 - 1),
       duration=st.floats(1.0, 60.0), initial=st.sampled_from([None, *STATES]),
       min_blinks=st.integers(0, 5))
def test_sampling_never_takes_a_zero_probability_transition(model, seed, duration, initial,
                                                            min_blinks):
    from usdgaze.synth.rng import Streams
    from usdgaze.synth.timeline import gaze_transition_rows, sample_timeline

    # sampling never refuses a request (a shot refuses what it cannot hold before it)
    timeline = sample_timeline(model, duration, Streams(seed, "sh", "C"), initial_state=initial,
                               min_blinks=min_blinks)
    rows = gaze_transition_rows(model)
    path = timeline.state_path
    if initial is None:
        assert model.initial[path[0]] > 0
    if path[0] == BLINK:
        assert rows[BLINK][path[1]] > 0
    states = [s.state for s in timeline.sequences]
    for a, b in zip(states, states[1:]):
        assert rows[a][b] > 0, (STATES[a], STATES[b])

    def walk(chain, classes):
        for k, c in enumerate(classes):
            p = chain.initial[c] if k == 0 else chain.transitions[classes[k - 1], c]
            assert p > 0, (k, c)

    for state_index, state in enumerate(STATES[:2]):
        for name in ELEMENTS[state]:
            classes = [s.classes[name] for s in timeline.sequences
                       if s.state == state_index and name in s.classes]
            walk(model.element(state, name), classes)
    drawn = [b for b in timeline.blinks if b.classes.get("interval_s", -1) >= 0]
    walk(model.element("blink", "duration_s"), [b.classes["duration_s"] for b in drawn])
    walk(model.element("blink", "interval_s"), [b.classes["interval_s"] for b in drawn])
    extra = [b for b in timeline.blinks if b.classes.get("interval_s") == -1]
    assert all(model.element("blink", "duration_s").initial[b.classes["duration_s"]] > 0
               for b in extra)


@examples(100)
@given(model=random_models(), seed=st.integers(0, 2**31 - 1),
       window=st.floats(0.0, 30.0), initial=st.sampled_from([None, *STATES]),
       data=st.data())
def test_a_min_blinks_request_within_the_capacity_is_always_met(model, seed, window, initial,
                                                                data):
    from usdgaze.synth.rng import Streams
    from usdgaze.synth.timeline import blink_capacity, sample_timeline

    room = blink_capacity(model, window, initial)
    wanted = data.draw(st.integers(1, max(1, room)), label="wanted")
    assume(wanted <= room)
    timeline = sample_timeline(model, window + 1.0, Streams(seed, "sh", "C"),
                               initial_state=initial, min_blinks=wanted, blink_window_s=window)
    onsets = sorted(b.t_onset for b in timeline.blinks)
    assert sum(0.0 <= t <= window for t in onsets) >= wanted
    # the lids never overlap: each blink ends (plus the open gap) before the next begins
    ordered = sorted(timeline.blinks, key=lambda b: b.t_onset)
    for a, b in zip(ordered, ordered[1:]):
        assert a.t_onset + a.lid_duration_s <= b.t_onset + 1e-9


# --- curves stay inside their limits -----------------------------------------------------------------


@examples(40)
@given(model=random_models(), seed=st.integers(0, 2**31 - 1), frames=st.integers(2, 2000),
       fps=st.sampled_from(["24", "25", "30", "24000/1001", "60"]),
       saccade_scale=st.floats(0.0, 3.0), micro_scale=st.floats(0.0, 3.0),
       blink_scale=st.floats(0.0, 1.0), min_blinks=st.integers(0, 4),
       initial=st.sampled_from([None, *STATES]))
def test_curves_stay_within_the_limits_for_any_valid_model(model, seed, frames, fps,
                                                           saccade_scale, micro_scale,
                                                           blink_scale, min_blinks, initial):
    from dataclasses import replace

    from usdgaze.shot import FrameRate, ShotSpec, SynthOptions, synthesize_shot

    options = replace(SynthOptions(), initial_state=initial, saccade_scale=saccade_scale,
                      micro_scale=micro_scale, blink_scale=blink_scale, min_blinks=min_blinks)
    try:
        spec = ShotSpec(shot="sh", character="C", seed=seed, emotion="random", model=model,
                        frame_start=1001, frame_end=1000 + frames, fps=FrameRate.parse(fps),
                        options=options)
    except UsageError as exc:  # more blinks asked for than the shot holds: refused, one line
        assert exc.field == "min_blinks" and "\n" not in str(exc)
        return
    curves = synthesize_shot(spec).curves  # a request the spec took is never refused later
    for a in (curves.yaw_deg, curves.pitch_deg, curves.blink):
        assert np.all(np.isfinite(a))
    # soft limits: strictly inside the range, never on a limit (issue 15)
    assert np.all(np.abs(curves.yaw_deg) < options.yaw_limit_deg)
    assert np.all(curves.pitch_deg < options.pitch_up_limit_deg)
    assert np.all(curves.pitch_deg > -options.pitch_down_limit_deg)
    assert np.all((curves.blink >= 0.0) & (curves.blink <= 1.0))


# --- the validator never crashes on a mutated layer ----------------------------------------------


@functools.lru_cache(maxsize=1)
def a_layer_text() -> str:
    """A generated gaze layer as text (made once; hypothesis must not print it)."""
    from usdgaze.cli import main

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "g.usda"
        assert main(["generate", "--emotion", "happy", "--seed", "4", "--frames", "1001-1030",
                     "--fps", "24", "--quiet", "-o", str(path)]) == 0
        return path.read_text()


ODD_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**63, 2**63 - 1),
    st.text(max_size=20), st.booleans(), st.none(),
    st.lists(st.integers(-5, 5), max_size=3), st.lists(st.text(max_size=3), max_size=3),
    st.lists(st.one_of(st.integers(-5, 5), st.text(max_size=3)), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(-3, 3), max_size=3),
)
META_KEYS = ["formatVersion", "version", "shot", "character", "seed", "emotion", "intensity",
             "frameStart", "frameEnd", "fps", "options", "models", "numpyVersion", "usdVersion",
             "samplesSha256", "provenanceSha256", "emotionTimeline", "rig", "nonsense"]
TYPES = ["float", "double", "int", "string", "token", "float3", "bool", "half", "float[]"]


def _attributes(layer):
    from pxr import Sdf

    found = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: found.append(p) if p.IsPropertyPath() else None)
    return sorted(found, key=str)


def _prims(layer):
    from pxr import Sdf

    found = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: found.append(p) if p.IsPrimPath() else None)
    return sorted(found, key=str)


def _plain(value):
    """A value USD dictionaries can hold (no None, ints within 64 bits)."""
    if value is None:
        return ""
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


@st.composite
def mutations(draw):
    kinds = ["sample value", "sample removed", "sample added", "attribute removed",
             "attribute retyped", "metadata value", "metadata removed", "metadata replaced",
             "time codes", "prim removed", "prim type", "prim custom data", "api schemas"]
    return [(draw(st.sampled_from(kinds)), draw(st.integers(0, 10**6)), draw(ODD_VALUES),
             draw(st.sampled_from(META_KEYS)), draw(st.sampled_from(TYPES)),
             draw(st.floats(-1e6, 1e6)))
            for _ in range(draw(st.integers(1, 4)))]


def _mutate(layer, kind, pick, value, key, type_name, number) -> None:
    from pxr import Sdf, Tf, Vt

    attrs = [p for p in _attributes(layer) if layer.GetAttributeAtPath(p) is not None]
    prims = [p for p in _prims(layer) if p != Sdf.Path("/")]
    try:
        if kind.startswith("sample") and attrs:
            path = attrs[pick % len(attrs)]
            times = layer.ListTimeSamplesForPath(path)
            if kind == "sample value" and times:
                layer.SetTimeSample(path, times[pick % len(times)], _plain(value))
            elif kind == "sample removed" and times:
                layer.EraseTimeSample(path, times[pick % len(times)])
            elif kind == "sample added":
                layer.SetTimeSample(path, number, 0.5)
        elif kind == "attribute removed" and attrs:
            path = attrs[pick % len(attrs)]
            prim = layer.GetPrimAtPath(path.GetPrimPath())
            prim.RemoveProperty(prim.properties[path.name])
        elif kind == "attribute retyped" and attrs:
            path = attrs[pick % len(attrs)]
            prim = layer.GetPrimAtPath(path.GetPrimPath())
            old = layer.GetAttributeAtPath(path)
            samples = {t: old.GetInfo("timeSamples")[t] for t in layer.ListTimeSamplesForPath(path)}
            prim.RemoveProperty(old)
            new = Sdf.AttributeSpec(prim, path.name, Sdf.ValueTypeNames.Find(type_name))
            for t, v in list(samples.items())[:5]:
                with contextlib.suppress(Tf.ErrorException, TypeError, ValueError):
                    layer.SetTimeSample(new.path, t, v)
        elif kind.startswith("metadata"):
            data = dict(layer.customLayerData)
            meta = dict(data.get("usdgaze", {})) if isinstance(data.get("usdgaze"), dict) else {}
            if kind == "metadata value":
                meta[key] = _plain(value)
                data["usdgaze"] = meta
            elif kind == "metadata removed":
                meta.pop(key, None)
                data["usdgaze"] = meta
            else:
                data["usdgaze"] = _plain(value)
            layer.customLayerData = data
        elif kind == "time codes":
            which = ["startTimeCode", "endTimeCode", "timeCodesPerSecond",
                     "framesPerSecond"][pick % 4]
            setattr(layer, which, number)
        elif kind.startswith("prim") and prims:
            path = prims[pick % len(prims)]
            spec = layer.GetPrimAtPath(path)
            if kind == "prim removed":
                parent = layer.GetPrimAtPath(path.GetParentPath()) if path.GetParentPath() != \
                    Sdf.Path("/") else layer.pseudoRoot
                del parent.nameChildren[path.name]
            elif kind == "prim type":
                spec.typeName = type_name.replace("[]", "") if isinstance(value, bool) else "Scope"
            else:
                spec.customData = {"usdgaze": _plain(value)}
        elif kind == "api schemas" and prims:
            spec = layer.GetPrimAtPath(prims[pick % len(prims)])
            spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(
                prependedItems=[str(value)[:10] or "X"]))
    except (Tf.ErrorException, TypeError, ValueError, OverflowError, KeyError, IndexError):
        pass  # a mutation USD refuses is no mutation; the next one still applies
    _ = (Vt, math)


@examples(60)
@given(changes=mutations(), suffix=st.sampled_from([".usda", ".usdc"]))
def test_the_validator_never_crashes_on_a_mutated_layer(changes, suffix):
    from pxr import Sdf, Tf

    from usdgaze.cli import main

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(a_layer_text())
    for change in changes:
        _mutate(layer, *change)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"m{suffix}"
        try:
            layer.Export(str(path))
        except Tf.ErrorException:
            assume(False)  # USD cannot write this mutation at all (e.g. an untyped list)
        try:
            readable = Sdf.Layer.OpenAsAnonymous(str(path)) is not None
        except Tf.ErrorException:
            readable = False  # USD wrote what it cannot read back: that is exit 4's case
        for argv in (["validate", str(path)], ["validate", "--json", str(path)],
                     ["audit", str(path)]):
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                    warnings.catch_warnings():
                warnings.simplefilter("error", RuntimeWarning)  # a numpy warning is a bug too
                code = main(argv)
            assert code in ((0, 3) if readable else (4,)), (argv[0], code, err.getvalue()[-1500:])
            assert "Traceback" not in err.getvalue()
            if code == 4:
                assert len(err.getvalue().strip().splitlines()) == 1
    _ = Fraction


# --- sample-level detection on any recording -------------------------------------------------


@examples(30)
@given(seed=st.integers(0, 2**31 - 1), rate=st.sampled_from([200.0, 250.0, 300.0, 500.0, 1000.0]),
       seconds=st.floats(0.05, 8.0), loss_share=st.floats(0.0, 0.6),
       with_pupil=st.booleans())
def test_detected_events_tile_the_recording_for_any_signal(seed, rate, seconds, loss_share,
                                                           with_pupil):
    """Saccades, PSOs and blinks of the ``pso`` detector on random walks with jumps, losses
    and pupil drops: inside the recording, in time order, a PSO starts where its saccade
    ends, no two events of the saccade / PSO kinds overlap, every lost sample lies in a
    blink, and a blink's covered time never exceeds its span."""
    from usdgaze.analysis.events import PSO, blink_runs, sample_events
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.errors import InputError
    from usdgaze.io.recording import finish
    from usdgaze.model.markov import SACCADE

    rng = np.random.default_rng(seed)
    n = max(2, int(seconds * rate))
    t = np.arange(n) / rate
    jumps = (rng.random((2, n)) < 3.0 / rate) * rng.normal(0, 8, (2, n))
    x, y = np.cumsum(jumps + rng.normal(0, 0.05, (2, n)), axis=1)
    valid = np.ones(n, bool)
    for start in rng.integers(0, n, size=int(loss_share * 10)):
        valid[start:start + int(rng.integers(1, max(2, int(0.3 * rate))))] = False
    if not valid.any():
        valid[0] = True
    pupil = (np.where(rng.random(n) < 0.02, 0.0, rng.uniform(500, 1500, n))
             if with_pupil else None)
    try:
        rec = finish("random", "generic", t, x, y, valid, first_line=None, pupil=pupil)
    except InputError:  # refused by the readers' checks (every sample lost): not ours
        return
    events = sample_events(rec, AnalysisOptions(reference="node"))
    end = float(rec.t[-1]) + 1.0 / rec.rate_hz + 1e-9
    assert all(float(rec.t[0]) - 1e-9 <= e.t_start < e.t_end <= end for e in events)
    assert [e.t_start for e in events] == sorted(e.t_start for e in events)
    moves = [e for e in events if e.state in (SACCADE, PSO)]
    for a, b in zip(moves, moves[1:]):
        assert a.t_end <= b.t_start + 1e-9
        if b.state == PSO:
            assert a.state == SACCADE and a.t_end == b.t_start
    blinks = [e for e in events if e.state == BLINK]
    for e in blinks:
        assert 0 < e.covered_s <= e.t_end - e.t_start + 1e-9
    # every run of lost samples long enough to be a blink (MIN_BLINK_S) lies in one
    inside = np.zeros(n, bool)
    for e in blinks:
        inside[e.i_start:e.i_end] = True
    for a, b in blink_runs(rec.t, rec.valid, 1.0 / rec.rate_hz):
        assert inside[a:b].all()


# --- the realism measure's KS across two clocks (decision 040) ------------------------------------

durations = st.lists(st.floats(0.05, 12.0, allow_nan=False), min_size=1, max_size=60)
steps = st.sampled_from([0.0, 1 / 90, 1 / 60, 1 / 24, 0.1])


@examples(60)
@given(a=durations, b=durations, step_a=steps, step_b=steps, shift=st.floats(-0.04, 0.04))
def test_the_two_clock_ks_is_a_distance_for_any_durations(a, b, step_a, step_b, shift):
    from usdgaze.analysis.realism import ks_distance, smoothed_ks_distance

    d = smoothed_ks_distance(a, step_a, b, step_b)
    assert 0.0 <= d <= 1.0 + 1e-12
    assert d == smoothed_ks_distance(b, step_b, a, step_a)  # symmetric
    assert smoothed_ks_distance(a, step_a, a, step_a) == 0.0
    if step_a == step_b == 0.0:  # no clock to spread over: the plain KS
        assert math.isclose(d, ks_distance(a, b), abs_tol=1e-12)
    # moving both samples together changes nothing (up to rounding)
    moved = smoothed_ks_distance(np.add(a, shift), step_a, np.add(b, shift), step_b)
    assert math.isclose(moved, d, abs_tol=1e-9)
