"""Synthesis: the timeline follows the chains; the curves are physically plausible."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from usdgaze.model import ELEMENTS, FIXATION, SACCADE, model_from_dict, model_to_dict
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin
from usdgaze.synth.curves import (
    SOFT_LIMIT_KNEE_DEG,
    SynthOptions,
    saccade_duration_s,
    soft_limit,
    synthesize,
    vergence_angles,
)
from usdgaze.synth.rng import Streams
from usdgaze.synth.timeline import gaze_transition_rows, sample_timeline

CONVERSATIONAL = BUILTIN_NAMES  # every built-in model is a conversational one


def a_sparse_model():
    """A built-in model with zeros punched into its rows (renormalised)."""
    data = copy.deepcopy(model_to_dict(load_builtin("neutral")))
    for state, names in ELEMENTS.items():
        for name in names:
            el = data["elements"][state][name]
            n = len(el["initial"])
            for row_i, row in enumerate(el["transitions"]):
                row = [0.0 if (j + row_i) % 3 == 0 and j != row_i else v for j, v in enumerate(row)]
                total = sum(row)
                el["transitions"][row_i] = [v / total for v in row]
            init = [0.0 if j % 2 else v for j, v in enumerate(el["initial"])]
            el["initial"] = [v / sum(init) for v in init]
            assert n == len(el["initial"])
    return model_from_dict(data)


def test_sampling_never_takes_a_zero_probability_transition():
    model = a_sparse_model()
    timeline = sample_timeline(model, 1800.0, Streams(5, "sh", "c"))
    gaze_rows = gaze_transition_rows(model)
    seqs = timeline.sequences
    for a, b in zip(seqs, seqs[1:]):
        assert gaze_rows[a.state][[SACCADE, FIXATION].index(b.state)] > 0
    checked = 0
    for state, names in ELEMENTS.items():
        occurrences = ([s for s in seqs if s.state == ("saccade", "fixation").index(state)]
                       if state != "blink" else timeline.blinks)
        for name in names:
            chain = model.element(state, name)
            if state == "fixation" and name == "direction_deg":
                continue
            classes = [o.classes[name] for o in occurrences if name in o.classes]
            assert chain.initial[classes[0]] > 0
            for prev, m in zip(classes, classes[1:]):
                assert chain.transitions[prev, m] > 0, (state, name, prev, m)
                checked += 1
    assert checked > 1000


def test_the_timeline_covers_the_shot_without_gaps():
    timeline = sample_timeline(load_builtin("happy"), 120.0, Streams(1, "sh", "c"))
    seqs = timeline.sequences
    assert seqs[0].t_start == 0.0 and seqs[-1].t_end >= 120.0
    for a, b in zip(seqs, seqs[1:]):
        assert b.t_start == a.t_end
    onsets = [b.t_onset for b in timeline.blinks]
    assert onsets == sorted(onsets)
    for a, b in zip(timeline.blinks, timeline.blinks[1:]):
        assert b.t_onset >= a.t_onset + a.duration_s


@pytest.mark.parametrize("state", ["saccade", "fixation", "blink"])
def test_the_initial_state_option_fixes_the_first_state(state):
    for seed in range(5):
        motion = synthesize(load_builtin("happy"), 10.0, Streams(seed, "sh", "c"),
                            SynthOptions(initial_state=state))
        tl = motion.timeline
        if state == "blink":
            first_frame = motion.evaluate(np.array([0.0]))
            assert first_frame.state[0] == 2
            assert first_frame.blink[0] == pytest.approx(1.0)  # the lids are closed at frame one
        else:
            assert tl.sequences[0].state == ("saccade", "fixation").index(state)


def test_saccades_follow_the_main_sequence_and_stay_below_700_deg_per_s():
    motion = synthesize(load_builtin("sad"), 300.0, Streams(2, "sh", "c"))
    saccades = motion.saccades()
    assert len(saccades) > 100
    ratios = []
    from usdgaze.synth.curves import (
        MAIN_SEQUENCE_INTERCEPT_S,
        MAIN_SEQUENCE_SLOPE_S_PER_DEG,
        SACCADE_CURVATURE_MAX,
        _peak_ratios,
    )

    # the most peaked profile a saccade can get (skew and bow): it is lengthened to stay
    # below 650 deg/s
    ratio = float(_peak_ratios().max()) * np.sqrt(1.0 + (np.pi * SACCADE_CURVATURE_MAX) ** 2)
    # a gaze shift whose window a blink's lids move in has a lower limit (decision 047)
    from usdgaze.synth.curves import BLINKED_PEAK_FLOOR

    lids = [(b.t_onset - 0.005, b.t_onset + b.lid_duration_s + 0.005) for b in motion.timeline.blinks]
    onsets = [s[0] for s in saccades] + [300.0]
    blinked = 0
    for k, (onset, duration, amplitude) in enumerate(saccades):
        expected = MAIN_SEQUENCE_INTERCEPT_S + MAIN_SEQUENCE_SLOPE_S_PER_DEG * amplitude
        # each saccade scatters around the main sequence (issue 15), within exp(+-0.15)
        low, high = expected * np.exp(-0.15), expected * np.exp(0.15)
        with_blink = any(a < onsets[k + 1] and b > onset for a, b in lids)
        blinked += with_blink
        limit = 650 * (BLINKED_PEAK_FLOOR if with_blink else 1.0)
        assert low - 1e-9 <= duration <= max(high, ratio * amplitude / limit) + 1e-9
        ratios.append(duration / expected)
    assert blinked > 0  # the lower limit is exercised too
    assert 0.95 < np.median(ratios) < 1.06 and np.std(np.log(ratios)) > 0.05
    t = np.arange(0.0, 300.0, 0.0005)
    c = motion.evaluate(t)
    speed = np.hypot(np.diff(c.offset_deg[0]), np.diff(c.offset_deg[1])) / 0.0005
    assert speed.max() <= 700.0
    assert speed.max() > 300.0  # the big shifts are real saccades, not slow drifts


def test_the_velocity_profile_is_skewed_toward_the_start():
    # decision 031: 20 ms + 3.2 ms/deg to the end of a long deceleration tail, the peak at
    # 1/4.5 of the time (fitted to real 1 kHz recordings on the realism detector's measure)
    d = float(saccade_duration_s(10.0))
    assert d == pytest.approx(0.052)
    from usdgaze.synth.curves import PROFILE_PEAK_RATIO, profile_velocity, saccade_profile

    u = np.linspace(0, 1, 3001)
    v = np.gradient(saccade_profile(u), u)
    assert u[np.argmax(v)] == pytest.approx(1 / 4.5, abs=0.01)
    assert saccade_profile(np.array([0.0, 1.0])).tolist() == [0.0, 1.0]
    assert np.allclose(v[1:-1], profile_velocity(u)[1:-1], atol=1e-3)
    assert v.max() == pytest.approx(PROFILE_PEAK_RATIO, rel=1e-3)
    # the fall takes longer than the rise: half the peak is reached sooner than it is left
    half = u[v >= 0.5 * v.max()]
    assert (u[np.argmax(v)] - half[0]) < 0.7 * (half[-1] - u[np.argmax(v)])


def test_blinks_close_fully_within_0_to_1_and_close_faster_than_they_open():
    motion = synthesize(load_builtin("happy"), 120.0, Streams(3, "sh", "c"))
    t = np.arange(0.0, 120.0, 0.001)
    b = motion.blink(t)
    assert b.min() >= 0.0 and b.max() <= 1.0
    blink = motion.timeline.blinks[3]
    tt = np.linspace(blink.t_onset, blink.t_onset + blink.lid_duration_s, 1001)
    bb = motion.blink(tt)
    assert bb.max() == pytest.approx(1.0, abs=1e-3)
    peak = tt[np.argmax(bb)] - blink.t_onset
    assert peak < (blink.lid_duration_s - peak) / 2.5


def test_angles_stay_inside_the_oculomotor_range():
    options = SynthOptions(yaw_limit_deg=10.0, pitch_up_limit_deg=5.0, pitch_down_limit_deg=8.0)
    motion = synthesize(load_builtin("sad"), 300.0, Streams(4, "sh", "c"), options)
    c = motion.evaluate(np.arange(0.0, 300.0, 1 / 24))
    # soft limits (issue 15): strictly inside, never on a limit
    assert c.yaw_deg.min() > -10.0 and c.yaw_deg.max() < 10.0
    assert c.pitch_deg.min() > -8.0 and c.pitch_deg.max() < 5.0
    knee = min(SOFT_LIMIT_KNEE_DEG, 0.25 * 20.0)
    assert c.yaw_deg.max() > 10.0 - knee  # the saturation is reached, so it was tested
    # and saturating eyes still move: no channel is constant while the eye is open
    open_ = c.blink == 0
    for channel in (c.yaw_deg[0], c.yaw_deg[1], c.pitch_deg[0], c.pitch_deg[1]):
        still = (np.diff(channel) == 0) & open_[1:] & open_[:-1]
        assert not still.any()


def test_the_soft_limit_is_continuous_monotonic_and_the_identity_well_inside():
    x = np.linspace(-200.0, 200.0, 400001)
    y = soft_limit(x, -25.0, 20.0)
    assert np.all(np.diff(y) >= 0)
    assert y.min() > -25.0 and y.max() < 20.0
    inside = (x > -20.0) & (x < 15.0)
    np.testing.assert_array_equal(y[inside], x[inside])
    assert np.max(np.abs(np.diff(y))) <= np.max(np.diff(x)) * (1 + 1e-9)  # slope <= 1


def test_the_eyes_keep_converging_as_they_near_the_range_limits():
    # an outside review found 0.4.0's eyes turning parallel near the yaw limit (vergence
    # 2.4 deg straight ahead, 0.2-0.5 beyond 33 deg): each eye was limited on its own
    from usdgaze.synth.curves import both_eyes_limited

    offsets = np.linspace(-60.0, 60.0, 2401)
    yaw, _ = vergence_angles(offsets, np.zeros_like(offsets), 0.063, 1.5)
    limited = both_eyes_limited(yaw, -35.0, 35.0)
    vergence = yaw[1] - yaw[0]
    np.testing.assert_allclose(limited[1] - limited[0], vergence, atol=1e-12)
    assert np.abs(limited).max() < 35.0 and np.all(np.diff(limited, axis=1) >= 0)
    inside = np.abs(offsets) < 25.0
    np.testing.assert_array_equal(limited[:, inside], yaw[:, inside])
    # any pair of angles, eyes either side of 180 deg or far apart (hypothesis found both):
    # strictly inside the range
    pairs = np.random.default_rng(3).uniform(-180.0, 180.0, (2, 100000))
    pairs[:, :4] = [[170.0, 80.0, -179.0, 34.0], [-170.0, -80.0, 179.0, 36.0]]
    out = both_eyes_limited(pairs, -25.0, 20.0)
    assert np.all(out > -25.0) and np.all(out < 20.0) and np.all(np.isfinite(out))


def test_both_eyes_converge_on_the_reference_at_1_5_m():
    yaw, pitch = vergence_angles(np.array([0.0]), np.array([0.0]), 0.063, 1.5)
    vergence = np.degrees(2 * np.arctan(0.0315 / 1.5))
    assert yaw[0, 0] == pytest.approx(-vergence / 2)  # left eye (at +X) turns toward -X
    assert yaw[1, 0] == pytest.approx(vergence / 2)
    assert pitch[:, 0] == pytest.approx([0.0, 0.0])


def test_fixations_stay_within_the_threshold_that_defines_them():
    model = load_builtin("listening")
    motion = synthesize(model, 600.0, Streams(6, "sh", "c"))
    t = np.arange(0.0, 600.0, 0.005)
    c = motion.evaluate(t)
    in_fixation = (c.state == FIXATION)
    # after the saccade into it has landed
    starts = np.array([s.t_start for s in motion.timeline.sequences])
    since = t - starts[np.searchsorted(starts, t, side="right") - 1]
    steady = in_fixation & (since > 0.15)
    displacement = np.hypot(c.offset_deg[0], c.offset_deg[1])
    assert displacement[steady].max() < model.threshold_deg


def test_fixational_micro_movement_is_present_and_small():
    motion = synthesize(load_builtin("listening"), 60.0, Streams(6, "sh", "c"),
                        SynthOptions(microsaccade_rate_hz=0.0))
    # the longest single fixation (a sequence holds several since issue 15)
    windows = [(a[0], b[0]) for s in motion.timeline.sequences if s.state == FIXATION
               for a, b in zip(s.fixations, s.fixations[1:] + ((s.t_end, 0.0),))]
    start, end = max(windows, key=lambda w: w[1] - w[0])
    t = np.linspace(start + 0.1, end - 0.01, 500)
    off = motion.offset(t)
    wander = np.hypot(off[0] - off[0].mean(), off[1] - off[1].mean())
    assert 0.01 < wander.std() and wander.max() < 0.5


def test_a_long_sad_shot_looks_down_more_than_a_happy_one():
    pitches = {}
    for name in ("sad", "happy"):
        motion = synthesize(load_builtin(name), 1200.0, Streams(11, "long", "c"))
        pitches[name] = motion.evaluate(np.arange(0.0, 1200.0, 1 / 24)).pitch_deg.mean()
    assert pitches["sad"] < pitches["happy"] - 1.0


@pytest.mark.parametrize("name", CONVERSATIONAL)
def test_each_conversational_model_blinks_10_5_to_32_5_times_a_minute(name):
    minutes = 20.0
    motion = synthesize(load_builtin(name), minutes * 60, Streams(12, "sh", "c"))
    rate = len(motion.timeline.blinks) / minutes
    assert 10.5 <= rate <= 32.5, rate


def test_the_same_motion_is_evaluated_at_any_frame_rate():
    motion = synthesize(load_builtin("angry"), 10.0, Streams(1, "sh", "c"))
    t24 = np.arange(0, 241) / 24
    t48 = np.arange(0, 481) / 48
    a, b = motion.evaluate(t24), motion.evaluate(t48)
    np.testing.assert_array_equal(a.yaw_deg, b.yaw_deg[:, ::2])


def test_listeners_look_at_their_partner_more_than_speakers():
    shares = {}
    for name in ("talking", "listening"):
        motion = synthesize(load_builtin(name), 1800.0, Streams(9, "sh", "c"))
        c = motion.evaluate(np.arange(0.0, 1800.0, 0.05))
        shares[name] = np.mean(np.hypot(*c.offset_deg) < 2.0)
    # A 30-minute shot: the real turns longer than 30 s spend 0.26-0.36 of their time near
    # the partner speaking and 0.61-0.67 listening (analysed at 100 ms nodes); short
    # turns more (0.41 speaking) -- test_fit checks shots as long as the real turns.
    assert 0.2 < shares["talking"] < 0.4
    assert 0.55 < shares["listening"] < 0.75


def test_drift_is_a_random_process_with_a_1_over_f_spectrum_and_no_lines():
    options = SynthOptions(microsaccade_rate_hz=0.0)
    motion = synthesize(load_builtin("listening"), 700.0, Streams(8, "sh", "c"), options)
    t = np.arange(0.0, 655.36, 0.01)
    d = motion.drift(t)
    rms = np.sqrt((d**2).sum(axis=0).mean())
    assert 0.07 < rms < 0.13  # the option's 0.1 deg (2-D RMS)
    power = np.abs(np.fft.rfft(d[0] - d[0].mean()))[1:] ** 2
    f = np.fft.rfftfreq(t.size, 0.01)[1:]
    octaves = [(0.05 * 2**k, 0.1 * 2**k) for k in range(6)]  # 0.05 ... 3.2 Hz
    per_octave = [power[(f >= lo) & (f < hi)].sum() for lo, hi in octaves]
    assert max(per_octave) < 3 * min(per_octave)  # about equal power per octave: 1/f
    for lo, hi in octaves:  # no spectral line: no bin towers over its octave's median
        band = power[(f >= lo) & (f < hi)]
        assert band.max() < 40 * np.median(band), (lo, hi)


def test_no_sample_steps_at_a_landing():
    motion = synthesize(load_builtin("talking"), 120.0, Streams(3, "sh", "c"))
    t = np.arange(0.0, 120.0, 1e-4)
    off = motion.offset(t)
    step = np.hypot(*np.diff(off, axis=1))
    # at 10 kHz even a 700 deg/s saccade moves 0.07 deg a sample
    assert step.max() < 0.075
    # and outside the moves (where the gaze only drifts), nothing jumps: 0.1 deg/s of
    # drift is 1e-5 deg a sample; the holds at the threshold fade in after a landing
    i = np.searchsorted(motion._move_onsets, t, side="right") - 1
    ends = motion._move_onsets + motion._move_durations
    # intervals that neither overlap a move nor touch its end
    still = (i[:-1] == i[1:]) & ((i[:-1] < 0) | (t[:-1] > ends[np.maximum(i[:-1], 0)] + 1e-4))
    assert step[still].max() < 0.002


def test_blinks_vary_some_stop_short_and_each_still_covers_the_pupil_for_its_duration():
    from usdgaze.synth.blink import INCOMPLETE_PEAK, OCCLUDING_CLOSURE

    motion = synthesize(load_builtin("talking"), 1200.0, Streams(5, "sh", "c"))
    blinks = motion.timeline.blinks
    peaks = np.array([b.peak for b in blinks])
    assert 0.05 <= np.mean(peaks < 1.0) <= 0.25  # incomplete blinks (issue 15)
    assert np.all((peaks == 1.0) | ((peaks >= INCOMPLETE_PEAK[0]) & (peaks <= INCOMPLETE_PEAK[1])))
    lids = np.array([b.lid_duration_s for b in blinks])
    assert lids.std() / lids.mean() >= 0.2
    for b in [b for b in blinks if b.peak < 1.0][:5]:
        tt = np.linspace(b.t_onset, b.t_onset + b.lid_duration_s, 20001)
        closure = motion.blink(tt)
        assert closure.max() == pytest.approx(b.peak, abs=1e-4)
        covered = np.mean(closure >= OCCLUDING_CLOSURE) * b.lid_duration_s
        assert covered == pytest.approx(b.duration_s, rel=2e-3)


def test_a_sad_shot_looks_lower_than_a_happy_one_for_at_least_5_of_6_seeds():
    t = np.arange(0.0, 600.0, 0.1)
    lower = 0
    for seed in range(1, 7):
        pitch = {name: synthesize(load_builtin(name), 600.0, Streams(seed, "sh", "C"))
                 .evaluate(t).pitch_deg.mean() for name in ("sad", "happy")}
        lower += pitch["sad"] < pitch["happy"]
    assert lower >= 5


def test_the_two_lids_blink_together_within_a_few_ms_but_not_identically():
    from usdgaze.synth.blink import SIDE_OFFSET_MAX_S, SIDE_PEAK_DIFFERENCE_MAX

    motion = synthesize(load_builtin("talking"), 300.0, Streams(2, "sh", "c"))
    t = np.arange(0.0, 300.0, 0.0005)
    left, right = motion.blink_eyes(t)
    assert not np.array_equal(left, right)
    for b in motion.timeline.blinks[:20]:
        if b.t_onset <= 0:
            continue
        window = (t >= b.t_onset - 0.01) & (t <= b.t_onset + b.lid_duration_s + 0.01)
        lag = t[window][np.argmax(right[window])] - t[window][np.argmax(left[window])]
        assert abs(lag) <= SIDE_OFFSET_MAX_S + 0.001
        ratio = right[window].max() / left[window].max()
        if b.peak >= 1.0:  # a complete blink: both lids meet (0.4.0's right lid stopped short)
            assert right[window].max() > 0.999 and left[window].max() > 0.999
        else:
            assert 1 - SIDE_PEAK_DIFFERENCE_MAX - 1e-3 <= ratio <= 1 + SIDE_PEAK_DIFFERENCE_MAX + 1e-3
    incomplete = [b for b in motion.timeline.blinks if b.peak < 1.0]
    assert incomplete and len({b.right[1] > 1.0 for b in incomplete}) == 2  # either side less


def test_a_glissade_is_off_by_default_and_when_on_overshoots_and_settles_without_a_step():
    from usdgaze.synth.curves import GLISSADE_S, SynthOptions

    model = load_builtin("talking")
    plain = synthesize(model, 60.0, Streams(1, "sh", "c"))
    assert "glissadeDeg" not in plain.options.to_metadata()
    wobbly = synthesize(model, 60.0, Streams(1, "sh", "c"), SynthOptions(glissade_deg=0.3))
    assert wobbly.options.to_metadata()["glissadeDeg"] == 0.3  # recorded in provenance
    t = np.arange(0.0, 60.0, 0.0005)
    a, b = plain.offset(t), wobbly.offset(t)
    onset, duration, amplitude = max(plain.saccades(), key=lambda s: s[2])
    assert amplitude >= 10.0
    end = onset + duration
    after = (t >= end) & (t < end + GLISSADE_S)
    d = np.hypot(*(b - a))
    assert 0.25 <= d[after].max() <= 0.3 + 1e-6  # the first overshoot: its full size
    # the same motion before the saccade ends and once the glissade is over
    assert d[(t >= onset - 0.05) & (t < end)].max() < 1e-12
    assert d[(t >= end + GLISSADE_S) & (t < end + GLISSADE_S + 0.02)].max() < 1e-12
    # no step in position or velocity; peak velocity still in range
    v = np.hypot(*np.diff(b, axis=1)) / 0.0005
    assert v.max() <= 700.0
    # its speed changes no faster than 40,000 deg/s^2 (a big saccade's peak acceleration)
    assert np.abs(np.diff(v[after[1:]])).max() < 40_000 * 0.0005


def test_the_blink_eye_movement_varies_per_blink_and_with_the_gaze(monkeypatch):
    # issue 15 item 4: not the same nasal-down dip on every blink
    from usdgaze.synth.blink import MOVEMENT_FACTOR
    from usdgaze.synth.curves import PEAK_VELOCITY_LIMIT, Motion

    # the same gaze shifts with and without the down turn: a shift during a blink is
    # limited by the turn's size (decision 047), so the limit is held at its plain value
    monkeypatch.setattr(Motion, "_peak_limit", lambda self, start, end: PEAK_VELOCITY_LIMIT)

    model = load_builtin("talking")
    motion = synthesize(model, 120.0, Streams(8, "sh", "c"))
    flat = synthesize(model, 120.0, Streams(8, "sh", "c"), SynthOptions(blink_down_deg=0.0))
    t = np.arange(0.0, 120.0, 0.002)
    c, f = motion.evaluate(t), flat.evaluate(t)
    closed = c.blink_eyes[0] > 0.9
    dip = (f.pitch_deg[0] - c.pitch_deg[0])[closed] / c.blink_eyes[0][closed]
    per_blink = motion.blink_movement(t)[closed]
    assert len(set(per_blink.round(6))) > 10
    assert MOVEMENT_FACTOR[0] <= per_blink.min() and per_blink.max() <= MOVEMENT_FACTOR[1]
    # the same blink factor removed, the dip grows with the eye's elevation: x (1 + pitch /
    # 20 deg) where neither the scale's clip nor the soft limit near the range's end acts
    from usdgaze.synth.blink import movement_gaze_scale

    gaze = dip / (SynthOptions().blink_down_deg * per_blink)
    pitch = f.pitch_deg[0][closed]
    inside = np.abs(pitch) < 11.0
    assert inside.sum() > 100 and np.ptp(pitch[inside]) > 5.0
    assert np.allclose(gaze[inside], movement_gaze_scale(pitch[inside]), atol=1e-3)
    assert np.corrcoef(gaze[inside], pitch[inside])[0, 1] > 0.99
    assert dip.max() > 1.5 * dip.min()


def test_a_model_fitted_with_a_node_reference_wanders_from_where_it_landed():
    # issue 16: free viewing is not a return to the reference after every saccade
    from dataclasses import replace

    from usdgaze.synth.curves import FREE_VIEWING_RANGE_DEG, is_free_viewing

    talking = replace(load_builtin("talking"), fixation_level=None)
    free = replace(talking, provenance={**talking.provenance, "analysis": {"reference": "node"}})
    assert is_free_viewing(free) and not is_free_viewing(talking)
    assert not is_free_viewing(load_builtin("talking"))  # a fixation level: a partner
    t = np.arange(0.0, 300.0, 0.01)
    motion = synthesize(free, 300.0, Streams(2, "sh", "c"))
    off = motion.offset(t)
    near = np.hypot(*off) < 2.0
    assert near.mean() < 0.2  # the partner model spends 0.3-0.6 of its time there
    assert np.all(np.abs(off[0]) < FREE_VIEWING_RANGE_DEG[0] + 1.0)
    assert np.all(np.abs(off[1]) < FREE_VIEWING_RANGE_DEG[1] + 1.0)
    # each saccade is the sequence's step from where the gaze was (mirrored at the range's
    # edge, or pulled in to fit its time, now and then), not a move back to the reference
    steps = [s.magnitude_deg for s in motion.timeline.sequences[1:] if s.state == SACCADE]
    amps = [a for _, _, a in motion.saccades()]
    assert len(amps) == len(steps) and np.mean(np.isclose(amps, steps, rtol=1e-6)) > 0.5


def _alternating(pairs, duration_s=None):
    """A hand-made timeline: (state, seconds, magnitude deg, direction deg) in turn."""
    from usdgaze.synth.timeline import GazeSequence, Timeline

    seqs, t = [], 0.0
    for state, seconds, magnitude, direction in pairs:
        seqs.append(GazeSequence(state, t, t + seconds, magnitude, direction))
        t += seconds
    return Timeline(duration_s or t, seqs, [], [s.state for s in seqs])


def test_a_gaze_lands_on_its_sequences_side_of_the_threshold_drift_and_all():
    # aversions 0.03 deg past 2 deg: drift (0.1 deg RMS) at the landing would carry many of
    # them back inside; the landing point moves out along its radius just enough instead,
    # so from the landing on every sample is on the side the model chose, without a step
    from usdgaze.synth.curves import Motion

    pairs = []
    for k in range(300):
        pairs += [(SACCADE, 0.4, 2.03, 37.0 * k), (FIXATION, 0.4, 1.0, 0.0)]
    motion = Motion(_alternating(pairs), Streams(3, "sh", "c"), SynthOptions(), 2.0)
    t = np.arange(0.0, 240.0, 0.0005)
    r = np.hypot(*motion.offset(t))
    seqs = motion.timeline.sequences
    k = np.searchsorted([s.t_start for s in seqs], t, side="right") - 1
    landed = t >= motion._landed[k]
    state = np.array([s.state for s in seqs])[k]
    assert np.all(r[landed & (state == SACCADE)] > 2.0)
    assert np.all(r[landed & (state == FIXATION)] < 2.0)
    # held, not stepped: in the 20 ms after each landing (no microsaccade yet) only drift
    # and the hold fading in move the gaze, slowly, at 0.01 ms steps
    after = np.concatenate([np.arange(a - 1e-5, a + 0.02, 1e-5) for a in motion._landed[1:]])
    step = np.hypot(*np.diff(motion.offset(after), axis=1))
    within = np.diff(after) < 2e-5
    assert step[within].max() / 1e-5 < 20.0


def test_a_move_pulled_in_to_fit_a_short_window_keeps_below_700_deg_per_s():
    # 34 deg away, then 0.108 s of mutual gaze: the saccade cannot reach the partner in
    # that time, so it is pulled in and lands short, and nothing pushes it the rest
    from usdgaze.synth.curves import Motion

    pairs = [(FIXATION, 1.0, 1.0, 0.0), (SACCADE, 1.0, 34.3, 180.0), (FIXATION, 0.108, 1.2, 0.0),
             (SACCADE, 1.0, 10.0, 90.0), (FIXATION, 1.0, 1.0, 0.0)]
    motion = Motion(_alternating(pairs), Streams(1, "sh", "c"), SynthOptions(), 2.0)
    t = np.arange(0.0, 4.1, 0.0002)
    off = motion.offset(t)
    speed = np.hypot(np.diff(off[0]), np.diff(off[1])) / 0.0002
    assert speed.max() < 700.0
    assert np.hypot(*motion.offset(np.array([2.107])))[0] > 3.0  # it landed short


def _quiet_mask(motion, t: np.ndarray, margin_s: float) -> np.ndarray:
    """Samples within ``margin_s`` of a lost pupil (either lid at closure >= 0.5), from
    the lids' curves as written."""
    from usdgaze.synth.blink import OCCLUDING_CLOSURE

    lost = motion.blink_eyes(t).max(axis=0) >= OCCLUDING_CLOSURE
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(np.int8), [0]])))
    w = int(round(margin_s / (t[1] - t[0])))
    quiet = np.zeros(t.size, dtype=bool)
    for a, b in zip(edges[::2], edges[1::2]):
        quiet[max(a - w, 0):b + w] = True
    return quiet


@pytest.mark.parametrize("name, seed", [("talking", 5), ("listening", 5), ("sad", 2)])
def test_microsaccades_keep_clear_of_blinks_and_come_at_the_option_rate_of_open_fixation_time(
        name, seed):
    # decision 047: none starts while a lid hides the pupil or within 0.15 s of it (the
    # time a lab's rate leaves out), and the clock runs on the rest of the fixations' time,
    # so that time holds the option's 1.5 a second (0.8.0: 1.43 there, 16 % of them in it)
    from usdgaze.synth.curves import MICROSACCADE_BLINK_QUIET_S

    motion = synthesize(load_builtin(name), 1200.0, Streams(seed, "sh", "c"))
    t = np.arange(0.0, 1200.0, 0.001)
    micro = motion._move_onsets[~motion._move_is_gaze]
    micro = micro[micro < t[-1]]
    # 2 ms short of the margin: the mask is on a 1 ms grid
    quiet = _quiet_mask(motion, t, MICROSACCADE_BLINK_QUIET_S - 0.002)
    assert len(motion.timeline.blinks) > 300 and micro.size > 1000
    assert not quiet[np.searchsorted(t, micro)].any()
    gaze = motion._move_is_gaze
    ends = motion._move_onsets[gaze] + motion._move_durations[gaze]
    fixating = np.zeros(t.size, dtype=bool)
    for a, b in zip(np.searchsorted(t, ends[:-1]), np.searchsorted(t, motion._move_onsets[gaze][1:])):
        fixating[a:b] = True
    open_s = np.sum(fixating & ~_quiet_mask(motion, t, MICROSACCADE_BLINK_QUIET_S)) * 0.001
    assert micro.size / open_s == pytest.approx(SynthOptions().microsaccade_rate_hz, rel=0.04)


def test_the_wait_between_microsaccades_has_a_refractory_shape_and_the_option_mean():
    from usdgaze.synth.curves import MICROSACCADE_INTERVAL_STAGES, _micro_wait

    stream = Streams(1, "sh", "c")["microsaccade.time"]
    waits = np.array([_micro_wait(stream, 1.5) for _ in range(20000)])
    assert waits.mean() == pytest.approx(1 / 1.5, rel=0.02)
    cv = waits.std() / waits.mean()
    assert cv == pytest.approx(MICROSACCADE_INTERVAL_STAGES ** -0.5, rel=0.05) and cv < 0.8
    assert np.mean(waits < 0.1) < 0.05  # an exponential wait would give 0.14
    # from a random moment: the steady state's wait, (k + 1) / (2 k) of the mean
    first = np.array([_micro_wait(stream, 1.5, first=True) for _ in range(20000)])
    k = MICROSACCADE_INTERVAL_STAGES
    assert first.mean() == pytest.approx((k + 1) / (2 * k) / 1.5, rel=0.03)


def test_quiet_spans_measure_open_time_and_place_shares_inside_it():
    from usdgaze.synth.curves import MICROSACCADE_BLINK_QUIET_S, _QuietSpans
    from usdgaze.synth.timeline import Blink

    rng = np.random.default_rng(4)
    blinks = [Blink(float(t), float(d), peak=float(p)) for t, d, p in zip(
        np.sort(rng.uniform(0, 20, 30)), rng.uniform(0.08, 0.3, 30), rng.choice([1.0, 0.7], 30))]
    q = _QuietSpans(blinks)
    grid = np.arange(-1.0, 22.0, 1e-4)
    quiet = np.zeros(grid.size, dtype=bool)
    for b in blinks:  # the lost pupil from the waveform itself, widened
        from usdgaze.synth.blink import blink_waveform
        u = (grid - b.t_onset) / b.lid_duration_s
        lost = blink_waveform(u, b.peak) >= 0.5
        if lost.any():
            a, z = grid[lost][[0, -1]]
            quiet |= (grid >= a - MICROSACCADE_BLINK_QUIET_S) & (grid <= z + MICROSACCADE_BLINK_QUIET_S)
    assert len(q.starts) < len(blinks)  # overlapping spans merged
    for a, b in rng.uniform(-1, 21, (50, 2)):
        a, b = min(a, b), max(a, b)
        inside = (grid >= a) & (grid < b)
        assert q.open_s(a, b) == pytest.approx(np.sum(inside & ~quiet) * 1e-4, abs=2e-3)
        for share in (0.0, 0.3, 0.9):
            t = q.at_share(a, b, share)
            assert a <= t <= b
            assert q.open_s(a, t) == pytest.approx(share * q.open_s(a, b), abs=1e-9)
            # never inside a span, unless the open time before it ends there (at b)
            assert q.open_from(t) == t or share == 0.0 or t == b
    assert q.open_from(q.starts[0] + 1e-3) == q.ends[0]


@pytest.mark.parametrize("name", ["talking", "listening"])
def test_a_hold_lets_go_smoothly_when_its_sequence_ends(name):
    # a drift peak and a microsaccade outward at the end of an aversion (or inward at the
    # end of mutual gaze) are held on the sequence's side; 0.8.0 let go at the next
    # sequence's start at once (listening seed 3: a step of 0.166 deg)
    motion = synthesize(load_builtin(name), 600.0, Streams(3, "sh", "c"))
    starts = np.array([s.t_start for s in motion.timeline.sequences[1:]])
    t = (starts[:, None] + np.arange(-3, 1)[None, :] * 1e-4).ravel()
    off = motion.offset(t).reshape(2, starts.size, 4)
    step = np.hypot(*np.diff(off, axis=2))  # the last one: onto the next sequence's start
    assert step.max() < 0.005  # drift, and the next saccade at its onset (0.1 ms: 0.001)


def test_no_eye_passes_700_deg_per_s_in_a_gaze_shift_with_a_blink(tmp_path):
    # happy seed 3 (sh003, 500 s at 24 fps): a 29.6 deg shift came with a blink and the right
    # eye, with the blink's nasal-down turn on top, turned at 709 deg/s between written
    # samples (GZ008); such shifts now get a lower peak limit (decision 047)
    from usdgaze.generate import generate_to_file
    from usdgaze.shot import FrameRate, ShotSpec
    from usdgaze.usd.gaze_data import read_gaze
    from usdgaze.validate.rules import apply_rules

    spec = ShotSpec(shot="sh003", character="Character", seed=3, emotion="happy",
                    model=load_builtin("happy"), frame_start=1, frame_end=12000,
                    fps=FrameRate.parse("24"))
    shot = generate_to_file(spec, tmp_path / "sh003.usda")
    assert apply_rules(read_gaze(tmp_path / "sh003.usda")) == []
    t = np.arange(494.5, 495.0, 0.0005)  # the shift with the blink, at 2 kHz
    c = shot.motion.evaluate(t)
    assert any(abs(b.t_onset - 494.73) < 0.01 for b in shot.motion.timeline.blinks)
    speed = np.hypot(np.diff(c.yaw_deg, axis=1), np.diff(c.pitch_deg, axis=1)) / 0.0005
    assert 500.0 < speed.max() < 700.0


def test_gaze_evoked_blinks_get_the_same_care_as_spontaneous_ones():
    # the evoked blinks come after the moves are built; the moves are built again around
    # the blinks kept (a review of decision 047: with --gaze-blink 10 an eye reached 726
    # deg/s at 2 kHz and 56 of 312 microsaccades started beside a lost pupil)
    from usdgaze.synth.curves import MICROSACCADE_BLINK_QUIET_S

    options = SynthOptions(gaze_blink_deg=10.0)
    motion = synthesize(load_builtin("happy"), 300.0, Streams(3, "sh", "c"), options)
    assert sum(1 for b in motion.timeline.blinks if b.classes.get("evoked")) > 50
    t = np.arange(0.0, 300.0, 0.0005)
    c = motion.evaluate(t)
    assert (np.hypot(np.diff(c.yaw_deg, axis=1), np.diff(c.pitch_deg, axis=1)) / 0.0005).max() < 700
    grid = np.arange(0.0, 300.0, 0.001)
    micro = motion._move_onsets[~motion._move_is_gaze]
    micro = micro[micro < grid[-1]]
    quiet = _quiet_mask(motion, grid, MICROSACCADE_BLINK_QUIET_S - 0.002)
    assert micro.size > 100 and not quiet[np.searchsorted(grid, micro)].any()
    # the shifts are the same ones, in the same order: the moves' streams start afresh
    plain = synthesize(load_builtin("happy"), 300.0, Streams(3, "sh", "c"))
    assert np.array_equal(motion._move_onsets[motion._move_is_gaze],
                          plain._move_onsets[plain._move_is_gaze])


def test_without_visible_blinks_no_time_is_kept_from_microsaccades():
    # blink_scale 0: the lids never cover the pupil, so no quiet span (review of 047)
    motion = synthesize(load_builtin("talking"), 120.0, Streams(1, "sh", "c"),
                        SynthOptions(blink_scale=0.0))
    assert motion.timeline.blinks and motion._quiet.starts == []
    assert motion.blink_eyes(np.arange(0.0, 120.0, 0.01)).max() == 0.0
