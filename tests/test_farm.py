"""Farm bundles: the template is valid Open Job Description and `openjd run` runs it."""

from __future__ import annotations

import json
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
