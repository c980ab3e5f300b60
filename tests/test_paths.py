"""The output guard (usdgaze/io/paths.py) and folders that failures leave behind."""

from __future__ import annotations

import json
import os

import pytest

from usdgaze.errors import UsageError, WriteError
from usdgaze.io.atomic import new_folder
from usdgaze.io.paths import check_writes


def test_outputs_are_compared_with_inputs_as_files(tmp_path):
    (tmp_path / "rec.csv").write_text("t,x\n")
    (tmp_path / "link").symlink_to(tmp_path)
    os.link(tmp_path / "rec.csv", tmp_path / "hard.csv")
    for out in ("rec.csv", "./rec.csv", "link/rec.csv", "hard.csv", "link/link/hard.csv"):
        with pytest.raises(UsageError, match="the recording"):
            check_writes([("-o", tmp_path / out)], [("the recording", tmp_path / "rec.csv")])
    check_writes([("-o", tmp_path / "other.csv")], [("the recording", tmp_path / "rec.csv")])


def test_two_outputs_of_one_file_are_refused_naming_both(tmp_path):
    (tmp_path / "alias").symlink_to(".")
    with pytest.raises(UsageError) as err:
        check_writes([("shot a", tmp_path / "x.usda"), ("shot b", tmp_path / "alias/x.usda")])
    assert "shot a" in str(err.value) and "shot b" in str(err.value)


def test_a_failing_block_removes_the_folders_it_created_and_only_those(tmp_path):
    keep = tmp_path / "keep"
    keep.mkdir()
    with pytest.raises(WriteError):
        with new_folder(keep / "a" / "b"):
            raise WriteError("disk full")
    assert keep.is_dir() and list(keep.iterdir()) == []
    with pytest.raises(WriteError):
        with new_folder(keep / "c"):
            (keep / "c" / "frame.exr").write_bytes(b"x")  # a whole file written before
            raise WriteError("disk full")
    assert (keep / "c" / "frame.exr").exists()  # not empty: left for the rerun


def test_farm_with_an_output_root_override_refuses_nothing_it_accepted(run_usdgaze, tmp_path):
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps({"version": 1, "output_root": "/abs/out", "shots": [
        {"name": "sh010", "seed": 1, "emotion": "happy", "frames": "1-10", "fps": 24}]}))
    r = run_usdgaze("farm", manifest, "-o", tmp_path / "b", "--output-root", "out")
    assert r.code == 0, r.err
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == [
        "asset_references.yaml", "openjd_parameters.yaml", "parameter_values.yaml",
        "template.yaml"]
    without = run_usdgaze("farm", manifest, "-o", tmp_path / "c")
    assert without.code == 2 and "output_root" in without.err
    assert not (tmp_path / "c").exists()  # refused before the folder was made
