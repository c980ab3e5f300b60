"""The bad-input catalogue, round two (issue 18): classes of hostile input, each guarded at
its mechanism, each with cases here.

The contract is the catalogue's (``tests/test_catalogue.py``): the documented code, exactly
one line on stderr naming the file (or option) and the problem, no traceback, nothing
written. Two things are stricter here: stderr is captured at the file-descriptor level, so
a diagnostic USD prints itself fails the case; and cases that once killed the process, hung
or ran out of memory run through the installed script in a child process with a time limit,
so a regression fails the case instead of the test run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.test_catalogue import (
    GEOMETRY,
    Case,
    _eye_attrs,
    _materialise,
    _sparse,
    _tree,
    good_layer,
    irf,
    layer_edit,
    make_asset,
    model_json,
    npy,
    rows,
    text_file,
)
from usdgaze.cli import main

LIMIT_S = 60  # a case in a child process must finish within this (a hang fails it)
CHILD_MEMORY = 2 << 30  # and stay below this much resident memory


# Runs argv[2:], passes its output and exit code through, and writes its peak resident memory
# (KiB) to argv[1]; a death by signal N comes back as the code 128 + N, as a shell says it.
_MEASURE = """
import resource, subprocess, sys
code = subprocess.run(sys.argv[2:]).returncode
open(sys.argv[1], "w").write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
sys.exit(code if code >= 0 else 128 - code)
"""


def proc(case: Case) -> Case:
    """Run this case in a child process (the installed script)."""
    case.fixtures = (*case.fixtures, "process")
    return case


# --- class 1: sizes a file declares, bounded before anything is allocated -------------------------

ANA = ["analyze", "{d}/rec.csv", "--events-csv", "{d}/out/e.csv"]


def _gap(fmt: str, jump: float) -> bytes:
    body = rows(fmt)
    sep = "\t" if fmt == "tobii" else ","
    col = 0
    out = []
    for k, line in enumerate(body):
        fields = line.split(sep)
        if k >= len(body) // 2:
            fields[col] = f"{float(fields[col]) + jump:.3f}"
        out.append(sep.join(fields))
    return text_file(fmt, out)


def _huge_npy_header(d: Path) -> None:
    from numpy.lib import format as npy_format

    with open(d / "rec.npy", "wb") as handle:
        npy_format.write_array_header_1_0(handle, {
            "descr": irf().dtype.descr, "fortran_order": False, "shape": (10**12,)})


def _nul_tail(d: Path) -> None:
    path = d / "rec.csv"
    path.write_bytes(text_file("generic"))
    with open(path, "r+b") as handle:  # a sparse tail of zeros: 1 GiB that costs no disk
        handle.truncate(1 << 30)


def class_1() -> list[Case]:
    fix = ["analyze", "{d}/rec.csv", "--format", "fixations", "--events-csv", "{d}/out/e.csv",
           *GEOMETRY]
    body = rows("fixations")
    fields = body[5].split(",")
    fields[3] = "1e12"  # duration_ms
    body[5] = ",".join(fields)
    return [
        proc(Case("sizes", "generic: a time gap of 1e7 s", {"rec.csv": _gap("generic", 1e7)},
                  ANA, says="more than a day")),
        proc(Case("sizes", "gazebase: a time gap of 1e10 ms", {"rec.csv": _gap("gazebase", 1e10)},
                  ANA + ["--format", "gazebase"], says="more than a day")),
        proc(Case("sizes", "tobii: a time gap of 1e10 ms", {"rec.tsv": _gap("tobii", 1e10)},
                  ["analyze", "{d}/rec.tsv", "--format", "tobii", "--events-csv",
                   "{d}/out/e.csv", *GEOMETRY], says="more than a day")),
        proc(Case("sizes", "fixations: one duration_ms of 1e12", {"rec.csv": text_file(
            "fixations", body)}, fix, says="duration_ms")),
        proc(Case("sizes", "npy: a 200-byte file declaring 10^12 rows",
                  {"rec.npy": _huge_npy_header},
                  ["analyze", "{d}/rec.npy", "--events-csv", "{d}/out/e.csv"],
                  says="header declares")),
        proc(Case("sizes", "generic: a 1 GiB tail of NUL bytes", {"rec.csv": _nul_tail}, ANA,
                  says="binary")),
    ]


# --- class 2: every layer of a stack checked before USD's text parser sees it ---------------------

DEEP = 20_000


def _deep_body() -> bytes:
    return (b'def "Deep" (\n    customData = {' + b" dictionary a = {" * DEEP + b"}" * DEEP
            + b" }\n)\n{\n}\n")


def _usda(*parts: bytes) -> bytes:
    return b"#usda 1.0\n" + b"".join(parts)


def _stage_over(d: Path, name: str, sublayer: str, kind: str = "sublayer") -> None:
    from pxr import Sdf

    good_layer(d)
    layer = Sdf.Layer.CreateNew(str(d / name))
    if kind == "sublayer":
        layer.subLayerPaths = ["g.usda", sublayer]
    else:
        layer.subLayerPaths = ["g.usda"]
        prim = Sdf.PrimSpec(layer, "Set", Sdf.SpecifierDef)
        prim.referenceList.Prepend(Sdf.Reference(sublayer))
    layer.Save()


def class_2() -> list[Case]:
    closing = _usda(b'def "Z" (doc = "' + b"}" * (DEEP + 10) + b'")\n{\n}\n', _deep_body())
    commented = _usda(b"# " + b"}" * (DEEP + 10) + b"\n", _deep_body())
    single = _usda(b"def \"Z\" (doc = '" + b")" * (DEEP + 10) + b"')\n{\n}\n", _deep_body())

    def deep_file(d: Path) -> None:
        (d / "deep.usda").write_bytes(_usda(_deep_body()))

    def oversized(d: Path) -> None:
        from usdgaze.usd.precheck import MAX_LAYER_BYTES

        path = d / "bad.usda"
        path.write_bytes(b"#usda 1.0\n")
        with open(path, "r+b") as handle:
            handle.truncate(MAX_LAYER_BYTES + 1)

    out = []
    for cmd in ("validate", "render"):
        extra = ["-o", "{d}/out", "--size", "64x36"] if cmd == "render" else []
        out += [
            proc(Case("usd text", f"{cmd}: closing braces in a string, then deep nesting",
                      {"bad.usda": closing}, [cmd, "{d}/bad.usda", *extra], code=4,
                      says="nested more than 200")),
            proc(Case("usd text", f"{cmd}: a shot sublayering a deeply nested layer",
                      {"deep.usda": deep_file,
                       "shot.usda": lambda d: _stage_over(d, "shot.usda", "deep.usda")},
                      [cmd, "{d}/shot.usda", *extra], code=4, says="nested more than 200",
                      names="deep.usda")),
        ]
    out += [
        proc(Case("usd text", "audit: closing braces in a comment, then deep nesting",
                  {"bad.usda": commented}, ["audit", "{d}/bad.usda"], code=4,
                  says="nested more than 200")),
        proc(Case("usd text", "validate: closing parentheses in a single-quoted string",
                  {"bad.usda": single}, ["validate", "{d}/bad.usda"], code=4,
                  says="nested more than 200")),
        proc(Case("usd text", "validate: a shot referencing a deeply nested layer",
                  {"deep.usda": deep_file,
                   "shot.usda": lambda d: _stage_over(d, "shot.usda", "deep.usda", "reference")},
                  ["validate", "{d}/shot.usda"], code=4, says="nested more than 200",
                  names="deep.usda")),
        proc(Case("usd text", "validate: a text layer over the size limit", {"bad.usda": oversized},
                  ["validate", "{d}/bad.usda"], code=4, says="larger than")),
        proc(Case("usd text", "generate --asset: the asset sublayers a deeply nested layer",
                  {"deep.usda": deep_file, "alice.usda": lambda d: _asset_over(d, "deep.usda")},
                  ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps",
                   "24", "--asset", "{d}/alice.usda", "--rig", "xform", "-o", "{d}/out/g.usda"],
                  code=4, says="nested more than 200", names="deep.usda")),
    ]
    return out


def _asset_over(d: Path, sublayer: str) -> None:
    from pxr import Sdf

    make_asset(d)
    layer = Sdf.Layer.FindOrOpen(str(d / "alice.usda"))
    layer.subLayerPaths.append(sublayer)
    layer.Save()


# --- class 3: the sample layout checked before render writes anything ------------------------------

REN = ["render", "{d}/bad.usda", "-o", "{d}/out", "--size", "64x36"]


def _sample(name: str, time: float, value: float, eye: int = 0):
    def edit(layer):
        layer.SetTimeSample(_eye_attrs(layer, name)[eye].path, time, value)
    return edit


def class_3() -> list[Case]:
    return [
        Case("render layout", "one channel with an extra time sample",
             {"bad.usda": layer_edit(_sample("usdgaze:pitch", 5.5, 1.0), "bad.usda")}, REN,
             says="same times"),
        Case("render layout", "a yaw sample at +infinity",
             {"bad.usda": layer_edit(_sample("usdgaze:yaw", 3, float("inf")), "bad.usda")}, REN,
             says="outside"),
        Case("render layout", "a yaw sample of 1e300 (float: infinite)",
             {"bad.usda": layer_edit(_sample("usdgaze:yaw", 3, 1e300, 1), "bad.usda")}, REN,
             says="outside"),
        Case("render layout", "blink of 5",
             {"bad.usda": layer_edit(_sample("usdgaze:blink", 4, 5.0), "bad.usda")}, REN,
             says="outside 0"),
        Case("render layout", "one channel missing a sample",
             {"bad.usda": layer_edit(lambda l: l.EraseTimeSample(
                 _eye_attrs(l, "usdgaze:blink")[1].path, 7), "bad.usda")}, REN,
             says="no sample at time 7"),
    ]


# --- class 5: duplicate checks linear in the number of keys -----------------------------------------

MANY = 200_000  # keys: a quadratic check needs > 60 s (the child's limit) for this many


def _many_keys(prefix: str, n: int = MANY) -> str:
    return ", ".join(f'"{prefix}{k}": 0' for k in range(n))


def class_5() -> list[Case]:
    model = json.loads(model_json())
    model["provenance"] = {}
    text = json.dumps(model)
    model_text = text[:-1] + ', "provenance": {' + _many_keys("k") + ', "k7": 1}}'
    shot = json.dumps({"version": 1, "output_root": "out", "shots": [{}]})
    manifest_text = shot.replace("[{}]", "[{" + _many_keys("x") + ', "x5": 1}]')
    gen = ["generate", "--model", "{d}/m.json", "--seed", "1", "--frames", "1-24", "--fps",
           "24", "-o", "{d}/out/g.usda"]
    bat = ["batch", "{d}/m.json", "--summary", "{d}/out/s.json"]
    csv_head = ",".join(["name"] + ["seed"] * MANY)
    return [
        proc(Case("quadratic", "model JSON: 200k keys, one twice", {"m.json": model_text.encode()},
                  gen, says="twice")),
        proc(Case("quadratic", "manifest JSON: 200k keys, one twice",
                  {"m.json": manifest_text.encode()}, bat, says="twice")),
        proc(Case("quadratic", "CSV manifest: a header of 200k columns",
                  {"m.csv": (csv_head + "\n").encode()},
                  ["batch", "{d}/m.csv", "--summary", "{d}/out/s.json"], says="twice")),
        proc(Case("quadratic", "rig profile: 60k keys, one twice",
                  {"alice.usda": make_asset,
                   "rig.json": ("{" + _many_keys("k", 60_000) + ', "k3": 1}').encode()},
                  ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps",
                   "24", "--asset", "{d}/alice.usda", "--rig", "{d}/rig.json", "-o",
                   "{d}/out/g.usda"], says="twice", names="rig.json")),
    ]


# --- class 6: USD's own diagnostics caught, one line of ours ------------------------------------------


def class_6() -> list[Case]:
    out = []
    stacks = {
        "a sublayer /etc/passwd": ("/etc/passwd", "passwd"),
        "a sublayer cycle onto itself": ("shot.usda", "cycle"),
        "a missing sublayer": ("nope.usda", "not found"),
        "a sublayer /dev/zero": ("/dev/zero", "not a regular file"),
        "a folder as sublayer": ("sub", "folder"),
    }
    for cmd in ("validate", "audit"):
        for name, (sub, says) in stacks.items():
            def make(d, sub=sub):
                (d / "sub").mkdir()
                _stage_over(d, "shot.usda", sub)
            out.append(Case("usd diagnostics", f"{cmd}: {name}", {"shot.usda": make},
                            [cmd, "{d}/shot.usda"], code=4, says=says))

    def a_b(d: Path) -> None:
        from pxr import Sdf

        _stage_over(d, "shot.usda", "b.usda")
        b = Sdf.Layer.CreateNew(str(d / "b.usda"))
        b.subLayerPaths = ["shot.usda"]
        b.Save()
    out.append(Case("usd diagnostics", "audit: an A <-> B sublayer cycle", {"shot.usda": a_b},
                    ["audit", "{d}/shot.usda"], code=4, says="cycle"))
    out.append(Case("usd diagnostics", "generate --asset: the asset sublayers a missing layer",
                    {"alice.usda": lambda d: _asset_over(d, "gone.usda")},
                    ["generate", "--emotion", "happy", "--seed", "1", "--frames", "1-24", "--fps",
                     "24", "--asset", "{d}/alice.usda", "--rig", "xform", "-o", "{d}/out/g.usda"],
                    code=4, says="not found", names="gone.usda"))
    out.append(Case("usd diagnostics", "render: a reference to /dev/zero",
                    {"shot.usda": lambda d: _stage_over(d, "shot.usda", "/dev/zero", "reference")},
                    ["render", "{d}/shot.usda", "-o", "{d}/out", "--size", "64x36"], code=4,
                    says="not a regular file"))
    return out


# --- class 7: audit answers are verdicts ------------------------------------------------------------


def _recorded(edit):
    """Edit the provenance and recompute its digest, as a careful forger would."""
    def apply(layer):
        from usdgaze.usd.contract import provenance_sha256

        data = dict(layer.customLayerData)
        prov = dict(data["usdgaze"])
        edit(prov)
        prov["provenanceSha256"] = provenance_sha256(prov)
        data["usdgaze"] = prov
        layer.customLayerData = data
    return apply


def _option(key, value):
    return _recorded(lambda p: p.__setitem__("options", {**dict(p["options"]), key: value}))


def _retype(layer):
    from pxr import Sdf

    path = _eye_attrs(layer, "usdgaze:pitch")[0].path
    samples = {t: layer.QueryTimeSample(path, t) for t in layer.ListTimeSamplesForPath(path)}
    spec = layer.GetAttributeAtPath(path)
    owner, name = spec.owner, spec.name
    owner.RemoveProperty(spec)
    new = Sdf.AttributeSpec(owner, name, Sdf.ValueTypeNames.Double)
    for t, v in samples.items():
        layer.SetTimeSample(new.path, t, float(v))


def _individual(d: Path) -> None:
    from pxr import Sdf

    path = d / "bad.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "3", "--frames", "1-24", "--fps",
                 "24", "--individuality", "0.5", "--quiet", "-o", str(path)]) == 0
    layer = Sdf.Layer.FindOrOpen(str(path))
    _recorded(lambda p: p.__setitem__("emotionControl", {**dict(p["emotionControl"]),
                                                         "individuality": 1e308}))(layer)
    layer.Save()


def class_7() -> list[Case]:
    aud = ["audit", "{d}/bad.usda"]
    return [
        Case("audit verdicts", "minBlinks 100000, digest recomputed",
             {"bad.usda": layer_edit(_option("minBlinks", 100000), "bad.usda")}, aud, code=3,
             says="minBlinks"),
        Case("audit verdicts", "saccadeScale 1e308, digest recomputed",
             {"bad.usda": layer_edit(_option("saccadeScale", 1e308), "bad.usda")}, aud, code=3,
             says="saccadeScale"),
        Case("audit verdicts", "individuality 1e308, digest recomputed", {"bad.usda": _individual},
             aud, code=3, says="individuality"),
        Case("audit verdicts", "a channel retyped from float to double",
             {"bad.usda": layer_edit(_retype, "bad.usda")}, aud, code=3, says="double"),
        Case("audit verdicts", "one sample erased",
             {"bad.usda": layer_edit(lambda l: l.EraseTimeSample(
                 _eye_attrs(l, "usdgaze:blink")[1].path, 7), "bad.usda")}, aud, code=3,
             says="no sample at time 7"),
    ]


# --- class 8: values finite but absurd ----------------------------------------------------------------


def class_8() -> list[Case]:
    far = rows("generic")
    far[7] = "0.028000,1e308,0.5,1"
    evt = irf()
    evt = evt.astype([(n, "f8") if n == "evt" else (n, evt.dtype[n]) for n in evt.dtype.names])
    evt["evt"][5] = np.nan
    gen = ["generate", "--model", "{d}/m.json", "--seed", "1", "--frames", "1-24", "--fps",
           "24", "-o", "{d}/out/g.usda"]
    generic = {"rec.csv": text_file("generic")}
    return [
        Case("absurd values", "model threshold_deg 1e308", {"m.json": model_json(
            threshold_deg=1e308)}, gen, says="threshold_deg"),
        Case("absurd values", "model node_s 1e300", {"m.json": model_json(node_s=1e300)}, gen,
             says="node_s"),
        Case("absurd values", "recording x of 1e308 degrees", {"rec.csv": text_file(
            "generic", far)}, ANA, says="outside"),
        Case("absurd values", "IRF event label NaN",
             {"rec.npy": npy(evt)}, ["analyze", "{d}/rec.npy", "--events-csv", "{d}/out/e.csv"],
             says="evt"),
        Case("absurd values", "analyze --threshold-deg 1e308", generic,
             ANA + ["--threshold-deg", "1e308"], names="--threshold-deg"),
        Case("absurd values", "analyze --node-rate 1e9", generic, ANA + ["--node-rate", "1e9"],
             names="--node-rate"),
        Case("absurd values", "recording time of 1e300 s", {"rec.csv": text_file(
            "generic", ["1e300,0,0,1"] + rows("generic")[1:])}, ANA, says="beyond any clock"),
    ]


# --- class 9: messages -----------------------------------------------------------------------------


def _utf16(fmt: str, suffix: str) -> dict:
    return {"rec" + suffix: text_file(fmt).decode().encode("utf-16")}


def class_9() -> list[Case]:
    long = "x" * 100_000
    return [
        Case("messages", "an --emotion of 100k characters", {},
             ["generate", "--emotion", long, "--seed", "1", "--frames", "1-24", "--fps", "24",
              "-o", "{d}/out/g.usda"], names="unknown emotion"),
        Case("messages", "a --format of 100k characters", {"rec.csv": text_file("generic")},
             ["analyze", "{d}/rec.csv", "--format", long], names="--format"),
        Case("messages", "a UTF-16 generic CSV (auto format)", _utf16("generic", ".csv"),
             ["analyze", "{d}/rec.csv", "--events-csv", "{d}/out/e.csv"], says="UTF-16"),
        Case("messages", "a UTF-16 generic CSV (--format generic)", _utf16("generic", ".csv"),
             ANA + ["--format", "generic"], says="UTF-16"),
        Case("messages", "a UTF-16 Tobii export", _utf16("tobii", ".tsv"),
             ["analyze", "{d}/rec.tsv", "--format", "tobii", "--events-csv", "{d}/out/e.csv",
              *GEOMETRY], says="UTF-16"),
        Case("messages", "a UTF-16 fixation list", _utf16("fixations", ".csv"),
             ["analyze", "{d}/rec.csv", "--format", "fixations", "--events-csv",
              "{d}/out/e.csv", *GEOMETRY], says="UTF-16"),
    ]


CASES = [*class_1(), *class_2(), *class_3(), *class_5(), *class_6(), *class_7(), *class_8(),
         *class_9()]


def _check(case: Case, d: Path, code: int, out: str, err: str, before: set[str]) -> None:
    named = case.names or next(iter(case.files), None)
    if case.code == 3:  # findings on stdout, stderr quiet
        assert (code, err) == (3, ""), (code, err[-2000:])
        lines = out.strip().splitlines()[-1:]
        assert any(w in out.lower() for w in ("fail", "different", "unverifiable")), out
        assert "identical" not in out
    else:
        lines = err.strip().splitlines()
        assert (code, len(lines)) == (case.code, 1), (code, err[-2000:])
    text = out if case.code == 3 else lines[0]
    assert "Traceback" not in err
    assert "Warning" not in err and "_ReportErrors" not in err, err[-2000:]  # USD's own lines
    assert named in text, text[:600]
    assert case.says in text, text[:600]
    assert len(lines[0]) < 600, lines[0][:600]
    assert "pxrInternal" not in text
    assert _tree(d) == before, sorted(_tree(d) - before)
    assert list((d / "out").iterdir()) == []


@pytest.mark.parametrize("case", CASES, ids=[f"{c.kind}: {c.name}" for c in CASES])
def test_a_hostile_input_gets_its_code_one_line_and_writes_nothing(case, tmp_path, capfd):
    d = tmp_path
    _materialise(case, d)
    capfd.readouterr()
    before = _tree(d)
    argv = [a.replace("{d}", str(d)) for a in case.argv]
    if "process" in case.fixtures:
        from tests.conftest import installed_script

        peak_file = tmp_path.parent / f"{tmp_path.name}.peak"
        try:  # through a fresh parent, whose children's peak memory is this command's alone
            run = subprocess.run([sys.executable, "-c", _MEASURE, str(peak_file),
                                  installed_script(), *argv], capture_output=True, text=True,
                                 timeout=LIMIT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"still running after {LIMIT_S} s")
        assert run.returncode < 128, f"killed by signal {run.returncode - 128}"
        peak = int(peak_file.read_text()) * 1024
        assert peak < CHILD_MEMORY, f"the command used {peak >> 20} MiB"
        code, out, err = run.returncode, run.stdout, run.stderr
    else:
        code = main(argv)
        out, err = capfd.readouterr()
    _check(case, d, code, out, err, before)


def test_every_class_has_at_least_three_cases():
    kinds: dict[str, int] = {}
    for c in CASES:
        kinds[c.kind] = kinds.get(c.kind, 0) + 1
    assert len(kinds) == 8 and min(kinds.values()) >= 3, kinds


# --- what the guards must let through ---------------------------------------------------------------


def test_braces_inside_a_string_are_not_nesting(tmp_path, capfd):
    """300 '{' in a layer's documentation string: a string, not 300 levels (issue 18, class 9)."""
    from pxr import Sdf

    path = good_layer(tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.documentation = "{" * 300 + " and ) ] } too"
    layer.Save()
    capfd.readouterr()
    assert main(["validate", str(path)]) == 0
    out, err = capfd.readouterr()
    assert err == "" and "nested" not in out


def test_the_nesting_scan_reads_strings_comments_and_paths_as_usd_does():
    from usdgaze.usd.precheck import MAX_NESTING, nesting_depth

    deep = b"{" * (MAX_NESTING + 1)
    assert nesting_depth(b'"' + deep + b'"') == 0  # a string
    assert nesting_depth(b"'''" + deep + b"\n'''") == 0  # a triple-quoted string
    assert nesting_depth(b"# " + deep + b"\n") == 0  # a comment
    assert nesting_depth(b"/* " + deep + b" */") == 0
    assert nesting_depth(b"@" + deep + b"@") == 0  # an asset path
    assert nesting_depth(b'"a\\"' + deep + b'"') == 0  # an escaped quote stays inside
    assert nesting_depth(b'"a\\\\"' + deep) > MAX_NESTING  # an escaped backslash does not
    assert nesting_depth(b'"never closed\n' + deep) > MAX_NESTING
    assert nesting_depth(b'"never closed ' + deep) > MAX_NESTING  # counted, not hidden
    assert nesting_depth(b"}" * 1000 + deep) > MAX_NESTING  # closing first cannot hide it


def test_a_real_gaze_layer_and_the_shot_stages_pass_the_precheck(tmp_path):
    from usdgaze.usd.precheck import check_stack

    path = good_layer(tmp_path)
    check_stack(path)  # raises on refusal
    for baseline in (Path(__file__).parent / "baselines").glob("*.usda"):
        check_stack(baseline)


def test_the_curves_plot_draws_at_most_two_points_per_pixel_column():
    from usdgaze.render.plot import _envelope

    xs = np.linspace(0, 1199.9, 5_000_000)
    ys = np.sin(xs)
    ex, ey = _envelope(xs, ys, 1200)
    assert ex.size <= 2 * 1200 and ex.size == ey.size
    assert ey.max() == ys.max() and ey.min() == ys.min()
    small = np.arange(10.0)
    assert _envelope(small, small, 1200)[0] is small
