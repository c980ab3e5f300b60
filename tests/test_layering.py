"""The layering holds mechanically (issue 14): what each layer of the package may know.

* pxr is imported only in ``usdgaze/usd/`` (and by the UsdValidation registration);
* nothing below ``usdgaze/cli/`` spells a command-line flag in an error: the core names the
  field (``UsageError(..., field="min_blinks")``, ``ref("emotion_timeline")``) and whoever
  reports it spells it (``--min-blinks`` on the command line, ``min_blinks`` in a manifest);
* no function is longer than 80 lines.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from usdgaze.errors import InputError, UsageError, ref

ROOT = Path(__file__).resolve().parents[1] / "usdgaze"
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]+")
MAX_FUNCTION_LINES = 80
#: ``usdgaze/usd/`` is the USD layer; the validator plug-in registers with UsdValidation
PXR_ALLOWED = ("usd/", "validate/usd_validators.py")
#: advice a verdict (not an error) gives the one command that prints it
FLAG_ADVICE = {("audit.py", "--models")}


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        yield path.relative_to(ROOT).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


def _pxr_importers() -> list[str]:
    found = []
    for rel, tree in _modules():
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "pxr" or n.startswith("pxr.") for n in names):
                found.append(f"{rel}:{node.lineno}")
    return found


def test_pxr_is_imported_only_in_the_usd_layer():
    outside = [f for f in _pxr_importers() if not f.startswith(PXR_ALLOWED)]
    assert not outside, f"pxr imported outside usdgaze/usd/: {outside}"


def _flags_in_raises(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and node.exc.args:
            text = "".join(c.value for c in ast.walk(node.exc.args[0])
                           if isinstance(c, ast.Constant) and isinstance(c.value, str))
            found += [(node.lineno, flag) for flag in FLAG.findall(text)]
    return found


def test_no_error_below_the_command_line_spells_a_flag():
    spelled = []
    for rel, tree in _modules():
        if rel.startswith("cli/"):
            continue
        spelled += [f"{rel}:{line}: {flag}" for line, flag in _flags_in_raises(tree)
                    if (Path(rel).name, flag) not in FLAG_ADVICE]
    assert not spelled, f"errors below usdgaze/cli/ that name flags, not fields: {spelled}"


def test_the_flag_scan_finds_a_flag_spelled_in_an_error():
    tree = ast.parse('def f():\n    raise UsageError(f"--min-blinks: {x} is not a number")\n')
    assert _flags_in_raises(tree) == [(2, "--min-blinks")]


def test_a_field_error_is_spelled_by_whoever_reports_it():
    from usdgaze.batch import manifest_key
    from usdgaze.cli import cli_flag

    exc = UsageError(f"has no effect without {ref('emotion_timeline')}", field="blend")
    assert str(exc) == "blend: has no effect without emotion_timeline"
    assert exc.spelled(cli_flag) == "--blend: has no effect without --emotion-timeline"
    named = UsageError("the shot name is empty", field="shot")
    assert named.spelled(manifest_key) == "name: the shot name is empty"
    assert named.spelled(cli_flag) == "--shot: the shot name is empty"
    plain = InputError("x.csv: line 3: not a number")  # no field: as written
    assert plain.spelled(cli_flag) == str(plain) == "x.csv: line 3: not a number"


@pytest.mark.parametrize("argv, flag_message, key_message", [
    (["--seed", "1", "--frames", "9-1"], "--frames: end 1 is before start 9",
     "frames: end 1 is before start 9"),
    (["--seed", "1", "--frames", "1-24", "--min-blinks", "two"], None, None),
])
def test_the_command_line_and_a_manifest_name_the_same_refusal_their_own_way(
        argv, flag_message, key_message, tmp_path, capsys):
    import json

    from usdgaze.cli import main

    code = main(["generate", "--emotion", "happy", "--fps", "24", *argv,
                 "-o", str(tmp_path / "g.usda")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    if flag_message is None:  # argparse's own refusal of a non-number names its flag
        assert "--min-blinks" in err and "--seed" not in err, err
        return
    assert err.strip().endswith(flag_message), err
    values = dict(zip(argv[::2], argv[1::2]))
    shot = {"name": "sh010", "emotion": "happy", "fps": 24, "seed": 1,
            "frames": values["--frames"]}
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "shots": [shot]}))
    assert main(["batch", str(manifest)]) == 2
    err = capsys.readouterr().err
    assert err.strip().endswith(f"shots[0] (sh010): {key_message}"), err


def _long_functions() -> list[str]:
    found = []
    for rel, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    found.append(f"{rel}:{node.lineno} {node.name} ({lines} lines)")
    return found


def test_no_function_is_longer_than_80_lines():
    assert not _long_functions(), f"split these: {_long_functions()}"
