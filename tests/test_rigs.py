"""Rig profiles and layers over real assets: each mode against a composed stage."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from tests.rig_assets import ARKIT, LIDS, composed, plain_asset, skel_asset, xform_asset
from usdgaze.cli import main
from usdgaze.errors import InputError, UsageError
from usdgaze.rigs import BUILTIN_RIGS, load_builtin_rig, load_profile, mapping
from usdgaze.usd.rigs import ANIM_NAME, GAZE_OP

FRAMES = ["--emotion", "happy", "--seed", "5", "--frames", "1001-1036", "--fps", "24",
          "--quiet"]


def generate(tmp_path: Path, asset: Path, rig: str, *extra: str, name="gaze.usda") -> Path:
    out = tmp_path / name
    assert main(["generate", *FRAMES, "--asset", str(asset), "--rig", rig, *extra,
                 "-o", str(out)]) == 0
    return out


def fails(capsys, *args: str) -> tuple[int, str]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return code, err


def channels(stage: Usd.Stage, path: str):
    prim = stage.GetPrimAtPath(path)
    yaw, pitch, blink = (prim.GetAttribute(f"usdgaze:{n}") for n in ("yaw", "pitch", "blink"))
    times = yaw.GetTimeSamples()
    return (np.array(times), np.array([yaw.Get(t) for t in times]),
            np.array([pitch.Get(t) for t in times]), np.array([blink.Get(t) for t in times]))


def check_specifiers(gaze: Path, asset: Path, own: set[str]) -> None:
    """Every prim the asset has is an over; the layer's only defs are its own new prims."""
    stage = Usd.Stage.Open(str(asset))
    existing = {str(p.GetPath()) for p in stage.TraverseAll()}
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    seen = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: seen.append(p) if p.IsPrimPath() else None)
    assert seen
    for path in seen:
        spec = layer.GetPrimAtPath(path)
        if str(path) in existing:
            assert spec.specifier == Sdf.SpecifierOver, path
        else:
            assert spec.specifier == Sdf.SpecifierDef and path.name in own, path


# -- profiles ---------------------------------------------------------------------------------


def test_builtin_profiles_validate_against_the_schema():
    import jsonschema

    from usdgaze.resources import schemas_dir

    schema = json.loads((schemas_dir() / "rig_profile.schema.json").read_text())
    for name in BUILTIN_RIGS:
        profile = load_builtin_rig(name)
        jsonschema.Draft202012Validator(schema).validate(profile.data)
        assert profile.name == name and profile.mode == name and len(profile.sha256) == 64
    arkit = load_builtin_rig("arkit")
    names = [n for s in ("left", "right") for n in arkit.channels(s).values()]
    assert sorted(names) == sorted(ARKIT)
    mh = load_builtin_rig("metahuman")
    assert (mh.saturation("up"), mh.saturation("down"), mh.saturation("sideways")) == (30, 40, 40)


@pytest.mark.parametrize("edit, key", [
    ({"colour": "red"}, "colour"),
    ({"signs": {"yaw": 2}}, "signs/yaw"),
    ({"neutral": {"up": [0, 1, 0], "facing": [0, 1, 0]}}, "neutral"),
    ({"eyes": {"left": "Head/Eye_L"}}, "eyes"),
    ({"limits_deg": {"yaw": -3}}, "limits_deg/yaw"),
])
def test_a_bad_profile_file_exits_2_naming_file_and_key(tmp_path, capsys, edit, key):
    data = dict(load_builtin_rig("xform").data, name="studio")
    data.update(edit)
    path = tmp_path / "studio_rig.json"
    path.write_text(json.dumps(data))
    asset = xform_asset(tmp_path / "alice.usda")
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", path,
                      "-o", tmp_path / "out.usda")
    assert code == 2 and str(path) in err and key in err
    assert not (tmp_path / "out.usda").exists()


@pytest.mark.parametrize("edit, key", [
    ({"neutral": {"up": [0, 1, 0], "facing": [0, 1, 0]}}, "neutral"),  # a parallel frame
    ({"channels": {"left": {"blink": "eyeBlinkLeft"}, "right": {"blink": "eyeBlinkRight"}}},
     "channels"),  # read only by blend-shape modes
])
def test_validate_refuses_a_profile_generate_would_refuse(tmp_path, capsys, edit, key):
    """The schema alone lets these through; the mode's own checks do not, in either command."""
    data = dict(load_builtin_rig("xform").data, name="studio")
    data.update(edit)
    path = tmp_path / "studio_rig.json"
    path.write_text(json.dumps(data))
    code, err = fails(capsys, "generate", *FRAMES, "--asset", xform_asset(tmp_path / "a.usda"),
                      "--rig", path, "-o", tmp_path / "out.usda")
    assert code == 2 and key in err
    assert main(["validate", str(path)]) == 3
    out = capsys.readouterr().out
    assert "RIG" in out and key in out, out


def test_profiles_load_by_name_or_path(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(dict(load_builtin_rig("usdskel").data, name="mine")))
    assert load_profile(str(path)).source == str(path)
    assert load_profile("usdskel").builtin
    with pytest.raises(UsageError, match="not a built-in rig profile"):
        load_profile("maya")
    path.write_text('{"format": "usdgaze-rig-profile", "format": "x"}')
    with pytest.raises(InputError, match="duplicate key"):
        load_profile(str(path))


def test_an_unknown_rig_name_and_rig_misuse_exit_2(tmp_path, capsys):
    asset = xform_asset(tmp_path / "alice.usda")
    out = tmp_path / "out.usda"
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "maya", "-o", out)
    assert code == 2 and "'maya' is not a built-in rig profile" in err
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "-o", out)
    assert code == 2 and "--rig" in err
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "default", "-o", out)
    assert code == 2 and "default" in err
    code, err = fails(capsys, "generate", *FRAMES, "--rig", "xform", "-o", out)
    assert code == 2 and "--asset" in err
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "xform",
                      "--eyes", "Head/Eye_L", "-o", out)
    assert code == 2 and "LEFT,RIGHT" in err
    assert not out.exists()


def test_an_unreadable_asset_exits_4(tmp_path, capsys):
    bad = tmp_path / "broken.usda"
    bad.write_text("#usda 1.0\nthis is not usd {")
    for asset in (bad, tmp_path / "missing.usda"):
        code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "xform",
                          "-o", tmp_path / "out.usda")
        assert code == 4 and str(asset) in err
    assert not (tmp_path / "out.usda").exists()


# -- mapping ----------------------------------------------------------------------------------


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_angles_match_usd_rotate_ops(order):
    angles = np.random.default_rng(3).uniform(-60, 60, (4, 3))
    m = mapping.matrices_from_euler(angles, order)
    assert np.allclose(mapping.euler_from_matrices(m, order), angles)
    stage = Usd.Stage.CreateInMemory()
    xf = UsdGeom.Xform.Define(stage, "/a")
    getattr(xf, f"AddRotate{order}Op")().Set(Gf.Vec3f(*angles[0]))
    usd = np.array(xf.GetLocalTransformation())[:3, :3].T
    assert np.allclose(usd, m[0], atol=1e-6)
    q = mapping.quat_from_matrices(m)
    assert np.allclose(mapping.quat_to_matrices(q), m)


def test_look_weights_mirror_for_the_subjects_sides():
    sat = {"up": 30.0, "down": 40.0, "sideways": 40.0}
    yaw, pitch = np.array([20.0, -20.0, 80.0]), np.array([15.0, -20.0, -90.0])
    left = mapping.look_weights("left", yaw, pitch, np.zeros(3), sat)
    right = mapping.look_weights("right", yaw, pitch, np.zeros(3), sat)
    # yaw + = toward the subject's left: the left eye looks out, the right eye looks in
    assert np.allclose(left["lookOut"], [0.5, 0, 1]) and np.allclose(left["lookIn"], [0, 0.5, 0])
    assert np.allclose(right["lookIn"], [0.5, 0, 1]) and np.allclose(right["lookOut"], [0, .5, 0])
    assert np.allclose(left["lookLeft"], right["lookLeft"])
    assert np.allclose(left["lookUp"], [0.5, 0, 0]) and np.allclose(left["lookDown"], [0, .5, 1])


# -- xform ------------------------------------------------------------------------------------


def world_forward_error_deg(stage: Usd.Stage, eye_path: str, channel_path: str | None = None):
    """Largest angle between the composed eye's world forward (+Z) and the head-space gaze
    direction of its usdgaze:yaw / pitch mapped through the parent's world transform."""
    eye = stage.GetPrimAtPath(eye_path)
    times, yaw, pitch, _ = channels(stage, channel_path or eye_path)
    dirs = mapping.gaze_directions(yaw, pitch, (0, 1, 0), (0, 0, 1))
    worst = 0.0
    for t, d in zip(times, dirs):
        cache = UsdGeom.XformCache(t)
        world = np.array(cache.GetLocalToWorldTransform(eye))[:3, :3].T
        parent = np.array(cache.GetParentToWorldTransform(eye))[:3, :3].T
        got, want = world @ [0, 0, 1], parent @ d
        cos = got @ want / np.linalg.norm(got) / np.linalg.norm(want)
        worst = max(worst, float(np.degrees(np.arccos(min(1.0, cos)))))
    return worst


def test_xform_rig_adds_a_gaze_op_and_the_world_forward_matches(tmp_path):
    asset = xform_asset(tmp_path / "alice.usda")
    gaze = generate(tmp_path, asset, "xform")
    check_specifiers(gaze, asset, set())
    stage = composed(gaze, asset)
    for name in ("Eye_L", "Eye_R"):
        path = f"/Alice/Head/{name}"
        eye = UsdGeom.Xformable(stage.GetPrimAtPath(path))
        assert [op.GetOpName() for op in eye.GetOrderedXformOps()] == ["xformOp:translate", GAZE_OP]
        assert eye.GetPrim().HasAPI("GazeAPI") or "GazeAPI" in eye.GetPrim().GetAppliedSchemas()
        assert world_forward_error_deg(stage, path) < 1e-4
    # the asset's own transforms stay: the eye is still where the asset put it
    centre = UsdGeom.XformCache(1010).GetLocalToWorldTransform(
        stage.GetPrimAtPath("/Alice/Head/Eye_L")).ExtractTranslation()
    alone = Usd.Stage.Open(str(asset))
    rest = UsdGeom.XformCache(1010).GetLocalToWorldTransform(
        alone.GetPrimAtPath("/Alice/Head/Eye_L")).ExtractTranslation()
    assert (centre - rest).GetLength() < 1e-6 and rest.GetLength() > 100
    _, yaw, _, _ = channels(stage, "/Alice/Head/Eye_L")
    assert np.ptp(yaw) > 1.0  # the gaze moves


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YXZ", "XZY"])
def test_xform_rig_drives_the_eyes_own_rotate_op_of_any_order(tmp_path, order):
    asset = xform_asset(tmp_path / "alice.usda", eye_rotate=order)
    gaze = generate(tmp_path, asset, "xform")
    stage = composed(gaze, asset)
    eye = UsdGeom.Xformable(stage.GetPrimAtPath("/Alice/Head/Eye_L"))
    ops = [op.GetOpName() for op in eye.GetOrderedXformOps()]
    assert ops == ["xformOp:translate", f"xformOp:rotate{order}", "xformOp:scale"]
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    assert layer.GetAttributeAtPath(f"/Alice/Head/Eye_L.xformOp:rotate{order}") is not None
    assert layer.GetAttributeAtPath("/Alice/Head/Eye_L.xformOpOrder") is None  # the asset's
    for name in ("Eye_L", "Eye_R"):
        assert world_forward_error_deg(stage, f"/Alice/Head/{name}") < 1e-4


def test_xform_eyes_under_different_parents_keep_channels_on_scopes(tmp_path):
    asset = xform_asset(tmp_path / "alice.usda", eye_parents_differ=True)
    gaze = generate(tmp_path, asset, "xform", "--eyes",
                    "Head/Socket_L/Eye_L,/Alice/Head/Socket_R/Eye_R")
    check_specifiers(gaze, asset, {"usdgaze_L", "usdgaze_R"})
    stage = composed(gaze, asset)
    assert world_forward_error_deg(stage, "/Alice/Head/Socket_L/Eye_L", "/Alice/usdgaze_L") < 1e-4
    assert world_forward_error_deg(stage, "/Alice/Head/Socket_R/Eye_R", "/Alice/usdgaze_R") < 1e-4


def test_a_missing_eye_prim_exits_2_naming_it(tmp_path, capsys):
    asset = xform_asset(tmp_path / "alice.usda")
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "xform",
                      "--eyes", "Head/Eye_L,Head/EyeRight", "-o", tmp_path / "o.usda")
    assert code == 2 and "/Alice/Head/EyeRight" in err
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "xform",
                      "--eyes", "Head/Eye_L,Head/Eye_L", "-o", tmp_path / "o.usda")
    assert code == 2 and "same prim" in err
    assert not (tmp_path / "o.usda").exists()


# -- usdskel ----------------------------------------------------------------------------------


def skel_query(stage: Usd.Stage):
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Alice"))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Alice/Skel")))
    assert query.GetAnimQuery().GetPrim().GetPath() == f"/Alice/{ANIM_NAME}"
    return query


def test_usdskel_rig_animates_the_eye_joints_only(tmp_path):
    asset = skel_asset(tmp_path / "alice.usda")
    gaze = generate(tmp_path, asset, "usdskel")
    check_specifiers(gaze, asset, {"usdgaze_L", "usdgaze_R", ANIM_NAME})
    stage = composed(gaze, asset)
    query = skel_query(stage)
    anim = query.GetAnimQuery()
    assert list(anim.GetJointOrder()) == ["Root/Head/Eye_L", "Root/Head/Eye_R"]
    joints = list(query.GetJointOrder())
    rest = UsdSkel.Skeleton(stage.GetPrimAtPath("/Alice/Skel")).GetRestTransformsAttr().Get()
    head = joints.index("Root/Head")
    worst = 0.0
    for side, name in (("left", "Root/Head/Eye_L"), ("right", "Root/Head/Eye_R")):
        times, yaw, pitch, _ = channels(stage, f"/Alice/usdgaze_{side[0].upper()}")
        i = joints.index(name)
        for t, d in zip(times[::3], mapping.gaze_directions(yaw, pitch, (0, 1, 0), (0, 0, 1))[::3]):
            local = query.ComputeJointLocalTransforms(t)
            skel_space = query.ComputeJointSkelTransforms(t)
            for k in (joints.index("Root"), head, joints.index("Root/Jaw")):
                assert Gf.IsClose(local[k], rest[k], 1e-9)  # the rest of the skeleton stays
            assert (local[i].ExtractTranslation() - rest[i].ExtractTranslation()).GetLength() < 1e-5
            eye_fwd = np.array(skel_space[i])[:3, :3].T @ [0, 0, 1]
            want = np.array(skel_space[head])[:3, :3].T @ d
            cos = eye_fwd @ want / np.linalg.norm(eye_fwd) / np.linalg.norm(want)
            worst = max(worst, float(np.degrees(np.arccos(min(1.0, cos)))))
    assert worst < 1e-3


def test_usdskel_lids_as_blend_shapes_from_the_profile(tmp_path):
    asset = skel_asset(tmp_path / "alice.usda")
    profile = dict(load_builtin_rig("usdskel").data, name="lids",
                   channels={"left": {"blink": LIDS[0]}, "right": {"blink": LIDS[1]}})
    path = tmp_path / "lids.json"
    path.write_text(json.dumps(profile))
    gaze = generate(tmp_path, asset, str(path))
    stage = composed(gaze, asset)
    anim = skel_query(stage).GetAnimQuery()
    assert list(anim.GetBlendShapeOrder()) == LIDS
    times, _, _, blink = channels(stage, "/Alice/usdgaze_L")
    got = np.array([list(anim.ComputeBlendShapeWeights(t)) for t in times])
    assert np.allclose(got[:, 0], blink, atol=1e-6) and blink.max() > 0.5


def test_usdskel_missing_joint_or_bound_animation_exits_2(tmp_path, capsys):
    asset = skel_asset(tmp_path / "alice.usda")
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "usdskel",
                      "--eyes", "Eye_L,FACIAL_R_Eye", "-o", tmp_path / "o.usda")
    assert code == 2 and "'FACIAL_R_Eye'" in err
    busy = skel_asset(tmp_path / "busy.usda", animation_source=True)
    code, err = fails(capsys, "generate", *FRAMES, "--asset", busy, "--rig", "usdskel",
                      "-o", tmp_path / "o.usda")
    assert code == 2 and "animationSource" in err
    code, err = fails(capsys, "generate", *FRAMES, "--asset", xform_asset(tmp_path / "x.usda"),
                      "--rig", "usdskel", "-o", tmp_path / "o.usda")
    assert code == 2 and "no Skeleton" in err
    assert not (tmp_path / "o.usda").exists()


# -- arkit / metahuman ------------------------------------------------------------------------


def test_arkit_weights_through_the_anim_query(tmp_path):
    asset = skel_asset(tmp_path / "alice.usda")
    gaze = generate(tmp_path, asset, "arkit")
    check_specifiers(gaze, asset, {"usdgaze_L", "usdgaze_R", ANIM_NAME})
    stage = composed(gaze, asset)
    anim = skel_query(stage).GetAnimQuery()
    order = list(anim.GetBlendShapeOrder())
    assert sorted(order) == sorted(ARKIT) and len(order) == 14
    sat = load_builtin_rig("arkit").saturation
    for side, suffix in (("L", "Left"), ("R", "Right")):
        times, yaw, pitch, blink = channels(stage, f"/Alice/usdgaze_{side}")
        w = np.array([list(anim.ComputeBlendShapeWeights(t)) for t in times])
        col = {n: w[:, order.index(n)] for n in order}
        assert w.min() >= 0 and w.max() <= 1
        nasal = -yaw if side == "L" else yaw  # toward the nose
        assert np.allclose(col[f"eyeLookIn{suffix}"], np.clip(nasal / sat("sideways"), 0, 1),
                           atol=1e-6)
        assert np.allclose(col[f"eyeLookOut{suffix}"], np.clip(-nasal / sat("sideways"), 0, 1),
                           atol=1e-6)
        assert np.allclose(col[f"eyeLookUp{suffix}"], np.clip(pitch / sat("up"), 0, 1), atol=1e-6)
        assert np.allclose(col[f"eyeLookDown{suffix}"], np.clip(-pitch / sat("down"), 0, 1),
                           atol=1e-6)
        assert np.allclose(col[f"eyeBlink{suffix}"], blink, atol=1e-6)
    # the mesh binds the same names, so the skinning query maps every weight
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Alice/Face"))
    assert set(binding.GetBlendShapesAttr().Get()) >= set(order)


def test_arkit_missing_blend_shape_exits_2_naming_it(tmp_path, capsys):
    asset = skel_asset(tmp_path / "alice.usda", blend_shapes=ARKIT[:-1])
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "arkit",
                      "-o", tmp_path / "o.usda")
    assert code == 2 and f"'{ARKIT[-1]}'" in err and not (tmp_path / "o.usda").exists()
    code, err = fails(capsys, "generate", *FRAMES, "--asset", asset, "--rig", "arkit",
                      "--eyes", "a,b", "-o", tmp_path / "o.usda")
    assert code == 2 and "--eyes" in err


def test_metahuman_curves_saturate_at_30_up_40_down_40_sideways(tmp_path):
    asset = plain_asset(tmp_path / "hero.usda")
    gaze = generate(tmp_path, asset, "metahuman")
    check_specifiers(gaze, asset, {"usdgaze_L", "usdgaze_R", "usdgaze_Curves"})
    stage = composed(gaze, asset)
    curves = stage.GetPrimAtPath("/Hero/usdgaze_Curves")
    assert curves.GetTypeName() == "Scope"
    for side in ("L", "R"):
        times, yaw, pitch, blink = channels(stage, f"/Hero/usdgaze_{side}")

        def curve(name):
            attr = curves.GetAttribute(name)
            assert attr.GetTypeName() == Sdf.ValueTypeNames.Float
            return np.array([attr.Get(t) for t in times])

        assert np.allclose(curve(f"eyeLookUp{side}"), np.clip(pitch / 30, 0, 1), atol=1e-6)
        assert np.allclose(curve(f"eyeLookDown{side}"), np.clip(-pitch / 40, 0, 1), atol=1e-6)
        assert np.allclose(curve(f"eyeLookLeft{side}"), np.clip(yaw / 40, 0, 1), atol=1e-6)
        assert np.allclose(curve(f"eyeLookRight{side}"), np.clip(-yaw / 40, 0, 1), atol=1e-6)
        assert np.allclose(curve(f"eyeBlink{side}"), blink, atol=1e-6)
        assert np.allclose(curve(f"eyeWiden{side}"), 0)


# -- validate, render, audit on every mode --------------------------------------------------


MODES = {
    "xform": lambda d: xform_asset(d / "alice.usda", eye_rotate="ZYX"),
    "usdskel": lambda d: skel_asset(d / "alice.usda"),
    "arkit": lambda d: skel_asset(d / "alice.usda"),
    "metahuman": lambda d: plain_asset(d / "hero.usda"),
}


@pytest.mark.parametrize("mode", sorted(MODES))
def test_validate_render_and_audit_work_unchanged(tmp_path, capsys, mode):
    asset = MODES[mode](tmp_path)
    out = tmp_path / "gaze.usdc"
    assert main(["generate", "--emotion", "sad", "--seed", "2", "--frames", "1001-1012",
                 "--fps", "24", "--quiet", "--asset", str(asset), "--rig", mode,
                 "-o", str(out)]) == 0
    assert main(["validate", str(out)]) == 0
    assert main(["render", str(out), "-o", str(tmp_path / "renders"), "--size", "160x90",
                 "--quiet"]) == 0
    assert any((tmp_path / "renders").iterdir())
    capsys.readouterr()
    assert main(["audit", str(out)]) == 0
    assert "identical" in capsys.readouterr().out
    prov = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
    rig = prov["rig"]
    assert rig["profile"] == mode and rig["profileSha256"] == load_builtin_rig(mode).sha256
    assert rig["asset"] == str(asset) and len(rig["assetSha256"]) == 64
    assert prov["options"]["rig"] == mode


def test_audit_of_a_rigged_layer_checks_the_asset_and_the_rig_data(tmp_path, capsys):
    asset = xform_asset(tmp_path / "alice.usda")
    gaze = generate(tmp_path, asset, "xform")
    capsys.readouterr()
    # rig data edited: the channels still match, the rotations do not
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    path = Sdf.Path(f"/Alice/Head/Eye_L.{GAZE_OP}")
    t = layer.ListTimeSamplesForPath(path)[5]
    layer.SetTimeSample(path, t, Gf.Vec3f(20, 20, 0))
    edited = tmp_path / "edited.usda"
    layer.Export(str(edited))
    layer.Reload(force=True)
    assert main(["audit", str(edited)]) == 3
    out = capsys.readouterr().out
    assert "different" in out and GAZE_OP in out
    # the asset changed after generation: unverifiable
    stage = Usd.Stage.Open(str(asset))
    UsdGeom.Xformable(stage.GetPrimAtPath("/Alice/Head")).GetOrderedXformOps()[0].Set(
        Gf.Vec3d(0, 170, 0))
    stage.Save()
    assert main(["audit", str(gaze)]) == 3
    out = capsys.readouterr().out
    assert "unverifiable" in out and "changed" in out
    asset.unlink()
    assert main(["audit", str(gaze)]) == 3
    assert "not found" in capsys.readouterr().out


def test_profile_limits_cap_the_synthesis_and_are_recorded(tmp_path):
    asset = xform_asset(tmp_path / "alice.usda")
    profile = dict(load_builtin_rig("xform").data, name="narrow",
                   limits_deg={"yaw": 5, "pitch_up": 4, "pitch_down": 3})
    path = tmp_path / "narrow.json"
    path.write_text(json.dumps(profile))
    gaze = generate(tmp_path, asset, str(path))
    stage = composed(gaze, asset)
    _, yaw, pitch, _ = channels(stage, "/Alice/Head/Eye_L")
    assert np.abs(yaw).max() <= 5 + 1e-4 and pitch.max() <= 4 + 1e-4 and pitch.min() >= -3 - 1e-4
    opts = Sdf.Layer.FindOrOpen(str(gaze)).customLayerData["usdgaze"]["options"]
    assert (opts["yawLimitDeg"], opts["pitchUpLimitDeg"], opts["pitchDownLimitDeg"]) == (5, 4, 3)
    assert main(["audit", str(gaze)]) == 0
    assert main(["validate", str(gaze)]) == 0


def test_the_function_api_takes_asset_rig_and_eyes(tmp_path):
    from usdgaze.generate import generate_layer, generate_to_file
    from usdgaze.model.builtin import load_builtin
    from usdgaze.shot import FrameRate, ShotSpec

    spec = ShotSpec(shot="sh010", character="Alice", seed=4, emotion="angry",
                    model=load_builtin("angry"), frame_start=1, frame_end=24,
                    fps=FrameRate.parse("24"))
    asset = xform_asset(tmp_path / "alice.usda")
    layer, _ = generate_layer(spec, asset=asset, rig="xform",
                              eyes=("/Alice/Head/Eye_L", "/Alice/Head/Eye_R"))
    assert layer.defaultPrim == "Alice" and layer.GetPrimAtPath("/Alice/Head/Eye_L")
    out = tmp_path / "a.usda"
    generate_to_file(spec, out, asset=asset, rig=load_builtin_rig("xform"))
    again = tmp_path / "b.usda"
    generate_to_file(spec, again, asset=asset, rig="xform")
    assert out.read_bytes() == again.read_bytes()  # reproducible, no wall-clock data


def test_a_key_the_mode_does_not_read_is_refused(tmp_path):
    path = tmp_path / "ark.json"
    path.write_text(json.dumps(dict(load_builtin_rig("arkit").data, name="ark",
                                    eyes={"left": "a", "right": "b"})))
    with pytest.raises(InputError, match=r"ark\.json: eyes: not used by arkit profiles"):
        load_profile(str(path))


@pytest.mark.parametrize("name", BUILTIN_RIGS)
def test_usdgaze_validate_accepts_the_builtin_profiles(name):
    from usdgaze.rigs import BUILTIN_DIR

    assert main(["validate", str(BUILTIN_DIR / f"{name}.json")]) == 0


def test_a_shot_composing_the_gaze_layer_over_the_asset_validates_and_audits(tmp_path, capsys):
    asset = skel_asset(tmp_path / "alice.usda")
    gaze = generate(tmp_path, asset, "usdskel")
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths = [gaze.name, asset.name]
    shot.defaultPrim = "Alice"
    shot.pseudoRoot.SetInfo("upAxis", "Y")
    shot.pseudoRoot.SetInfo("metersPerUnit", 0.01)
    shot.Save()
    assert main(["validate", str(tmp_path / "shot.usda")]) == 0
    capsys.readouterr()
    assert main(["audit", str(tmp_path / "shot.usda")]) == 0
    assert "identical" in capsys.readouterr().out
