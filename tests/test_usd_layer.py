"""The written layer, read back through pxr: the USD contract of docs/design.md."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from usdgaze.errors import UsageError, WriteError
from usdgaze.generate import generate_to_file
from usdgaze.model.builtin import load_builtin
from usdgaze.shot import FrameRate, ShotSpec
from usdgaze.synth.curves import SynthOptions
from usdgaze.usd.contract import BLINK, PITCH, PROVENANCE_KEYS, STATE, YAW, samples_sha256
from usdgaze.usd.reader import read_gaze_layer


def a_spec(**overrides) -> ShotSpec:
    fields = dict(shot="sh010", character="hero", seed=7, emotion="sad",
                  model=load_builtin("sad"), frame_start=1001, frame_end=1240,
                  fps=FrameRate.parse("24"), options=SynthOptions())
    fields.update(overrides)
    return ShotSpec(**fields)


@pytest.fixture
def a_layer(tmp_path):
    path = tmp_path / "sh010_gaze.usda"
    result = generate_to_file(a_spec(), path)
    return path, result


def test_the_layer_metadata_follows_the_contract(a_layer):
    path, _ = a_layer
    layer = Sdf.Layer.FindOrOpen(str(path))
    assert layer.defaultPrim == "hero"
    assert layer.timeCodesPerSecond == 24 and layer.framesPerSecond == 24
    assert (layer.startTimeCode, layer.endTimeCode) == (1001, 1240)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/hero")


def test_the_provenance_has_every_key_with_its_type(a_layer):
    path, _ = a_layer
    data = Sdf.Layer.FindOrOpen(str(path)).customLayerData["usdgaze"]
    for key, kind in PROVENANCE_KEYS.items():
        assert isinstance(data[key], kind), key
    assert data["seed"] == 7 and data["emotion"] == "sad" and data["shot"] == "sh010"
    assert (data["frameStart"], data["frameEnd"], data["fps"]) == (1001, 1240, "24")
    assert data["models"] == {"sad": load_builtin("sad").sha256}
    assert data["usdVersion"] == ".".join(map(str, Usd.GetVersion()))
    assert data["numpyVersion"] == np.__version__
    assert data["options"]["initialState"] == "" and data["options"]["interocularMm"] == 63


def test_no_clock_host_or_user_leaks_into_the_file(a_layer):
    import getpass
    import socket

    path, _ = a_layer
    text = path.read_text()
    for leak in (socket.gethostname(), getpass.getuser(), str(path.parent)):
        assert leak not in text
    import re

    assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", text)  # no date or clock
    assert not any("time" in key.lower() or "date" in key.lower()
                   for key in Sdf.Layer.FindOrOpen(str(path)).customLayerData["usdgaze"])


def test_each_eye_prim_carries_the_same_provenance_in_custom_data(a_layer):
    path, _ = a_layer
    stage = Usd.Stage.Open(str(path))
    layer_data = stage.GetRootLayer().customLayerData["usdgaze"]
    for name in ("Eye_L", "Eye_R"):
        prim = stage.GetPrimAtPath(f"/hero/Head/{name}")
        assert prim.GetCustomDataByKey("usdgaze") == layer_data


def test_the_samples_read_back_equal_the_curves_in_memory(a_layer):
    path, result = a_layer
    read = read_gaze_layer(path)
    assert read.eye_paths == {"left": "/hero/Head/Eye_L", "right": "/hero/Head/Eye_R"}
    c = result.curves
    for i, side in enumerate(("left", "right")):
        ch = read.channels[side]
        np.testing.assert_array_equal(ch[YAW][0], result.time_codes)
        np.testing.assert_array_equal(ch[YAW][1], c.yaw_deg[i].astype(np.float32))
        np.testing.assert_array_equal(ch[PITCH][1], c.pitch_deg[i].astype(np.float32))
        np.testing.assert_array_equal(ch[BLINK][1], c.blink_eyes[i].astype(np.float32))
    stage = Usd.Stage.Open(str(path))
    attr = stage.GetPrimAtPath("/hero/Head/Eye_L").GetAttribute(YAW)
    k = len(result.time_codes) // 2
    assert attr.Get(float(result.time_codes[k])) == pytest.approx(float(c.yaw_deg[0, k]), abs=1e-5)


def test_the_recorded_samples_sha256_matches_the_samples_in_the_file(a_layer):
    path, _ = a_layer
    read = read_gaze_layer(path)
    assert samples_sha256(read.eyes()) == read.provenance["samplesSha256"]


def test_every_frame_is_sampled_plus_sub_frame_samples_at_saccades(a_layer):
    path, result = a_layer
    times = read_gaze_layer(path).channels["left"][YAW][0]
    frames = np.arange(1001, 1241)
    assert np.isin(frames, times).all()
    sub = times[times != np.round(times)]
    assert sub.size > 0
    onsets = [1001 + on * 24 for on, _, _ in result.motion.saccades() if on * 24 < 239]
    for onset in onsets:
        if abs(onset - round(onset)) > 0.001:
            assert np.min(np.abs(sub - onset)) < 0.001
    assert np.all(np.diff(times) > 0)


def test_the_eye_rotation_turns_the_eye_where_yaw_and_pitch_say(a_layer):
    path, result = a_layer
    stage = Usd.Stage.Open(str(path))
    read = read_gaze_layer(path)
    cache = UsdGeom.XformCache()
    for side, name in (("left", "Eye_L"), ("right", "Eye_R")):
        prim = stage.GetPrimAtPath(f"/hero/Head/{name}")
        times, yaws = read.channels[side][YAW]
        pitches = read.channels[side][PITCH][1]
        for k in range(0, len(times), 23):
            cache.SetTime(Usd.TimeCode(times[k]))
            forward = cache.GetLocalToWorldTransform(prim).TransformDir(Gf.Vec3d(0, 0, 1))
            forward = forward.GetNormalized()
            y, p = math.radians(yaws[k]), math.radians(pitches[k])
            expected = (math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p))
            assert tuple(forward) == pytest.approx(expected, abs=1e-5)


def test_the_default_character_has_a_head_and_two_eyes_with_iris_and_pupil(a_layer):
    path, _ = a_layer
    stage = Usd.Stage.Open(str(path))
    for p in ("/hero/Head/Skull", "/hero/Head/Eye_L/Eyeball", "/hero/Head/Eye_L/Iris",
              "/hero/Head/Eye_L/Pupil", "/hero/Head/Eye_R/Pupil"):
        assert stage.GetPrimAtPath(p).IsA(UsdGeom.Gprim), p
    left = UsdGeom.Xformable(stage.GetPrimAtPath("/hero/Head/Eye_L"))
    assert left.ComputeLocalToWorldTransform(1001).ExtractTranslation()[0] > 0  # left is +X
    assert stage.GetPrimAtPath("/hero/Head/Eye_L").GetAttribute("usdgaze:side").Get() == "left"
    states = set(stage.GetPrimAtPath("/hero/Head/Eye_R").GetAttribute(STATE).GetTimeSamples())
    assert states


def test_the_same_inputs_give_a_byte_identical_file(tmp_path):
    for ext in (".usda", ".usdc"):
        a, b = tmp_path / f"a{ext}", tmp_path / f"b{ext}"
        generate_to_file(a_spec(), a)
        generate_to_file(a_spec(), b)
        assert a.read_bytes() == b.read_bytes()


def test_a_different_seed_changes_the_curves(tmp_path):
    one = generate_to_file(a_spec(seed=7), tmp_path / "a.usda").curves
    two = generate_to_file(a_spec(seed=8), tmp_path / "b.usda").curves
    assert not np.array_equal(one.yaw_deg[:, :240], two.yaw_deg[:, :240])


def test_adding_a_character_does_not_change_the_first_ones_curves(tmp_path):
    from usdgaze.shot import synthesize_shot

    alone = synthesize_shot(a_spec(character="hero"))
    synthesize_shot(a_spec(character="sidekick"))
    again = synthesize_shot(a_spec(character="hero"))
    other = synthesize_shot(a_spec(character="sidekick"))
    np.testing.assert_array_equal(alone.curves.yaw_deg, again.curves.yaw_deg)
    assert not np.array_equal(alone.curves.yaw_deg[:, :200], other.curves.yaw_deg[:, :200])


@pytest.mark.parametrize("fps", ["24", "25", "30", "48", "60", "24000/1001", "29.97"])
def test_any_frame_rate_gets_every_frame_and_matching_time_metadata(tmp_path, fps):
    path = tmp_path / "shot.usdc"
    generate_to_file(a_spec(fps=FrameRate.parse(fps), frame_end=1100), path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    assert layer.timeCodesPerSecond == pytest.approx(float(FrameRate.parse(fps).value))
    assert layer.framesPerSecond == layer.timeCodesPerSecond
    read = read_gaze_layer(path)
    assert np.isin(np.arange(1001, 1101), read.channels["right"][YAW][0]).all()
    assert read.provenance["fps"] == fps


def test_an_unknown_output_extension_is_refused_before_any_work(tmp_path):
    with pytest.raises(UsageError, match="extension"):
        generate_to_file(a_spec(), tmp_path / "shot.abc")
    assert list(tmp_path.iterdir()) == []


def test_an_output_in_a_folder_that_cannot_take_files_fails_cleanly():
    # /proc refuses new files even to root: a real write failure, not a simulated one.
    with pytest.raises(WriteError, match="cannot write"):
        generate_to_file(a_spec(), "/proc/usdgaze_shot.usda")


def test_an_output_in_a_missing_folder_is_refused(tmp_path):
    with pytest.raises(WriteError, match="does not exist"):
        generate_to_file(a_spec(), tmp_path / "no" / "shot.usda")
    assert list(tmp_path.iterdir()) == []


def test_writing_over_an_existing_layer_replaces_it_whole(tmp_path):
    target = tmp_path / "shot.usda"
    target.write_text("old")
    generate_to_file(a_spec(), target)
    assert Sdf.Layer.FindOrOpen(str(target)) is not None
    assert [p.name for p in tmp_path.iterdir()] == ["shot.usda"]


def test_a_rational_rate_samples_the_motion_at_the_exact_frame_times():
    from usdgaze.shot import synthesize_shot

    spec = a_spec(fps=FrameRate.parse("24000/1001"), frame_end=3000)
    result = synthesize_shot(spec)
    frames = result.time_codes == np.round(result.time_codes)
    t_exact = (result.time_codes[frames] - 1001) * 1001 / 24000
    expected = result.motion.evaluate(t_exact)
    np.testing.assert_array_equal(result.curves.yaw_deg[:, frames], expected.yaw_deg)
    # and it is not the 24 fps motion: by frame 3000 the two clocks are 2 s apart
    at24 = synthesize_shot(a_spec(frame_end=3000))
    assert not np.array_equal(at24.curves.yaw_deg[:, -50:], result.curves.yaw_deg[:, -50:])


def test_29_97_means_the_exact_ntsc_rate():
    assert FrameRate.parse("29.97").value == FrameRate.parse("30000/1001").value
    assert FrameRate.parse("23.976").value * 1001 == 24000
    assert FrameRate.parse("25").value == 25


def test_saccade_onsets_and_ends_both_get_sub_frame_samples(tmp_path):
    path = tmp_path / "long.usdc"
    result = generate_to_file(a_spec(frame_end=3400), path)
    times = read_gaze_layer(path).channels["left"][YAW][0]
    checked = {"onset": 0, "end": 0}
    for onset, duration, _ in result.motion.saccades():
        for kind, t in (("onset", onset), ("end", onset + duration)):
            code = round(1001 + t * 24, 3)
            if 1001 < code < 3400 and abs(code - round(code)) > 0.001:
                assert np.min(np.abs(times - code)) < 1e-9, (kind, code)
                checked[kind] += 1
    assert min(checked.values()) >= 10


@pytest.mark.parametrize("frames", [(1001, 1001), (1001, 1002), (-10, 10), (-20, -5)])
def test_tiny_and_negative_frame_ranges_sample_every_frame_and_nothing_outside(tmp_path, frames):
    start, end = frames
    path = tmp_path / "s.usda"
    generate_to_file(a_spec(frame_start=start, frame_end=end), path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    assert (layer.startTimeCode, layer.endTimeCode) == (start, end)
    times = read_gaze_layer(path).channels["left"][YAW][0]
    assert np.isin(np.arange(start, end + 1), times).all()
    assert times.min() == start and times.max() == end


@pytest.mark.parametrize("rigged", [False, True])
def test_a_shot_is_built_in_crate_data_and_exports_the_same_text_and_crate(tmp_path, rigged):
    # decision 035: the anonymous layer a shot is built in holds crate data (a third less
    # memory for its time samples than the text format's data); both exports are the bytes
    # a text-backed layer gives
    from usdgaze.generate import generate_layer

    spec = ShotSpec(shot="sh1", character="Character", seed=2, emotion="happy",
                    model=load_builtin("happy"), frame_start=1, frame_end=48,
                    fps=FrameRate.parse("24"))
    if rigged:
        from tests.rig_assets import xform_asset

        layer, _ = generate_layer(spec, asset=xform_asset(tmp_path / "alice.usda"), rig="xform")
    else:
        layer, _ = generate_layer(spec)
    assert layer.GetFileFormat().formatId == "usdc"
    text = Sdf.Layer.CreateAnonymous(".usda")
    text.TransferContent(layer)
    for ext in ("usda", "usdc"):
        ours, theirs = tmp_path / f"ours.{ext}", tmp_path / f"theirs.{ext}"
        layer.Export(str(ours))
        text.Export(str(theirs))
        assert ours.read_bytes() == theirs.read_bytes(), ext
