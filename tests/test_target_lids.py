"""Look-at targets and lids (issue 7 items 2 and 3; decisions 010 and 011), on real composed
USD stages built with pxr: an animated partner head in a shot stage, the xform test asset."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from tests.rig_assets import skel_asset, xform_asset
from usdgaze.audit import audit_layer
from usdgaze.cli import main
from usdgaze.generate import generate_layer, generate_to_file
from usdgaze.model.builtin import load_builtin
from usdgaze.model.markov import model_from_dict, model_to_dict
from usdgaze.rigs import load_builtin_rig
from usdgaze.shot import FrameRate, ShotSpec, synthesize_shot
from usdgaze.synth.blink import MIN_BLINK_GAP_S
from usdgaze.synth.curves import SynthOptions, synthesize
from usdgaze.synth.lids import upper_lid
from usdgaze.synth.rng import Streams
from usdgaze.usd.contract import UPPER_LID
from usdgaze.validate.data import read_gaze
from usdgaze.validate.rules import apply_rules

FRAMES = (1001, 1048)
EYES = ("/Character/Head/Eye_L", "/Character/Head/Eye_R")
# The partner's head moves across and toward the character (centimetres, Y up).
PATH_CM = {1001: (-30.0, 12.0, 150.0), 1024: (10.0, -6.0, 90.0), 1048: (22.0, 4.0, 60.0)}


def still_model():
    """A model that holds one fixation on the reference for the whole shot: its offset is
    zero when drift and microsaccades are off, so the eyes look exactly at the reference."""
    data = model_to_dict(load_builtin("neutral"))
    fix = data["elements"]["fixation"]
    fix["magnitude_deg"].update(edges=[0.0, 1e-6], initial=[1.0], transitions=[[1.0]])
    fix["duration_s"].update(edges=[3000.0, 3600.0], initial=[1.0], transitions=[[1.0]])
    data["name"] = "still"
    # one resting point per sequence: no fixations hopping inside it (a version-1 model)
    data.pop("fixation_level", None)
    data["version"] = 1
    return model_from_dict(data)


STILL = SynthOptions(initial_state="fixation", drift_rms_deg=0.0, microsaccade_rate_hz=0.0,
                     blink_nasal_deg=0.0, blink_down_deg=0.0)


@pytest.fixture
def models_dir(tmp_path):
    """Where audits find the still model."""
    from usdgaze.io.model_file import write_model

    folder = tmp_path / "models"
    folder.mkdir()
    write_model(still_model(), folder / "still.json")
    return [folder]


def spec(model=None, options=STILL, frames=FRAMES, emotion="neutral", seed=4, shot="sh020"):
    return ShotSpec(shot=shot, character="Character", seed=seed, emotion=emotion,
                    model=model or still_model(), frame_start=frames[0], frame_end=frames[1],
                    fps=FrameRate.parse("24"), options=options)


def partner_stage(path: Path, mpu: float = 0.01, sublayers=(), offset=(0.0, 0.0, 0.0)) -> Path:
    """A shot stage with an animated /Partner/Head (a rotated, translated parent and an
    animated translate on the head), optionally composing other layers."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(FRAMES[0])
    stage.SetEndTimeCode(FRAMES[1])
    for layer in sublayers:
        stage.GetRootLayer().subLayerPaths.append(str(layer))
    partner = UsdGeom.Xform.Define(stage, "/Partner")
    partner.AddTranslateOp().Set(Gf.Vec3d(*offset))
    partner.AddRotateYOp().Set(180.0)  # facing the character; the head is a child of it
    head = UsdGeom.Xform.Define(stage, "/Partner/Head")
    op = head.AddTranslateOp()
    scale = 0.01 / mpu
    for frame, (x, y, z) in PATH_CM.items():
        # under the 180 deg turn, local (-x, y, -z) is world (x, y, z)
        op.Set(Gf.Vec3d(-x * scale, y * scale, -z * scale), frame)
    stage.Save()
    return path


def world_position(stage: Usd.Stage, path: str, time: float) -> np.ndarray:
    return np.array(UsdGeom.XformCache(time).GetLocalToWorldTransform(
        stage.GetPrimAtPath(path)).ExtractTranslation())


def aim_errors_deg(stage: Usd.Stage, eyes, target: str, times) -> np.ndarray:
    """Angle between each composed eye's world forward (+Z) and the direction to the target."""
    out = []
    for t in times:
        cache = UsdGeom.XformCache(t)
        aim = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(target))
                       .ExtractTranslation())
        for eye in eyes:
            m = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(eye))
            forward = np.array(m.TransformDir(Gf.Vec3d(0, 0, 1)))
            to = aim - np.array(m.ExtractTranslation())
            cos = forward @ to / np.linalg.norm(forward) / np.linalg.norm(to)
            out.append(np.degrees(np.arccos(min(1.0, cos))))
    return np.array(out)


def composed(*layers: Path) -> Usd.Stage:
    shot = Sdf.Layer.CreateAnonymous(".usda")
    shot.subLayerPaths = [str(p) for p in layers]
    return Usd.Stage.Open(shot)


def time_codes(stage: Usd.Stage, eye: str) -> list[float]:
    return stage.GetPrimAtPath(eye).GetAttribute("usdgaze:yaw").GetTimeSamples()


# -- look-at target ----------------------------------------------------------------------------


def test_the_eyes_look_at_an_animated_target_in_a_shot_stage(tmp_path):
    shot = partner_stage(tmp_path / "shot.usda")
    gaze = tmp_path / "gaze.usda"
    generate_to_file(spec(), gaze, target="/Partner/Head", target_stage=shot)
    stage = composed(gaze, shot)
    times = time_codes(stage, EYES[0])
    assert any(t != int(t) for t in times) or len(times) == FRAMES[1] - FRAMES[0] + 1
    errors = aim_errors_deg(stage, EYES, "/Partner/Head", times)
    assert errors.max() < 0.01, errors.max()
    # the target really moves: the eyes turn by tens of degrees over the shot
    yaw = stage.GetPrimAtPath(EYES[0]).GetAttribute("usdgaze:yaw")
    assert yaw.Get(FRAMES[1]) - yaw.Get(FRAMES[0]) > 20.0


def test_vergence_distance_follows_the_target(tmp_path):
    shot = partner_stage(tmp_path / "shot.usda")
    gaze = tmp_path / "gaze.usda"
    generate_to_file(spec(), gaze, target="/Partner/Head", target_stage=shot)
    stage = composed(gaze, shot)
    for frame in (1001, 1024, 1048):
        cache = UsdGeom.XformCache(frame)
        rays = []
        for eye in EYES:
            m = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(eye))
            rays.append((np.array(m.ExtractTranslation()),
                         np.array(m.TransformDir(Gf.Vec3d(0, 0, 1)))))
        (p, u), (q, v) = rays
        u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
        # closest points of the two gaze rays: where the eyes converge
        w = p - q
        a, b, c, d, e = u @ u, u @ v, v @ v, u @ w, v @ w
        s, t = (b * e - c * d) / (a * c - b * b), (a * e - b * d) / (a * c - b * b)
        converge = 0.5 * ((p + s * u) + (q + t * v))
        centre = 0.5 * (p + q)
        target = world_position(stage, "/Partner/Head", frame)
        assert np.linalg.norm(converge - centre) == pytest.approx(
            np.linalg.norm(target - centre), rel=0.01)
    # nearer target, more convergence
    left, right = (stage.GetPrimAtPath(e).GetAttribute("usdgaze:yaw") for e in EYES)
    assert right.Get(1048) - left.Get(1048) > right.Get(1001) - left.Get(1001) + 2.0


def test_a_target_in_metres_gives_the_same_gaze_as_in_centimetres(tmp_path):
    cm = partner_stage(tmp_path / "cm.usda")
    m = partner_stage(tmp_path / "m.usda", mpu=1.0)
    a = synthesize_shot(spec(), _target(cm))
    b = synthesize_shot(spec(), _target(m))
    assert np.allclose(a.curves.yaw_deg, b.curves.yaw_deg, atol=1e-9)
    assert np.allclose(a.curves.pitch_deg, b.curves.pitch_deg, atol=1e-9)


def _target(stage_path, prim="/Partner/Head"):
    from usdgaze.usd.target import prepare_target

    return prepare_target(prim, stage_path, None)


def test_saccades_and_micro_movement_ride_on_top_of_the_target(tmp_path):
    shot = partner_stage(tmp_path / "shot.usda")
    model = load_builtin("happy")
    plain = synthesize_shot(spec(model, SynthOptions()))
    looking = synthesize_shot(spec(model, SynthOptions()), _target(shot))
    # the same Markov offset (same streams), now around the moving reference
    assert np.array_equal(plain.curves.offset_deg, looking.curves.offset_deg)
    track = _target(shot).track(looking.time_codes, looking.spec)
    ref_yaw, ref_pitch = track.reference_angles()
    cyclopean = looking.curves.yaw_deg.mean(axis=0)
    inside = np.abs(cyclopean) < 30  # away from the clamp
    # cyclopean yaw = reference + offset (vergence is symmetric to first order)
    assert np.abs(cyclopean - ref_yaw - looking.curves.offset_deg[0])[inside].max() < 0.3
    assert np.abs(looking.curves.offset_deg).max() > 2.0


def test_a_target_on_the_xform_asset_in_a_shot_that_composes_it(tmp_path, models_dir):
    asset = xform_asset(tmp_path / "alice.usda")
    base = Usd.Stage.Open(str(asset))
    head = world_position(base, "/Alice/Head", 1001)
    facing = np.array(UsdGeom.XformCache(1001).GetLocalToWorldTransform(
        base.GetPrimAtPath("/Alice/Head")).TransformDir(Gf.Vec3d(0, 0, 1)))
    facing /= np.linalg.norm(facing)
    # put the partner about 1.2 m in front of Alice's head (scale 2: 60 asset units ~ 1.2 m)
    centre = head + 120.0 * facing
    shot = partner_stage(tmp_path / "shot.usda", sublayers=[asset],
                         offset=tuple(centre - np.array(PATH_CM[1024]) * (1, 1, 1)))
    gaze = tmp_path / "gaze.usda"
    generate_to_file(spec(), gaze, asset=asset, rig="xform", target="/Partner/Head",
                     target_stage=shot)
    stage = composed(gaze, shot)
    eyes = ("/Alice/Head/Eye_L", "/Alice/Head/Eye_R")
    errors = aim_errors_deg(stage, eyes, "/Partner/Head", time_codes(stage, eyes[0]))
    assert errors.max() < 0.01, errors.max()
    prov = Sdf.Layer.FindOrOpen(str(gaze)).customLayerData["usdgaze"]
    assert prov["target"]["head"] == "target-stage" and prov["target"]["source"] == "target-stage"
    assert audit_layer(gaze, models_dir).verdict == "identical"


def test_a_target_in_the_asset_itself(tmp_path, models_dir):
    asset = xform_asset(tmp_path / "alice.usda")
    stage = Usd.Stage.Open(str(asset))
    head = UsdGeom.Xform.Define(stage, "/Alice/Mirror")
    head.AddTranslateOp().Set(Gf.Vec3d(0, 165, 40))
    stage.Save()
    gaze = tmp_path / "gaze.usda"
    generate_to_file(spec(), gaze, asset=asset, rig="xform", target="Mirror")
    prov = Sdf.Layer.FindOrOpen(str(gaze)).customLayerData["usdgaze"]
    assert prov["target"]["prim"] == "/Alice/Mirror" and prov["target"]["source"] == "asset"
    view = composed(gaze, asset)
    eyes = ("/Alice/Head/Eye_L", "/Alice/Head/Eye_R")
    assert aim_errors_deg(view, eyes, "/Alice/Mirror", [1001, 1030]).max() < 0.01
    assert audit_layer(gaze, models_dir).verdict == "identical"


def fails(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return code, err


GEN = ["generate", "--emotion", "happy", "--seed", "3", "--frames", "1001-1048", "--fps", "24",
       "--quiet"]


def test_target_errors_are_one_line_with_their_exit_code(tmp_path, capsys):
    shot = partner_stage(tmp_path / "shot.usda")
    out = tmp_path / "g.usda"
    code, err = fails(capsys, *GEN, "--target", "/Partner/Head", "-o", out)
    assert code == 2 and "--target-stage" in err
    code, err = fails(capsys, *GEN, "--target", "/Partner/Nobody", "--target-stage", shot,
                      "-o", out)
    assert code == 2 and "/Partner/Nobody" in err
    code, err = fails(capsys, *GEN, "--target-stage", shot, "-o", out)
    assert code == 2 and "--target" in err
    bad = tmp_path / "bad.usda"
    bad.write_text("not usd")
    code, err = fails(capsys, *GEN, "--target", "/P", "--target-stage", bad, "-o", out)
    assert code == 4
    code, err = fails(capsys, *GEN, "--target", "/P", "--target-stage", tmp_path / "no.usda",
                      "-o", out)
    assert code == 4
    code, err = fails(capsys, *GEN, "--target", "/Partner/Head", "--target-stage", shot,
                      "--asset", skel_asset(tmp_path / "skel.usda"), "--rig", "arkit", "-o", out)
    assert code == 2 and "xform" in err
    code, err = fails(capsys, *GEN, "--gaze-blink", "-5", "-o", out)
    assert code == 2 and "--gaze-blink" in err
    assert not out.exists() and not list(tmp_path.glob(".g*"))


def test_layers_made_before_lids_and_targets_still_validate_and_audit():
    from tests.test_golden import BASELINE

    assert audit_layer(BASELINE).verdict == "identical"
    assert apply_rules(read_gaze(BASELINE)) == []


def test_validate_render_audit_with_a_target_and_lids(tmp_path, capsys):
    shot = partner_stage(tmp_path / "shot.usda")
    out = tmp_path / "g.usda"
    assert main([*GEN, "--target", "/Partner/Head", "--target-stage", str(shot), "--lids",
                 "follow", "--gaze-blink", "33", "-o", str(out)]) == 0
    assert main(["validate", str(out)]) == 0
    assert main(["render", str(out), "-o", str(tmp_path / "r"), "--frames", "1001-1003",
                 "--size", "128x72"]) == 0
    exrs = sorted((tmp_path / "r").glob("*.exr"))
    assert len(exrs) >= 3
    import OpenEXR

    with OpenEXR.File(str(exrs[0]), separate_channels=True) as f:
        lid = f.channels()["gaze.L.upperLid"].pixels[0, 0]
    layer = Sdf.Layer.FindOrOpen(str(out))
    want = layer.QueryTimeSample(Sdf.Path(EYES[0]).AppendProperty(UPPER_LID), 1001.0)
    assert lid == pytest.approx(want, abs=1e-6)
    assert main(["audit", str(out)]) == 0
    capsys.readouterr()
    # the shot stage changes: the layer can no longer be verified
    stage = Usd.Stage.Open(str(shot))
    UsdGeom.Xformable(stage.GetPrimAtPath("/Partner/Head")).GetOrderedXformOps()[0].Set(
        Gf.Vec3d(0, 0, -99), 1030)
    stage.Save()
    assert main(["audit", str(out)]) == 3
    assert "changed" in capsys.readouterr().out


def test_without_the_new_options_nothing_new_is_recorded(tmp_path):
    gaze = tmp_path / "g.usda"
    generate_to_file(spec(load_builtin("sad"), SynthOptions(), emotion="sad"), gaze)
    prov = Sdf.Layer.FindOrOpen(str(gaze)).customLayerData["usdgaze"]
    assert "target" not in prov
    assert not {"lids", "lidPitchGain", "lidClosedDeg", "gazeBlinkDeg"} & set(prov["options"])
    assert Sdf.Layer.FindOrOpen(str(gaze)).GetAttributeAtPath(
        Sdf.Path(EYES[0]).AppendProperty(UPPER_LID)) is None


# -- upper lid -----------------------------------------------------------------------------------


LIDS = SynthOptions(lids="follow")


def test_the_upper_lid_follows_pitch_and_closes_with_the_blink(tmp_path):
    gaze = tmp_path / "g.usda"
    generate_to_file(spec(load_builtin("happy"), LIDS, frames=(1001, 1480), emotion="happy"),
                     gaze)
    stage = Usd.Stage.Open(str(gaze))
    for eye in EYES:
        prim = stage.GetPrimAtPath(eye)
        lid, pitch, blink = (prim.GetAttribute(f"usdgaze:{n}") for n in ("upperLid", "pitch",
                                                                          "blink"))
        times = lid.GetTimeSamples()
        assert times == pitch.GetTimeSamples()
        lid, pitch, blink = (np.array([a.Get(t) for t in times]) for a in (lid, pitch, blink))
        open_ = blink == 0.0
        assert open_.sum() > 100 and np.ptp(pitch[open_]) > 2.0
        assert np.array_equal(lid[open_], pitch[open_])  # gain 1: the lid moves with the eye
        # the lid closes with the blink itself (decision 032): halfway at 0.5, shut at 1
        assert (blink >= 0.5).any()
        assert np.allclose(lid, (1.0 - blink) * pitch - 50.0 * blink, atol=1e-3)
        partly = (blink > 0) & (blink < 1)
        assert np.all(lid[partly] < np.maximum(pitch[partly], 0) + 1e-4)
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    assert layer.customLayerData["usdgaze"]["options"]["lids"] == "follow"
    assert apply_rules(read_gaze(gaze)) == []
    assert audit_layer(gaze).verdict == "identical"


def test_the_upper_lid_is_in_the_samples_digest(tmp_path):
    gaze = tmp_path / "g.usda"
    generate_to_file(spec(load_builtin("sad"), LIDS, emotion="sad"), gaze)
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    path = Sdf.Path(EYES[1]).AppendProperty(UPPER_LID)
    layer.SetTimeSample(path, 1010.0, layer.QueryTimeSample(path, 1010.0) + 0.5)
    layer.Save()
    rules = {f.rule for f in apply_rules(read_gaze(gaze))}
    assert {"GZ011", "GZ013"} <= rules
    assert audit_layer(gaze).verdict == "different"


def test_a_layer_that_promises_lids_must_have_them(tmp_path):
    gaze = tmp_path / "g.usda"
    generate_to_file(spec(load_builtin("sad"), LIDS, emotion="sad"), gaze)
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    del layer.GetPrimAtPath(EYES[0]).properties[UPPER_LID]
    layer.Save()
    findings = [f for f in apply_rules(read_gaze(gaze)) if f.rule == "GZ013"]
    assert findings and findings[0].message == "missing attribute"
    assert audit_layer(gaze).verdict == "different"


def test_upper_lid_formula():
    o = SynthOptions(lids="follow", lid_pitch_gain=0.8, lid_closed_deg=40.0)
    pitch = np.array([[10.0, 10.0, 10.0, -20.0]] * 2)
    blink = np.array([0.0, 0.25, 0.5, 1.0])
    # the lid closes with the blink (decision 032); layers before 0.4.0: shut from 0.5
    assert np.allclose(upper_lid(pitch, blink, o)[0],
                       [8.0, 0.75 * 8 - 0.25 * 40, 0.5 * 8 - 0.5 * 40, -40])
    from usdgaze.synth.lids import closes_linearly, lid_closure

    assert np.allclose(lid_closure(blink, linear=False), [0.0, 0.5, 1.0, 1.0])
    assert closes_linearly("0.4.0") and closes_linearly("1.0.0") and closes_linearly("")
    assert not closes_linearly("0.3.0") and not closes_linearly("0.1.0")


def test_usdskel_profile_maps_the_lid_follow_to_its_blend_shapes(tmp_path):
    shapes = ["lidUp_L", "lidDown_L", "lidUp_R", "lidDown_R", "blink_L", "blink_R"]
    asset = skel_asset(tmp_path / "alice.usda", blend_shapes=shapes)
    profile = dict(load_builtin_rig("usdskel").data, name="lidrig", channels={
        "left": {"blink": "blink_L", "upperLidUp": "lidUp_L", "upperLidDown": "lidDown_L"},
        "right": {"blink": "blink_R", "upperLidUp": "lidUp_R", "upperLidDown": "lidDown_R"}})
    path = tmp_path / "lidrig.json"
    path.write_text(json.dumps(profile))
    layer, result = generate_layer(spec(load_builtin("happy"), LIDS, emotion="happy",
                                        frames=(1001, 1480)), asset=asset, rig=str(path))
    out = tmp_path / "g.usda"
    layer.Export(str(out))
    from tests.rig_assets import composed as over_asset
    from usdgaze.usd.rigs import ANIM_NAME

    from pxr import UsdSkel

    stage = over_asset(out, asset)
    anim = UsdSkel.AnimQuery  # noqa: F841 - the query comes from the skeleton below
    skel = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Alice/Skel")))
    query = skel.GetAnimQuery()
    assert str(query.GetPrim().GetPath()).endswith(ANIM_NAME)
    order = list(query.GetBlendShapeOrder())
    times = result.time_codes
    w = np.array([list(query.ComputeBlendShapeWeights(t)) for t in times])
    pitch, blink = result.curves.pitch_deg[0], result.curves.blink
    up, down = w[:, order.index("lidUp_L")], w[:, order.index("lidDown_L")]
    open_ = blink == 0
    assert np.allclose(up[open_], np.clip(pitch[open_] / 30, 0, 1), atol=1e-5)  # saturation 30
    assert np.allclose(down[open_], np.clip(-pitch[open_] / 30, 0, 1), atol=1e-5)
    assert down[open_].max() > 0.1
    # the closure is the blink shape's, never the lid-down shape's: the lid-down weight is
    # the pitch-following part only, fading out as the lid closes (decision 032)
    assert np.allclose(down, np.clip(-(1.0 - blink) * pitch / 30, 0, 1), atol=1e-5)
    assert np.all(down[blink >= 0.999] < 1e-3)
    assert np.allclose(w[:, order.index("blink_L")], blink, atol=1e-6)
    assert audit_layer(out).verdict in ("identical",)


def channel_samples(prim, *names: str) -> list[np.ndarray]:
    """Every time sample of the prim's ``usdgaze:NAME`` attributes, on the first's time codes."""
    attrs = [prim.GetAttribute(f"usdgaze:{n}") for n in names]
    times = attrs[0].GetTimeSamples()
    return [np.array([a.Get(t) for t in times]) for a in attrs]


def test_an_incomplete_blink_does_not_shut_the_upper_lid(tmp_path):
    # 0.3.0 shut the lid from blink 0.5, so an incomplete blink (peak 0.6-0.9) looked
    # complete on the lid channel (decision 032)
    gaze = tmp_path / "g.usdc"
    generate_to_file(spec(load_builtin("happy"), LIDS, frames=(1001, 4600), emotion="happy"),
                     gaze)
    stage = Usd.Stage.Open(str(gaze))
    lid, blink = channel_samples(stage.GetPrimAtPath(EYES[0]), "upperLid", "blink")
    edges = np.diff(np.concatenate([[0], (blink > 0).astype(np.int8), [0]]))
    runs = list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))
    incomplete = [(a, b) for a, b in runs if 0.5 <= blink[a:b].max() < 0.95]
    complete = [(a, b) for a, b in runs if blink[a:b].max() >= 0.999]
    assert incomplete and complete
    for a, b in incomplete:
        assert lid[a:b].min() > -50.0 * 0.95 + 1.0  # stops short, as its blink does
    for a, b in complete:
        assert lid[a:b].min() == pytest.approx(-50.0, abs=0.2)


def test_validation_reads_an_upper_lid_by_the_rule_its_version_wrote_it_with(tmp_path):
    import shutil

    # a real layer of usdgaze 0.3.0 with --lids follow: its lid shut at blink 0.5
    old = tmp_path / "old.usda"
    shutil.copy(Path(__file__).parent / "data" / "layer_usdgaze_0.3.0_lids.usda", old)
    assert apply_rules(read_gaze(old)) == []
    old_stage = Usd.Stage.Open(str(old))
    blink, lid = channel_samples(old_stage.GetPrimAtPath("/Golden/Head/Eye_L"), "blink",
                                 "upperLid")
    between = (blink > 0.5) & (blink < 1.0)
    assert between.any() and np.allclose(lid[between], -50.0, atol=1e-3)
    # the same shut-at-0.5 lid in a layer of this version is caught
    new = tmp_path / "new.usda"
    generate_to_file(spec(load_builtin("happy"), LIDS, frames=(1001, 1480), emotion="happy"),
                     new)
    stage = Usd.Stage.Open(str(new))
    for eye in EYES:
        prim = stage.GetPrimAtPath(eye)
        lid_attr, pitch_attr, blink_attr = (prim.GetAttribute(f"usdgaze:{n}")
                                            for n in ("upperLid", "pitch", "blink"))
        for t in lid_attr.GetTimeSamples():
            c = min(1.0, 2.0 * blink_attr.Get(t))
            lid_attr.Set((1.0 - c) * pitch_attr.Get(t) - 50.0 * c, t)
    stage.GetRootLayer().Save()
    found = {f.message for f in apply_rules(read_gaze(new)) if f.attribute == "usdgaze:upperLid"}
    assert "the lid is not where the blink and the pitch put it" in found


def test_the_renderer_draws_the_upper_lid_channel():
    from usdgaze.render.eyes import EyeRenderer, pupil_centroids

    r = EyeRenderer(192, 108)
    look = ({"left": 0.0, "right": 0.0}, {"left": 0.0, "right": 0.0},
            {"left": 0.0, "right": 0.0})
    high = r.render(*look, upper_lid={"left": 15.0, "right": 15.0})
    low = r.render(*look, upper_lid={"left": -20.0, "right": -20.0})
    assert np.abs(high - low).max() > 0.1
    shut = r.render(*look, upper_lid={"left": -50.0, "right": -50.0})
    assert pupil_centroids(shut) == {"left": None, "right": None}
    assert pupil_centroids(high)["left"] is not None


# -- gaze-evoked blinks and the blink's nasal-down turn ----------------------------------------------


def _motion(options, seed=11, model="angry", duration=600.0):
    return synthesize(load_builtin(model), duration, Streams(seed, "sh", "c"), options)


def test_gaze_shifts_above_33_deg_start_a_blink_at_their_onset():
    off = _motion(SynthOptions())
    on = _motion(SynthOptions(gaze_blink_deg=33.0))
    big = [(t, a) for t, _, a in on.saccades() if a > 33.0]
    assert big, "the shot needs gaze shifts above 33 deg"
    # a shift while an earlier shift's blink still moves the lids is covered by that blink
    # (the lids are still closing or opening at its onset); one in the 50 ms after that
    # blink gets none: two blinks need the gap between them
    evoked = [b for b in on.timeline.blinks if b.classes.get("evoked")]
    covered = in_gap = 0
    for onset, _ in big:
        if any(b.t_onset < onset < b.t_onset + b.lid_duration_s for b in evoked):
            covered += 1
            assert on.blink(np.array([onset]))[0] > 0.0, onset
            continue
        if any(b.t_onset < onset < b.t_onset + b.lid_duration_s + MIN_BLINK_GAP_S
               for b in evoked):
            in_gap += 1
            continue
        closure = on.blink(np.linspace(onset, onset + 0.15, 151))
        assert closure.max() > 0.5, onset
    assert covered + in_gap < len(big) / 2 and in_gap <= 1
    # at least some of them are blinks the model alone would not have made
    onsets_on = {b.t_onset for b in on.timeline.blinks}
    assert sum(t in onsets_on for t, _ in big) >= 1
    assert len(on.timeline.blinks) >= len(off.timeline.blinks) - len(big)
    # the gaze shifts are the same ones (the blinks have a stream of their own); the moves
    # are built again around the blinks kept, so a shift with a blink is slower and the
    # microsaccades keep clear of the new blinks (decision 047)
    g_off, g_on = off._move_is_gaze, on._move_is_gaze
    assert np.array_equal(off._move_onsets[g_off], on._move_onsets[g_on])
    same = np.all(off._move_targets[g_off] == on._move_targets[g_on], axis=1)
    assert same.mean() > 0.9
    # (and a shift whose spontaneous blink gave way to an evoked one may be faster)
    assert (on._move_durations[g_on] > off._move_durations[g_off] + 1e-12).any()
    # small shifts evoke nothing
    assert all(b.t_onset not in {s for s, _, a in on.saccades() if a <= 33.0}
               or not b.classes.get("evoked") for b in on.timeline.blinks)


def test_gaze_evoked_blinks_are_recorded_reproducible_and_audited(tmp_path):
    options = SynthOptions(gaze_blink_deg=33.0)
    s = spec(load_builtin("angry"), options, frames=(1001, 2440), emotion="angry", seed=11)
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    generate_to_file(s, a)
    generate_to_file(s, b)
    assert a.read_bytes() == b.read_bytes()
    prov = Sdf.Layer.FindOrOpen(str(a)).customLayerData["usdgaze"]
    assert prov["options"]["gazeBlinkDeg"] == 33.0
    assert audit_layer(a).verdict == "identical"
    assert apply_rules(read_gaze(a)) == []


def test_the_eye_turns_nasal_down_by_1_to_2_deg_while_the_blink_closes():
    turn = _motion(SynthOptions(), model="neutral", duration=60.0)
    still = _motion(SynthOptions(blink_nasal_deg=0.0, blink_down_deg=0.0), model="neutral",
                    duration=60.0)
    for blink in turn.timeline.blinks:  # one away from the oculomotor limits (no clamping)
        t = blink.t_onset + np.linspace(0, blink.lid_duration_s, 41)
        a, b = turn.evaluate(t), still.evaluate(t)
        if blink.t_onset > 0 and np.abs(b.yaw_deg).max() < 30 and np.abs(b.pitch_deg).max() < 15:
            break
    dyaw, dpitch = a.yaw_deg - b.yaw_deg, a.pitch_deg - b.pitch_deg
    # nasal: the left eye (at +X) turns toward -yaw, the right toward +yaw; down: -pitch
    # each eye with its own lid (the right a few ms off the left, issue 15), by this
    # blink's own size, the down turn larger when the eye looks up (decision 030)
    from usdgaze.synth.blink import movement_gaze_scale

    lids, size = a.blink_eyes, turn.blink_movement(t)
    assert np.allclose(dyaw[0], -0.75 * size * lids[0])
    assert np.allclose(dyaw[1], 0.75 * size * lids[1])
    assert np.allclose(dpitch, -1.5 * size * movement_gaze_scale(b.pitch_deg) * lids)
    closed = a.blink.argmax()
    assert a.blink[closed] == pytest.approx(1.0, abs=1e-3)
    scale = movement_gaze_scale(b.pitch_deg[0, closed])
    assert 1.0 <= np.hypot(dyaw[0, closed], dpitch[0, closed] / scale) / size[closed] <= 2.0
    # the turn grows while the lid closes (the first quarter of the blink) and goes back
    closing = t <= blink.t_onset + 0.25 * blink.lid_duration_s
    assert np.all(np.diff(dpitch[0][closing]) <= 1e-12)


def test_a_layer_with_every_new_option_still_matches_old_layers_streams():
    base = synthesize_shot(spec(load_builtin("happy"), SynthOptions(), emotion="happy"))
    lids = synthesize_shot(spec(load_builtin("happy"), replace(SynthOptions(), lids="follow"),
                                emotion="happy"))
    assert np.array_equal(base.curves.yaw_deg, lids.curves.yaw_deg)
    assert np.array_equal(base.curves.blink, lids.curves.blink)
    assert base.curves.upper_lid_deg is None and lids.curves.upper_lid_deg is not None


def test_a_target_drives_the_usdskel_eye_joints(tmp_path, models_dir):
    from pxr import UsdSkel

    asset = skel_asset(tmp_path / "alice.usda")
    base = Usd.Stage.Open(str(asset))
    skel = UsdSkel.Skeleton(base.GetPrimAtPath("/Alice/Skel"))
    joints = [str(j) for j in skel.GetJointsAttr().Get()]
    rest = UsdSkel.ConcatJointTransforms(UsdSkel.Topology(joints),
                                         skel.GetRestTransformsAttr().Get())
    head = rest[joints.index("Root/Head")]
    facing = np.array(head.TransformDir(Gf.Vec3d(0, 0, 1)))
    centre = np.array(head.ExtractTranslation()) + 120.0 * facing / np.linalg.norm(facing)
    shot = partner_stage(tmp_path / "shot.usda", sublayers=[asset],
                         offset=tuple(centre - np.array(PATH_CM[1024])))
    gaze = tmp_path / "gaze.usda"
    generate_to_file(spec(), gaze, asset=asset, rig="usdskel", target="/Partner/Head",
                     target_stage=shot)
    stage = composed(gaze, shot)
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Alice")), Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Alice/Skel")))
    worst = 0.0
    for t in (1001.0, 1013.0, 1024.0, 1036.0, 1048.0):
        skel_space = query.ComputeJointSkelTransforms(t)  # the Skeleton prim sits at the origin
        target = world_position(stage, "/Partner/Head", t)
        for name in ("Root/Head/Eye_L", "Root/Head/Eye_R"):
            m = skel_space[joints.index(name)]
            forward = np.array(m.TransformDir(Gf.Vec3d(0, 0, 1)))
            to = target - np.array(m.ExtractTranslation())
            cos = forward @ to / np.linalg.norm(forward) / np.linalg.norm(to)
            worst = max(worst, float(np.degrees(np.arccos(min(1.0, cos)))))
    assert worst < 0.01, worst
    prov = Sdf.Layer.FindOrOpen(str(gaze)).customLayerData["usdgaze"]
    assert prov["target"]["head"] == "target-stage"
    assert audit_layer(gaze, models_dir).verdict == "identical"
