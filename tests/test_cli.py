"""The command line, in-process and through the installed ``usdgaze`` script."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf

from usdgaze.io.model_file import write_model
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin

MAIN_JOB = ("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1240",
            "--fps", "24", "-o")


def test_the_main_job_writes_a_layer_and_says_so(run_usdgaze, tmp_path):
    out = tmp_path / "sh010_gaze.usda"
    r = run_usdgaze(*MAIN_JOB, out)
    assert r.code == 0, r.err
    assert "wrote" in r.out and r.err == ""
    data = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
    assert data["shot"] == "sh010_gaze"  # defaults to the output's stem
    assert data["emotion"] == "sad" and data["seed"] == 7


def test_rerunning_the_main_job_gives_the_same_bytes(run_usdgaze, tmp_path):
    a, b = tmp_path / "a" / "sh010.usda", tmp_path / "b" / "sh010.usda"
    a.parent.mkdir()
    b.parent.mkdir()
    assert run_usdgaze(*MAIN_JOB, a).code == 0
    assert run_usdgaze(*MAIN_JOB, b).code == 0
    assert a.read_bytes() == b.read_bytes()


def test_the_script_and_the_library_write_the_same_bytes(tmp_path, capsys):
    import subprocess

    from tests.conftest import installed_script
    from usdgaze.cli import main

    a, b = tmp_path / "x" / "s.usdc", tmp_path / "y" / "s.usdc"
    a.parent.mkdir()
    b.parent.mkdir()
    assert main([*MAIN_JOB, str(a), "--quiet"]) == 0
    subprocess.run([installed_script(), *MAIN_JOB, str(b), "--quiet"], check=True)
    assert a.read_bytes() == b.read_bytes()


def test_shot_character_and_initial_state_are_recorded(run_usdgaze, tmp_path):
    out = tmp_path / "x.usdc"
    r = run_usdgaze(*MAIN_JOB, out, "--shot", "sh020", "--character", "Hero",
                    "--initial-state", "blink", "--quiet")
    assert r.code == 0, r.err
    assert r.out == ""
    layer = Sdf.Layer.FindOrOpen(str(out))
    data = layer.customLayerData["usdgaze"]
    assert (data["shot"], data["character"]) == ("sh020", "Hero")
    assert data["options"]["initialState"] == "blink"
    assert layer.defaultPrim == "Hero"


def test_a_model_file_can_replace_the_builtin(run_usdgaze, tmp_path):
    model_path = tmp_path / "mine.json"
    write_model(load_builtin("listening"), model_path)
    out = tmp_path / "m.usda"
    r = run_usdgaze("generate", "--model", model_path, "--seed", "1", "--frames", "1-48",
                    "--fps", "24", "-o", out)
    assert r.code == 0, r.err
    data = Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]
    assert data["emotion"] == "listening"
    assert data["models"] == {"listening": load_builtin("listening").sha256}


def test_models_lists_every_builtin_with_its_provenance(run_usdgaze):
    r = run_usdgaze("models")
    assert r.code == 0
    for name in BUILTIN_NAMES:
        assert name in r.out
    assert "no emotion-labelled recordings" in r.out
    rows = json.loads(run_usdgaze("models", "--json").out)
    assert [row["name"] for row in rows] == list(BUILTIN_NAMES)
    assert all(len(row["sha256"]) == 64 for row in rows)


def test_help_shows_an_example(run_usdgaze):
    r = run_usdgaze("generate", "--help")
    assert r.code == 0 and "example:" in r.out and "--frames 1001-1240" in r.out


@pytest.mark.parametrize("command", ["generate", "fit", "farm", "batch", "render", "validate",
                                     "audit", "analyze", "evaluate", "inspect", "models"])
def test_every_help_example_keeps_its_line_breaks(run_usdgaze, command):
    # a docstring's backslash-newline would join an example's lines into one with runs of
    # spaces (fit and farm did until a new user saw it)
    r = run_usdgaze(command, "--help")
    assert r.code == 0
    for line in r.out.splitlines():
        if line.lstrip().startswith("usdgaze ") or line.lstrip().startswith("openjd "):
            assert "    " not in line.strip().split("#")[0].rstrip(), line


def test_the_version_is_printed(run_usdgaze):
    from usdgaze import __version__

    r = run_usdgaze("--version")
    assert r.code == 0 and __version__ in r.out


BAD = {
    "unknown emotion": (["--emotion", "gleeful"], "unknown emotion 'gleeful'"),
    "end before start": (["--frames", "1240-1001"], "end 1001 is before start 1240"),
    "frames not a range": (["--frames", "ten"], "--frames"),
    "absurd frame count": (["--frames", "1-99999999"], "more than"),
    "fps zero": (["--fps", "0"], "--fps"),
    "fps negative": (["--fps", "-24"], "--fps"),
    "fps text": (["--fps", "fast"], "--fps"),
    "fps infinite": (["--fps", "inf"], "--fps"),
    "fps nan": (["--fps", "nan"], "--fps"),
    "fps over zero": (["--fps", "24/0"], "--fps"),
    "negative seed": (["--seed", "-1"], "--seed"),
    "fractional seed": (["--seed", "1.5"], "--seed"),
    "huge seed": (["--seed", str(2**40)], "--seed"),
    "bad character": (["--character", "1st hero"], "--character"),
    "bad initial state": (["--initial-state", "sleep"], "initial-state"),
    "missing model": (["--model", "/nonexistent/model.json"], "model file not found"),
    "unknown extension": (["-o", "{tmp}/out.abc"], "unknown extension"),
    "missing seed": (["--seed", None], "--seed"),
    "fps vanishingly small": (["--fps", "1e-300"], "--fps"),
    "fps overflowing": (["--fps", "1e400"], "--fps"),
    "frame beyond an int": (["--frames", "3000000000-3000000001"], "--frames"),
    "shot longer than a day": (["--frames", "1-900000", "--fps", "1"], "more than a shot may"),
    "seed with underscores": (["--seed", "1_000"], "--seed"),
}


def _args(tmp_path, change):
    args = {"--emotion": "sad", "--seed": "7", "--frames": "1001-1240", "--fps": "24",
            "-o": str(tmp_path / "out.usda")}
    for key, value in zip(change[::2], change[1::2]):
        if value is None:
            args.pop(key)
        else:
            args[key] = value.format(tmp=tmp_path) if isinstance(value, str) else value
    return ["generate"] + [x for kv in args.items() for x in kv]


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_input_exits_2_with_one_line_and_writes_nothing(case, run_usdgaze, tmp_path):
    change, expected = BAD[case]
    r = run_usdgaze(*_args(tmp_path, change))
    assert r.code == 2, (r.out, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert expected in lines[0]
    assert "Traceback" not in r.err
    assert list(tmp_path.iterdir()) == []


def test_a_broken_model_file_exits_2_naming_file_and_field(run_usdgaze, tmp_path):
    bad = tmp_path / "bad.json"
    from usdgaze.model import model_to_dict

    data = model_to_dict(load_builtin("sad"))
    data["transitions"][1] = [0.5, 0.0, 0.2]
    bad.write_text(json.dumps(data))
    r = run_usdgaze("generate", "--model", bad, "--seed", "1", "--frames", "1-10", "--fps", "24",
                    "-o", tmp_path / "o.usda")
    assert r.code == 2
    assert str(bad) in r.err and "transitions[1]" in r.err and len(r.err.splitlines()) == 1
    assert not (tmp_path / "o.usda").exists()


def test_an_output_that_cannot_be_written_exits_4(run_usdgaze, tmp_path):
    r = run_usdgaze(*MAIN_JOB, tmp_path / "missing" / "x.usda")
    assert r.code == 4 and len(r.err.splitlines()) == 1 and "does not exist" in r.err
    r = run_usdgaze(*MAIN_JOB, "/proc/x.usda")
    assert r.code == 4 and "cannot write" in r.err and "Traceback" not in r.err


def test_no_command_is_a_usage_error(run_usdgaze):
    r = run_usdgaze()
    assert r.code == 2 and len(r.err.splitlines()) == 1


def test_generate_does_not_import_image_or_plotting_libraries():
    import subprocess
    import sys

    code = ("import sys; from usdgaze.cli import main; "
            "main(['generate','--emotion','sad','--seed','1','--frames','1-24','--fps','24',"
            "'-o',sys.argv[1],'--quiet']); "
            "bad=[m for m in sys.modules if m.split('.')[0] in "
            "('OpenImageIO','OpenEXR','matplotlib','jsonschema','yaml','scipy')]; "
            "print(','.join(bad))")
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([sys.executable, "-c", code, os.path.join(d, "x.usda")],
                             capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_standard_output_that_cannot_be_written_exits_4_after_a_complete_layer(tmp_path):
    import subprocess

    from tests.conftest import installed_script

    out = tmp_path / "s.usda"
    with open("/dev/full", "w") as full:
        proc = subprocess.run([installed_script(), *MAIN_JOB, str(out)], stdout=full,
                              stderr=subprocess.PIPE, text=True)
    assert proc.returncode == 4 and "standard output" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert Sdf.Layer.FindOrOpen(str(out)) is not None


def test_sigterm_stops_generate_with_143_and_leaves_no_partial_file(tmp_path):
    import signal
    import subprocess
    import time

    from tests.conftest import installed_script

    out = tmp_path / "long.usdc"
    proc = subprocess.Popen([installed_script(), "generate", "--emotion", "happy", "--seed", "1",
                             "--frames", "1-400000", "--fps", "24", "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
