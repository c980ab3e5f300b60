"""Emotion control beyond the paper: intensity, modes, timelines, individuality, stylisation."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf

from usdgaze.model.builtin import load_builtin
from usdgaze.model.control import (
    EmotionControl,
    EmotionKey,
    ModelSchedule,
    combine,
    parse_timeline,
)
from usdgaze.model.literature import mean_value, stationary
from usdgaze.model.markov import normalized_rows
from usdgaze.shot import FrameRate, ShotSpec, synthesize_shot
from usdgaze.synth.curves import SynthOptions

SAD, NEUTRAL, HAPPY = load_builtin("sad"), load_builtin("neutral"), load_builtin("happy")
TALKING, LISTENING = load_builtin("talking"), load_builtin("listening")


def down_share(model) -> float:
    """Long-run share of saccades in the three downward sectors (225, 270, 315 degrees)."""
    chain = model.element("saccade", "direction_deg")
    return float(stationary(normalized_rows(chain.transitions))[5:8].sum())


def aversion_s(model) -> float:
    return mean_value(model.element("saccade", "duration_s"))


def at(alpha, emotion=SAD, base=NEUTRAL):
    return combine([base, emotion], [1 - alpha, alpha], "m", emotion.emotion)


def test_intensity_interpolates_from_the_base_and_exaggerates_beyond_the_emotion():
    zero, one = at(0.0), at(1.0)
    np.testing.assert_allclose(zero.transitions, NEUTRAL.transitions, atol=1e-12)
    np.testing.assert_allclose(one.element("saccade", "direction_deg").transitions,
                               SAD.element("saccade", "direction_deg").transitions, atol=1e-12)
    np.testing.assert_allclose(one.element("saccade", "duration_s").edges,
                               SAD.element("saccade", "duration_s").edges, rtol=1e-12)
    shares = [down_share(at(a)) for a in (0.0, 0.5, 1.0, 2.0)]
    assert shares == sorted(shares) and shares[-1] > shares[2] + 0.05
    durations = [aversion_s(at(a)) for a in (0.0, 1.0, 2.0)]
    assert durations == sorted(durations)  # sad aversions last longer, more so exaggerated


def test_a_forbidden_transition_stays_forbidden_at_any_intensity():
    for alpha in (0.0, 0.5, 2.0, 3.0):
        m = at(alpha)
        assert np.all(np.diag(m.transitions) == 0.0)
        for state, names in (("saccade", ("magnitude_deg",)), ("fixation", ("magnitude_deg",))):
            edges = m.element(state, names[0]).edges
            assert np.all(np.diff(edges) > 0)
        assert m.element("saccade", "magnitude_deg").edges[0] >= m.threshold_deg
        assert m.element("fixation", "magnitude_deg").edges[-1] <= m.threshold_deg


def test_a_mode_applies_the_emotions_difference_from_conversation_to_it():
    control = EmotionControl(keys=(EmotionKey(1, "happy", HAPPY),), mode=LISTENING,
                             reference=TALKING)
    happy_listening = control.model_for(control.keys[0], "c")
    # happy is ordinary conversation: as a listener it is the listening model
    np.testing.assert_allclose(happy_listening.transitions, LISTENING.transitions, atol=1e-9)
    np.testing.assert_allclose(happy_listening.element("fixation", "duration_s").edges,
                               LISTENING.element("fixation", "duration_s").edges, rtol=1e-9)
    sad = EmotionControl(keys=(EmotionKey(1, "sad", SAD),), mode=LISTENING, reference=TALKING)
    sad_listening = sad.model_for(sad.keys[0], "c")
    assert down_share(sad_listening) > down_share(LISTENING) + 0.05
    assert aversion_s(sad_listening) > aversion_s(LISTENING)


def test_individuality_is_a_property_of_the_character_not_of_the_shot():
    def model(character, seed=0):
        c = EmotionControl(keys=(EmotionKey(1, "happy", HAPPY),), individuality=0.3,
                           individuality_seed=seed)
        return c.model_for(c.keys[0], character)

    assert model("Ann").sha256 == model("Ann").sha256
    assert model("Ann").sha256 != model("Bob").sha256
    assert model("Ann").sha256 != model("Ann", seed=1).sha256
    assert np.all(np.diag(model("Ann").transitions) == 0.0)


def test_a_timeline_switches_models_with_a_blend_in_between():
    keys = parse_timeline("1:happy,49:sad@2", load_builtin)
    control = EmotionControl(keys=keys, base=NEUTRAL, blend_s=1.0)
    schedule = ModelSchedule.for_shot(control, "c", 24.0, 1)
    assert schedule.at(0.0) is schedule.models[0] is schedule.at(1.49)
    assert schedule.at(2.6) is schedule.models[1]
    middle = schedule.at(2.0)
    assert middle not in schedule.models
    shares = [down_share(schedule.at(t)) for t in (1.0, 1.7, 2.0, 2.3, 3.0)]
    assert shares == sorted(shares)


def spec(frames=(1, 2400), control=None, **options):
    return ShotSpec(shot="sh", character="c", seed=4, emotion="happy", model=HAPPY,
                    frame_start=frames[0], frame_end=frames[1], fps=FrameRate.parse("24"),
                    options=SynthOptions(**options), control=control)


def test_before_a_timeline_change_the_shot_is_the_first_emotions_shot():
    plain = synthesize_shot(spec())
    keys = parse_timeline("1:happy,1201:sad@2", load_builtin)
    changed = synthesize_shot(spec(control=EmotionControl(keys=keys, base=NEUTRAL, blend_s=1.0)))
    switch = (1201 - 1) / 24 - 0.5
    first_new = min(s.t_start for s in changed.motion.timeline.sequences if s.t_start >= switch)
    # a blink drawn after the switch (the new emotion's) may take a hop of the sequence it
    # falls in behind its lid, up to BLINK_SNAP_S before it (decision 029)
    from usdgaze.synth.timeline import BLINK_SNAP_S

    later = [b.t_onset for b in changed.motion.timeline.blinks if b.t_onset >= switch]
    first_new = min([first_new] + [b - BLINK_SNAP_S for b in later[:1]])
    t = np.arange(0.0, 99.0, 1 / 96)
    a, b = plain.motion.evaluate(t), changed.motion.evaluate(t)
    early = t < first_new
    assert early.sum() > 96 * 40
    np.testing.assert_array_equal(a.yaw_deg[:, early], b.yaw_deg[:, early])
    np.testing.assert_array_equal(a.blink[early], b.blink[early])
    assert not np.array_equal(a.yaw_deg[:, ~early], b.yaw_deg[:, ~early])


def test_stylisation_scales_each_layer_on_its_own():
    base = synthesize_shot(spec())
    still = synthesize_shot(spec(saccade_scale=0.0))
    assert np.abs(base.curves.offset_deg).max() > 5.0
    assert np.abs(still.curves.offset_deg).max() < 1.5  # micro-movement only
    no_micro = synthesize_shot(spec(micro_scale=0.0))
    # between moves the gaze holds perfectly still without drift
    m = no_micro.motion
    ends = m._move_onsets + m._move_durations
    gaps = m._move_onsets[1:] - ends[:-1]
    k = int(np.argmax(gaps))  # the longest stretch between two moves
    t = np.linspace(ends[k] + 0.01, m._move_onsets[k + 1] - 0.01, 50)
    held = no_micro.motion.offset(t)
    assert np.ptp(held, axis=1).max() < 1e-9
    no_blinks = synthesize_shot(spec(blink_scale=0.0))
    assert no_blinks.curves.blink.max() == 0.0 and base.curves.blink.max() == pytest.approx(1.0)
    half = synthesize_shot(spec(blink_scale=0.5))
    assert half.curves.blink.max() == pytest.approx(0.5, abs=1e-6)


def test_min_blinks_guarantees_blinks_in_a_short_shot():
    for seed in range(6):
        s = ShotSpec(shot="sh", character="c", seed=seed, emotion="happy", model=HAPPY,
                     frame_start=1, frame_end=36, fps=FrameRate.parse("24"),
                     options=SynthOptions(min_blinks=3))
        onsets = [b.t_onset for b in synthesize_shot(s).motion.timeline.blinks
                  if 0.0 <= b.t_onset <= s.duration_s]
        assert len(onsets) >= 3, seed
        lids = sorted(synthesize_shot(s).motion.timeline.blinks, key=lambda b: b.t_onset)
        for a, b in zip(lids, lids[1:]):
            assert b.t_onset >= a.t_onset + a.lid_duration_s  # never two at once


def test_the_cli_records_the_controls_and_audit_regenerates_them(run_usdgaze, tmp_path):
    out = tmp_path / "sh.usda"
    r = run_usdgaze("generate", "--emotion-timeline", "1001:happy,1049:sad@1.5", "--mode",
                    "listening", "--individuality", "0.2", "--saccade-scale", "0.8",
                    "--min-blinks", "2", "--seed", "3", "--frames", "1001-1096", "--fps", "24",
                    "--character", "Ann", "-o", out)
    assert r.code == 0, r.err
    prov = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
    assert prov["emotionTimeline"] == "1001:happy,1049:sad@1.5"
    assert prov["emotionControl"]["mode"] == "listening"
    assert set(prov["models"]) == {"happy", "sad", "neutral", "listening", "talking"}
    assert prov["options"]["saccadeScale"] == pytest.approx(0.8)
    assert run_usdgaze("audit", out).code == 0
    assert run_usdgaze("validate", out).code == 0
    plain = tmp_path / "plain.usda"
    assert run_usdgaze("generate", "--emotion", "sad", "--intensity", "1", "--seed", "3",
                       "--frames", "1-24", "--fps", "24", "-o", plain).code == 0
    assert "emotionControl" not in Sdf.Layer.FindOrOpen(str(plain)).customLayerData["usdgaze"]


@pytest.mark.parametrize("args, expected", [
    (["--intensity", "5"], "--intensity: '5.0' must be a number from 0 to 3"),
    (["--intensity", "x"], "--intensity: 'x' is not a number"),
    (["--emotion-timeline", "1001-sad"], "is not FRAME:EMOTION"),
    (["--emotion-timeline", "1001:sad,1001:happy"], "does not come after"),
    (["--emotion-timeline", "1001:glee"], "glee"),
    (["--mode", "shouting"], "invalid choice"),
    (["--individuality", "2"], "--individuality"),
    (["--blink-scale", "2"], "--blink-scale: '2' must be from 0 to 1"),
    (["--min-blinks", "-1"], "--min-blinks"),
    (["--min-blinks", "100"], "--min-blinks: a 0.958 s shot has room for"),
    (["--blend", "0.3"], "--blend: has no effect without --emotion-timeline"),
    (["--base", "happy"], "--base: has no effect without --intensity"),
    (["--individuality-seed", "3"], "--individuality-seed: has no effect without"),
    (["--eyes", "Eye_L,Eye_R"], "--eyes: name eye prims of an asset"),
    (["--base", "nosuch", "--intensity", "2"], "--base: unknown model 'nosuch'"),
    (["--emotion", "sad", "--emotion-timeline", "1001:happy"], "leave out --emotion"),
])
def test_bad_controls_exit_2_with_one_line(run_usdgaze, tmp_path, args, expected):
    out = tmp_path / "x.usda"
    emotion = [] if "--emotion-timeline" in args else ["--emotion", "sad"]
    r = run_usdgaze("generate", *emotion, "--seed", "1", "--frames", "1001-1024",
                    "--fps", "24", "-o", out, *args)
    assert r.code == 2 and expected in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not out.exists()


def test_manifest_controls_reach_each_shot(run_usdgaze, tmp_path):
    import json

    data = {"version": 1, "output_root": "out", "seed": 2,
            "defaults": {"fps": 24, "frames": "1-48", "emotion": "sad", "intensity": 1.5},
            "shots": [{"name": "a"}, {"name": "b", "emotion_timeline": "1:happy,25:angry",
                                      "mode": "listening", "min_blinks": 2}]}
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps(data))
    assert run_usdgaze("batch", manifest).code == 0
    a = Sdf.Layer.FindOrOpen(str(tmp_path / "out/a/a_Character_gaze.usda")).customLayerData
    b = Sdf.Layer.FindOrOpen(str(tmp_path / "out/b/b_Character_gaze.usda")).customLayerData
    assert a["usdgaze"]["intensity"] == 1.5
    assert b["usdgaze"]["emotionTimeline"] == "1:happy,25:angry"
    assert b["usdgaze"]["options"]["minBlinks"] == 2
    r = run_usdgaze("batch", manifest, "--json")
    assert [s["status"] for s in json.loads(r.out)["shots"]] == ["skipped", "skipped"]


def test_an_input_given_as_the_output_is_refused(run_usdgaze, tmp_path):
    from tests.rig_assets import xform_asset

    asset = xform_asset(tmp_path / "alice.usda")
    before = asset.read_bytes()
    r = run_usdgaze("generate", "--emotion", "sad", "--seed", "1", "--frames", "1-24",
                    "--fps", "24", "--asset", asset, "--rig", "xform", "-o", asset)
    assert r.code == 2 and "is the --asset file" in r.err
    assert asset.read_bytes() == before
