"""Validation: every rule fails on a layer edited to break it, and passes on good ones."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf, Usd, UsdValidation

from usdgaze.generate import generate_to_file
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin
from usdgaze.shot import FrameRate, ShotSpec
from usdgaze.validate.data import read_gaze
from usdgaze.validate.rules import apply_rules, load_rules

EYE_L, EYE_R = "/hero/Head/Eye_L", "/hero/Head/Eye_R"


def a_good_layer(path, emotion="sad", seed=7, frames=(1001, 1072)):
    spec = ShotSpec(shot="sh010", character="hero", seed=seed, emotion=emotion,
                    model=load_builtin(emotion), frame_start=frames[0], frame_end=frames[1],
                    fps=FrameRate.parse("24"))
    generate_to_file(spec, path)
    return path


def rule_ids(path):
    return {f.rule for f in apply_rules(read_gaze(path)) if f.severity in ("error", "warning")}


def edit(path, fn):
    layer = Sdf.Layer.FindOrOpen(str(path))
    fn(layer)
    layer.Save()
    Sdf.Layer.FindOrOpen(str(path)).Reload()


def _sample(layer, prim, attr, time, value):
    layer.SetTimeSample(Sdf.Path(prim).AppendProperty(attr), time, value)


def _flip_state(layer):
    """An edit that only the digest sees: the first state token another valid one (a blink
    sample would also leave the default character's lids behind, GZ015)."""
    path = Sdf.Path(EYE_L).AppendProperty("usdgaze:state")
    first = min(layer.ListTimeSamplesForPath(path))
    token = layer.QueryTimeSample(path, first)
    layer.SetTimeSample(path, first, "fixation" if token != "fixation" else "saccade")


def _remove_prim(layer, path):
    parent = layer.GetPrimAtPath(Sdf.Path(path).GetParentPath())
    del parent.nameChildren[Sdf.Path(path).name]


def _retype(layer, prim, name, type_name):
    spec = layer.GetPrimAtPath(prim)
    del spec.properties[name]
    Sdf.AttributeSpec(spec, name, type_name)


def _set_prov(key, value):
    def fn(layer):
        data = dict(layer.customLayerData)
        prov = dict(data["usdgaze"])
        if value is _DELETE:
            del prov[key]
        else:
            prov[key] = value
        data["usdgaze"] = prov
        layer.customLayerData = data
    return fn


_DELETE = object()


def _lid_off_pitch(layer):
    """An upper lid 5 deg above where the pitch puts it."""
    spec = layer.GetPrimAtPath(EYE_L)
    lid = Sdf.AttributeSpec(spec, "usdgaze:upperLid", Sdf.ValueTypeNames.Float)
    pitch = Sdf.Path(EYE_L).AppendProperty("usdgaze:pitch")
    for t in layer.ListTimeSamplesForPath(pitch):
        layer.SetTimeSample(lid.path, t, layer.QueryTimeSample(pitch, t) + 5.0)

BREAKS = {
    "GZ001": lambda layer: _remove_prim(layer, EYE_R),
    "GZ002": lambda layer: layer.GetPrimAtPath(EYE_L).ClearInfo("apiSchemas"),
    "GZ003": lambda layer: _retype(layer, EYE_L, "usdgaze:blink", Sdf.ValueTypeNames.Double),
    "GZ004": lambda layer: _sample(layer, EYE_L, "usdgaze:pitch", 1010.0, float("nan")),
    "GZ005": lambda layer: _sample(layer, EYE_R, "usdgaze:blink", 1020.0, 1.5),
    "GZ006": lambda layer: layer.EraseTimeSample(Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw"),
                                                 1030.0),
    "GZ007": lambda layer: [_sample(layer, e, a, 1300.0, 0.0) for e in (EYE_L, EYE_R)
                            for a in ("usdgaze:yaw", "usdgaze:pitch", "usdgaze:blink")],
    "GZ008": lambda layer: _sample(layer, EYE_L, "usdgaze:yaw", 1040.0, 35.0),
    "GZ009": lambda layer: [_sample(layer, EYE_R, "usdgaze:yaw", float(t), -20.0)
                            for t in range(1001, 1073)],
    "GZ010": _set_prov("seed", "seven"),
    "GZ011": lambda layer: _flip_state(layer),
    "GZ012": lambda layer: setattr(layer, "timeCodesPerSecond", 12.0),
    "GZ013": _lid_off_pitch,
    "GZ015": lambda layer: _sample(layer, EYE_L, "xformOp:rotateXYZ", 1050.0, (0.0, 40.0, 0.0)),
}


def a_shot(folder, gaze, fps=24.0):
    """A shot layer sublayering the gaze layer, at ``fps`` time codes per second."""
    shot = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
    shot.subLayerPaths.append(gaze.name)
    shot.timeCodesPerSecond = shot.framesPerSecond = fps
    shot.startTimeCode, shot.endTimeCode = 1001, 1072
    shot.Save()
    return folder / "shot.usda"


#: rules about how a shot composes gaze layers: (shot builder, expected clean on a good shot)
def _asset_edited_after_generation(folder, gaze):
    """An xform-rigged layer, then a scale op added to the asset's left eye."""
    from pxr import Gf, UsdGeom

    from tests.rig_assets import composed, xform_asset

    asset = xform_asset(folder / "alice.usda")
    rigged = folder / "alice_gaze.usda"
    spec = ShotSpec(shot="sh010", character="Alice", seed=7, emotion="sad",
                    model=load_builtin("sad"), frame_start=1001, frame_end=1072,
                    fps=FrameRate.parse("24"))
    generate_to_file(spec, rigged, asset=str(asset), rig="xform",
                     eyes=("Head/Eye_L", "Head/Eye_R"))
    stage = Usd.Stage.Open(str(asset))
    UsdGeom.Xformable(stage.GetPrimAtPath("/Alice/Head/Eye_L")).AddScaleOp().Set(
        Gf.Vec3f(1.1, 1.1, 1.1))
    stage.Save()
    shot = composed(rigged, asset).GetRootLayer()
    shot.Export(str(folder / "shot.usda"))
    return folder / "shot.usda"


STAGE_BREAKS = {
    "GZ014": lambda folder, gaze: a_shot(folder, gaze, fps=25.0),
    "GZ016": _asset_edited_after_generation,
}


def test_every_rule_in_the_rules_file_has_a_failing_fixture_here():
    assert {r["id"] for r in load_rules()} == set(BREAKS) | set(STAGE_BREAKS)


@pytest.mark.parametrize("rule", sorted(STAGE_BREAKS))
def test_a_shot_composed_to_break_a_rule_fails_that_rule(rule, tmp_path):
    gaze = a_good_layer(tmp_path / "gaze.usda")
    assert rule_ids(a_shot(tmp_path, gaze)) == set()
    (tmp_path / "shot.usda").unlink()
    assert rule in rule_ids(STAGE_BREAKS[rule](tmp_path, gaze))


@pytest.mark.parametrize("rule", sorted(BREAKS))
def test_a_layer_edited_to_break_a_rule_fails_that_rule(rule, tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    assert rule_ids(path) == set()
    edit(path, BREAKS[rule])
    assert rule in rule_ids(path)


@pytest.mark.parametrize("key,value,expected", [
    ("samplesSha256", "not-a-digest", "not a sha256"),
    ("models", {"sad": "1234"}, "model sha256"),
    ("formatVersion", 99, "unknown format version"),
    ("fps", _DELETE, "missing"),
])
def test_provenance_keys_are_checked_for_presence_type_and_form(key, value, expected, tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    edit(path, _set_prov(key, value))
    messages = [f.message for f in apply_rules(read_gaze(path)) if f.rule == "GZ010"]
    assert any(expected in m for m in messages), messages


@pytest.mark.parametrize("emotion", BUILTIN_NAMES)
@pytest.mark.parametrize("seed", [0, 7, 123456])
def test_layers_from_every_builtin_model_and_several_seeds_validate_clean(emotion, seed, tmp_path):
    path = a_good_layer(tmp_path / "g.usdc", emotion, seed, (1001, 1480))
    assert [f for f in apply_rules(read_gaze(path))] == []


def test_a_token_channel_left_without_samples_is_reported_not_a_crash(tmp_path):
    # found by the property test at 1000 examples: an edited state channel with no samples
    # read back as an empty array, which the allowed-values check took for a list
    path = a_good_layer(tmp_path / "g.usda")

    def clear(layer):
        spec = layer.GetAttributeAtPath(f"{EYE_L}.usdgaze:state")
        spec.ClearInfo("timeSamples")

    edit(path, clear)
    findings = apply_rules(read_gaze(path))  # no exception
    assert all(f.describe() for f in findings)


def test_a_composed_shot_stage_finds_the_provenance_on_the_gaze_sublayer(tmp_path):
    gaze = a_good_layer(tmp_path / "gaze.usda")
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("gaze.usda")
    shot.timeCodesPerSecond = 24
    shot.startTimeCode, shot.endTimeCode = 1001, 1072
    shot.Save()
    data = read_gaze(tmp_path / "shot.usda")
    assert data.mode == "stage" and "gaze.usda" in data.provenance_source
    assert apply_rules(data) == []
    edit(gaze, BREAKS["GZ008"])
    assert "GZ008" in {f.rule for f in apply_rules(read_gaze(tmp_path / "shot.usda"))}


def test_the_rules_run_inside_usds_own_validation_framework(tmp_path):
    import usdgaze.validate.usd_validators  # noqa: F401 - registers the validator

    path = a_good_layer(tmp_path / "g.usda")
    context = UsdValidation.ValidationContext(keywords=["usdgaze"])
    assert list(context.Validate(Usd.Stage.Open(str(path)))) == []
    edit(path, BREAKS["GZ005"])
    errors = {e.GetName(): e for e in context.Validate(Usd.Stage.Open(str(path)))}
    # the range, the edit changed the digest, and the default character's lids no longer
    # show the edited blink
    assert set(errors) == {"GZ005", "GZ011", "GZ015"}
    assert errors["GZ005"].GetType() == UsdValidation.ValidationErrorType.Error
    assert errors["GZ011"].GetType() == UsdValidation.ValidationErrorType.Warn
    assert "usdgaze:blink" in errors["GZ005"].GetMessage()


def test_the_command_reports_in_text_and_json_with_documented_exit_codes(run_usdgaze, tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    r = run_usdgaze("validate", path)
    assert r.code == 0 and "ok" in r.out
    edit(path, BREAKS["GZ011"])  # a warning only
    assert run_usdgaze("validate", path).code == 0
    assert run_usdgaze("validate", path, "--strict").code == 3
    edit(path, BREAKS["GZ005"])
    r = run_usdgaze("validate", path, "--json")
    assert r.code == 3
    report = json.loads(r.out)
    assert report["status"] == "fail" and report["errors"] >= 1
    finding = next(f for f in report["findings"] if f["rule"] == "GZ005")
    assert finding["prim"] == EYE_R and finding["attribute"] == "usdgaze:blink"
    assert finding["time"] == 1020.0 and finding["value"] == 1.5
    assert finding["expected"] == "0 ... 1"


def test_a_finding_reads_the_same_in_the_report_and_in_usds_validation(run_usdgaze, tmp_path):
    import usdgaze.validate.usd_validators  # noqa: F401 - registers the validator

    path = a_good_layer(tmp_path / "g.usda")
    edit(path, BREAKS["GZ005"])
    (f,) = findings(path, "GZ005")
    said = f.describe()
    assert said == (f"{EYE_R} usdgaze:blink: {f.message} "
                    "(time 1020; value 1.5; expected 0 ... 1)")
    assert f"ERROR   GZ005        {said}" in run_usdgaze("validate", path).out.splitlines()
    context = UsdValidation.ValidationContext(keywords=["usdgaze"])
    errors = {e.GetName(): e for e in context.Validate(Usd.Stage.Open(str(path)))}
    assert errors["GZ005"].GetMessage() == f"GZ005 {said}"


@pytest.mark.parametrize("make", ["truncated usdc", "random bytes usda", "empty usda",
                                  "not utf-8 usda"])
def test_unreadable_layers_exit_4_with_one_line(make, run_usdgaze, tmp_path):
    if make == "truncated usdc":
        good = a_good_layer(tmp_path / "g.usdc")
        path = tmp_path / "cut.usdc"
        path.write_bytes(good.read_bytes()[:300])
    elif make == "random bytes usda":
        path = tmp_path / "r.usda"
        path.write_bytes(bytes(range(256)) * 20)
    elif make == "empty usda":
        path = tmp_path / "e.usda"
        path.write_bytes(b"")
    else:
        path = tmp_path / "u.usda"
        path.write_bytes(b'#usda 1.0\n(\n    doc = "\xff\xfe"\n)\n')
    r = run_usdgaze("validate", path)
    assert r.code in (3, 4), r.err
    assert "Traceback" not in r.err
    if r.code == 4:
        assert len(r.err.strip().splitlines()) == 1 and str(path) in r.err


def test_a_layer_without_eyes_is_a_clean_report(run_usdgaze, tmp_path):
    layer = Sdf.Layer.CreateNew(str(tmp_path / "empty.usda"))
    Sdf.CreatePrimInLayer(layer, "/World").specifier = Sdf.SpecifierDef
    layer.Save()
    r = run_usdgaze("validate", tmp_path / "empty.usda")
    assert r.code == 3 and "GZ001" in r.out and "GZ010" in r.out


def test_json_files_are_checked_against_their_schema_by_kind(run_usdgaze, tmp_path):
    from usdgaze.io.model_file import model_json_text

    model = tmp_path / "m.json"
    model.write_text(model_json_text(load_builtin("happy")))
    assert run_usdgaze("validate", model).code == 0
    data = json.loads(model.read_text())
    data["initial"] = [0.5, 0.5, 0.5]
    model.write_text(json.dumps(data))
    r = run_usdgaze("validate", model)
    assert r.code == 3 and "initial" in r.out
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "defaults": {
        "fps": 24, "emotion": "happy", "frames": "1001-1048"}, "shots": [
        {"name": "sh010", "seed": 1, "emotion": "sad"}, {"name": "sh020", "seed": 2}]}))
    assert run_usdgaze("validate", manifest).code == 0
    manifest.write_text(json.dumps({"version": 1, "shots": [{"name": "../x", "seed": -1}]}))
    r = run_usdgaze("validate", manifest, "--json")
    assert r.code == 3 and json.loads(r.out)["kind"] == "manifest"
    other = tmp_path / "o.json"
    other.write_text("{\"hello\": 1}")
    assert run_usdgaze("validate", other).code == 3


def test_a_missing_file_exits_4(run_usdgaze, tmp_path):
    r = run_usdgaze("validate", tmp_path / "nope.usda")
    assert r.code == 4 and "not found" in r.err


def findings(path, rule=None):
    return [f for f in apply_rules(read_gaze(path)) if rule is None or f.rule == rule]


def test_the_findings_name_prim_time_value_and_expectation(tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    edit(path, BREAKS["GZ004"])
    (f,) = findings(path, "GZ004")
    assert (f.prim, f.attribute, f.time) == (EYE_L, "usdgaze:pitch", 1010.0)
    assert f.expected == "a finite number"


@pytest.mark.parametrize("name,make", [
    ("a blocked sample", lambda layer: _sample(layer, EYE_L, "usdgaze:yaw", 1010.0,
                                                Sdf.ValueBlock())),
    ("widened limits", lambda layer: (_set_prov("options", {"yawLimitDeg": 1000.0})(layer),
                                      _sample(layer, EYE_L, "usdgaze:yaw", 1010.0, 150.0))),
    ("an integer intensity", _set_prov("intensity", 1)),
    ("a nonsense fps", _set_prov("fps", "banana")),
    ("an inactive eye", lambda layer: setattr(layer.GetPrimAtPath(EYE_L), "active", False)),
    ("a class eye", lambda layer: setattr(layer.GetPrimAtPath(EYE_R), "specifier",
                                          Sdf.SpecifierClass)),
    ("a deleted state channel", lambda layer: [
        layer.GetPrimAtPath(e).RemoveProperty(layer.GetPrimAtPath(e).attributes["usdgaze:state"])
        for e in (EYE_L, EYE_R)]),
    ("two left eyes", lambda layer: setattr(layer.GetAttributeAtPath(
        EYE_R + ".usdgaze:side"), "default", "left")),
    ("a start time code that moved", lambda layer: setattr(layer, "startTimeCode", 1.0)),
])
def test_edits_that_used_to_slip_through_are_caught(name, make, tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    edit(path, make)
    assert findings(path), name


def test_a_second_broken_eye_pair_in_one_layer_is_checked_too(tmp_path):
    path = a_good_layer(tmp_path / "g.usda")

    def copy_eye(layer):
        Sdf.CopySpec(layer, "/hero", layer, "/villain")
        layer.SetTimeSample("/villain/Head/Eye_L.usdgaze:yaw", 1010.0, float("nan"))

    edit(path, copy_eye)
    assert any(f.prim.startswith("/villain") for f in findings(path, "GZ004"))


def test_a_shot_that_offsets_the_gaze_layer_is_checked_in_its_own_time(tmp_path):
    a_good_layer(tmp_path / "gaze.usda")
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("gaze.usda")
    shot.subLayerOffsets[0] = Sdf.LayerOffset(100.0)
    shot.timeCodesPerSecond = 24
    shot.startTimeCode, shot.endTimeCode = 1101, 1172
    shot.Save()
    assert findings(tmp_path / "shot.usda") == []


def test_text_that_is_not_utf8_inside_samples_is_a_clean_error(run_usdgaze, tmp_path):
    path = a_good_layer(tmp_path / "g.usda")
    text = path.read_text().replace('"fixation"', '"fix\\xffation"', 1)
    path.write_text(text)
    r = run_usdgaze("validate", path)
    assert r.code in (3, 4) and "Traceback" not in r.err


def test_json_reports_are_printed_for_unreadable_files_too(run_usdgaze, tmp_path):
    r = run_usdgaze("validate", tmp_path / "none.usda", "--json")
    assert r.code == 4
    report = json.loads(r.out)
    assert report["status"] == "error" and "not found" in report["error"]


@pytest.mark.parametrize("text", ['{"format": []}', '{"format": {}}',
                                  '{"format": "usdgaze-rig-profile", "version": 1, "name": "x", '
                                  '"mode": "xform", "limits_deg": {"yaw": NaN}}'])
def test_odd_json_files_get_a_report_not_a_traceback(run_usdgaze, tmp_path, text):
    path = tmp_path / "odd.json"
    path.write_text(text)
    r = run_usdgaze("validate", path)
    assert r.code == 3 and "Traceback" not in r.err


def test_a_deeply_nested_layer_is_refused_before_usd_parses_it(run_usdgaze, tmp_path):
    depth = 5000
    path = tmp_path / "deep.usda"
    path.write_text("#usda 1.0\n(\n customLayerData = {\n" + "dictionary a = {\n" * depth
                    + "}\n" * depth + "}\n)\n")
    r = run_usdgaze("validate", path)
    assert r.code == 4 and "nested" in r.err


def test_the_usd_framework_validator_leaves_stages_without_eyes_alone(tmp_path):
    import usdgaze.validate.usd_validators  # noqa: F401

    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/World", "Xform")
    assert list(UsdValidation.ValidationContext(keywords=["usdgaze"]).Validate(stage)) == []


def test_manifests_of_every_format_are_checked_as_batch_would(run_usdgaze, tmp_path):
    (tmp_path / "m.yaml").write_text("version: 1\noutput_root: out\ndefaults: {fps: 24, "
                                     "emotion: happy, frames: '1-24'}\nshots:\n  - {name: a, "
                                     "seed: 1}\n")
    r = run_usdgaze("validate", tmp_path / "m.yaml")
    assert r.code == 0 and "manifest: ok" in r.out
    (tmp_path / "m.csv").write_text("name,seed,emotion,frames,fps\na,1,glee,1-24,24\n")
    r = run_usdgaze("validate", tmp_path / "m.csv")
    assert r.code == 3 and "unknown emotion 'glee'" in r.out
    (tmp_path / "m.json").write_text(
        '{"version": 1, "shots": [{"name": "a", "seed": 1, "emotion": "happy", "frames": '
        '"1-24", "fps": 24, "characters": [{"name": "A", "asset": "nope.usda", "rig": '
        '"xform"}]}]}')
    r = run_usdgaze("validate", tmp_path / "m.json")
    assert r.code == 3 and "asset 'nope.usda' not found" in r.out
    assert not (tmp_path / "out").exists()
