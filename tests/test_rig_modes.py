"""The rig modes are modules behind one registry (docs/decisions/028): the schema and the
registry agree, no code outside the modes branches on a mode's name, and a mode added to
the registry alone is prepared, written and read back by generate and validate."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf

from tests.rig_assets import xform_asset
from usdgaze.cli import main
from usdgaze.resources import schemas_dir
from usdgaze.rigs import BUILTIN_RIGS, load_builtin_rig
from usdgaze.usd import rig_modes
from usdgaze.usd.contract import YAW
from usdgaze.usd.rig_modes.base import RigMode, RigState, set_samples

PACKAGE = Path(rig_modes.__file__).resolve().parents[2]  # usdgaze/
MODES_DIR = Path(rig_modes.__file__).resolve().parent
COMMON_KEYS = {"format", "version", "name", "description", "mode"}
FRAMES = ["--emotion", "happy", "--seed", "5", "--frames", "1001-1024", "--fps", "24",
          "--quiet"]


def _schema() -> dict:
    return json.loads((schemas_dir() / "rig_profile.schema.json").read_text(encoding="utf-8"))


def test_the_registry_has_exactly_the_modes_the_profile_schema_allows():
    assert list(rig_modes.MODES) == _schema()["properties"]["mode"]["enum"]
    for name, mode in rig_modes.MODES.items():
        assert isinstance(mode, RigMode) and mode.name == name
        assert (MODES_DIR / f"{name}.py").is_file(), f"mode {name} is not a module of its own"


def test_mode_specific_keys_are_the_schemas_keys_beyond_the_common_ones():
    properties = set(_schema()["properties"])
    assert set(rig_modes.MODE_SPECIFIC_KEYS) == properties - COMMON_KEYS
    for mode in rig_modes.MODES.values():
        assert mode.profile_keys <= set(rig_modes.MODE_SPECIFIC_KEYS), mode.name


@pytest.mark.parametrize("name", BUILTIN_RIGS)
def test_every_key_of_a_builtin_profile_is_read_by_its_mode(name):
    profile = load_builtin_rig(name)
    keys = set(profile.data) - COMMON_KEYS
    assert keys <= rig_modes.rig_mode(profile.mode).profile_keys


def test_a_key_only_other_modes_read_is_refused_naming_them(tmp_path):
    from usdgaze.errors import InputError
    from usdgaze.rigs import profile_from_dict

    data = dict(load_builtin_rig("arkit").data, neutral={"up": [0, 1, 0]})
    with pytest.raises(InputError, match=r"neutral: not used by arkit profiles \(only by "
                                         r"default / xform / usdskel\)"):
        profile_from_dict(data, "p.json")


# -- nothing outside the modes branches on a mode's name ---------------------------------------


def _names_a_mode(node: ast.AST) -> bool:
    """``mode``, ``x_mode``, ``x.mode``, ``x.get("mode")``, ``x["mode"]``, ``str(...)`` of one."""
    if isinstance(node, ast.Name):
        return node.id == "mode" or node.id.endswith("_mode")
    if isinstance(node, ast.Attribute):
        return node.attr == "mode"
    if isinstance(node, ast.Subscript):
        return isinstance(node.slice, ast.Constant) and node.slice.value == "mode"
    if isinstance(node, ast.Call) and node.args:
        func = node.func
        if isinstance(func, ast.Attribute) and func.attr == "get":
            return isinstance(node.args[0], ast.Constant) and node.args[0].value == "mode"
        if isinstance(func, ast.Name) and func.id == "str":
            return _names_a_mode(node.args[0])
    return False


def _literals(node: ast.AST) -> set[str]:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return set().union(*map(_literals, node.elts)) if node.elts else set()
    return set()


def mode_comparisons(source: str) -> list[str]:
    """Comparisons of a mode with a rig mode's name (``mode == "xform"``, ``x.mode in
    ("usdskel", "arkit")``) in Python source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            parts = [node.left, *node.comparators]
            if any(map(_names_a_mode, parts)) and \
                    any(_literals(p) & set(rig_modes.MODES) for p in parts):
                found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def test_the_scan_finds_a_branch_on_a_mode_name():
    source = ('if profile.mode == "xform": pass\n'
              'elif mode in ("usdskel", "arkit"): pass\n'
              'ok = rig.get("mode") != "metahuman"\n'
              'fine = data.mode == "stage"\n')
    assert len(mode_comparisons(source)) == 3


def test_no_module_outside_the_rig_modes_branches_on_a_mode_name():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if MODES_DIR in path.parents:
            continue
        found += [f"{path.relative_to(PACKAGE)}:{hit}"
                  for hit in mode_comparisons(path.read_text(encoding="utf-8"))]
    assert found == []


def test_no_state_is_kept_as_a_private_attribute_read_back_with_a_default():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id == "getattr" and len(node.args) == 3 \
                    and isinstance(node.args[0], ast.Name) and node.args[0].id == "self" \
                    and isinstance(node.args[1], ast.Constant) \
                    and str(node.args[1].value).startswith("_"):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert found == []


def test_a_rig_target_holds_what_modes_share_and_the_state_its_mode_prepared(tmp_path):
    from dataclasses import fields

    from tests.rig_assets import skel_asset
    from usdgaze.usd.rig_modes.metahuman import CurvesState
    from usdgaze.usd.rig_modes.usdskel import SkelState
    from usdgaze.usd.rig_modes.xform import XformState
    from usdgaze.usd.rigs import RigTarget, prepare_rig

    assert [f.name for f in fields(RigTarget)] == [
        "profile", "asset", "asset_sha256", "root", "up_axis", "meters_per_unit", "existing",
        "rig"]
    xform, skel = xform_asset(tmp_path / "x.usda"), skel_asset(tmp_path / "s.usda")
    target = prepare_rig(xform, "xform")
    assert type(target.rig) is XformState and target.rig.channels_on_eyes
    assert target.eyes == {"left": "/Alice/Head/Eye_L", "right": "/Alice/Head/Eye_R"}
    target = prepare_rig(skel, "usdskel")
    assert type(target.rig) is SkelState and target.rig.skeleton.endswith("Skel")
    assert target.eyes == {"left": "Root/Head/Eye_L", "right": "Root/Head/Eye_R"}
    target = prepare_rig(skel, "arkit")
    assert type(target.rig) is SkelState and target.eyes == {}
    assert len(target.rig.blend_shapes) == 14
    target = prepare_rig(skel, "metahuman")
    assert type(target.rig) is CurvesState and target.eyes == {}


# -- a mode is one module and a registry entry -------------------------------------------------


class ToyState(RigState):
    """Writes the left eye's yaw, doubled, on a Scope of its own."""

    def write(self, layer, root, eyes, lid_closed_deg):
        prim = Sdf.PrimSpec(root, "usdgaze_Toy", Sdf.SpecifierDef, "Scope")
        attr = Sdf.AttributeSpec(prim, "look", Sdf.ValueTypeNames.Float)
        times, yaw = eyes[0][YAW]
        set_samples(layer, attr.path, times, (2.0 * np.asarray(yaw)).tolist())


class ToyMode(RigMode):
    name = "toy"
    profile_keys = frozenset({"signs"})

    def __init__(self):
        self.calls = []

    def check_profile(self, data, where):
        self.calls.append("check_profile")

    def prepare(self, stage, root, target, names, what):
        self.calls.append("prepare")
        return ToyState(target.profile)

    def read_back(self, ctx):
        self.calls.append("read_back")
        assert ctx.root is not None and set(ctx.samples) == {"left", "right"}
        return []


def test_a_mode_added_to_the_registry_alone_is_prepared_written_and_read_back(tmp_path,
                                                                            monkeypatch):
    import jsonschema

    import usdgaze.rigs

    toy = ToyMode()
    monkeypatch.setitem(rig_modes.MODES, "toy", toy)
    schema = _schema()
    schema["properties"]["mode"]["enum"].append("toy")  # the schema's part of adding one
    monkeypatch.setattr(usdgaze.rigs, "_validator",
                        lambda: jsonschema.Draft202012Validator(schema))
    profile = tmp_path / "toy.json"
    profile.write_text(json.dumps({"format": "usdgaze-rig-profile", "version": 1,
                                   "name": "toy", "mode": "toy", "signs": {"yaw": -1}}))
    asset = xform_asset(tmp_path / "alice.usda")
    out = tmp_path / "gaze.usda"
    assert main(["generate", *FRAMES, "--asset", str(asset), "--rig", str(profile),
                 "-o", str(out)]) == 0
    assert toy.calls[:2] == ["check_profile", "prepare"]
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert layer.customLayerData["usdgaze"]["rig"]["mode"] == "toy"
    look = Sdf.Path("/Alice/usdgaze_Toy.look")
    yaw = Sdf.Path("/Alice/usdgaze_L.usdgaze:yaw")
    times = layer.ListTimeSamplesForPath(look)
    assert len(times) > 24 and list(times) == list(layer.ListTimeSamplesForPath(yaw))
    assert all(layer.QueryTimeSample(look, t) == pytest.approx(
        2.0 * layer.QueryTimeSample(yaw, t), rel=1e-6) for t in times)
    assert main(["validate", str(out)]) == 0
    assert "read_back" in toy.calls
