"""What TDs rely on in composed USD (issue 17): strict JSON reports, ``.usd`` files,
the GazeAPI plugin in USD's validation framework, time scales, audits through composition,
the rotations that turn the eyes."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf

EYE_L = "/Character/Head/Eye_L"


def strict_json(text: str):
    """RFC 8259: no NaN / Infinity (Python's json module accepts them by default)."""

    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def a_layer(run_usdgaze, path, *extra):
    assert run_usdgaze("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048",
                       "--fps", "24", "-o", path, "--quiet", *extra).code == 0
    return path


# -- 5: every --json output is strict JSON, in every exit path ---------------------------------


def test_an_audit_report_with_a_missing_channel_is_strict_json(run_usdgaze, tmp_path):
    layer = a_layer(run_usdgaze, tmp_path / "sh010.usda", "--lids", "follow")
    edited = Sdf.Layer.FindOrOpen(str(layer))
    prim = edited.GetPrimAtPath(EYE_L)
    prim.RemoveProperty(prim.properties["usdgaze:upperLid"])
    edited.Save()
    r = run_usdgaze("audit", layer, "--json")
    report = strict_json(r.out)
    assert r.code == 3 and report["verdict"] == "different"
    assert report["first_difference"]["time"] is None  # "no time", not NaN


@pytest.mark.parametrize("args,code", [
    (["audit", "{missing}", "--json"], 4),
    (["audit", "--json"], 2),
    (["audit", "{folder}", "--json"], 4),
    (["validate", "{missing}", "--json"], 4),
    (["validate", "--json", "--bogus", "x.usda"], 2),
    (["batch", "{missing}", "--json"], 4),
    (["batch", "{bad_manifest}", "--json"], 2),
    (["batch", "{bad_manifest}", "--json", "--jobs", "0"], 2),
    (["models", "--json"], 0),
])
def test_every_json_report_parses_strictly_also_on_failures(args, code, run_usdgaze, tmp_path):
    bad = tmp_path / "shots.json"
    bad.write_text('{"version": 1, "shots": [')
    names = {"missing": str(tmp_path / "nope.usda"), "folder": str(tmp_path),
             "bad_manifest": str(bad)}
    r = run_usdgaze(*[a.format(**names) for a in args])
    assert r.code == code
    report = strict_json(r.out)  # exactly one document on stdout
    if code:
        assert report["status"] == "error" and report["exit_code"] == code
        assert report["error"] in r.err  # the same line as on stderr
        assert len(r.err.strip().splitlines()) == 1


def test_a_batch_and_a_validation_report_are_strict_json(run_usdgaze, tmp_path):
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "defaults": {
        "fps": 24, "emotion": "happy", "frames": "1001-1012"},
        "shots": [{"name": "sh010", "seed": 1}]}))
    r = run_usdgaze("batch", manifest, "--json", "--quiet")
    assert r.code == 0 and strict_json(r.out)["shots"][0]["status"] in ("generated", "skipped")
    layer = a_layer(run_usdgaze, tmp_path / "sh020.usda")
    edited = Sdf.Layer.FindOrOpen(str(layer))
    edited.SetTimeSample(Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw"), 1010.0, float("inf"))
    edited.Save()
    r = run_usdgaze("validate", layer, "--json", "--no-usd-validators")
    report = strict_json(r.out)
    assert r.code == 3 and report["status"] == "fail"
    assert any(f["rule"] == "GZ004" for f in report["findings"])


# -- 7: .usd everywhere a layer is written or read ---------------------------------------------


def test_a_usd_output_is_crate_by_default_and_text_on_request(run_usdgaze, tmp_path):
    crate = a_layer(run_usdgaze, tmp_path / "sh010.usd")
    (tmp_path / "text").mkdir()
    text = a_layer(run_usdgaze, tmp_path / "text" / "sh010.usd", "--usd-format", "usda")
    assert crate.read_bytes()[:8] == b"PXR-USDC"
    assert text.read_bytes().startswith(b"#usda 1.0")
    # the same shot, the same samples: only the encoding differs
    a, b = Sdf.Layer.FindOrOpen(str(crate)), Sdf.Layer.FindOrOpen(str(text))
    yaw = Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw")
    assert a.ListTimeSamplesForPath(yaw) == b.ListTimeSamplesForPath(yaw)
    assert a.customLayerData == b.customLayerData
    for command in (["validate", crate], ["audit", crate], ["audit", text],
                    ["render", crate, "-o", tmp_path / "renders", "--frames", "1001-1002",
                     "--size", "64x36", "--quiet"]):
        r = run_usdgaze(*command)
        assert r.code == 0, (command, r.out, r.err)
    assert len(list((tmp_path / "renders").glob("*.100[12].exr"))) == 2


def test_usd_format_applies_to_usd_outputs_only(run_usdgaze, tmp_path):
    r = run_usdgaze("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1010",
                    "--fps", "24", "-o", tmp_path / "x.usda", "--usd-format", "usdc")
    assert r.code == 2 and "--usd-format" in r.err and not list(tmp_path.iterdir())


def test_a_batch_template_may_write_usd(run_usdgaze, tmp_path):
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out",
                                    "output": "{shot}/{shot}_{character}.usd",
                                    "defaults": {"fps": 24, "emotion": "happy",
                                                 "frames": "1001-1012"},
                                    "shots": [{"name": "sh010", "seed": 1}]}))
    r = run_usdgaze("batch", manifest, "--quiet")
    assert r.code == 0, r.err
    out = tmp_path / "out" / "sh010" / "sh010_Character.usd"
    assert out.read_bytes()[:8] == b"PXR-USDC"
    assert run_usdgaze("audit", out).code == 0
    r = run_usdgaze("batch", manifest, "--json", "--quiet")  # up to date: the .usd is read back
    assert [s["status"] for s in strict_json(r.out)["shots"]] == ["skipped"]


def test_a_manifest_may_ask_for_text_usd_and_a_change_of_encoding_regenerates(run_usdgaze,
                                                                              tmp_path):
    def manifest(fmt, output="{shot}/{shot}_{character}.usd"):
        path = tmp_path / "shots.json"
        path.write_text(json.dumps({"version": 1, "output_root": "out", "output": output,
                                    "defaults": {"fps": 24, "emotion": "happy",
                                                 "frames": "1001-1012", "usd_format": fmt},
                                    "shots": [{"name": "sh010", "seed": 1}]}))
        return path

    out = tmp_path / "out" / "sh010" / "sh010_Character.usd"
    r = run_usdgaze("batch", manifest("usda"), "--json", "--quiet")
    assert r.code == 0, r.err
    assert out.read_bytes()[:5] == b"#usda"
    assert run_usdgaze("audit", out).code == 0
    text = out.read_bytes()
    r = run_usdgaze("batch", manifest("usda"), "--json", "--quiet")
    assert [s["status"] for s in strict_json(r.out)["shots"]] == ["skipped"]
    r = run_usdgaze("batch", manifest("usdc"), "--json", "--quiet")  # same shot, other bytes
    assert [s["status"] for s in strict_json(r.out)["shots"]] == ["generated"]
    assert out.read_bytes()[:8] == b"PXR-USDC" and out.read_bytes() != text
    # as on the command line: the key applies to .usd outputs only, said before any shot runs
    bad = manifest("usda", "{shot}/{shot}_{character}.usdc")
    r = run_usdgaze("validate", bad)
    assert r.code == 3 and "usd_format: applies to .usd outputs only" in r.out, r.out
    r = run_usdgaze("batch", bad)
    assert r.code == 2 and "shots[0] (sh010)" in r.err and "usd_format" in r.err, r.err
    assert "--usd-format" not in r.err


# -- 6: the README's UsdValidation recipe in a plain Python ------------------------------------


def a_shot_stage(tmp_path, gaze, fps=24.0, name="shot.usda"):
    """A shot layer sublayering a gaze layer, with the metadata USD's validators want."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / name))
    stage.GetRootLayer().subLayerPaths = [str(gaze)]
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Character"))
    stage.SetTimeCodesPerSecond(fps)
    stage.SetStartTimeCode(1001)
    stage.SetEndTimeCode(1048)
    stage.GetRootLayer().Save()
    return tmp_path / name


RECIPE = """
import sys
from pxr import Usd, UsdValidation
if sys.argv[2] == "open-first":
    stage = Usd.Stage.Open(sys.argv[1])
import usdgaze.validate.usd_validators
if sys.argv[2] != "open-first":
    stage = Usd.Stage.Open(sys.argv[1])
context = UsdValidation.ValidationContext(keywords=["usdgaze"])
print(sorted({e.GetName() for e in context.Validate(stage)}))
"""


@pytest.mark.parametrize("order", ["import-first", "open-first"])
def test_the_validation_recipe_needs_no_plugin_path(order, run_usdgaze, tmp_path):
    import os
    import subprocess
    import sys

    shot = a_shot_stage(tmp_path, a_layer(run_usdgaze, tmp_path / "sh010.usda"))
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    proc = subprocess.run([sys.executable, "-c", RECIPE, str(shot), order], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"  # no GZ002, and nothing else either


# -- 3: a shot at another rate than its gaze layer ---------------------------------------------


def test_a_shot_at_another_rate_is_one_error_naming_both_rates_and_the_layer(run_usdgaze,
                                                                             tmp_path):
    gaze = tmp_path / "sh010_gaze.usda"
    assert run_usdgaze("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048",
                       "--fps", "25", "-o", gaze, "--quiet").code == 0
    shot = a_shot_stage(tmp_path, gaze, fps=24.0)
    r = run_usdgaze("validate", shot, "--json", "--no-usd-validators")
    report = strict_json(r.out)
    assert r.code == 3 and report["errors"] == 1, report["findings"]
    (finding,) = report["findings"]
    assert finding["rule"] == "GZ014"
    assert "24" in finding["message"] and "25" in finding["message"]
    assert str(gaze) in finding["message"]
    # at the gaze layer's own rate the same shot is clean
    shot = a_shot_stage(tmp_path, gaze, fps=25.0, name="shot25.usda")
    assert run_usdgaze("validate", shot, "--no-usd-validators").code == 0


# -- 1: audits of shot stages that reference, payload, vary or instance the character ----------


def rigged(folder, rig):
    """A character asset and its rigged gaze layer (generate through the command line)."""
    from tests.rig_assets import skel_asset, xform_asset
    from usdgaze.cli import main

    asset = (xform_asset if rig == "xform" else skel_asset)(folder / "alice.usda")
    eyes = "Head/Eye_L,Head/Eye_R" if rig == "xform" else "Eye_L,Eye_R"
    gaze = folder / "alice_gaze.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048",
                 "--fps", "24", "--asset", str(asset), "--rig", rig, "--eyes", eyes,
                 "-o", str(gaze), "--quiet"]) == 0
    return gaze, asset


@pytest.mark.parametrize("arc", ["reference", "payload", "variant", "instance"])
@pytest.mark.parametrize("rig", ["xform", "usdskel"])
def test_a_shot_that_brings_the_character_in_by_any_arc_audits_identical(rig, arc, tmp_path):
    from tests.rig_assets import shot_with_character
    from usdgaze.audit import audit_layer

    gaze, asset = rigged(tmp_path, rig)
    shot = shot_with_character(tmp_path, gaze, asset, arc)
    result = audit_layer(shot)
    assert result.verdict == "identical", (result.reason, result.first_difference)
    assert result.digest_matches


def test_a_shot_overriding_what_the_gaze_layer_delivers_is_different_at_the_shot_path(
        tmp_path, run_usdgaze):
    from pxr import Gf, Usd

    from tests.rig_assets import shot_with_character

    gaze, asset = rigged(tmp_path, "xform")
    shot = shot_with_character(tmp_path, gaze, asset, "reference")
    stage = Usd.Stage.Open(str(shot))
    op = stage.GetPrimAtPath("/World/Alice_01/Head/Eye_L").GetAttribute("xformOp:rotateXYZ:gaze")
    op.Set(Gf.Vec3f(0, 40, 0), 1020.0)
    stage.GetRootLayer().Save()
    r = run_usdgaze("audit", shot, "--json")
    report = strict_json(r.out)
    assert r.code == 3 and report["verdict"] == "different"
    assert report["first_difference"]["attribute"] == \
        "/World/Alice_01/Head/Eye_L.xformOp:rotateXYZ:gaze"  # the shot's path, not the layer's
    assert "shot.usda" in report["reason"]


# -- 2: the rotation that turns the eyes must agree with the channels --------------------------


def test_an_edited_rotate_op_of_the_default_character_is_different_in_audit(run_usdgaze,
                                                                             tmp_path):
    from pxr import Gf

    layer = a_layer(run_usdgaze, tmp_path / "sh010.usda")
    edited = Sdf.Layer.FindOrOpen(str(layer))
    edited.SetTimeSample(Sdf.Path(EYE_L).AppendProperty("xformOp:rotateXYZ"), 1030.0,
                         Gf.Vec3f(0, 40, 0))
    edited.Save()
    r = run_usdgaze("audit", layer)
    assert r.code == 3 and "different" in r.out
    assert "xformOp:rotateXYZ" in r.out and "1030" in r.out


def test_an_edited_rotate_op_of_the_default_character_is_an_error_in_validate(run_usdgaze,
                                                                               tmp_path):
    from pxr import Gf

    layer = a_layer(run_usdgaze, tmp_path / "sh010.usda")
    assert run_usdgaze("validate", layer).code == 0
    edited = Sdf.Layer.FindOrOpen(str(layer))
    edited.SetTimeSample(Sdf.Path(EYE_L).AppendProperty("xformOp:rotateXYZ"), 1030.0,
                         Gf.Vec3f(0, 40, 0))
    edited.Save()
    r = run_usdgaze("validate", layer, "--json", "--no-usd-validators")
    report = strict_json(r.out)
    assert r.code == 3
    (finding,) = [f for f in report["findings"] if f["rule"] == "GZ015"]
    assert finding["severity"] == "error" and finding["prim"] == EYE_L
    assert finding["time"] == 1030.0 and finding["count"] == 1


def _edit_rig_output(layer, rig):
    """Change one sample of what the rig plays, leaving the usdgaze channels alone."""
    from pxr import Gf, Vt

    if rig == "xform":
        path = Sdf.Path("/Alice/Head/Eye_L.xformOp:rotateXYZ:gaze")
        layer.SetTimeSample(path, 1020.0, Gf.Vec3f(0, 30, 0))
    elif rig == "usdskel":
        path = Sdf.Path("/Alice/usdgaze_EyeAnim.rotations")
        value = list(layer.QueryTimeSample(path, 1020.0))
        layer.SetTimeSample(path, 1020.0, Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0), value[1]]))
    elif rig == "arkit":
        path = Sdf.Path("/Alice/usdgaze_EyeAnim.blendShapeWeights")
        value = list(layer.QueryTimeSample(path, 1020.0))
        value[0] = 1.0 - value[0]
        layer.SetTimeSample(path, 1020.0, Vt.FloatArray(value))
    else:
        layer.SetTimeSample(Sdf.Path("/Hero/usdgaze_Curves.eyeLookUpL"), 1020.0, 0.7)


@pytest.mark.parametrize("rig", ["xform", "usdskel", "arkit", "metahuman"])
def test_a_rig_output_that_disagrees_with_the_channels_is_an_error_alone_and_in_a_shot(
        rig, tmp_path):
    from tests.rig_assets import plain_asset, shot_with_character, skel_asset
    from usdgaze.cli import main
    from usdgaze.validate.data import read_gaze
    from usdgaze.validate.rules import apply_rules

    if rig in ("xform", "usdskel"):
        gaze, asset = rigged(tmp_path, rig)
    else:
        asset = (skel_asset(tmp_path / "alice.usda") if rig == "arkit"
                 else plain_asset(tmp_path / "hero.usda"))
        gaze = tmp_path / "gaze.usda"
        assert main(["generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048",
                     "--fps", "24", "--asset", str(asset), "--rig", rig, "--lids", "follow",
                     "-o", str(gaze), "--quiet"]) == 0
    shot = shot_with_character(tmp_path, gaze, asset, "reference")

    def gz015(path):
        return [f for f in apply_rules(read_gaze(path)) if f.rule == "GZ015"]

    assert gz015(gaze) == [] and gz015(shot) == []
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    _edit_rig_output(layer, rig)
    layer.Save()
    alone, composed = gz015(gaze), gz015(shot)
    assert len(alone) == 1 and len(composed) == 1, (alone, composed)
    assert alone[0].severity == "error" and alone[0].time == 1020.0
    assert composed[0].prim.startswith("/World/Alice_01") or composed[0].prim.startswith(
        "/World/Hero_01")  # named where the shot has it


# -- 4: the asset's own ops, dropped by the gaze layer's copy of their order -------------------


def test_an_op_added_to_the_asset_after_generation_is_a_warning_alone_and_in_a_shot(
        run_usdgaze, tmp_path):
    from pxr import Gf, Usd, UsdGeom

    from tests.rig_assets import shot_with_character

    gaze, asset = rigged(tmp_path, "xform")
    shot = shot_with_character(tmp_path, gaze, asset, "reference")
    for path in (gaze, shot):
        assert run_usdgaze("validate", path, "--strict", "--no-usd-validators").code == 0
    stage = Usd.Stage.Open(str(asset))
    UsdGeom.Xformable(stage.GetPrimAtPath("/Alice/Head/Eye_L")).AddScaleOp().Set(
        Gf.Vec3f(1.1, 1.1, 1.1))
    stage.Save()
    for path, prim in ((gaze, "/Alice/Head/Eye_L"), (shot, "/World/Alice_01/Head/Eye_L")):
        r = run_usdgaze("validate", path, "--json", "--no-usd-validators")
        report = strict_json(r.out)
        assert r.code == 0 and report["errors"] == 0  # a warning: the eyes still turn right
        (finding,) = [f for f in report["findings"] if f["rule"] == "GZ016"]
        assert finding["severity"] == "warning" and finding["prim"] == prim
        assert "xformOp:scale" in finding["message"]
        assert run_usdgaze("validate", path, "--strict", "--no-usd-validators").code == 3


# -- 8: small stumbles ------------------------------------------------------------------------


def test_render_refuses_to_overwrite_another_layers_frames_without_force(run_usdgaze,
                                                                          tmp_path):
    import shutil

    layer = a_layer(run_usdgaze, tmp_path / "sh010_gaze.usda", "--shot", "sh010")
    edited = tmp_path / "edited.usda"
    shutil.copy(layer, edited)
    renders = tmp_path / "renders"
    common = ("-o", renders, "--frames", "1001-1002", "--size", "64x36", "--quiet")
    assert run_usdgaze("render", layer, *common).code == 0
    before = (renders / "sh010.1001.exr").read_bytes()
    assert run_usdgaze("render", layer, *common).code == 0  # the same layer again: a retry
    r = run_usdgaze("render", edited, *common)
    assert r.code == 2 and "sh010_gaze.usda" in r.err and "--force" in r.err
    assert len(r.err.strip().splitlines()) == 1
    assert (renders / "sh010.1001.exr").read_bytes() == before
    assert run_usdgaze("render", edited, *common, "--force").code == 0


def test_inspect_plots_creates_its_folder_and_keeps_whole_headers(run_usdgaze, tmp_path):
    pytest.importorskip("matplotlib", reason="--plots needs the [plots] extra")
    r = run_usdgaze("inspect", "sad", "--plots", tmp_path / "new" / "plots")
    assert r.code == 0, r.err
    assert list((tmp_path / "new" / "plots").glob("*.png"))
    assert "saccade fixation" in r.out


def test_inspect_prints_whole_state_names(run_usdgaze):
    r = run_usdgaze("inspect", "sad")
    header = next(line for line in r.out.splitlines() if line.startswith("states"))
    assert header.split()[1:] == ["saccade", "fixation", "blink"]


def test_generate_says_what_emotion_control_it_used(run_usdgaze, tmp_path):
    base = ("generate", "--seed", "7", "--frames", "1001-1060", "--fps", "24")
    r = run_usdgaze(*base, "--emotion-timeline", "1001:happy,1030:sad@1.5",
                    "-o", tmp_path / "tl.usda")
    assert r.code == 0 and "happy -> sad @ 1.5 from frame 1030" in r.out
    r = run_usdgaze(*base, "--emotion", "sad", "--intensity", "2", "--mode", "listening",
                    "-o", tmp_path / "m.usda")
    assert r.code == 0 and "sad @ 2, listening mode" in r.out


def test_generate_help_keeps_its_examples_on_their_lines_and_every_option_has_help(
        run_usdgaze):
    r = run_usdgaze("generate", "--help")
    lines = r.out.splitlines()
    assert any(line.strip().startswith("--asset alice.usd --rig xform") for line in lines)
    assert not any("--fps 24       --" in line for line in lines)
    text = " ".join(lines)
    assert "--individuality-seed N  " in r.out or "--individuality-seed N\n" in r.out
    after = text.split("--individuality-seed N", 2)[-1].split("--saccade-scale")[0]
    assert "manner" in after


def test_render_says_one_frame(run_usdgaze, tmp_path):
    layer = a_layer(run_usdgaze, tmp_path / "sh010.usda")
    r = run_usdgaze("render", layer, "-o", tmp_path / "r", "--frames", "1001-1001",
                    "--size", "64x36")
    assert r.code == 0 and "wrote 1 frame," in r.out


def test_an_audit_missing_a_fitted_model_says_to_pass_its_folder(run_usdgaze, tmp_path):
    from dataclasses import replace

    from usdgaze.io.model_file import write_model
    from usdgaze.model.builtin import load_builtin

    (tmp_path / "models").mkdir()
    model = load_builtin("sad")
    model = replace(model, provenance={**model.provenance, "fitted": "by us"})
    write_model(model, tmp_path / "models" / "mine.json")
    layer = tmp_path / "m.usda"
    assert run_usdgaze("generate", "--model", tmp_path / "models" / "mine.json", "--seed", "1",
                       "--frames", "1-24", "--fps", "24", "-o", layer, "--quiet").code == 0
    r = run_usdgaze("audit", layer)
    assert r.code == 3 and "unverifiable" in r.out and "--models DIR" in r.out
    assert run_usdgaze("audit", layer, "--models", tmp_path / "models").code == 0


def test_an_audit_names_a_hundredth_of_a_degree_as_such(run_usdgaze, tmp_path):
    layer = a_layer(run_usdgaze, tmp_path / "sh010.usda")
    edited = Sdf.Layer.FindOrOpen(str(layer))
    path = Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw")
    edited.SetTimeSample(path, 1020.0, edited.QueryTimeSample(path, 1020.0) + 0.01)
    edited.Save()
    r = run_usdgaze("audit", layer)
    assert r.code == 3 and "differs by 0.01 " in r.out


def test_a_shot_of_two_characters_validates_and_audits_each_gaze_layer(tmp_path, run_usdgaze):
    from pxr import Usd, UsdGeom

    from usdgaze.cli import main

    for name, seed in (("Ann", "7"), ("Bob", "8")):  # two default characters, own saccades
        assert main(["generate", "--emotion", "sad", "--seed", seed, "--frames", "1001-1048",
                     "--fps", "24", "--character", name, "-o", str(tmp_path / f"{name}.usda"),
                     "--quiet"]) == 0
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    UsdGeom.Xform.Define(stage, "/World")
    for name in ("Ann", "Bob"):
        stage.DefinePrim(f"/World/{name}_01").GetReferences().AddReference(f"{name}.usda")
    stage.SetTimeCodesPerSecond(24)
    stage.GetRootLayer().Save()
    shot = tmp_path / "shot.usda"
    assert run_usdgaze("validate", shot, "--no-usd-validators").code == 0
    assert run_usdgaze("audit", shot).code == 0
    bob = Sdf.Layer.FindOrOpen(str(tmp_path / "Bob.usda"))
    yaw = Sdf.Path("/Bob/Head/Eye_L.usdgaze:yaw")
    bob.SetTimeSample(yaw, 1020.0, bob.QueryTimeSample(yaw, 1020.0) + 1.0)
    bob.Save()
    r = run_usdgaze("audit", shot)
    assert r.code == 3 and "different" in r.out and "Bob.usda" in r.out


def test_a_difference_inside_a_referenced_gaze_layer_is_named_at_the_shot_path(tmp_path):
    from pxr import Gf

    from tests.rig_assets import shot_with_character
    from usdgaze.audit import audit_layer

    gaze, asset = rigged(tmp_path, "xform")
    shot = shot_with_character(tmp_path, gaze, asset, "payload")
    layer = Sdf.Layer.FindOrOpen(str(gaze))
    layer.SetTimeSample(Sdf.Path("/Alice/Head/Eye_R.xformOp:rotateXYZ:gaze"), 1030.0,
                        Gf.Vec3f(0, 20, 0))
    layer.Save()
    result = audit_layer(shot)
    assert result.verdict == "different"
    assert result.first_difference["attribute"] == \
        "/World/Alice_01/Head/Eye_R.xformOp:rotateXYZ:gaze"
    assert result.first_difference["layer_attribute"] == "/Alice/Head/Eye_R.xformOp:rotateXYZ:gaze"
    assert result.first_difference["time"] == 1030.0
