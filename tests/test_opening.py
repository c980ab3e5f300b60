"""The one USD opener (usdgaze.usd.opening): a layer alone or a composed stage, every
failure one ReadError line naming the file."""

from __future__ import annotations

import hashlib

import pytest
from pxr import Sdf, Usd

from usdgaze.errors import ReadError
from usdgaze.usd.opening import open_layer, open_stage, open_stage_sha256


def a_small_stage(path):
    stage = Usd.Stage.CreateNew(str(path))
    stage.DefinePrim("/World", "Xform")
    stage.SetDefaultPrim(stage.GetPrimAtPath("/World"))
    stage.GetRootLayer().Save()
    return path


def test_a_readable_file_opens_as_a_layer_or_a_stage_with_its_sha256(tmp_path):
    path = a_small_stage(tmp_path / "a.usda")
    assert isinstance(open_layer(path), Sdf.Layer)
    assert open_stage(path).GetDefaultPrim().GetPath() == Sdf.Path("/World")
    stage, digest = open_stage_sha256(path, "asset")
    assert stage.GetPrimAtPath("/World")
    assert digest == hashlib.sha256(path.read_bytes()).hexdigest()


CASES = [(opener, make) for opener in ("layer", "stage", "asset")
         for make in ("missing", "a folder", "not usd")]
CASES += [("stage", "a missing sublayer"), ("asset", "a missing sublayer")]  # composed only


@pytest.mark.parametrize("opener, make", CASES)
def test_every_opener_refuses_an_unreadable_file_with_one_line_naming_it(opener, make,
                                                                          tmp_path):
    path = tmp_path / "bad.usda"
    if make == "a folder":
        path.mkdir()
    elif make == "not usd":
        path.write_text("#usda 1.0\nthis is not usd {")
    elif make == "a missing sublayer":
        layer = Sdf.Layer.CreateNew(str(path))
        layer.subLayerPaths.append("./nowhere.usda")
        layer.Save()
    call = {"layer": open_layer, "stage": open_stage,
            "asset": lambda p: open_stage_sha256(p, "asset")}[opener]
    with pytest.raises(ReadError) as caught:
        call(path)
    message = str(caught.value)
    assert message.startswith((str(path), f"{path.name}: layer @")) and "\n" not in message
    assert caught.value.exit_code == 4
