"""The provenance is one typed value, and the only code that spells its keys (decision 027)."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import pytest

from usdgaze.cli import main
from usdgaze.provenance import (
    KEYS,
    PROVENANCE_KEYS,
    Provenance,
    ProvenanceError,
    RigRecord,
    TargetRecord,
    option_key,
    provenance_sha256,
)
from usdgaze.synth.curves import SynthOptions
from usdgaze.usd.gaze_data import read_gaze

PACKAGE = Path(__file__).resolve().parents[1] / "usdgaze"
GEN = ["generate", "--seed", "7", "--frames", "1001-1030", "--fps", "24", "--quiet"]


def _layer(tmp_path, *flags) -> dict:
    out = tmp_path / "sh010.usda"
    assert main([*GEN, *flags, "-o", str(out)]) == 0
    return dict(read_gaze(out).provenance)


@pytest.mark.parametrize("flags", [
    ("--emotion", "sad"),
    ("--emotion", "happy", "--lids", "follow", "--gaze-blink", "20", "--glissade", "0.3",
     "--min-blinks", "2", "--saccade-scale", "1.5", "--initial-state", "blink"),
    ("--emotion-timeline", "1001:happy,1015:sad@1.5", "--individuality", "0.2",
     "--mode", "listening"),
], ids=["plain", "options", "emotion-control"])
def test_a_written_provenance_reads_back_into_the_same_dictionary(tmp_path, flags):
    recorded = _layer(tmp_path, *flags)
    typed = Provenance.from_dict(recorded)
    assert typed.to_dict() == recorded  # the same keys, values and provenanceSha256
    assert typed.provenance_sha256 == recorded["provenanceSha256"] == provenance_sha256(recorded)
    SynthOptions(**typed.synth_options())  # the options are SynthOptions fields


def test_a_rigged_layers_rig_and_target_read_back_as_records():
    rig = RigRecord("xform", "a" * 64, "builtin:xform", "xform", "alice.usd", "b" * 64,
                    {"left": "/A/Eye_L", "right": "/A/Eye_R"})
    assert RigRecord.from_dict(rig.to_dict(), "xform") == rig
    assert rig.eye_pair() == ("/A/Eye_L", "/A/Eye_R")
    target = TargetRecord("/Bob/Head", "sh010.usda", "c" * 64, "target-stage", "default")
    assert TargetRecord.from_dict(target.to_dict()) == target
    with pytest.raises(ProvenanceError, match="rig 'xform' is recorded without its profile"):
        RigRecord.from_dict({**rig.to_dict(), "assetSha256": 5}, "xform")
    with pytest.raises(ProvenanceError, match="without its prim and stage"):
        TargetRecord.from_dict({"prim": "/Bob/Head"})


def _edit(recorded: dict, key: str, value) -> dict:
    out = dict(recorded)
    if value is _DROP:
        del out[key]
    elif key.startswith("options."):
        out["options"] = {**out["options"], key.split(".", 1)[1]: value}
    else:
        out[key] = value
    return out


_DROP = object()
REFUSALS = [
    ("colour", "blue", "provenance key 'colour' is not known"),
    ("seed", _DROP, "provenance key 'seed' is missing or not a int"),
    ("seed", True, "provenance key 'seed' is missing or not a int"),
    ("frameStart", "1001", "provenance key 'frameStart' is missing or not a int"),
    ("intensity", float("nan"), "provenance key 'intensity' is missing or not a number"),
    ("models", ["sad"], "provenance key 'models' is missing or not a dict"),
    ("formatVersion", 2, "formatVersion 2; this usdgaze reads 1"),
    ("options.lidFollowsPitch", True, "option 'lidFollowsPitch' is not known"),
    ("options.initialState", 5, "option 'initialState' is 5, not text"),
    ("options.minBlinks", 2.5, "option 'minBlinks' is 2.5, not a whole number"),
    ("options.saccadeScale", "big", "option 'saccadeScale' is 'big', not a number"),
    ("options.rig", 3, "option 'rig' is 3, not a name"),
    ("rig", {"profile": "xform"}, "rig 'default' is recorded without its profile and asset"),
    ("target", {"prim": "/Bob"}, "the look-at target is recorded without its prim and stage"),
]


@pytest.mark.parametrize("key, value, says", REFUSALS, ids=[
    f"{k}={'(absent)' if v is _DROP else repr(v)}"[:40] for k, v, _ in REFUSALS])
def test_a_provenance_with_an_unknown_missing_or_ill_typed_value_is_refused_naming_the_key(
        tmp_path, key, value, says):
    recorded = _layer(tmp_path, "--emotion", "sad")
    with pytest.raises(ProvenanceError) as caught:
        Provenance.from_dict(_edit(recorded, key, value))
    assert says in str(caught.value)


def test_the_rules_file_checks_the_keys_and_types_the_provenance_type_requires():
    from usdgaze.resources import schemas_dir

    rules = json.loads((schemas_dir() / "gaze_rules.json").read_text(encoding="utf-8"))
    (rule,) = [r for r in rules["rules"] if r["check"] == "provenance"]
    python = {"int": int, "string": str, "double": float, "dictionary": dict}
    assert {k: python[v] for k, v in rule["keys"].items()} == PROVENANCE_KEYS


def test_every_option_key_is_a_synth_options_field_in_camel_case():
    names = [f.name for f in dataclasses.fields(SynthOptions)]
    keys = [option_key(n) for n in names]
    assert len(set(keys)) == len(keys)
    assert option_key("gaze_blink_deg") == "gazeBlinkDeg" and option_key("lids") == "lids"


# --- the keys are spelled in one module ------------------------------------------------------

def _all_keys() -> set[str]:
    keys = {k.key for k in KEYS}
    keys |= {option_key(f.name) for f in dataclasses.fields(SynthOptions)}
    keys |= set(RigRecord._KEYS.values()) | set(TargetRecord._KEYS.values())
    keys |= {"lidFollowsPitch"}  # the key nothing wrote (issue 14): never read again
    return keys


#: keys that are camelCase spell nothing but the provenance: no module may hold them
DISTINCT = {k for k in _all_keys() if k != k.lower()}
#: keys that are plain words (shot, seed, asset, ...) are also manifest keys and names:
#: no module may look them up in a provenance-like dictionary (prov[...], meta.get(...))
WORDS = _all_keys() - DISTINCT
_PROVENANCE_NAMES = ("prov", "meta", "recorded", "customlayerdata", "customdata")


def _provenance_like(node: ast.AST) -> bool:
    name = node.id if isinstance(node, ast.Name) else \
        node.attr if isinstance(node, ast.Attribute) else ""
    if isinstance(node, ast.Call):  # prov.get("options") ...: the dictionary it returns
        return _provenance_like(node.func)
    if isinstance(node, ast.Attribute) and _provenance_like(node.value):
        return True
    return any(p in name.lower() for p in _PROVENANCE_NAMES)


#: dictionaries of other formats with provenance-like names, whose plain-word keys are their
#: own: a model file's provenance (usdgaze/model/, analysis, the model commands) and the
#: emotion control's metadata (usdgaze/model/control.py); camelCase keys are still refused
OTHER_FORMATS = ("usdgaze/model/", "usdgaze/analysis/", "usdgaze/cli/models.py",
                 "usdgaze/cli/inspect.py", "usdgaze/cli/fit.py")


def _offences(tree: ast.AST, words: bool = True) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                node.value in DISTINCT:
            out.append((node.lineno, node.value))
        key = None
        if isinstance(node, ast.Subscript) and _provenance_like(node.value):
            key = node.slice
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                node.func.attr in ("get", "pop", "setdefault") and node.args and \
                _provenance_like(node.func.value):
            key = node.args[0]
        elif isinstance(node, ast.Compare) and len(node.ops) == 1 and \
                isinstance(node.ops[0], (ast.In, ast.NotIn)) and \
                _provenance_like(node.comparators[0]):
            key = node.left
        if words and isinstance(key, ast.Constant) and key.value in WORDS:
            out.append((node.lineno, key.value))
    return out


def test_no_module_but_the_provenance_module_spells_the_provenance_keys():
    offences = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "provenance.py" and path.parent == PACKAGE:
            continue
        name = path.relative_to(PACKAGE.parent).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        words = not name.startswith(OTHER_FORMATS)
        offences += [f"{name}:{line}: {key!r}" for line, key in _offences(tree, words)]
    assert offences == []


@pytest.mark.parametrize("code", [
    'x = d["frameStart"]',
    'x = prov["seed"]',
    'x = data.provenance.get("emotion")',
    'ok = "rig" in provenance',
    'x = meta.get("options").get("lidClosedDeg")',
])
def test_the_key_scan_finds_a_key_spelled_elsewhere(code):
    assert _offences(ast.parse(code))  # the scan above can fail
