"""The command line and a manifest refuse exactly the same shot requests (usdgaze/request.py)."""

from __future__ import annotations

import json
import re

import pytest

from usdgaze.cli import main

BASE = {"seed": 1, "emotion": "happy", "frames": "1-24", "fps": 24}
# (manifest fields, the same as generate flags)
REFUSALS = [
    ({"blend": 2.0}, ["--blend", "2"]),
    ({"min_blinks": 100}, ["--min-blinks", "100"]),
    ({"min_blinks": 5000}, ["--min-blinks", "5000"]),
    ({"saccade_scale": 5.0}, ["--saccade-scale", "5"]),
    ({"blink_scale": 1.5}, ["--blink-scale", "1.5"]),
    ({"intensity": 99.0}, ["--intensity", "99"]),
    ({"individuality": 5.0}, ["--individuality", "5"]),
    ({"gaze_blink": 500.0}, ["--gaze-blink", "500"]),
    ({"glissade": 2.0}, ["--glissade", "2"]),
    ({"emotion_timeline": "1:happy,5:nosuch"}, ["--emotion-timeline", "1:happy,5:nosuch"]),
    ({"emotion_timeline": "1:happy,12:sad", "blend": 100.0},
     ["--emotion-timeline", "1:happy,12:sad", "--blend", "100"]),
    ({"emotion_timeline": "1:happy,12:sad", "intensity": 2.0},
     ["--emotion-timeline", "1:happy,12:sad", "--intensity", "2"]),
]


def _line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("fields, flags", REFUSALS, ids=[" ".join(f) for _, f in REFUSALS])
def test_a_request_the_command_line_refuses_a_manifest_refuses_too(fields, flags, tmp_path,
                                                                  capsys):
    shot = {"name": "sh010", **BASE, **fields}
    if "emotion_timeline" in fields:
        del shot["emotion"]
    argv = ["generate", "--seed", "1", "--frames", "1-24", "--fps", "24", "--shot", "sh010",
            *([] if "emotion_timeline" in fields else ["--emotion", "happy"]), *flags,
            "-o", str(tmp_path / "g.usda")]
    assert main(argv) == 2
    said = _line(capsys.readouterr().err).removeprefix("usdgaze: error: ")
    key = next(iter(fields.keys() - {"emotion_timeline"}), "emotion_timeline")
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "shots": [shot]}))
    for command in (["batch", str(manifest)], ["farm", str(manifest), "-o", str(tmp_path / "b")]):
        assert main(command) == 2, command
        line = _line(capsys.readouterr().err)
        # the same refusal: exit 2, one line naming the shot and the setting (in the
        # schema's words for a value out of its range, else in the very words of generate)
        # the manifest names its keys, never the command line's flags (issue 14, item 8)
        assert "shots[0]" in line and " --" not in line, line
        in_keys = re.sub(r"--([a-z][a-z-]*)", lambda m: m.group(1).replace("-", "_"), said)
        assert line.endswith(in_keys) or (key in line and (
            "maximum" in line or "minimum" in line)), (line, in_keys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]  # nothing written


def test_the_checks_are_the_same_code_for_both():
    """Below the command line nothing builds parsed arguments to reuse the CLI's checks."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "usdgaze"
    for path in root.rglob("*.py"):
        if "cli" in path.relative_to(root).parts or path.name == "__main__.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not (name == "argparse" or name.startswith("usdgaze.cli")), \
                    f"{path.relative_to(root)} imports {name}"


def test_a_glissade_asked_for_by_flag_or_manifest_gives_the_same_layer_and_audits(tmp_path,
                                                                                  capsys):
    from pxr import Sdf

    out = tmp_path / "g.usda"
    assert main(["generate", "--emotion", "happy", "--seed", "3", "--frames", "1-48", "--fps",
                 "24", "--shot", "sh010", "--glissade", "0.4", "-o", str(out)]) == 0
    options = dict(Sdf.Layer.FindOrOpen(str(out)).customLayerData["usdgaze"]["options"])
    assert any("glissade" in k.lower() and v == 0.4 for k, v in options.items()), options
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "out", "output": "{shot}.usda",
                                    "shots": [{"name": "sh010", "seed": 3, "emotion": "happy",
                                               "frames": "1-48", "fps": 24, "glissade": 0.4}]}))
    assert main(["batch", str(manifest)]) == 0
    assert (tmp_path / "out" / "sh010.usda").read_bytes() == out.read_bytes()
    capsys.readouterr()
    assert main(["audit", str(out)]) == 0
    assert "identical" in capsys.readouterr().out
