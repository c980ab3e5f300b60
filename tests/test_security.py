"""Hostile files: nothing escapes the output root, nothing is unpickled or evaluated, and
every size limit holds with a clear message.

(The bad-input catalogue, tests/test_catalogue.py, covers malformed files in bulk; here are
the cases that would do harm if they were accepted.)
"""

from __future__ import annotations

import ast
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

from usdgaze.cli import main

REPO = Path(__file__).resolve().parents[1]
SHOT = {"name": "sh010", "seed": 1, "emotion": "happy", "frames": "1-10", "fps": 24}


def run(capsys, *argv) -> tuple[int, str]:
    capsys.readouterr()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    run.out = out
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    return code, err


def everything_in(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --- nothing is written outside the output root --------------------------------------------------


def _escape(kind: str, work: Path, elsewhere: Path) -> dict:
    """Set up one way out of the root; returns the manifest data."""
    data = {"version": 1, "output_root": "out", "shots": [dict(SHOT)]}
    (work / "out").mkdir()
    if kind == "output_root symlinked out":
        (work / "out").rmdir()
        os.symlink(elsewhere, work / "out")
    elif kind == "shot folder symlinked out":
        os.symlink(elsewhere, work / "out" / "sh010")
    elif kind == "output file symlinked out":
        (work / "out" / "sh010").mkdir()
        (elsewhere / "victim.usda").write_text("precious")
        os.symlink(elsewhere / "victim.usda", work / "out" / "sh010" / "sh010_Character_gaze.usda")
    elif kind == "template folder symlinked out":
        os.symlink(elsewhere, work / "out" / "deep")
        data["output"] = "deep/{shot}.usda"
    elif kind == "output with ..":
        data["shots"][0]["output"] = "x/../../../escaped.usda"
    elif kind == "absolute output":
        data["shots"][0]["output"] = str(elsewhere / "escaped.usda")
    elif kind == "output_root with ..":
        data["output_root"] = "../elsewhere"
    elif kind == "absolute output_root":
        data["output_root"] = str(elsewhere)
    elif kind == "template with ..":
        data["output"] = "../{shot}.usda"
    return data


ESCAPES = ["output_root symlinked out", "shot folder symlinked out", "output file symlinked out",
           "template folder symlinked out", "output with ..", "absolute output",
           "output_root with ..", "absolute output_root", "template with .."]


@pytest.mark.parametrize("fmt", ["json", "yaml"])
@pytest.mark.parametrize("kind", ESCAPES)
def test_a_manifest_cannot_write_outside_its_output_root(kind, fmt, tmp_path, capsys):
    import yaml

    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    data = _escape(kind, work, elsewhere)
    manifest = work / f"shots.{fmt}"
    manifest.write_text(json.dumps(data) if fmt == "json" else yaml.safe_dump(data))
    before = everything_in(elsewhere)
    code, err = run(capsys, "batch", manifest, "--summary", work / "summary.json")
    assert code == 2, err
    assert str(manifest) in err and ("output" in err or "root" in err)
    assert everything_in(elsewhere) == before
    if kind == "output file symlinked out":
        assert (elsewhere / "victim.usda").read_text() == "precious"
    code, err = run(capsys, "task", "generate", manifest, "--index", "0")
    assert code == 2 and everything_in(elsewhere) == before


def test_a_csv_manifest_cannot_write_outside_its_folder(tmp_path, capsys):
    (tmp_path / "work").mkdir()
    for output in ("../escaped.usda", "/tmp/escaped_usdgaze.usda", "a/../../escaped.usda"):
        manifest = tmp_path / "work" / "shots.csv"
        manifest.write_text(f"name,seed,emotion,frames,fps,output\nsh010,1,happy,1-10,24,{output}\n")
        code, err = run(capsys, "batch", manifest)
        assert code == 2 and "output" in err
    assert everything_in(tmp_path) == ["work", "work/shots.csv"]
    assert not Path("/tmp/escaped_usdgaze.usda").exists()


@pytest.mark.parametrize("change, says", [
    ({"curves_prim": "../../Evil"}, "curves_prim"),
    ({"curves_prim": "/Evil"}, "curves_prim"),
    ({"curves_prim": "a/b"}, "curves_prim"),
    ({"output": "/tmp/evil.usda"}, "output"),
    ({"file": "../../evil.usda"}, "file"),
])
def test_a_rig_profile_names_prims_under_the_character_never_files(change, says, tmp_path,
                                                                    capsys):
    from tests.rig_assets import skel_asset

    skel_asset(tmp_path / "alice.usda")
    data = json.loads((REPO / "usdgaze" / "rigs" / "builtin" / "metahuman.json").read_text())
    data.update(change)
    (tmp_path / "rig.json").write_text(json.dumps(data))
    (tmp_path / "out").mkdir()
    before = everything_in(tmp_path)
    code, err = run(capsys, "generate", "--emotion", "happy", "--seed", "1", "--frames", "1-10",
                    "--fps", "24", "--asset", tmp_path / "alice.usda", "--rig",
                    tmp_path / "rig.json", "-o", tmp_path / "out" / "g.usda")
    assert code == 2 and "rig.json" in err and says in err, err
    assert everything_in(tmp_path) == before


def test_eye_prims_outside_the_asset_are_refused(tmp_path, capsys):
    from tests.rig_assets import xform_asset

    xform_asset(tmp_path / "alice.usda")
    for eyes in ("/Elsewhere/Eye_L,Head/Eye_R", "../../Eye_L,Head/Eye_R", "Head/Eye_L,/Other/E"):
        code, err = run(capsys, "generate", "--emotion", "happy", "--seed", "1", "--frames",
                        "1-10", "--fps", "24", "--asset", tmp_path / "alice.usda", "--rig",
                        "xform", "--eyes", eyes, "-o", tmp_path / "g.usda")
        assert code == 2 and "--eyes" in err, err
    assert not (tmp_path / "g.usda").exists()


def test_a_hostile_shot_name_in_a_layer_cannot_steer_where_renders_go(tmp_path, capsys):
    from pxr import Sdf

    layer_path = tmp_path / "g.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-2", "--fps", "24",
                 "--quiet", "-o", str(layer_path)]) == 0
    layer = Sdf.Layer.FindOrOpen(str(layer_path))
    data = dict(layer.customLayerData)
    data["usdgaze"] = {**dict(data["usdgaze"]), "shot": "/tmp/../../etc/passwd"}
    layer.customLayerData = data
    layer.Save()
    (tmp_path / "renders").mkdir()
    code, err = run(capsys, "render", layer_path, "-o", tmp_path / "renders", "--size", "64x36",
                    "--quiet")
    assert code == 0, err
    made = everything_in(tmp_path)
    assert all(m.startswith("renders/") for m in made if m not in ("g.usda", "renders")), made


# --- YAML through the safe loader only, no pickle, no eval ------------------------------------------


@pytest.mark.parametrize("document", [
    "version: 1\nshots: !!python/object/apply:os.system ['touch {marker}']\n",
    "version: 1\nshots: !!python/object/new:os.system ['touch {marker}']\n",
    "version: !!python/name:os.system\nshots: []\n",
    "version: !!python/module:os\nshots: []\n",
    "!!python/object:argparse.Namespace {{version: 1, shots: []}}\n",
    "version: 1\nshots: [!!python/tuple [1, 2]]\n",
])
def test_python_tags_in_yaml_manifests_are_refused_and_never_run(document, tmp_path, capsys):
    marker = tmp_path / "pwned"
    manifest = tmp_path / "shots.yaml"
    manifest.write_text(document.format(marker=marker))
    for argv in (["batch", manifest], ["farm", manifest, "-o", tmp_path / "bundle"],
                 ["task", "generate", manifest, "--index", "0"]):
        code, err = run(capsys, *argv)
        assert code == 2 and str(manifest) in err, err
    assert not marker.exists()
    assert everything_in(tmp_path) == ["shots.yaml"]


class _Boom:
    """Unpickling this would create the marker file."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_npy_recordings_are_loaded_without_pickle(tmp_path, capsys, monkeypatch):
    marker = tmp_path / "pwned"
    rec = tmp_path / "rec.npy"
    buf = io.BytesIO()
    np.save(buf, np.array([_Boom(str(marker)), 1.0], dtype=object), allow_pickle=True)
    rec.write_bytes(buf.getvalue())
    calls = []
    real_load = np.load

    def spy(*args, **kwargs):
        calls.append(kwargs.get("allow_pickle"))
        return real_load(*args, **kwargs)

    monkeypatch.setattr(np, "load", spy)
    code, err = run(capsys, "analyze", rec, "--events-csv", tmp_path / "e.csv")
    assert code == 2 and str(rec) in err and "pickle" in err.lower() or "object" in err.lower()
    assert calls == [False]
    assert not marker.exists() and not (tmp_path / "e.csv").exists()


UNSAFE_CALLS = {"eval", "exec", "compile", "__import__"}
UNSAFE_ATTRS = {("pickle", "load"), ("pickle", "loads"), ("pickle", "Unpickler"),
                ("marshal", "load"), ("marshal", "loads"), ("yaml", "load"),
                ("yaml", "unsafe_load"), ("yaml", "full_load"), ("yaml", "Loader"),
                ("yaml", "UnsafeLoader"), ("yaml", "FullLoader"), ("shelve", "open")}


def test_no_source_file_unpickles_or_evaluates_anything():
    """A static check of the package: no eval/exec, no pickle/marshal/shelve loads, YAML
    only through SafeLoader, and every numpy load with allow_pickle=False."""
    found = []
    for path in sorted((REPO / "usdgaze").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            where = f"{path.relative_to(REPO)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id in UNSAFE_CALLS:
                found.append(f"{where}: {node.func.id}()")
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and (node.value.id, node.attr) in UNSAFE_ATTRS:
                found.append(f"{where}: {node.value.id}.{node.attr}")
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr == "load" and getattr(node.func.value, "id", "") == "np":
                pickle = [k for k in node.keywords if k.arg == "allow_pickle"]
                if not pickle or not (isinstance(pickle[0].value, ast.Constant)
                                      and pickle[0].value.value is False):
                    found.append(f"{where}: np.load without allow_pickle=False")
    assert found == []


# --- limits -------------------------------------------------------------------------------------


def _sparse(path: Path, size: int, head: bytes = b"") -> Path:
    with open(path, "wb") as handle:
        handle.write(head)
        handle.truncate(size)
    return path


@pytest.mark.parametrize("name, head, limit, says", [
    ("rec.csv", b"t,x,y,valid\n", "usdgaze.io.trackers.MAX_RECORDING_BYTES", "larger than"),
    ("rec.npy", b"\x93NUMPY", "usdgaze.io.trackers.MAX_RECORDING_BYTES", "larger than"),
    ("m.json", b"{", "usdgaze.io.model_file.MAX_MODEL_BYTES", "too large"),
    ("shots.json", b"{", "usdgaze.io.manifest_file.MAX_MANIFEST_BYTES", "too large"),
    ("rig.json", b"{", "usdgaze.rigs.MAX_BYTES", "larger than"),
    ("any.json", b"{", "usdgaze.validate.json_files.MAX_BYTES", ""),
])
def test_every_file_size_limit_refuses_a_larger_file_before_reading_it(name, head, limit, says,
                                                                       tmp_path, capsys):
    import importlib

    module, attr = limit.rsplit(".", 1)
    size = getattr(importlib.import_module(module), attr) + 1
    path = _sparse(tmp_path / name, size, head)  # sparse: no disk used, never read whole
    argv = {
        "rec.csv": ["analyze", path], "rec.npy": ["analyze", path],
        "m.json": ["inspect", path], "shots.json": ["batch", path],
        "rig.json": ["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-2", "--fps",
                     "24", "--asset", REPO / "README.md", "--rig", path, "-o", tmp_path / "g.usda"],
        "any.json": ["validate", path],
    }[name]
    code, err = run(capsys, *argv)
    out = run.out
    assert code in (2, 3, 4), err
    assert str(path) in err or str(path) in out
    assert says in err
    assert not (tmp_path / "g.usda").exists()


@pytest.mark.parametrize("fmt", ["generic header", "gazebase header", "eyelink", "tobii"])
def test_the_line_length_limit_is_exact(fmt, tmp_path, capsys):
    """MAX_LINE_CHARS holds for header lines, for every line of the line-by-line formats
    (EyeLink, Tobii), and for any line the exact text path reads; a clean row of numbers is
    read by pyarrow whatever its length (no line is ever held longer than a block)."""
    from tests.test_catalogue import GEOMETRY, HEADERS, rows
    from usdgaze.io.trackers import MAX_LINE_CHARS

    for length, code in ((MAX_LINE_CHARS, 0), (MAX_LINE_CHARS + 1, 2)):
        if fmt.endswith("header"):
            kind = fmt.split()[0]
            head = HEADERS[kind] + ",note_"
            lines = [head + "n" * (length - len(head))] + [r + "," for r in rows(kind)]
            rec, line = tmp_path / "rec.csv", 1
        elif fmt == "eyelink":
            body = rows("eyelink")
            msg = "MSG 1000 "
            lines = [*HEADERS["eyelink"].splitlines(), msg + "m" * (length - len(msg)), *body]
            rec, line = tmp_path / "rec.asc", 3
        else:
            body = rows("tobii")
            lines = [HEADERS["tobii"] + "\tNote", *body]
            lines[2] += "\t" + "n" * (length - len(lines[2]) - 1)
            rec, line = tmp_path / "rec.tsv", 3
        assert len(lines[line - 1]) == length
        rec.write_text("\n".join(lines) + "\n")
        geometry = GEOMETRY if fmt in ("eyelink", "tobii") else []
        got, err = run(capsys, "analyze", rec, *geometry)
        assert got == code, (length, err)
        if code:
            assert f"line {line}: longer than {MAX_LINE_CHARS} characters" in err


def test_the_frame_count_limit(capsys, tmp_path):
    from usdgaze.shot import MAX_FRAMES, parse_frames

    assert parse_frames(f"1-{MAX_FRAMES}") == (1, MAX_FRAMES)
    code, err = run(capsys, "generate", "--emotion", "sad", "--seed", "1", "--frames",
                    f"1-{MAX_FRAMES + 1}", "--fps", "1000", "-o", tmp_path / "g.usda")
    assert code == 2 and f"more than the {MAX_FRAMES}" in err
    assert list(tmp_path.iterdir()) == []


def test_the_sample_count_limit_of_layers_read_back(tmp_path, capsys, monkeypatch):
    from usdgaze.usd import gaze_data

    layer = tmp_path / "g.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-48", "--fps", "24",
                 "--quiet", "-o", str(layer)]) == 0
    monkeypatch.setattr(gaze_data, "MAX_SAMPLES", 20)  # the real one is 2 million
    for cmd in ("validate", "audit", "render"):
        argv = [cmd, layer] + (["-o", tmp_path / "r", "--size", "64x36"] if cmd == "render" else [])
        code, err = run(capsys, *argv)
        assert code == 4 and "samples, more than" in err and "(20)" in err, (cmd, err)
    assert not (tmp_path / "r").exists() or list((tmp_path / "r").iterdir()) == []
