"""Batches: manifests checked whole, shots in a pool, resumable, failures isolated."""

from __future__ import annotations

import json
import os

import pytest
from pxr import Sdf

from usdgaze.batch import derived_seed, load_manifest

MINIMAL = {"version": 1, "output_root": "out",
           "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1048"},
           "shots": [{"name": "sh010", "seed": 1, "emotion": "sad"}, {"name": "sh020", "seed": 2}]}


def a_manifest(folder, data=MINIMAL, name="shots.json"):
    path = folder / name
    path.write_text(json.dumps(data))
    return path


def outputs(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*.usd?"))


def test_the_minimal_manifest_runs_every_shot(run_usdgaze, tmp_path):
    r = run_usdgaze("batch", a_manifest(tmp_path), "--jobs", "2")
    assert r.code == 0, r.err
    assert outputs(tmp_path / "out") == ["sh010/sh010_Character_gaze.usda",
                                         "sh020/sh020_Character_gaze.usda"]
    data = Sdf.Layer.FindOrOpen(str(tmp_path / "out/sh010/sh010_Character_gaze.usda")) \
        .customLayerData["usdgaze"]
    assert (data["emotion"], data["seed"], data["frameStart"], data["shot"]) == ("sad", 1, 1001,
                                                                                "sh010")
    summary = json.loads((tmp_path / "out" / "batch_summary.json").read_text())
    assert [s["status"] for s in summary["shots"]] == ["generated", "generated"]
    assert all(len(s["sha256"]) == 64 and s["seconds"] >= 0 for s in summary["shots"])


def test_a_rerun_changes_nothing_and_skips_every_shot(run_usdgaze, tmp_path):
    manifest = a_manifest(tmp_path)
    assert run_usdgaze("batch", manifest).code == 0
    before = {p: (tmp_path / "out" / p).read_bytes() for p in outputs(tmp_path / "out")}
    mtimes = {p: os.stat(tmp_path / "out" / p).st_mtime_ns for p in before}
    r = run_usdgaze("batch", manifest, "--json")
    assert r.code == 0
    assert [s["status"] for s in json.loads(r.out)["shots"]] == ["skipped", "skipped"]
    for p, content in before.items():
        assert (tmp_path / "out" / p).read_bytes() == content
        assert os.stat(tmp_path / "out" / p).st_mtime_ns == mtimes[p]


def test_a_changed_input_regenerates_only_that_shot(run_usdgaze, tmp_path):
    assert run_usdgaze("batch", a_manifest(tmp_path)).code == 0
    changed = json.loads(json.dumps(MINIMAL))
    changed["shots"][1]["seed"] = 3
    r = run_usdgaze("batch", a_manifest(tmp_path, changed), "--json")
    assert [s["status"] for s in json.loads(r.out)["shots"]] == ["skipped", "generated"]


def test_several_characters_and_a_template(run_usdgaze, tmp_path):
    data = {"version": 1, "output_root": "out", "seed": 99, "output": "{shot}_{character}.usdc",
            "defaults": {"fps": "24000/1001", "emotion": "listening", "frames": "1-24"},
            "shots": [{"name": "sh010", "characters": [{"name": "Ann"}, {"name": "Bob"}]}]}
    r = run_usdgaze("batch", a_manifest(tmp_path, data))
    assert r.code == 0, r.err
    assert outputs(tmp_path / "out") == ["sh010_Ann.usdc", "sh010_Bob.usdc"]
    seed = Sdf.Layer.FindOrOpen(str(tmp_path / "out/sh010_Ann.usdc")).customLayerData[
        "usdgaze"]["seed"]
    assert seed == derived_seed(99, "sh010")


def test_a_manifest_seed_derives_stable_distinct_shot_seeds():
    assert derived_seed(5, "sh010") == derived_seed(5, "sh010")
    assert derived_seed(5, "sh010") != derived_seed(5, "sh020")
    assert 0 <= derived_seed(2**31 - 1, "x") <= 2**31 - 1


def test_yaml_and_csv_manifests(run_usdgaze, tmp_path):
    (tmp_path / "shots.yaml").write_text(
        "version: 1\noutput_root: out\ndefaults: {fps: 25, frames: 1-10, emotion: angry}\n"
        "shots:\n  - {name: sh030, seed: 4}\n")
    assert run_usdgaze("batch", tmp_path / "shots.yaml").code == 0
    (tmp_path / "shots.csv").write_text("name,seed,emotion,frames,fps\nsh040,5,sad,1-10,30\n")
    assert run_usdgaze("batch", tmp_path / "shots.csv").code == 0
    assert "sh030/sh030_Character_gaze.usda" in outputs(tmp_path / "out")
    assert "sh040/sh040_Character_gaze.usda" in outputs(tmp_path)


def test_yaml_is_read_with_a_safe_loader(tmp_path):
    (tmp_path / "evil.yaml").write_text("!!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(Exception) as info:
        load_manifest(tmp_path / "evil.yaml")
    assert "not valid YAML" in str(info.value)


BAD = {
    "unknown emotion": {"shots": [{"name": "a", "seed": 1, "emotion": "gleeful"}]},
    "bad frames": {"shots": [{"name": "a", "seed": 1, "frames": "1048-1001"}]},
    "bad fps": {"shots": [{"name": "a", "seed": 1, "fps": 0}]},
    "duplicate names": {"shots": [{"name": "a", "seed": 1}, {"name": "a", "seed": 2}]},
    "unknown field": {"shots": [{"name": "a", "seed": 1, "colour": "red"}]},
    "dotdot escape": {"shots": [{"name": "a", "seed": 1, "output": "../a.usda"}]},
    "absolute escape": {"shots": [{"name": "a", "seed": 1, "output": "/tmp/a.usda"}]},
    "root escape": {"output_root": "../elsewhere", "shots": [{"name": "a", "seed": 1}]},
    "path in a name": {"shots": [{"name": "a/b", "seed": 1}]},
    "negative seed": {"shots": [{"name": "a", "seed": -1}]},
    "future version": {"version": 2, "shots": [{"name": "a", "seed": 1}]},
    "no seed": {"shots": [{"name": "a"}]},
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_manifest_exits_2_and_writes_nothing(case, run_usdgaze, tmp_path):
    data = {"version": 1, "output_root": "out",
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1010"}, **BAD[case]}
    (tmp_path / "work").mkdir()
    r = run_usdgaze("batch", a_manifest(tmp_path / "work", data))
    assert r.code == 2, (r.out, r.err)
    assert len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
    assert outputs(tmp_path) == [] and not (tmp_path / "work" / "out").exists()


def test_a_symlink_out_of_the_root_is_refused(run_usdgaze, tmp_path):
    (tmp_path / "work" / "out").mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    os.symlink(tmp_path / "elsewhere", tmp_path / "work" / "out" / "sh010")
    r = run_usdgaze("batch", a_manifest(tmp_path / "work"))
    assert r.code == 2 and "leaves output_root" in r.err
    assert list((tmp_path / "elsewhere").iterdir()) == []


def test_a_failing_shot_does_not_stop_the_others(run_usdgaze, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "sh010").write_text("a file where the shot's folder should be")
    r = run_usdgaze("batch", a_manifest(tmp_path), "--jobs", "2")
    assert r.code == 3
    summary = json.loads((tmp_path / "out" / "batch_summary.json").read_text())
    status = {s["shot"]: s["status"] for s in summary["shots"]}
    assert status == {"sh010": "failed", "sh020": "generated"}
    assert outputs(tmp_path / "out") == ["sh020/sh020_Character_gaze.usda"]


def test_sigterm_stops_the_batch_and_leaves_no_temporaries(tmp_path):
    import signal
    import subprocess
    import time

    from tests.conftest import installed_script

    data = {"version": 1, "output_root": "out",
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1-200000"},
            "shots": [{"name": f"sh{k:03d}", "seed": k} for k in range(4)]}
    proc = subprocess.Popen([installed_script(), "batch", str(a_manifest(tmp_path, data)),
                             "--jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    time.sleep(4.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    leftovers = [p.name for p in tmp_path.rglob("*") if ".tmp" in p.name]
    assert leftovers == []
    for p in (tmp_path / "out").rglob("*.usda"):
        assert Sdf.Layer.FindOrOpen(str(p)) is not None  # whatever finished is whole


def test_two_batches_on_one_manifest_at_once_leave_complete_outputs(tmp_path):
    import subprocess

    from tests.conftest import installed_script
    from usdgaze.validate.data import read_gaze
    from usdgaze.validate.rules import apply_rules

    data = {"version": 1, "output_root": "out",
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1-2000"},
            "shots": [{"name": f"sh{k:03d}", "seed": k} for k in range(4)]}
    manifest = a_manifest(tmp_path, data)
    procs = [subprocess.Popen([installed_script(), "batch", str(manifest), "--quiet",
                               "--summary", str(tmp_path / f"summary{k}.json")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    layers = sorted((tmp_path / "out").rglob("*.usda"))
    assert len(layers) == 4
    for layer in layers:
        assert apply_rules(read_gaze(layer)) == []
    assert [p.name for p in tmp_path.rglob("*") if ".tmp" in p.name] == []


def test_yaml_aliases_are_refused_before_they_can_expand(tmp_path):
    from usdgaze.errors import InputError

    (tmp_path / "bomb.yaml").write_text(
        "version: 1\na: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a]\n"
        "shots: [{name: s, seed: 1}]\n")
    with pytest.raises(InputError, match="aliases"):
        load_manifest(tmp_path / "bomb.yaml")


@pytest.mark.parametrize("template", ["{shot!r}.usda", "{shot.__class__}.usda", "{0}.usda",
                                      "{shot:>300}.usda", "{shot}/.hidden.usda"])
def test_output_templates_may_use_only_shot_and_character(template, tmp_path):
    from usdgaze.errors import InputError

    data = json.loads(json.dumps(MINIMAL))
    data["output"] = template
    with pytest.raises(InputError):
        load_manifest(a_manifest(tmp_path, data))


def test_a_hand_edited_output_is_regenerated_not_skipped(run_usdgaze, tmp_path):
    manifest = a_manifest(tmp_path)
    assert run_usdgaze("batch", manifest).code == 0
    path = tmp_path / "out/sh010/sh010_Character_gaze.usda"
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.SetTimeSample("/Character/Head/Eye_L.usdgaze:yaw", 1010.0, 20.0)
    layer.Save()
    r = run_usdgaze("batch", manifest, "--json")
    status = {s["shot"]: s["status"] for s in json.loads(r.out)["shots"]}
    assert status == {"sh010": "generated", "sh020": "skipped"}


# --- --only keeps the rest of the summary ---------------------------------------------------

def _summary(folder):
    return json.loads((folder / "out" / "batch_summary.json").read_text())


def test_only_updates_its_shots_and_keeps_the_others_entries(run_usdgaze, tmp_path):
    manifest = a_manifest(tmp_path)
    assert run_usdgaze("batch", manifest).code == 0
    before = {s["shot"]: s for s in _summary(tmp_path)["shots"]}
    r = run_usdgaze("batch", manifest, "--only", "sh020")
    assert r.code == 0, r.err
    after = _summary(tmp_path)
    assert [s["shot"] for s in after["shots"]] == ["sh010", "sh020"]
    assert after["shots"][0] == before["sh010"]  # kept as it was
    assert after["shots"][1]["status"] == "skipped"
    assert (after["generated"], after["skipped"], after["failed"]) == (1, 1, 0)
    assert [p.name for p in (tmp_path / "out").iterdir() if ".tmp" in p.name] == []


def test_only_drops_the_entry_of_a_shot_edited_since(run_usdgaze, tmp_path):
    assert run_usdgaze("batch", a_manifest(tmp_path)).code == 0
    edited = json.loads(json.dumps(MINIMAL))
    edited["shots"][0]["seed"] = 5  # sh010's old entry no longer describes its output
    r = run_usdgaze("batch", a_manifest(tmp_path, edited), "--only", "sh020")
    assert r.code == 0
    assert [s["shot"] for s in _summary(tmp_path)["shots"]] == ["sh020"]


def test_only_never_keeps_entries_of_another_manifests_summary(run_usdgaze, tmp_path):
    other = {**MINIMAL, "shots": [{"name": "sh010", "seed": 1, "emotion": "sad"},
                                  {"name": "sh030", "seed": 3}]}
    assert run_usdgaze("batch", a_manifest(tmp_path, other, "other.json")).code == 0
    r = run_usdgaze("batch", a_manifest(tmp_path), "--only", "sh020")
    assert r.code == 0
    summary = _summary(tmp_path)
    assert summary["manifest"] == str(tmp_path / "shots.json")
    assert [s["shot"] for s in summary["shots"]] == ["sh020"]  # not other.json's sh010/sh030


def test_only_replaces_a_summary_that_is_not_json(run_usdgaze, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "batch_summary.json").write_text("{half a summ")
    r = run_usdgaze("batch", a_manifest(tmp_path), "--only", "sh010")
    assert r.code == 0
    assert [s["shot"] for s in _summary(tmp_path)["shots"]] == ["sh010"]


def test_an_unwritable_summary_is_exit_4_before_any_shot_runs(run_usdgaze, tmp_path):
    (tmp_path / "a_file").write_text("")
    r = run_usdgaze("batch", a_manifest(tmp_path), "--summary", tmp_path / "a_file" / "s.json")
    assert r.code == 4 and len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
    assert "s.json" in r.err and "not a folder" in r.err
    assert not (tmp_path / "out").exists()


# --- YAML 1.1 quirks, and the same values in JSON and CSV -----------------------------------

YAML_HEAD = ("version: 1\noutput_root: out\ndefaults: {fps: 24, emotion: happy, "
             "frames: 1001-1010}\nshots:\n")

QUIRKS = {  # a shot line -> what the one-line error must say
    "{name: 010, seed: 1}": ["line 5", "shots[0].name", "010", "number 8", "quote"],
    "{name: no, seed: 1}": ["line 5", "shots[0].name", "boolean false", 'quote it ("no")'],
    "{name: on, seed: 1}": ["shots[0].name", "boolean true", 'quote it ("on")'],
    "{name: yes, seed: 1}": ["shots[0].name", "boolean true", "quote"],
    "{name: 1e3, seed: 1}": ["shots[0].name", "'1e3' is not a valid name"],
    "{name: sh1, seed: 1, characters: [{name: off}]}": ["characters[0].name", "boolean false",
                                                         "quote"],
    "{name: sh1, seed: 1, emotion: no}": ["shots[0].emotion", "boolean false", "quote"],
    "{name: sh1, seed: 010}": ["shots[0].seed", "octal number 8", "plain decimal"],
    "{name: sh1, seed: 0x10}": ["shots[0].seed", "hexadecimal number 16"],
    "{name: sh1, seed: 1:30}": ["shots[0].seed", "sexagesimal number 90"],
    "{name: sh1, seed: 1, frames: 1001}": ["shots[0].frames", "number 1001", '"1001-1048"'],
    "{name: sh1, seed: 1, frames: 2024-01-01}": ["shots[0].frames", "date"],
    "{name: sh1, seed: 1, fps: 1e3}": ["shots[0].fps", "not a frame rate"],
    "{name: sh1, seed: 1, seed: 2}": ["line 5", "'seed' twice"],
}


@pytest.mark.parametrize("shot", sorted(QUIRKS))
def test_yaml_values_that_are_not_what_they_look_like_are_refused(shot, run_usdgaze, tmp_path):
    (tmp_path / "shots.yaml").write_text(YAML_HEAD + f"  - {shot}\n")
    r = run_usdgaze("batch", tmp_path / "shots.yaml")
    assert r.code == 2, (r.out, r.err)
    assert len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
    for expected in QUIRKS[shot]:
        assert expected in r.err, r.err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("fps,exact", [("23.976", "24000/1001"), ("'24000/1001'", "24000/1001"),
                                       ("29.97", "30000/1001"), ("25", "25")])
def test_yaml_frame_rates_as_numbers_or_ratios(fps, exact, tmp_path):
    from fractions import Fraction

    from usdgaze.batch import run_batch

    (tmp_path / "shots.yaml").write_text(YAML_HEAD + f"  - {{name: sh1, seed: 1, fps: {fps}}}\n")
    summary = run_batch(load_manifest(tmp_path / "shots.yaml"))
    assert summary["failed"] == 0
    layer = Sdf.Layer.FindOrOpen(summary["shots"][0]["outputs"][0])
    assert Fraction(layer.timeCodesPerSecond).limit_denominator(1001) == Fraction(exact)
    assert layer.customLayerData["usdgaze"]["fps"] == fps.strip("'")


@pytest.mark.parametrize("kind,text,expected", [
    ("json", ('{"version": 1, "output_root": "out", "defaults": {"fps": 24, "emotion": "happy", '
             '"frames": "1-10"}, "shots": [{"name": 10, "seed": 1}]}'), "number 10"),
    ("json", ('{"version": 1, "output_root": "out", "defaults": {"fps": 24, "emotion": "happy", '
             '"frames": "1-10"}, "shots": [{"name": false, "seed": 1}]}'), "boolean false"),
    ("json", ('{"version": 1, "output_root": "out", "defaults": {"fps": 24, "emotion": "happy", '
             '"frames": "1-10"}, "shots": [{"name": "a", "seed": 1, "seed": 2}]}'), "twice"),
    ("json", ('{"version": 1, "output_root": "out", "defaults": {"fps": 24, "emotion": "happy", '
             '"frames": 1001}, "shots": [{"name": "a", "seed": 1}]}'), '"1001-1048"'),
    ("csv", "name,seed,emotion,frames,fps\n010,1,happy,1-10,24\n", "'010' is not a valid name"),
    ("csv", "name,seed,emotion,frames,fps\nsh1,1,happy,1001,24\n", "is not a range"),
    ("csv", "name,seed,emotion,frames,fps\nsh1,1,happy,1-10,24,extra\n", "more fields"),
    ("csv", "name,seed,seed\nsh1,1,2\n", "appears twice"),
])
def test_json_and_csv_manifests_refuse_the_same_values_in_one_line(kind, text, expected,
                                                                   run_usdgaze, tmp_path):
    (tmp_path / f"shots.{kind}").write_text(text)
    r = run_usdgaze("batch", tmp_path / f"shots.{kind}")
    assert r.code == 2 and expected in r.err, r.err
    assert len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
    assert outputs(tmp_path) == []


def test_csv_names_like_010_stay_text_and_fps_like_23976_works(tmp_path):
    (tmp_path / "shots.csv").write_text("name,seed,emotion,frames,fps\nsh010,10,happy,1-10,"
                                        "23.976\n")
    job = load_manifest(tmp_path / "shots.csv").jobs[0]
    assert (job.shot, job.seed, job.fps) == ("sh010", 10, "23.976")


# --- checked before anything runs -----------------------------------------------------------

@pytest.mark.parametrize("shot,expected", [
    ({"name": "a", "seed": 1, "model": "notes.json"}, "notes.json"),
    ({"name": "a", "seed": 1, "fps": 1, "frames": "1-100000"}, "more than a shot may"),
])
def test_what_generate_would_refuse_is_refused_before_any_shot_runs(shot, expected, run_usdgaze,
                                                                    tmp_path):
    (tmp_path / "notes.json").write_text("{}")  # a JSON file that is no model
    data = {"version": 1, "output_root": "out",
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1010"},
            "shots": [{"name": "ok", "seed": 2}, shot]}
    r = run_usdgaze("batch", a_manifest(tmp_path, data))
    assert r.code == 2 and expected in r.err and "shots[1]" in r.err, r.err
    assert not (tmp_path / "out").exists()


def test_a_failed_shot_leaves_other_processes_temporaries_alone(run_usdgaze, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from usdgaze.io.atomic import temporary_name

    shot_dir = tmp_path / "out" / "sh010"
    (shot_dir / "sh010_Character_gaze.usda").mkdir(parents=True)  # a folder: the shot fails
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:  # another batch's write in progress: its process is alive
        foreign = shot_dir / temporary_name(Path("sh010_Character_gaze.usda"), 0, other.pid)
        foreign.write_text("#usda 1.0\n")
        r = run_usdgaze("batch", a_manifest(tmp_path), "--jobs", "8")
    finally:
        other.kill()
        other.wait()
    assert r.code == 3
    assert foreign.exists()
    status = {s["shot"]: s["status"] for s in _summary(tmp_path)["shots"]}
    assert status == {"sh010": "failed", "sh020": "generated"}


def test_characters_with_assets_and_rigs_compose_over_their_assets(run_usdgaze, tmp_path):
    from pxr import Usd

    from tests.rig_assets import composed, skel_asset, xform_asset

    xform_asset(tmp_path / "alice.usda")
    skel_asset(tmp_path / "bob.usda")
    data = {"version": 1, "output_root": "out", "seed": 5,
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1-24"},
            "shots": [{"name": "sh010", "characters": [
                {"name": "Alice", "asset": "alice.usda", "rig": "xform"},
                {"name": "Bob", "asset": "bob.usda", "rig": "usdskel"},
                {"name": "Extra"}]}]}
    manifest = a_manifest(tmp_path, data)
    r = run_usdgaze("batch", manifest, "--json")
    assert r.code == 0, r.err
    alice = tmp_path / "out/sh010/sh010_Alice_gaze.usda"
    bob = tmp_path / "out/sh010/sh010_Bob_gaze.usda"
    layer = Sdf.Layer.FindOrOpen(str(alice))
    assert layer.customLayerData["usdgaze"]["rig"]["profile"] == "xform"
    assert layer.GetPrimAtPath("/Alice").specifier == Sdf.SpecifierOver
    stage = composed(bob, tmp_path / "bob.usda")
    assert any(p.GetTypeName() == "SkelAnimation" for p in Usd.PrimRange(stage.GetPseudoRoot()))
    for out in (alice, bob):
        assert run_usdgaze("audit", out).code == 0
    # a rerun skips all three: the asset's digest is part of what the output records
    r = run_usdgaze("batch", manifest, "--json")
    assert [s["status"] for s in json.loads(r.out)["shots"]] == ["skipped"] * 3
    # the farm bundle attaches the assets
    assert run_usdgaze("farm", manifest, "-o", tmp_path / "bundle").code == 0
    refs = (tmp_path / "bundle" / "asset_references.yaml").read_text()
    assert "alice.usda" in refs and "bob.usda" in refs


@pytest.mark.parametrize("character, expected", [
    ({"name": "A", "asset": "missing.usda", "rig": "xform"}, "asset 'missing.usda' not found"),
    ({"name": "A", "asset": "alice.usda"}, "'asset' needs a 'rig'"),
    ({"name": "A", "rig": "xform"}, "need the character's 'asset'"),
    ({"name": "A", "asset": "alice.usda", "rig": "xform", "eyes": ["/Alice/Nope", "/Alice/X"]},
     "/Alice/Nope"),
    ({"name": "A", "asset": "alice.usda", "rig": "nosuchrig"}, "rig profile 'nosuchrig' not found"),
])
def test_a_bad_character_rig_is_refused_before_any_shot_runs(run_usdgaze, tmp_path, character,
                                                             expected):
    from tests.rig_assets import xform_asset

    xform_asset(tmp_path / "alice.usda")
    data = {"version": 1, "output_root": "out", "seed": 5,
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1-24"},
            "shots": [{"name": "sh001"}, {"name": "sh010", "characters": [character]}]}
    r = run_usdgaze("batch", a_manifest(tmp_path, data))
    assert r.code == 2 and expected in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "out").exists() or outputs(tmp_path / "out") == []


def test_manifest_targets_and_lids_reach_the_layers(run_usdgaze, tmp_path):
    from tests.test_target_lids import partner_stage

    partner_stage(tmp_path / "sh010.usda")
    data = {"version": 1, "output_root": "out", "seed": 5,
            "defaults": {"fps": 24, "emotion": "happy", "frames": "1-24", "lids": "follow",
                         "gaze_blink": 33},
            "shots": [{"name": "sh010", "target_stage": "sh010.usda",
                       "characters": [{"name": "Ann", "target": "/Partner/Head"}]}]}
    manifest = a_manifest(tmp_path, data)
    r = run_usdgaze("batch", manifest)
    assert r.code == 0, r.err
    out = tmp_path / "out/sh010/sh010_Ann_gaze.usda"
    prov = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
    assert prov["target"]["prim"] == "/Partner/Head"
    assert prov["options"]["lids"] == "follow" and prov["options"]["gazeBlinkDeg"] == 33
    assert run_usdgaze("audit", out).code == 0
    r = run_usdgaze("batch", manifest, "--json")
    assert [s["status"] for s in json.loads(r.out)["shots"]] == ["skipped"]
    data["shots"][0]["characters"][0]["target"] = "/Partner/Nobody"
    r = run_usdgaze("batch", a_manifest(tmp_path, data, "bad.json"))
    assert r.code == 2 and "/Partner/Nobody" in r.err and len(r.err.strip().splitlines()) == 1
