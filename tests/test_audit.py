"""Audits: a fresh layer is identical to its regeneration; edits of any kind are caught."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf

from usdgaze.audit import audit_layer
from usdgaze.io.model_file import write_model
from usdgaze.model.builtin import load_builtin

EYE_L = "/Character/Head/Eye_L"


@pytest.fixture
def a_fresh_layer(tmp_path, run_usdgaze):
    path = tmp_path / "sh010_gaze.usda"
    assert run_usdgaze("generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1100",
                       "--fps", "24", "-o", path, "--quiet").code == 0
    return path


def _edit_provenance(path, key, value):
    layer = Sdf.Layer.FindOrOpen(str(path))
    data = dict(layer.customLayerData)
    prov = dict(data["usdgaze"])
    prov[key] = value
    data["usdgaze"] = prov
    layer.customLayerData = data
    layer.Save()


def test_a_fresh_layer_is_identical_to_its_regeneration(a_fresh_layer, run_usdgaze):
    result = audit_layer(a_fresh_layer)
    assert result.verdict == "identical" and result.digest_matches
    r = run_usdgaze("audit", a_fresh_layer, "--json")
    assert r.code == 0 and json.loads(r.out)["verdict"] == "identical"


def test_a_sample_edited_by_a_hundredth_of_a_degree_is_caught(a_fresh_layer, run_usdgaze):
    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    attr = Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw")
    value = layer.QueryTimeSample(attr, 1050.0)
    layer.SetTimeSample(attr, 1050.0, value + 0.01)
    layer.Save()
    result = audit_layer(a_fresh_layer)
    assert result.verdict == "different"
    assert result.first_difference["attribute"] == "usdgaze:yaw"
    assert result.first_difference["eye"] == "left" and result.first_difference["time"] == 1050.0
    assert result.digest_matches is False
    r = run_usdgaze("audit", a_fresh_layer)
    assert r.code == 3 and "usdgaze:yaw" in r.out and "1050" in r.out


@pytest.mark.parametrize("key,value", [("seed", 8), ("emotion", "happy"), ("fps", "25")])
def test_an_edited_metadata_value_is_caught(a_fresh_layer, key, value):
    _edit_provenance(a_fresh_layer, key, value)
    result = audit_layer(a_fresh_layer)
    assert not result.ok and "edited" in result.reason


def test_a_swapped_model_is_caught(a_fresh_layer, tmp_path):
    happy = load_builtin("happy")
    _edit_provenance(a_fresh_layer, "models", {"sad": happy.sha256})
    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    data = dict(layer.customLayerData)
    prov = dict(data["usdgaze"])
    from usdgaze.usd.contract import provenance_sha256

    prov["provenanceSha256"] = provenance_sha256(prov)  # a careful forger
    data["usdgaze"] = prov
    layer.customLayerData = data
    layer.Save()
    result = audit_layer(a_fresh_layer)
    assert result.verdict == "different"


def test_models_are_found_by_sha256_in_the_given_folders(tmp_path, run_usdgaze):
    folder = tmp_path / "models"
    folder.mkdir()
    mine = load_builtin("listening")
    from dataclasses import replace

    mine = replace(mine, provenance={**mine.provenance, "studio": "ours"})
    write_model(mine, folder / "mine.json")
    (folder / "notes.json").write_text("{}")  # not a model: skipped
    out = tmp_path / "s.usdc"
    assert run_usdgaze("generate", "--model", folder / "mine.json", "--seed", "3", "--frames",
                       "1-48", "--fps", "25", "-o", out, "--quiet").code == 0
    assert audit_layer(out).verdict == "unverifiable"
    assert audit_layer(out, [folder]).verdict == "identical"
    r = run_usdgaze("audit", out, "--models", folder)
    assert r.code == 0 and "identical" in r.out


def test_a_layer_without_provenance_is_unverifiable(a_fresh_layer):
    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    layer.customLayerData = {}
    for eye in ("Eye_L", "Eye_R"):
        layer.GetPrimAtPath(f"/Character/Head/{eye}").ClearInfo("customData")
    layer.Save()
    assert audit_layer(a_fresh_layer).verdict == "unverifiable"


def test_removing_the_provenance_digest_makes_the_layer_unverifiable(a_fresh_layer):
    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    data = dict(layer.customLayerData)
    prov = dict(data["usdgaze"])
    del prov["provenanceSha256"]
    prov["emotion"] = "happy"
    data["usdgaze"] = prov
    layer.customLayerData = data
    layer.Save()
    assert audit_layer(a_fresh_layer).verdict == "unverifiable"


def test_the_first_difference_is_the_earliest_not_the_largest(a_fresh_layer):
    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    attr = Sdf.Path(EYE_L).AppendProperty("usdgaze:yaw")
    for t, delta in ((1010.0, 0.01), (1020.0, 5.0)):
        layer.SetTimeSample(attr, t, layer.QueryTimeSample(attr, t) + delta)
    layer.Save()
    assert audit_layer(a_fresh_layer).first_difference["time"] == 1010.0


def _forge(path, key, value):
    """Edit the provenance and recompute its digest: consistent, but not valid inputs."""
    from usdgaze.usd.contract import provenance_sha256

    layer = Sdf.Layer.FindOrOpen(str(path))
    data = dict(layer.customLayerData)
    prov = dict(data["usdgaze"])
    prov[key] = value
    prov["provenanceSha256"] = provenance_sha256(prov)
    data["usdgaze"] = prov
    layer.customLayerData = data
    layer.Save()


@pytest.mark.parametrize("key,value,reason", [
    ("frameEnd", 990, "before start"),
    ("seed", -5, "valid: seed: "),
    ("options", {"initialState": 5}, "option 'initialState' is 5, not text"),
])
def test_recorded_inputs_that_generate_would_refuse_are_unverifiable(a_fresh_layer, key, value,
                                                                     reason, run_usdgaze):
    _forge(a_fresh_layer, key, value)
    r = run_usdgaze("audit", a_fresh_layer)
    assert r.code == 3 and "unverifiable" in r.out and reason in r.out, (r.out, r.err)
    assert "Traceback" not in r.err


def test_a_layer_made_by_another_usdgaze_version_is_unverifiable_and_says_which(
        a_fresh_layer, run_usdgaze):
    from usdgaze import __version__
    from usdgaze.usd.contract import provenance_sha256

    layer = Sdf.Layer.FindOrOpen(str(a_fresh_layer))
    data = dict(layer.customLayerData)
    prov = dict(data["usdgaze"])
    prov["version"] = "0.1.0"
    prov["provenanceSha256"] = provenance_sha256(prov)  # consistent, as 0.1.0 wrote it
    data["usdgaze"] = prov
    layer.customLayerData = data
    layer.Save()
    result = audit_layer(a_fresh_layer)
    assert result.verdict == "unverifiable" and result.recorded_version == "0.1.0"
    assert result.reason == (f"made by usdgaze 0.1.0 (this is {__version__}); install 0.1.0 "
                             "to reproduce it")
    assert result.digest_matches  # the samples are untouched: only the version differs
    r = run_usdgaze("audit", a_fresh_layer)
    assert r.code == 3 and "unverifiable - made by usdgaze 0.1.0" in r.out


@pytest.mark.parametrize("old", ["0.2.0", "0.3.0", "0.4.0", "0.5.0", "0.6.0", "0.7.0", "0.8.0"])
def test_a_real_layer_written_by_an_earlier_usdgaze_is_unverifiable_and_says_which(
        run_usdgaze, tmp_path, old):
    # 0.3.0 changed the bytes layers get (decisions 029, 030), 0.4.0 (decision 031), 0.5.0
    # (decision 034), 0.6.0 (decision 042), 0.7.0 (decision 043), 0.8.0 (decision 045) and
    # 0.9.0 (decision 047) too: audit says so, with exit 3
    import shutil
    from pathlib import Path

    from usdgaze import __version__

    layer = tmp_path / "old.usda"
    shutil.copy(Path(__file__).parent / "data" / f"layer_usdgaze_{old}.usda", layer)
    result = audit_layer(layer)
    assert result.verdict == "unverifiable" and result.recorded_version == old
    assert result.reason == (f"made by usdgaze {old} (this is {__version__}); install {old} "
                             "to reproduce it")
    r = run_usdgaze("audit", layer)
    assert r.code == 3 and f"unverifiable - made by usdgaze {old}" in r.out
