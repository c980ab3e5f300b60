"""The installed ``usdgaze`` script: every command once as a real process.

The command-line tests run in-process (tests/conftest.py). What only the script adds is tested
here through it: the entry point, ``console_main``'s flush and ``os._exit`` with the command's
exit code, pool workers started from a real process, standard output that goes away. Each
command runs once to success (exit 0, what it wrote) and once to a refusal (its documented
exit code, one line on stderr or the report on stdout, nothing written). Decision 015.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from pxr import Sdf

from tests.conftest import installed_script
from usdgaze.cli import COMMANDS, main

Proc = subprocess.CompletedProcess


def script(*args, cwd: Path | None = None, **streams) -> Proc:
    """``usdgaze ARGS`` as a real process; its output captured unless ``streams`` say."""
    streams = streams or {"capture_output": True}
    # as a user's shell runs it: standard output block-buffered into a pipe, so what
    # console_main fails to flush before os._exit is lost
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    return subprocess.run([installed_script(), *map(str, args)], text=True, cwd=cwd, env=env,
                          timeout=300, **streams)


def one_error_line(proc: Proc, text: str) -> None:
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("usdgaze: error: ") and text in lines[0], proc.stderr


def a_layer(folder: Path, name: str = "sh010.usda", frames: str = "1001-1024") -> Path:
    """A gaze layer written in-process (quick): the input of validate, render and audit."""
    out = folder / name
    assert main(["generate", "--emotion", "sad", "--seed", "7", "--frames", frames, "--fps", "24",
                 "-o", str(out), "--quiet"]) == 0
    return out


def a_manifest(folder: Path) -> Path:
    path = folder / "shots.json"
    path.write_text(json.dumps({
        "version": 1, "output_root": "out",
        "defaults": {"fps": 24, "emotion": "happy", "frames": "1001-1012"},
        "shots": [{"name": "sh010", "seed": 1, "emotion": "sad"}, {"name": "sh020", "seed": 2}]}))
    return path


def a_recording(folder: Path) -> Path:
    """Six seconds at 250 Hz: a fixation, an aversion of 8 deg from 2 to 3 s, a fixation."""
    rec = folder / "rec.csv"
    t = np.arange(0, 6, 1 / 250)
    x = np.where((t > 2) & (t < 3), 8.0, 0.0)
    rec.write_text("t,x,y,valid\n" + "\n".join(f"{a:.4f},{b},0,1" for a, b in zip(t, x)) + "\n")
    return rec


def shot_layer(root: Path, shot: str) -> Path:
    return root / "out" / shot / f"{shot}_Character_gaze.usda"


@dataclass
class Case:
    ok: list                              # arguments of a run that succeeds
    check_ok: Callable[[Proc], None]      # what that run printed and wrote
    bad: list                             # arguments of a run that is refused
    bad_code: int
    check_bad: Callable[[Proc], None]     # what the refusal printed
    not_written: Path                     # what the refusal must not leave behind


def generate(tmp: Path) -> Case:
    out = tmp / "sh010_gaze.usda"

    def ok(p):
        assert p.stdout.startswith(f"wrote {out}: shot sh010_gaze, sad, seed 7")
        data = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
        assert (data["emotion"], data["seed"], data["frameEnd"]) == ("sad", 7, 1048)

    return Case(["generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048", "--fps",
                 "24", "-o", out], ok,
                ["generate", "--emotion", "gleeful", "--seed", "7", "--frames", "1001-1048",
                 "--fps", "24", "-o", tmp / "no.usda"], 2,
                lambda p: one_error_line(p, "unknown emotion 'gleeful'"), tmp / "no.usda")


def analyze(tmp: Path) -> Case:
    rec, events = a_recording(tmp), tmp / "events.csv"
    (tmp / "empty.csv").write_text("")

    def ok(p):
        lines = events.read_text().splitlines()
        assert lines[0] == "state,t_start,t_end,magnitude_deg,direction_deg"
        assert [line.split(",")[0] for line in lines[1:]] == ["fixation", "saccade", "fixation"]

    return Case(["analyze", rec, "--reference", "fixed", "--events-csv", events], ok,
                ["analyze", tmp / "empty.csv", "--format", "generic", "--events-csv",
                 tmp / "no.csv"], 2, lambda p: one_error_line(p, "empty"), tmp / "no.csv")


def fit(tmp: Path) -> Case:
    from tests.synthetic import a_fittable_recording

    rec, out = a_fittable_recording(tmp / "rec.csv", seed=4, seconds=120), tmp / "calm.json"

    def ok(p):
        data = json.loads(out.read_text())
        assert data["emotion"] == "calm"
        assert data["provenance"]["recordings"][0]["file"] == "rec.csv"

    return Case(["fit", rec, "--emotion", "calm", "-o", out, "--reference", "fixed"], ok,
                ["fit", tmp / "nope.csv", "--emotion", "calm", "-o", tmp / "no.json"], 4,
                lambda p: one_error_line(p, "nope.csv: file not found"), tmp / "no.json")


def models(tmp: Path) -> Case:
    from usdgaze.model.builtin import BUILTIN_NAMES

    def ok(p):
        rows = json.loads(p.stdout)  # all of it arrived: flushed before os._exit
        assert [row["name"] for row in rows] == list(BUILTIN_NAMES)

    return Case(["models", "--json"], ok, ["models", "--bogus"], 2,
                lambda p: one_error_line(p, "unrecognized arguments: --bogus"), tmp / "none")


def inspect(tmp: Path) -> Case:
    def ok(p):
        assert "saccade.direction_deg" in p.stdout and "from saccade" in p.stdout

    return Case(["inspect", "sad"], ok, ["inspect", tmp / "nosuch.json"], 2,
                lambda p: one_error_line(p, "model file not found"), tmp / "nosuch.json")


def evaluate(tmp: Path) -> Case:
    out = tmp / "e.json"

    def ok(p):
        assert p.stdout.startswith("recovery talking 0.05 h: state rows TV max")
        assert json.loads(out.read_text())["recovery"]["hours"] == 0.05

    # recovery needs no recordings, so it runs without ../shared/data
    return Case(["evaluate", "recovery", "--data", tmp, "--hours", "0.05", "--json", out], ok,
                ["evaluate", "coherency", "--data", tmp / "nope", "--json", tmp / "no.json"], 4,
                lambda p: one_error_line(p, "data folder not found"), tmp / "no.json")


def validate(tmp: Path) -> Case:
    good, edited = a_layer(tmp, "good.usda"), a_layer(tmp, "edited.usda")
    layer = Sdf.Layer.FindOrOpen(str(edited))
    layer.SetTimeSample(Sdf.Path("/Character/Head/Eye_R.usdgaze:blink"), 1010, 1.5)
    layer.Save()

    def ok(p):
        assert p.stdout.strip() == f"{good}: gaze layer: ok - 0 error(s), 0 warning(s)"

    def bad(p):
        assert p.stderr == "" and "GZ005" in p.stdout
        # the range, and the default character's two lids that do not show the edit (GZ015)
        assert p.stdout.splitlines()[-1].startswith(f"{edited}: gaze layer: FAIL - 3 error(s)")

    return Case(["validate", good], ok, ["validate", edited], 3, bad, tmp / "none")


def render(tmp: Path) -> Case:
    layer = a_layer(tmp, frames="1001-1004")

    def ok(p):
        frames = sorted(q.name for q in (tmp / "renders").glob("sh010.????.exr"))
        assert frames == [f"sh010.{f}.exr" for f in range(1001, 1005)]
        assert (tmp / "renders" / "sh010.contact.exr").is_file()

    return Case(["render", layer, "-o", tmp / "renders", "--size", "64x36", "--jobs", "2",
                 "--quiet"], ok, ["render", tmp / "none.usda", "-o", tmp / "no"], 4,
                lambda p: one_error_line(p, "none.usda: file not found"), tmp / "no")


def audit(tmp: Path) -> Case:
    fresh, edited = a_layer(tmp, "fresh.usda"), a_layer(tmp, "edited.usda")
    layer = Sdf.Layer.FindOrOpen(str(edited))
    layer.SetTimeSample(Sdf.Path("/Character/Head/Eye_R.usdgaze:blink"), 1010, 1.5)
    layer.Save()

    def ok(p):
        assert json.loads(p.stdout)["verdict"] == "identical"

    def bad(p):
        assert p.stderr == "" and p.stdout.startswith(f"{edited}: different - usdgaze:blink")

    return Case(["audit", fresh, "--json"], ok, ["audit", edited], 3, bad, tmp / "none")


def batch(tmp: Path) -> Case:
    manifest = a_manifest(tmp)
    (tmp / "bad").mkdir()
    (tmp / "bad" / "shots.json").write_text(json.dumps({
        "version": 1, "output_root": "out", "defaults": {"fps": 24, "frames": "1-4"},
        "shots": [{"name": "a", "seed": 1, "emotion": "gleeful"}]}))

    def ok(p):
        for shot in ("sh010", "sh020"):
            assert Sdf.Layer.FindOrOpen(str(shot_layer(tmp, shot))) is not None
        summary = json.loads((tmp / "out" / "batch_summary.json").read_text())
        assert [s["status"] for s in summary["shots"]] == ["generated", "generated"]

    # two pool workers started by the script's own process
    return Case(["batch", manifest, "--jobs", "2", "--quiet"], ok,
                ["batch", tmp / "bad" / "shots.json"], 2,
                lambda p: one_error_line(p, "gleeful"), tmp / "bad" / "out")


def farm(tmp: Path) -> Case:
    manifest = a_manifest(tmp)

    def ok(p):
        names = sorted(q.name for q in (tmp / "bundle").iterdir())
        assert names == ["asset_references.yaml", "openjd_parameters.yaml",
                         "parameter_values.yaml", "template.yaml"]
        import yaml

        values = yaml.safe_load((tmp / "bundle" / "parameter_values.yaml").read_text())
        values = {v["name"]: v["value"] for v in values["parameterValues"]}
        # the workers run the script this process was started as
        assert (values["Usdgaze"], values["ShotRange"]) == (installed_script(), "0-1")

    return Case(["farm", manifest, "-o", tmp / "bundle"], ok,
                ["farm", tmp / "nope.json", "-o", tmp / "no"], 4,
                lambda p: one_error_line(p, "nope.json: manifest not found"), tmp / "no")


def task(tmp: Path) -> Case:
    manifest = a_manifest(tmp)

    def ok(p):
        assert "openjd_progress: 100" in p.stdout
        assert Sdf.Layer.FindOrOpen(str(shot_layer(tmp, "sh010"))) is not None
        assert not shot_layer(tmp, "sh020").parent.exists()  # only the task's own shot

    return Case(["task", "generate", manifest, "--index", "0"], ok,
                ["task", "generate", manifest, "--index", "5"], 2,
                lambda p: one_error_line(p, "--index"), shot_layer(tmp, "sh020").parent)


CASES = {f.__name__: f for f in (generate, analyze, fit, models, inspect, evaluate, validate,
                                 render, audit, batch, farm, task)}


def test_every_command_has_a_script_case():
    assert sorted(CASES) == sorted(COMMANDS)


@pytest.mark.parametrize("command", sorted(CASES))
def test_each_command_runs_and_refuses_through_the_installed_script(command, tmp_path):
    case = CASES[command](tmp_path)
    ok = script(*case.ok, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert ok.stderr == ""
    case.check_ok(ok)
    bad = script(*case.bad, cwd=tmp_path)
    assert bad.returncode == case.bad_code, (bad.stdout, bad.stderr)
    assert "Traceback" not in bad.stderr
    case.check_bad(bad)
    assert not case.not_written.exists()


def test_no_command_help_and_version_leave_through_the_script(tmp_path):
    from usdgaze import __version__

    r = script()
    assert r.returncode == 2
    one_error_line(r, "the following arguments are required: COMMAND")
    r = script("--version")
    assert (r.returncode, r.stdout, r.stderr) == (0, f"usdgaze {__version__}\n", "")
    r = script("batch", "--help")
    assert r.returncode == 0 and "usage: usdgaze batch" in r.stdout and r.stderr == ""


def test_a_closed_standard_output_is_not_an_error_and_the_layer_is_whole(tmp_path):
    # ``usdgaze models | head -1``: the reader is gone before the first write
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        r = script("models", "--json", stdout=write_end, stderr=subprocess.PIPE)
        assert (r.returncode, r.stderr) == (0, "")
        out = tmp_path / "s.usda"
        r = script("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1024",
                   "--fps", "24", "-o", out, stdout=write_end, stderr=subprocess.PIPE)
        assert (r.returncode, r.stderr) == (0, "")
    finally:
        os.close(write_end)
    assert Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]["seed"] == 7
