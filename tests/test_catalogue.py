"""The bad-input catalogue: every input kind, many malformed variants, one rule.

Each case writes its malformed input into a fresh folder, runs the command in-process and
checks the contract of the README's "Exit codes" table: the documented code (2 bad input,
3 a check found problems, 4 unreadable input or unwritable output), exactly one line on
stderr that names the file (or the option) and the problem, no traceback, and nothing
written: the ``out`` folder stays empty and no file appears beside the inputs.

The catalogue is data: ``CASES`` below, grouped by input kind; add a row to add a case.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from usdgaze.cli import main
from usdgaze.model import model_to_dict
from usdgaze.model.builtin import load_builtin

GEOMETRY = ["--screen-px", "1920", "1080", "--screen-mm", "533", "301", "--distance-mm", "565"]
LONG_LINE = "9" * 100_001


@dataclass
class Case:
    kind: str
    name: str
    files: dict[str, bytes | Callable[[Path], None]]
    argv: list[str]
    code: int = 2
    says: str = ""  # a piece of the one stderr line (besides the file's name)
    names: str | None = None  # the name the line must hold (default: the first file)
    fixtures: tuple[str, ...] = ()


# --- recordings --------------------------------------------------------------------------------


def rows(fmt: str, n: int = 1000, rate: float = 250.0) -> list[str]:
    t = np.arange(n) / rate
    if fmt == "generic":
        return [f"{v:.6f},{np.sin(v):.4f},{np.cos(v):.4f},1" for v in t]
    if fmt == "pixels":
        return [f"{v:.6f},{960 + 50 * np.sin(v):.2f},{540 + 50 * np.cos(v):.2f},1" for v in t]
    if fmt == "pupil":
        return [f"{100 + v:.6f},0.9,{10 * np.sin(v):.3f},{10 * np.cos(v):.3f},500.0" for v in t]
    if fmt == "gazebase":
        return [f"{1000 * v:.3f},{np.sin(v):.4f},{np.cos(v):.4f},0" for v in t]
    if fmt == "tobii":
        return [f"{1000 * v:.3f}\t{960 + 50 * np.sin(v):.2f}\t{540 + 50 * np.cos(v):.2f}\tEye Tracker"
                for v in t]
    if fmt == "eyelink":
        return [f"{1000 + 1000 * v:.0f}\t{960 + 50 * np.sin(v):.1f}\t{540 + 50 * np.cos(v):.1f}\t1000.0\t..."
                for v in t]
    if fmt == "fixations":
        return [f"1,SPEAK,0,{200 + k % 7 * 30},{80 + k % 5 * 20},{900 + k % 9 * 20},{500 + k % 4 * 30}"
                for k in range(n // 10)]
    raise AssertionError(fmt)


HEADERS = {
    "generic": "t,x,y,valid", "pixels": "t,x_px,y_px,valid",
    "pupil": "gaze_timestamp,confidence,gaze_point_3d_x,gaze_point_3d_y,gaze_point_3d_z",
    "gazebase": "n,x,y,val",
    "tobii": "Recording timestamp [ms]\tGaze point X\tGaze point Y\tSensor",
    "eyelink": "** CONVERTED FROM x.edf\nSAMPLES GAZE LEFT RATE 250.00 TRACKING CR",
    "fixations": "participant,label,segment,duration_ms,pause_after_ms,center_x_px,center_y_px",
}
SUFFIX = {"generic": ".csv", "pixels": ".csv", "pupil": ".csv", "gazebase": ".csv",
          "tobii": ".tsv", "eyelink": ".asc", "fixations": ".csv"}
SEP = {"tobii": "\t", "eyelink": "\t"}


def text_file(fmt: str, body: list[str] | None = None, header: str | None = None) -> bytes:
    lines = [HEADERS[fmt] if header is None else header] + (rows(fmt) if body is None else body)
    return ("\n".join(lines) + "\n").encode()


def edited(fmt: str, index: int, column: int, value: str) -> bytes:
    body = rows(fmt)
    sep = SEP.get(fmt, ",")
    fields = body[index].split(sep)
    fields[column] = value
    body[index] = sep.join(fields)
    return text_file(fmt, body)


def recording_cases(fmt: str) -> list[Case]:
    name = "rec" + SUFFIX[fmt]
    argv = ["analyze", "{d}/" + name, "--format", fmt, "--events-csv", "{d}/out/events.csv"]
    if fmt in ("pixels", "tobii", "eyelink", "fixations"):
        argv += GEOMETRY
    sep = SEP.get(fmt, ",")
    time_col = 3 if fmt == "fixations" else 0
    x_col = 5 if fmt == "fixations" else (2 if fmt == "pupil" else 1)
    body = rows(fmt)
    mid = len(body) // 2
    backwards = body[:mid] + [body[mid - 100]] + body[mid:]
    repeated = body[:mid] + [body[mid - 1]] + body[mid:]
    slow = rows(fmt, n=60, rate=2.0)
    cases = {
        "empty": (b"", ""),
        "header only": (text_file(fmt, []), ""),
        "truncated mid row": (text_file(fmt, body[:-1])[:-1] + b"\n" + body[-1][:7].encode(), ""),
        "short row": (text_file(fmt, body[:30] + [body[30].split(sep)[0]] + body[31:]), "line"),
        "text in a number": (edited(fmt, 10, x_col, "abc"), ""),
        "text in the time": (edited(fmt, 10, time_col, "12noon"), ""),
        # an EyeLink sample line starts with a digit (others are events): its 'NaN' is 1e999
        "NaN time": (edited(fmt, 10, time_col, "1e999" if fmt == "eyelink" else "nan"), ""),
        "infinite value": (edited(fmt, 10, x_col, "inf"), ""),
        "huge value": (edited(fmt, 10, x_col, "1e309"), ""),
        "time backwards": (text_file(fmt, backwards), ""),
        "time repeating": (text_file(fmt, repeated), ""),
        "rate too low": (text_file(fmt, slow), ""),
        "not UTF-8": (text_file(fmt)[:200] + b"\xff\xfe\xe9" + text_file(fmt)[200:], ""),
        "binary garbage": (bytes(range(256)) * 64, ""),
        "extremely long line": (text_file(fmt, body[:100] + [LONG_LINE] + body[100:]), ""),
        "extremely long header": (text_file(fmt, header=HEADERS[fmt] + sep + LONG_LINE), ""),
    }
    if fmt == "fixations":  # fixations carry durations, not time stamps
        for k in ("time backwards", "time repeating", "rate too low", "NaN time"):
            cases.pop(k)
        cases["negative duration"] = (edited(fmt, 3, 3, "-200"), "durations")
        cases["NaN pause"] = (edited(fmt, 3, 4, "nan"), "durations")
        cases["participant not an id"] = (edited(fmt, 3, 0, "P1"), "participant")
    out = [Case(fmt, k, {name: v[0]}, argv, says=v[1]) for k, v in cases.items()]
    out.append(Case(fmt, "missing file", {}, argv, code=4, says="not found", names=name))
    out.append(Case(fmt, "a folder", {name: lambda d: (d / name).mkdir()}, argv, code=4))
    return out


def npy(data) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, data, allow_pickle=True)
    return buf.getvalue()


def irf(n=1000, rate=500.0, **change):
    a = np.zeros(n, dtype=[("t", "f8"), ("x", "f8"), ("y", "f8"), ("status", "?"), ("evt", "i2")])
    a["t"] = np.arange(n) / rate
    a["x"] = np.sin(a["t"])
    a["y"] = np.cos(a["t"])
    a["status"] = True
    a["evt"] = 1
    for key, (i, v) in change.items():
        a[key][i] = v
    return a


def irf_cases() -> list[Case]:
    argv = ["analyze", "{d}/rec.npy", "--format", "irf", "--events-csv", "{d}/out/events.csv"]
    back = irf()
    back["t"][500:] -= 0.5
    bad = {
        "empty": b"",
        "not numpy": b"t,x,y,valid\n0,0,0,1\n",
        "truncated": npy(irf())[:3000],
        "object array (pickle)": npy(np.array([{"t": 1}, "x"], dtype=object)),
        "no fields": npy(np.zeros(100)),
        "missing field": npy(irf()[["t", "x", "y"]]),
        "one sample": npy(irf(n=1)),
        "zero samples": npy(irf(n=0)),
        "NaN time": npy(irf(t=(10, np.nan))),
        "infinite x": npy(irf(x=(10, np.inf))),
        "time backwards": npy(back),
        "time repeating": npy(irf(t=(11, 10 / 500.0))),
        "rate too low": npy(irf(n=100, rate=5.0)),
        "text field": npy(np.array([("a", "b", "c", "d")] * 10,
                                   dtype=[("t", "U3"), ("x", "U3"), ("y", "U3"), ("status", "U3")])),
        "binary garbage": bytes(range(256)) * 64,
        "2-D fields": npy(np.zeros((10, 10), dtype=[("t", "f8"), ("x", "f8"), ("y", "f8"),
                                                    ("status", "?")])),
    }
    out = [Case("irf", k, {"rec.npy": v}, argv) for k, v in bad.items()]
    out.append(Case("irf", "missing file", {}, argv, code=4, names="rec.npy"))
    return out


# --- model files ----------------------------------------------------------------------------------


def model_json(**change) -> bytes:
    data = model_to_dict(load_builtin("sad"))
    for key, value in change.items():
        data[key] = value
    return json.dumps(data).encode()


def model_cases() -> list[Case]:
    gen = ["generate", "--model", "{d}/m.json", "--seed", "1", "--frames", "1-24", "--fps", "24",
           "-o", "{d}/out/g.usda"]
    good = model_to_dict(load_builtin("sad"))
    dup = json.dumps(good)[:-1] + ', "emotion": "happy"}'
    bad = {
        "empty": b"",
        "not JSON": b"emotion: sad\n",
        "truncated": model_json()[:-40],
        "a list": b"[1, 2, 3]",
        "deeply nested": b"[" * 100_000 + b"]" * 100_000,
        "not UTF-8": model_json()[:50] + b"\xff\xfe" + model_json()[50:],
        "binary garbage": bytes(range(256)) * 64,
        "NaN probability": model_json().replace(b'"transitions": [[', b'"transitions": [[NaN, ', 1),
        "huge number": model_json().replace(b'"transitions": [[', b'"transitions": [[1e999, ', 1),
        "an integer of 5000 digits": model_json()[:-1] + b', "x": ' + b"9" * 5000 + b"}",
        "future format version": model_json(formatVersion=99),
        "negative probability": None,
        "rows not summing to 1": None,
        "wrong matrix size": None,
        "duplicate key": dup.encode(),
        "extremely long line": model_json()[:-1] + b', "pad": "' + b"x" * 200_000 + b'"}',
    }
    if b"formatVersion" not in model_json():
        bad.pop("future format version")
    t = good["transitions"]
    neg = [list(r) for r in t]
    neg[0] = [-0.5, 1.0, 0.5]
    bad["negative probability"] = model_json(transitions=neg)
    unsummed = [list(r) for r in t]
    unsummed[0] = [0.2, 0.2, 0.2]
    bad["rows not summing to 1"] = model_json(transitions=unsummed)
    bad["wrong matrix size"] = model_json(transitions=[r[:2] for r in t[:2]])
    out = [Case("model", k, {"m.json": v}, gen) for k, v in bad.items()]
    out.append(Case("model", "too large", {"m.json": lambda d: _sparse(d / "m.json", 17 << 20)},
                    gen, says="too large"))
    out.append(Case("model", "missing", {}, gen, says="not found", names="m.json"))
    out.append(Case("model", "inspect: not JSON", {"m.json": b"{"},
                    ["inspect", "{d}/m.json"]))
    return out


def _sparse(path: Path, size: int) -> None:
    with open(path, "wb") as handle:
        handle.truncate(size)


# --- manifests ------------------------------------------------------------------------------------

GOOD_SHOT = {"name": "sh010", "seed": 1, "emotion": "happy", "frames": "1-10", "fps": 24}


def manifest(**change) -> bytes:
    data = {"version": 1, "output_root": "out", "shots": [dict(GOOD_SHOT)]}
    data.update(change)
    return json.dumps(data).encode()


def manifest_cases() -> list[Case]:
    def b(name):
        return ["batch", "{d}/" + name, "--summary", "{d}/out/summary.json"]

    j, y, c = b("m.json"), b("m.yaml"), b("m.csv")
    csv_head = "name,seed,emotion,frames,fps,output"
    cases = [
        ("json", "empty", "m.json", b"", j, ""),
        ("json", "not a mapping", "m.json", b"[]", j, ""),
        ("json", "truncated", "m.json", manifest()[:-10], j, ""),
        ("json", "deeply nested", "m.json", b'{"version": 1, "shots": ' + b"[" * 100_000
         + b"]" * 100_000 + b"}", j, ""),
        ("json", "NaN seed", "m.json", manifest().replace(b'"seed": 1', b'"seed": NaN'), j, ""),
        ("json", "huge seed", "m.json", manifest(shots=[{**GOOD_SHOT, "seed": 2**70}]), j, ""),
        ("json", "fractional seed", "m.json", manifest(shots=[{**GOOD_SHOT, "seed": 1.5}]), j, ""),
        ("json", "duplicate key", "m.json", manifest()[:-1] + b', "version": 1}', j, "twice"),
        ("json", "future version", "m.json", manifest(version=7), j, "version"),
        ("json", "not UTF-8", "m.json", b'{"version": 1, "shots": [{"name": "sh\xe9"}]}', j, ""),
        ("json", "binary garbage", "m.json", bytes(range(256)) * 16, j, ""),
        ("json", "no shots", "m.json", manifest(shots=[]), j, ""),
        ("json", "output with ..", "m.json",
         manifest(shots=[{**GOOD_SHOT, "output": "../../evil.usda"}]), j, ""),
        ("json", "absolute output", "m.json",
         manifest(shots=[{**GOOD_SHOT, "output": "/tmp/evil.usda"}]), j, ""),
        ("json", "absolute output_root", "m.json", manifest(output_root="/tmp"), j, ""),
        ("json", "frames backwards", "m.json",
         manifest(shots=[{**GOOD_SHOT, "frames": "10-1"}]), j, ""),
        ("json", "extremely long name", "m.json",
         manifest(shots=[{**GOOD_SHOT, "name": "a" * 100_000}]), j, ""),
        ("yaml", "empty", "m.yaml", b"", y, ""),
        ("yaml", "python object tag", "m.yaml",
         b"version: 1\nshots: !!python/object/apply:os.system ['touch pwned']\n", y, ""),
        ("yaml", "python name tag", "m.yaml", b"version: !!python/name:os.system\nshots: []\n", y, ""),
        ("yaml", "bad indentation", "m.yaml", b"version: 1\nshots:\n - name: a\n  seed: 1\n", y, ""),
        ("yaml", "duplicate key", "m.yaml", b"version: 1\nversion: 1\nshots: []\n", y, "twice"),
        ("yaml", "deeply nested", "m.yaml", b"version: 1\nshots: " + b"[" * 1000 + b"]" * 1000
         + b"\n", y, ""),
        ("yaml", "tab indentation", "m.yaml", b"version: 1\nshots:\n\t- name: a\n", y, ""),
        ("yaml", "octal seed", "m.yaml",
         b"version: 1\noutput_root: out\nshots:\n  - {name: a, seed: 010, emotion: happy, "
         b"frames: '1-10', fps: 24}\n", y, "octal"),
        ("yaml", "future version", "m.yaml", b"version: 2\nshots: []\n", y, ""),
        ("yaml", "binary garbage", "m.yaml", bytes(range(256)) * 16, y, ""),
        ("yaml", "a scalar", "m.yaml", b"just text\n", y, ""),
        ("csv", "empty", "m.csv", b"", c, ""),
        ("csv", "header only", "m.csv", (csv_head + "\n").encode(), c, ""),
        ("csv", "unknown column", "m.csv", b"name,colour\na,red\n", c, "colour"),
        ("csv", "duplicate column", "m.csv", b"name,seed,seed\na,1,2\n", c, "twice"),
        ("csv", "negative seed", "m.csv", (csv_head + "\na,-1,happy,1-10,24,\n").encode(), c, "seed"),
        ("csv", "fractional seed", "m.csv", (csv_head + "\na,1.5,happy,1-10,24,\n").encode(), c,
         "seed"),
        ("csv", "text fps", "m.csv", (csv_head + "\na,1,happy,1-10,fast,\n").encode(), c, "fps"),
        ("csv", "too many fields", "m.csv", (csv_head + "\na,1,happy,1-10,24,x.usda,9\n").encode(),
         c, ""),
        ("csv", "duplicate names", "m.csv",
         (csv_head + "\na,1,happy,1-10,24,\na,2,happy,1-10,24,\n").encode(), c, "duplicate"),
        ("csv", "output with ..", "m.csv",
         (csv_head + "\na,1,happy,1-10,24,../evil.usda\n").encode(), c, ""),
        ("csv", "not UTF-8", "m.csv", b"name,seed\nsh\xe9,1\n", c, ""),
        ("csv", "NUL bytes", "m.csv", b"name,seed\na\0,1\n", c, ""),
        ("csv", "extremely long line", "m.csv", ("name,seed\n" + "a" * 200_000 + ",1\n").encode(),
         c, ""),
        ("other", "unknown extension", "m.toml", b"version = 1\n", b("m.toml"), "extension"),
        ("other", "too large", "m.json", lambda d: _sparse(d / "m.json", 17 << 20), j, "too large"),
    ]
    out = [Case("manifest", f"{kind}: {name}", {fname: data}, argv, says=says)
           for kind, name, fname, data, argv, says in cases]
    out.append(Case("manifest", "missing", {}, j, code=4, names="m.json"))
    out.append(Case("manifest", "farm: future version", {"m.json": manifest(version=3)},
                    ["farm", "{d}/m.json", "-o", "{d}/out/bundle"]))
    out.append(Case("manifest", "farm task: index out of range", {"m.json": manifest()},
                    ["task", "generate", "{d}/m.json", "--index", "5"], says="index",
                    names="--index"))
    return out


# --- rig profiles ---------------------------------------------------------------------------------


def xform_profile(**change) -> bytes:
    data = json.loads((Path(__file__).resolve().parents[1] / "usdgaze" / "rigs" / "builtin"
                       / "xform.json").read_text())
    data.update(change)
    return json.dumps(data).encode()


def make_asset(d: Path) -> None:
    from tests.rig_assets import xform_asset

    xform_asset(d / "alice.usda")


def rig_cases() -> list[Case]:
    argv = ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps", "24",
            "--asset", "{d}/alice.usda", "--rig", "{d}/rig.json", "-o", "{d}/out/g.usda"]
    bad = {
        "empty": b"",
        "not JSON": b"mode: xform\n",
        "truncated": xform_profile()[:-20],
        "deeply nested": b"[" * 100_000 + b"]" * 100_000,
        "not UTF-8": xform_profile()[:40] + b"\xff" + xform_profile()[40:],
        "binary garbage": bytes(range(256)) * 16,
        "future version": xform_profile(version=9),
        "unknown mode": xform_profile(mode="puppet"),
        "duplicate key": xform_profile()[:-1] + b', "mode": "arkit"}',
        "NaN sign": xform_profile().replace(b'"yaw": 1', b'"yaw": NaN'),
        "zero axis": xform_profile(neutral={"up": [0, 0, 0], "facing": [0, 0, 1],
                                            "eye_forward": [0, 0, 1]}),
        "huge limits": xform_profile(limits_deg={"yaw": 1e309}),
        "eye path with ..": xform_profile(eyes={"left": "../../Evil", "right": "Head/Eye_R"}),
        "absolute eye path outside": xform_profile(eyes={"left": "/Elsewhere/Eye", "right": "Head/Eye_R"}),
        "a list": b"[]",
        "unknown key": xform_profile(output="/tmp/evil.usda"),
    }
    out = [Case("rig", k, {"alice.usda": make_asset, "rig.json": v}, argv, names="rig.json")
           for k, v in bad.items()]
    out.append(Case("rig", "missing profile", {"alice.usda": make_asset}, argv, code=4,
                    names="rig.json"))
    out.append(Case("rig", "too large", {"alice.usda": make_asset,
                                          "rig.json": lambda d: _sparse(d / "rig.json", 2 << 20)},
                    argv, names="rig.json"))
    out.append(Case("rig", "unknown built-in", {"alice.usda": make_asset},
                    [a.replace("{d}/rig.json", "puppet") for a in argv], names="--rig"))
    return out


# --- USD layers -----------------------------------------------------------------------------------


def good_layer(d: Path, name="g.usda") -> Path:
    assert main(["generate", "--emotion", "sad", "--seed", "3", "--frames", "1-24", "--fps", "24",
                 "--quiet", "-o", str(d / name)]) == 0
    return d / name


def layer_edit(edit: Callable, name="g.usda") -> Callable[[Path], None]:
    def make(d: Path) -> None:
        from pxr import Sdf

        path = good_layer(d, name)
        layer = Sdf.Layer.FindOrOpen(str(path))
        edit(layer)
        layer.Save()
    return make


def _set_meta(key, value):
    def edit(layer):
        data = dict(layer.customLayerData)
        data["usdgaze"] = {**dict(data["usdgaze"]), key: value}
        layer.customLayerData = data
    return edit


def _set_yaw(value):
    def edit(layer):
        for spec in _eye_attrs(layer, "usdgaze:yaw"):
            layer.SetTimeSample(spec.path, layer.ListTimeSamplesForPath(spec.path)[3], value)
    return edit


def _eye_attrs(layer, name):
    from pxr import Sdf

    found = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: found.append(layer.GetAttributeAtPath(p))
                   if p.IsPropertyPath() and p.name == name else None)
    return found


def layer_cases() -> list[Case]:
    out = []
    usda_head = b"#usda 1.0\n"
    for cmd, extra in (("validate", []), ("audit", []), ("render", ["-o", "{d}/out"])):
        argv = [cmd, "{d}/bad.usda", *extra]
        if cmd == "render":
            argv += ["--size", "64x36"]
        bad = {
            "empty": (b"", 4),
            "garbage text": (b"this is not a layer\n", 4),
            "binary garbage": (bytes(range(256)) * 16, 4),
            "not UTF-8": (usda_head + b'def "A\xff" {}\n', 4),
            "truncated": (lambda d: _truncated(d, "bad.usda"), 4),
        }
        for name, (data, code) in bad.items():
            out.append(Case(f"layer ({cmd})", name, {"bad.usda": data}, argv, code=code))
        out.append(Case(f"layer ({cmd})", "missing", {}, argv, code=4, names="bad.usda"))
        out.append(Case(f"layer ({cmd})", "a folder", {"bad.usda": lambda d: (d / "bad.usda").mkdir()},
                        argv, code=4))
        out.append(Case(f"layer ({cmd})", "unknown extension", {"bad.txt": b"#usda 1.0\n"},
                        [a.replace("bad.usda", "bad.txt") for a in argv], code=4))
        out.append(Case(f"layer ({cmd})", "binary .usdc garbage", {"bad.usdc": b"PXR-USDC" + bytes(500)},
                        [a.replace("bad.usda", "bad.usdc") for a in argv], code=4))
    check = {  # validate and audit report these as findings (exit 3)
        "yaw of 1e30": _set_yaw(1e30),
        "yaw NaN": _set_yaw(float("nan")),
        "future formatVersion": _set_meta("formatVersion", 99),
        "seed as text": _set_meta("seed", "seven"),
        "negative seed": _set_meta("seed", -5),
        "frame range backwards": _set_meta("frameEnd", -100),
        "options not a dictionary": _set_meta("options", 1.0),  # found by test_properties
    }
    for cmd in ("validate", "audit"):
        for name, edit in check.items():
            out.append(Case(f"layer ({cmd})", name, {"bad.usda": layer_edit(edit, "bad.usda")},
                            [cmd, "{d}/bad.usda"], code=3, says=""))
    return out


def _truncated(d: Path, name: str) -> None:
    path = good_layer(d, name)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


# --- command-line values --------------------------------------------------------------------------

GEN = ["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-24", "--fps", "24",
       "-o", "{d}/out/g.usda"]


def with_flag(base, flag, value):
    argv = list(base)
    if flag in argv:
        argv[argv.index(flag) + 1] = value
    else:
        argv += [flag, value]
    return argv


def cli_cases() -> list[Case]:
    generic = {"rec.csv": text_file("generic")}
    ana = ["analyze", "{d}/rec.csv", "--events-csv", "{d}/out/e.csv"]
    fit = ["fit", "{d}/rec.csv", "--emotion", "sad", "-o", "{d}/out/m.json"]
    layer = {"g.usda": lambda d: good_layer(d)}
    ren = ["render", "{d}/g.usda", "-o", "{d}/out", "--size", "64x36"]
    values = [
        (GEN, {}, "--seed", "-3"), (GEN, {}, "--seed", "0x10"), (GEN, {}, "--seed", "7.0"),
        (GEN, {}, "--seed", "1e3"), (GEN, {}, "--seed", "９"),
        (GEN, {}, "--intensity", "99"), (GEN, {}, "--intensity", "nan"),
        (GEN, {}, "--blink-scale", "2"), (GEN, {}, "--saccade-scale", "-1"),
        (GEN, {}, "--min-blinks", "-1"), (GEN, {}, "--min-blinks", "100000"),
        (GEN, {}, "--individuality", "5"), (GEN, {}, "--blend", "inf"),
        (GEN, {}, "--emotion-timeline", "garbage"), (GEN, {}, "--emotion-timeline", "5:sad,1:happy"),
        (GEN, {}, "--emotion-timeline", "1:sad@99"),
        (GEN, {}, "--frames", "1-" + "9" * 400), (GEN, {}, "--fps", "1" * 400),
        (GEN, {}, "--fps", "24/-1"), (GEN, {}, "--base", "gleeful"), (GEN, {}, "--rig", "xform"),
        (GEN, {}, "-o", "{d}/out/g.usdz"), (GEN, {}, "-o", "{d}/out/g"),
        (ana, generic, "--node-rate", "0"), (ana, generic, "--node-rate", "nan"),
        (ana, generic, "--node-ms", "-100"), (ana, generic, "--threshold-deg", "inf"),
        (ana, generic, "--blink-share", "7"), (ana, generic, "--reference", "somewhere"),
        (ana, generic, "--reference-point", "1,2,3"), (ana, generic, "--format", "docx"),
        (ana, generic, "--eye", "third"), (ana, generic, "--participants", "9-1"),
        (ana, generic, "--screen-px", "0"),
        (fit, generic, "--alpha", "-1"), (fit, generic, "--alpha", "nan"),
        (fit, generic, "--emotion", " "), (fit, generic, "--name", ""),
        (fit, generic, "-o", "{d}/out/m.txt"),
        (fit, generic, "--classes", "{d}/missing.json"), (fit, generic, "--blinks-from", "gleeful"),
        (ren, layer, "--size", "0x0"), (ren, layer, "--size", "wide"),
        (ren, layer, "--size", "100000x100000"), (ren, layer, "--step", "0"),
        (ren, layer, "--step", "-2"), (ren, layer, "--jobs", "0"), (ren, layer, "--frames", "24-1"),
        (ren, layer, "--frames", "500-600"), (ren, layer, "--compression", "bogus"),
        (ren, layer, "--font", "{d}/missing.ttf"), (ren, layer, "--pixel-type", "int"),
    ]
    out = []
    named = {"{d}/missing.json": "missing.json", "gleeful": "gleeful",
             "{d}/missing.ttf": "missing.ttf"}
    for base, files, flag, value in values:
        argv = with_flag(base, flag, value)
        shown = value if len(value) < 30 else value[:12] + "..."
        out.append(Case("command line", f"{base[0]} {flag} {shown}", dict(files), argv,
                        names=named.get(value, flag)))
    out.append(Case("command line", "batch --jobs 0", {"m.json": manifest()},
                    ["batch", "{d}/m.json", "--jobs", "0", "--summary", "{d}/out/s.json"],
                    names="--jobs"))
    out.append(Case("command line", "batch --only unknown", {"m.json": manifest()},
                    ["batch", "{d}/m.json", "--only", "nope", "--summary", "{d}/out/s.json"],
                    names="--only"))
    out.append(Case("command line", "unknown command", {}, ["frobnicate"], names="frobnicate"))
    out.append(Case("command line", "analyze: unknown extension and header",
                    {"rec.xyz": b"alpha,beta\n1,2\n"}, ["analyze", "{d}/rec.xyz"],
                    says="unknown recording format"))
    out.append(Case("command line", "analyze: output is a folder", generic,
                    ["analyze", "{d}/rec.csv", "--events-csv", "{d}/out"], code=4, names="out"))
    out.append(Case("command line", "render -o a file", {**layer, "f": b"x"},
                    ["render", "{d}/g.usda", "-o", "{d}/f", "--size", "64x36"], code=4, names="f"))
    out.append(Case("command line", "farm -o a file", {"m.json": manifest(), "f": b"x"},
                    ["farm", "{d}/m.json", "-o", "{d}/f"], names="-o"))
    return out


# --- outputs over inputs: no command ever destroys an input (usdgaze/io/paths.py) ---------------


def _link(name: str, target: str, hard: bool = False) -> Callable[[Path], None]:
    def make(d: Path) -> None:
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        if hard:
            os.link(d / target, d / name)
        else:
            os.symlink(target, d / name)
    return make


def _yaml_manifest(**change) -> bytes:
    import yaml

    return yaml.safe_dump(json.loads(manifest(**change))).encode()


def data_loss_cases() -> list[Case]:
    rec = {"rec.csv": text_file("generic")}
    alice_shot = {"name": "alice", "seed": 1, "emotion": "happy", "frames": "1-10", "fps": 24,
                  "characters": [{"name": "Alice", "asset": "alice.usda", "rig": "xform"}]}
    twins = [dict(GOOD_SHOT, name="a", output="x.usda"),
             dict(GOOD_SHOT, name="b", output="alias/x.usda")]
    batch = lambda m: ["batch", "{d}/" + m, "--summary", "{d}/out/summary.json"]
    cases = [
        Case("outputs over inputs", "analyze --events-csv the recording", rec,
             ["analyze", "{d}/rec.csv", "--events-csv", "{d}/rec.csv"], says="the recording"),
        Case("outputs over inputs", "analyze --nodes-csv the recording", rec,
             ["analyze", "{d}/rec.csv", "--nodes-csv", "{d}/rec.csv"], says="the recording"),
        Case("outputs over inputs", "analyze --nodes-csv through a symlinked folder",
             {**rec, "sub/alias": _link("sub/alias", "..")},
             ["analyze", "{d}/rec.csv", "--nodes-csv", "{d}/sub/alias/rec.csv"],
             says="the recording"),
        Case("outputs over inputs", "analyze --events-csv a hard link of the recording",
             {**rec, "hard.csv": _link("hard.csv", "rec.csv", hard=True)},
             ["analyze", "{d}/rec.csv", "--events-csv", "{d}/hard.csv"], says="the recording"),
        Case("outputs over inputs", "analyze: both tables into one file", rec,
             ["analyze", "{d}/rec.csv", "--events-csv", "{d}/out/t.csv", "--nodes-csv",
              "{d}/out/./t.csv"], says="the same file", names="t.csv"),
        Case("outputs over inputs", "fit -o the --classes file", {**rec, "c.json": b"{}"},
             ["fit", "{d}/rec.csv", "--emotion", "sad", "--classes", "{d}/c.json", "-o",
              "{d}/c.json"], says="the --classes file", names="c.json"),
        Case("outputs over inputs", "batch: a shot's output is a character's asset",
             {"m.json": manifest(output_root=".", output="{shot}.usda", shots=[alice_shot]),
              "alice.usda": make_asset},
             batch("m.json"), says="alice.usda", names="m.json"),
        Case("outputs over inputs", "batch: two outputs, one file through a symlink",
             {"m.json": manifest(output_root=".", shots=twins), "alias": _link("alias", ".")},
             batch("m.json"), says="the same file", names="x.usda"),
        Case("outputs over inputs", "batch: the summary is the manifest",
             {"m.json": manifest()}, ["batch", "{d}/m.json", "--summary", "{d}/m.json"],
             says="the manifest", names="--summary"),
        Case("outputs over inputs", "farm: the bundle's template is the manifest",
             {"template.yaml": _yaml_manifest()}, ["farm", "{d}/template.yaml", "-o", "{d}"],
             says="the manifest", names="template.yaml"),
        Case("outputs over inputs", "farm: the manifest in the bundle folder",
             {"b": lambda d: (d / "b").mkdir() or (
                 d / "b" / "openjd_parameters.yaml").write_bytes(_yaml_manifest())},
             ["farm", "{d}/b/openjd_parameters.yaml", "-o", "{d}/b/"], says="the manifest",
             names="openjd_parameters.yaml"),
        Case("outputs over inputs", "generate -o the asset", {"alice.usda": make_asset},
             ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps", "24",
              "--asset",
              "{d}/alice.usda", "--rig", "xform", "-o", "{d}/out/../alice.usda"],
             says="the --asset file", names="alice.usda"),
    ]
    return cases


def name_cases() -> list[Case]:
    """Names and paths a file system or a line-based tool cannot take (issue 18, class 4)."""
    gen = ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps", "24",
           "-o"]
    batch = lambda: ["batch", "{d}/m.json", "--summary", "{d}/out/summary.json"]
    wide = "\u00e9" * 150  # 150 letters, 300 bytes in UTF-8
    shot = lambda **change: dict(GOOD_SHOT, **change)
    return [
        Case("names and paths", "generate -o with a newline", {}, [*gen, "{d}/out/a\nb.usda"],
             says="control character", names="a\\nb.usda"),
        Case("names and paths", "generate -o with a tab", {}, [*gen, "{d}/out/a\tb.usda"],
             says="control character", names="a\\tb.usda"),
        Case("names and paths", "generate -o a name of 300 bytes", {},
             [*gen, "{d}/out/" + wide + ".usda"], says="305 bytes", names="-o"),
        Case("names and paths", "generate -o inside a file", {"f": b"x"}, [*gen, "{d}/f/x.usda"],
             code=4, says="is not a folder", names="f"),
        Case("names and paths", "validate a layer whose name has a newline",
             {"a\nb.usda": lambda d: good_layer(d).rename(d / "a\nb.usda")},
             ["validate", "{d}/a\nb.usda"],
             says="control character", names="a\\nb.usda"),
        Case("names and paths", "validate a path of an over-long name", {},
             ["validate", "{d}/" + "a" * 300 + ".usda"], code=4, names="aaaa"),
        Case("names and paths", "render -o a folder name of 300 bytes",
             {"g.usda": lambda d: good_layer(d)},
             ["render", "{d}/g.usda", "-o", "{d}/out/" + wide, "--size", "64x36"],
             says="bytes", names="-o"),
        Case("names and paths", "farm -o a folder name of 300 bytes", {"m.json": manifest()},
             ["farm", "{d}/m.json", "-o", "{d}/out/" + wide], says="bytes", names="-o"),
        Case("names and paths", "a shot name with a trailing newline",
             {"m.json": manifest(shots=[shot(name="sh010\n")])}, batch(), says="prim name",
             names="m.json"),
        Case("names and paths", "a character name with a trailing newline",
             {"m.json": manifest(shots=[shot(characters=[{"name": "Bob\n"}])])}, batch(),
             says="prim name", names="m.json"),
        Case("names and paths", "shot names that differ only in case",
             {"m.json": manifest(shots=[shot(), shot(name="SH010")])}, batch(),
             says="case-insensitive", names="SH010"),
        Case("names and paths", "a NUL byte in an output template",
             {"m.json": manifest(output="{shot}\u0000x.usda")}, batch(),
             says="control character", names="\\x00"),
        Case("names and paths", "an output template of 300 bytes in one name",
             {"m.json": manifest(output=wide + "{shot}.usda")}, batch(), says="bytes",
             names="m.json"),
        Case("names and paths", "outputs that differ only in case",
             {"m.json": manifest(shots=[shot(output="a.usda"), shot(name="b", output="A.usda")])},
             batch(), says="case-insensitive", names="A.usda"),
    ]


CASES = [*(c for fmt in HEADERS for c in recording_cases(fmt)), *irf_cases(), *model_cases(),
         *manifest_cases(), *rig_cases(), *layer_cases(), *cli_cases(), *data_loss_cases(),
         *name_cases()]


def _materialise(case: Case, d: Path) -> None:
    (d / "out").mkdir()
    for name, data in case.files.items():
        if callable(data):
            data(d)
        elif data is not None:
            (d / name).write_bytes(data)


def _tree(d: Path) -> dict[str, str]:
    """Every path under ``d`` with what it holds (a file's bytes' digest, a link's target):
    an input overwritten in place shows as well as a file added."""
    import hashlib

    tree = {}
    for folder, dirs, files in os.walk(d):  # symlinked folders are listed, not followed
        for name in dirs + files:
            p = Path(folder) / name
            rel = str(p.relative_to(d))
            if p.is_symlink():
                tree[rel] = "-> " + os.readlink(p)
            elif p.is_file():
                tree[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            else:
                tree[rel] = "folder"
    return tree


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a warning on stderr breaks "one line"
@pytest.mark.parametrize("case", CASES, ids=[f"{c.kind}: {c.name}" for c in CASES])
def test_a_bad_input_gets_its_code_one_line_and_writes_nothing(case, tmp_path, capsys):
    d = tmp_path
    _materialise(case, d)
    capsys.readouterr()
    before = _tree(d)
    argv = [a.replace("{d}", str(d)) for a in case.argv]
    code = main(argv)
    out, err = capsys.readouterr()
    named = case.names or next(iter(case.files), None) or Path(argv[1]).name
    if case.code == 3:  # a check's findings are its report on stdout; stderr stays quiet
        assert (code, err) == (3, ""), (code, err[-2000:])
        lines = out.strip().splitlines()[-1:]
        assert any(w in out.lower() for w in ("fail", "different", "unverifiable")), out
    else:
        lines = err.strip().splitlines()
        assert (code, len(lines)) == (case.code, 1), (code, err[-2000:])
    assert "Traceback" not in err
    assert named in (out if case.code == 3 else lines[0]), lines[0]
    assert case.says in lines[0], lines[0]
    assert len(lines[0]) < 600, lines[0][:600]
    assert "pxrInternal" not in lines[0]  # USD's own prefix is stripped: the message stays
    after = _tree(d)
    assert after == before, sorted(set(after.items()) ^ set(before.items()))
    assert list((d / "out").iterdir()) == []


def test_the_catalogue_has_at_least_ten_variants_of_every_input_kind():
    kinds = {}
    for c in CASES:
        kind = c.kind.split(" (")[0]
        kinds[kind] = kinds.get(kind, 0) + 1
    assert set(kinds) >= {*HEADERS, "irf", "model", "manifest", "rig", "layer", "command line",
                          "outputs over inputs", "names and paths"}
    assert min(kinds.values()) >= 10, kinds


SCRIPT_SAMPLE = [next(c for c in CASES if c.kind == kind and c.code != 3 and c.name == name)
                 for kind, name in (("generic", "NaN time"), ("tobii", "short row"),
                                    ("eyelink", "binary garbage"), ("irf", "object array (pickle)"),
                                    ("model", "deeply nested"), ("manifest", "yaml: python object tag"),
                                    ("rig", "duplicate key"), ("layer (validate)", "truncated"),
                                    ("command line", "generate --seed -3"))]


@pytest.mark.parametrize("case", SCRIPT_SAMPLE, ids=[f"{c.kind}: {c.name}" for c in SCRIPT_SAMPLE])
def test_the_installed_script_gives_the_same_code_and_line(case, tmp_path):
    """A sample of the catalogue through the console script: a real process, same contract."""
    import subprocess

    from tests.conftest import installed_script

    _materialise(case, tmp_path)
    before = _tree(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in case.argv]
    proc = subprocess.run([installed_script(), *argv], capture_output=True, text=True,
                          timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert (proc.returncode, len(lines)) == (case.code, 1), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert _tree(tmp_path) == before
