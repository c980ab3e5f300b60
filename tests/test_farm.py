"""Farm bundles: the template is valid Open Job Description and `openjd run` runs it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from pxr import Sdf

from usdgaze.farm import template_yaml

REPO = Path(__file__).resolve().parents[1]


def openjd() -> str:
    exe = Path(sys.executable).parent / "openjd"
    if not exe.exists():
        pytest.fail("openjd-cli is part of the test extra: pip install -e '.[test]'")
    return str(exe)


def test_the_committed_template_is_what_the_code_writes():
    assert (REPO / "farm_scripts" / "usdgaze_job.template.yaml").read_text() == template_yaml()


def test_openjd_check_accepts_the_template():
    out = subprocess.run([openjd(), "check", str(REPO / "farm_scripts" /
                                                  "usdgaze_job.template.yaml")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_bundle_runs_generate_validate_render_with_openjd_run(run_usdgaze, tmp_path):
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({
        "version": 1, "output_root": "out",
        "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1004"},
        "shots": [{"name": "sh010", "seed": 1, "emotion": "sad"}, {"name": "sh020", "seed": 2}]}))
    r = run_usdgaze("farm", manifest, "-o", tmp_path / "bundle")
    assert r.code == 0, r.err
    values = yaml.safe_load((tmp_path / "bundle" / "parameter_values.yaml").read_text())
    names = {v["name"]: v["value"] for v in values["parameterValues"]}
    assert names["ShotRange"] == "0-1" and Path(names["Manifest"]).is_absolute()
    run = subprocess.run([openjd(), "run", str(tmp_path / "bundle" / "template.yaml"), "-p",
                          f"file://{tmp_path / 'bundle' / 'openjd_parameters.yaml'}", "-p",
                          "RenderSize=160x90", "--step", "Render", "--run-dependencies"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "openjd_progress: 100" in run.stdout and "Session ended successfully" in run.stdout
    for shot in ("sh010", "sh020"):
        layer = tmp_path / "out" / shot / f"{shot}_Character_gaze.usda"
        assert Sdf.Layer.FindOrOpen(str(layer)) is not None
        renders = tmp_path / "out" / shot / "renders_Character"
        assert len(list(renders.glob(f"{shot}.????.exr"))) == 4
    # a farm retry of a finished task is a no-op: byte-identical output
    before = (tmp_path / "out" / "sh010" / "sh010_Character_gaze.usda").read_bytes()
    r = run_usdgaze("task", "generate", manifest, "--index", "0")
    assert r.code == 0 and "skipped" in r.out
    assert (tmp_path / "out" / "sh010" / "sh010_Character_gaze.usda").read_bytes() == before
    shutil.rmtree(tmp_path / "out")


def test_a_task_outside_the_manifest_is_a_clear_error(run_usdgaze, tmp_path):
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "defaults": {
        "fps": 24, "emotion": "happy", "frames": "1-4"}, "shots": [{"name": "a", "seed": 1}]}))
    r = run_usdgaze("task", "generate", manifest, "--index", "5")
    assert r.code == 2 and "--index" in r.err and len(r.err.splitlines()) == 1


# --- Deadline Cloud without a shared file system (job attachments) --------------------------

def a_studio_workspace(folder: Path) -> Path:
    """A manifest that names a model file by a path relative to itself."""
    from usdgaze.io.model_file import write_model
    from usdgaze.model.builtin import load_builtin

    (folder / "models").mkdir(parents=True)
    write_model(load_builtin("listening"), folder / "models" / "ours.json")
    manifest = folder / "shots.json"
    manifest.write_text(json.dumps({
        "version": 1, "output_root": "out",
        "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1004"},
        "shots": [{"name": "sh010", "seed": 1, "model": "models/ours.json"},
                  {"name": "sh020", "seed": 2}]}))
    return manifest


def test_the_template_declares_its_files_for_job_attachments():
    template = yaml.safe_load(template_yaml())
    params = {p["name"]: p for p in template["parameterDefinitions"]}
    assert {k: params["Manifest"][k] for k in ("type", "objectType", "dataFlow")} == {
        "type": "PATH", "objectType": "FILE", "dataFlow": "IN"}
    assert {k: params["OutputRoot"][k] for k in ("type", "objectType", "dataFlow")} == {
        "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "OUT"}
    assert "default" not in params["OutputRoot"]  # usdgaze farm always gives it
    steps = {s["name"]: s for s in template["steps"]}
    # Render reads Generate's layers, so it names Generate itself, not only via Validate
    assert {d["dependsOn"] for d in steps["Render"]["dependencies"]} == {"Generate", "Validate"}


def test_the_bundle_lists_the_manifest_the_files_it_names_and_the_output_root(run_usdgaze,
                                                                             tmp_path):
    manifest = a_studio_workspace(tmp_path / "ws")
    r = run_usdgaze("farm", manifest, "-o", tmp_path / "bundle")
    assert r.code == 0, r.err
    refs = yaml.safe_load((tmp_path / "bundle" / "asset_references.yaml").read_text())
    assert refs == {"assetReferences": {
        "inputs": {"filenames": [str(manifest), str(tmp_path / "ws" / "models" / "ours.json")],
                   "directories": []},
        "outputs": {"directories": [str(tmp_path / "ws" / "out")]}}}
    values = yaml.safe_load((tmp_path / "bundle" / "parameter_values.yaml").read_text())
    names = {v["name"]: v["value"] for v in values["parameterValues"]}
    assert names["OutputRoot"] == str(tmp_path / "ws" / "out")
    assert names["Manifest"] == str(manifest)


def test_an_absolute_model_path_gets_a_note_that_workers_will_not_find_it(run_usdgaze, tmp_path):
    manifest = a_studio_workspace(tmp_path / "ws")
    data = json.loads(manifest.read_text())
    data["shots"][0]["model"] = str(tmp_path / "ws" / "models" / "ours.json")
    manifest.write_text(json.dumps(data))
    r = run_usdgaze("farm", manifest, "-o", tmp_path / "bundle")
    assert r.code == 0 and "absolute path" in r.err and "ours.json" in r.err


def test_a_bundle_runs_where_only_the_attached_files_are(run_usdgaze, tmp_path):
    """What job attachments do, done by hand: copy the listed inputs to another root keeping
    their layout, map the submitter's paths there, and run; the originals are gone."""
    manifest = a_studio_workspace(tmp_path / "ws")
    assert run_usdgaze("farm", manifest, "-o", tmp_path / "bundle").code == 0
    refs = yaml.safe_load((tmp_path / "bundle" / "asset_references.yaml").read_text())
    inputs = refs["assetReferences"]["inputs"]["filenames"]
    out_dirs = refs["assetReferences"]["outputs"]["directories"]
    root = Path(os.path.commonpath(inputs + out_dirs))
    worker = tmp_path / "worker" / "session" / "assetroot-0"
    for name in inputs:
        target = worker / Path(name).relative_to(root)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(name, target)
    shutil.move(tmp_path / "ws", tmp_path / "ws_away")  # the worker shares nothing with us
    rules = {"version": "pathmapping-1.0", "path_mapping_rules": [
        {"source_path_format": "POSIX", "source_path": str(root), "destination_path": str(worker)}]}
    run = subprocess.run([openjd(), "run", str(tmp_path / "bundle" / "template.yaml"), "-p",
                          f"file://{tmp_path / 'bundle' / 'openjd_parameters.yaml'}", "-p",
                          "RenderSize=160x90", "--path-mapping-rules", json.dumps(rules),
                          "--step", "Render", "--run-dependencies"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    out = worker / Path(out_dirs[0]).relative_to(root)
    layer = Sdf.Layer.FindOrOpen(str(out / "sh010" / "sh010_Character_gaze.usda"))
    from usdgaze.model.builtin import load_builtin

    models = dict(layer.customLayerData["usdgaze"]["models"])
    assert list(models.values()) == [load_builtin("listening").sha256]  # the attached model
    assert len(list((out / "sh020" / "renders_Character").glob("sh020.????.exr"))) == 4
    assert not (tmp_path / "ws").exists()  # nothing written at the submitter's paths


def test_a_task_frame_below_1_names_the_frame_option(run_usdgaze, tmp_path):
    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "defaults": {
        "fps": 24, "emotion": "happy", "frames": "1-4"}, "shots": [{"name": "a", "seed": 1}]}))
    r = run_usdgaze("task", "generate", manifest, "--frame", "0")
    assert r.code == 2 and "--frame" in r.err and len(r.err.splitlines()) == 1


def test_a_validate_task_words_each_error_as_validate_does(run_usdgaze, tmp_path):
    from usdgaze.validate.data import read_gaze
    from usdgaze.validate.rules import apply_rules

    manifest = tmp_path / "shots.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "defaults": {
        "fps": 24, "emotion": "happy", "frames": "1-4"}, "shots": [{"name": "a", "seed": 1}]}))
    assert run_usdgaze("task", "generate", manifest, "--index", "0").code == 0
    (layer_path,) = (tmp_path / "out").rglob("*.usda")
    layer = Sdf.Layer.FindOrOpen(str(layer_path))
    layer.SetTimeSample(Sdf.Path("/Character/Head/Eye_R.usdgaze:blink"), 2.0, 1.5)
    layer.Save()
    (finding,) = [f for f in apply_rules(read_gaze(layer_path)) if f.rule == "GZ005"]
    r = run_usdgaze("task", "validate", manifest, "--index", "0")
    assert r.code == 3
    assert [line for line in r.err.splitlines() if "GZ005" in line] == [
        f"usdgaze: {layer_path}: GZ005 {finding.describe()}"]
