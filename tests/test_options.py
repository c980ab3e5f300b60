"""One list of shot options drives the flags, the manifest keys, the limits and what is
recorded (usdgaze/options.py, decision 027)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from usdgaze.cli import build_parser, main
from usdgaze.io.manifest_file import CONTROL_FLOATS, CSV_FIELDS, NUMBER_FIELDS
from usdgaze.options import BY_FIELD, OPTIONS
from usdgaze.provenance import option_key, record_options
from usdgaze.request import ShotRequest
from usdgaze.resources import schemas_dir
from usdgaze.synth.curves import SynthOptions

#: the manifest settings that are not options: the shot's basics, where its files are and
#: how its output is encoded
BASICS = {"fps", "frames", "emotion", "model", "initial_state", "seed", "target_stage",
          "usd_format"}
SCHEMA_TYPES = {float: "number", int: "integer", str: "string"}


def _settings() -> dict:
    schema = json.loads((schemas_dir() / "shots.schema.json").read_text(encoding="utf-8"))
    return schema["$defs"]["settings"]["properties"]


def test_the_manifest_schema_and_the_options_agree_on_names_types_and_limits():
    settings = _settings()
    assert set(settings) - BASICS == {o.name for o in OPTIONS}
    for option in OPTIONS:
        prop = settings[option.name]
        if option.choices is not None:
            assert prop["enum"] == list(option.choices), option.name
            continue
        assert prop["type"] == SCHEMA_TYPES[option.type], option.name
        assert prop.get("minimum") == option.minimum, option.name
        assert prop.get("maximum") == option.maximum, option.name


def test_every_option_is_a_generate_flag_a_manifest_key_and_a_request_field():
    generate = build_parser()._subparsers._group_actions[0].choices["generate"]
    flags = {a.option_strings[0]: a for a in generate._actions if a.option_strings}
    requested = {f.name: f for f in dataclasses.fields(ShotRequest)}
    for option in OPTIONS:
        action = flags[option.flag]
        assert action.dest == option.name and action.default == option.default
        assert action.help == option.help and action.choices == option.choices
        assert option.name in CSV_FIELDS  # a CSV manifest's column
        assert requested[option.name].default == option.default
        if option.type in (int, float):
            assert option.name in NUMBER_FIELDS
        assert (option.name in CONTROL_FLOATS) == (option.type is float)


def test_an_option_sets_a_synth_options_field_of_its_default_and_the_limits_agree():
    from usdgaze.model.control import MAX_INDIVIDUALITY, MAX_INTENSITY

    defaults = {f.name: f.default for f in dataclasses.fields(SynthOptions)}
    for option in OPTIONS:
        for name in option.recorded_fields:
            assert name in defaults, name
        if option.field:
            assert defaults[option.field] == option.default, option.name
    named = {o.name: o for o in OPTIONS}
    assert named["intensity"].maximum == MAX_INTENSITY
    assert named["individuality"].maximum == MAX_INDIVIDUALITY


@pytest.mark.parametrize("field", sorted(BY_FIELD))
def test_an_option_is_recorded_only_while_it_is_switched_on(field):
    option = BY_FIELD[field]
    on = option.choices[0] if option.choices else (
        option.maximum if option.maximum != option.default else option.minimum)
    plain, switched = record_options(SynthOptions()), record_options(
        dataclasses.replace(SynthOptions(), **{field: on}))
    for name in option.recorded_fields:
        assert option_key(name) not in plain
        assert option_key(name) in switched
    assert switched[option_key(field)] == on
    # the options that are no flag are always recorded (the first layers recorded them)
    always = {option_key(f.name) for f in dataclasses.fields(SynthOptions)} - {
        option_key(n) for o in BY_FIELD.values() for n in o.recorded_fields}
    assert always <= set(plain)


@pytest.mark.parametrize("option", [o for o in OPTIONS if o.maximum is not None],
                         ids=lambda o: o.name)
def test_a_value_beyond_an_options_limit_is_refused_on_the_command_line_naming_its_flag(
        option, tmp_path, capsys):
    too_big = option.maximum + (1 if option.type is int else 0.5)
    # --blend means something only with a timeline
    emotion = ["--emotion-timeline", "1:happy,12:sad"] if option.name == "blend" else \
        ["--emotion", "happy"]
    argv = ["generate", "--seed", "1", "--frames", "1-24", "--fps", "24", *emotion,
            option.flag, f"{too_big}", "-o", str(tmp_path / "g.usda")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"usdgaze: error: {option.flag}: "), err
    assert not (tmp_path / "g.usda").exists()
