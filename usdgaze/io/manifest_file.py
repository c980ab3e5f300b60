"""Reading shot manifests (JSON, YAML, CSV) into plain data, and saying what is wrong in them.

YAML is read as YAML 1.1 (PyYAML's safe loader), whose plain scalars surprise people:
``010`` is the octal number 8, ``no`` / ``on`` / ``yes`` are booleans, ``1:30`` is 90.
Nothing here turns such a value back into text behind the user's back: a number or a
boolean where text belongs is refused by the schema, and :func:`describe_schema_error`
says what was read, where, and to quote it; an integer written in a notation other than
plain decimal (octal, hex, sexagesimal) is refused before the schema runs. Duplicate keys,
which both the JSON and YAML readers would silently collapse, are refused too.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from usdgaze.errors import InputError, ReadError, UsageError
from usdgaze.options import OPTIONS, numeric_names

MAX_MANIFEST_BYTES = 16 * 1024 * 1024
#: the options (usdgaze/options.py) whose manifest values are numbers, whole numbers
CONTROL_FLOATS = numeric_names(float)
CONTROL_INTS = numeric_names(int)
CSV_FIELDS = ("name", "seed", "emotion", "frames", "fps", "model", "initial_state",
              "character", "output", *(o.name for o in OPTIONS if o.type is not float),
              "target_stage", *CONTROL_FLOATS, "usd_format")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # fullmatch
_DECIMAL_INT = re.compile(r"^[-+]?(0|[1-9][0-9_]*)$")
# Fields that hold numbers: there, 010 or 0x10 would silently become another number. Where
# text belongs, the schema refuses any number and describe_schema_error says to quote it.
NUMBER_FIELDS = ("version", "seed", "fps", *CONTROL_INTS, *CONTROL_FLOATS)

# where(path) -> (the text as written, its 1-based line), or None when unknown
Locator = Callable[[tuple], "tuple[str, int] | None"]


def read_manifest_data(path: Path) -> tuple[Any, Locator | None]:
    """The manifest's content as plain data, plus (YAML) a locator of source text and lines."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ReadError(f"{path}: manifest not found") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if size > MAX_MANIFEST_BYTES:
        raise InputError(f"{path}: {size} bytes is too large for a shot manifest")
    suffix = path.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml", ".csv"):
        raise UsageError(f"{path}: unknown manifest extension; give .json, .yaml, .yml or .csv")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if suffix == ".json":
        return _json(path, text), None
    if suffix == ".csv":
        return _csv(path, text), None
    return _yaml(path, text)


def _json(path: Path, text: str) -> Any:
    from usdgaze.io import strict_json

    try:
        return strict_json.loads(text)
    except strict_json.StrictJSONError as exc:
        raise InputError(f"{path}: {exc}") from None


def _yaml(path: Path, text: str) -> tuple[Any, Locator]:
    import yaml

    try:
        # Aliases can expand a kilobyte into gigabytes ("billion laughs"): refuse them.
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise InputError(f"{path}: YAML aliases (*name) are not allowed in a manifest")
        loader = yaml.SafeLoader(text)  # never yaml.Loader: no object construction from input
        try:
            node = loader.get_single_node()
            if node is not None:
                _check_nodes(path, node, ())
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark else ""
        raise InputError(f"{path}: {where}not valid YAML ({getattr(exc, 'problem', exc)})") from None
    except RecursionError:
        raise InputError(f"{path}: YAML nested too deeply") from None

    def locate(at: tuple) -> tuple[str, int] | None:
        current = node
        for part in at:
            if isinstance(current, yaml.MappingNode):
                current = next((v for k, v in current.value if k.value == part), None)
            elif isinstance(current, yaml.SequenceNode) and isinstance(part, int) \
                    and 0 <= part < len(current.value):
                current = current.value[part]
            else:
                return None
            if current is None:
                return None
        if isinstance(current, yaml.ScalarNode):
            return current.value, current.start_mark.line + 1
        return None

    return data, locate


def _check_nodes(path: Path, node, at: tuple) -> None:
    """Refuse what YAML 1.1 would silently read as something else (before construction)."""
    import yaml

    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    raise InputError(f"{path}: line {key.start_mark.line + 1}: "
                                     f"{format_path(at) or 'the top level'} has '{key.value}' "
                                     "twice")
                seen.add(key.value)
            _check_nodes(path, value, at + (key.value if isinstance(key, yaml.ScalarNode)
                                            else "?",))
    elif isinstance(node, yaml.SequenceNode):
        for k, item in enumerate(node.value):
            _check_nodes(path, item, at + (k,))
    elif isinstance(node, yaml.ScalarNode):
        raw = node.value
        tag = node.tag.rsplit(":", 1)[-1]
        if at and at[-1] not in NUMBER_FIELDS:
            return
        if tag == "int" and not _DECIMAL_INT.match(raw):
            value = yaml.safe_load(raw)
            digits = raw.lstrip("+-")
            kind = ("sexagesimal" if ":" in raw else "hexadecimal" if digits.startswith("0x")
                    else "binary" if digits.startswith("0b") else "octal")
            raise InputError(f"{path}: line {node.start_mark.line + 1}: {format_path(at)}: "
                             f"{raw} is read by YAML as the {kind} number {value}; write it in "
                             "plain decimal" + (" without leading zeros" if kind == "octal" else ""))
        if tag == "float" and ":" in raw:
            raise InputError(f"{path}: line {node.start_mark.line + 1}: {format_path(at)}: "
                             f"{raw} is read by YAML as a sexagesimal number; write it in plain "
                             "decimal")


def _csv(path: Path, text: str) -> dict:
    """One shot per row; columns from CSV_FIELDS (``name`` required); the manifest's output
    root is the CSV's folder. Every value is text, so names such as ``010`` stay text."""
    reader = csv.DictReader(io.StringIO(text))
    if not reader.fieldnames or "name" not in reader.fieldnames:
        raise InputError(f"{path}: line 1: a CSV manifest needs a 'name' column")
    unknown = [f for f in reader.fieldnames if f not in CSV_FIELDS]
    if unknown:
        raise InputError(f"{path}: line 1: unknown column '{unknown[0]}' (known: "
                         f"{', '.join(CSV_FIELDS)})")
    seen: set[str] = set()  # one pass: a header of 200k columns is checked in linear time
    twice = next((f for f in reader.fieldnames if f in seen or seen.add(f)), None)
    if twice is not None:
        raise InputError(f"{path}: line 1: column '{twice}' appears twice")
    shots = []
    try:
        for row in reader:
            k = reader.line_num
            if None in row:
                raise InputError(f"{path}: line {k}: more fields than the header has columns")
            shot: dict[str, Any] = {}
            for key, value in row.items():
                if value is None or value == "":
                    continue
                if key in ("seed", *CONTROL_INTS):
                    if not re.fullmatch(r"[0-9]+", value.strip()):
                        raise InputError(f"{path}: line {k}: {key} '{value}' is not a whole "
                                         "number")
                    shot[key] = int(value)
                elif key in CONTROL_FLOATS:
                    try:
                        shot[key] = float(value)
                    except ValueError:
                        raise InputError(f"{path}: line {k}: {key} '{value}' is not a "
                                         "number") from None
                elif key == "character":
                    shot["characters"] = [{"name": value}]
                else:
                    shot[key] = value
            shots.append(shot)
    except csv.Error as exc:
        raise InputError(f"{path}: line {reader.line_num}: not valid CSV ({exc})") from None
    return {"version": 1, "output_root": ".", "shots": shots}


def format_path(at) -> str:
    """``("shots", 0, "name")`` -> ``shots[0].name``."""
    out = ""
    for part in at:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _read_as(value: Any) -> str:
    import datetime

    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if value is None:
        return "null (nothing)"
    if isinstance(value, (datetime.date, datetime.datetime)):
        return f"the date {value.isoformat()}"
    if isinstance(value, (list, dict)):
        return "a list" if isinstance(value, list) else "a mapping"
    return f"the text {value!r}"


def describe_schema_error(err, locate: Locator | None) -> str:
    """One line for a jsonschema error: where (field path, and line for YAML), what was read,
    what was expected; a non-text value where text belongs says to quote it."""
    at = tuple(err.absolute_path)
    where = format_path(at) or "(top level)"
    found = locate(at) if locate else None
    line = f"line {found[1]}: " if found else ""
    value = err.instance
    field = at[-1] if at else ""
    if err.validator == "type":
        expected = err.validator_value if isinstance(err.validator_value, list) \
            else [err.validator_value]
        if not isinstance(value, str) and "string" in expected:
            raw = found[0] if found else json.dumps(value, default=str)
            if field == "frames":
                hint = 'give the range as text, e.g. "1001-1048"'
            elif field == "name" and not _NAME.fullmatch(raw):
                hint = ('a name must be text starting with a letter or _: quote it and fix it, '
                        'e.g. "sh010"')
            else:
                hint = f'it must be text: quote it ("{raw}")'
            return f"{line}{where}: {raw} is read as {_read_as(value)}; {hint}"
        if isinstance(value, (bool, int, float)) or value is None:
            shown = found[0] if found else json.dumps(value)
            return (f"{line}{where}: {shown} is read as {_read_as(value)}; expected "
                    f"{' or '.join(expected)}")
    if field == "fps" and err.validator in ("oneOf", "pattern", "type"):
        shown = found[0] if found else json.dumps(value, default=str)
        return (f"{line}{where}: {shown} is not a frame rate; give a number such as 24 or "
                '23.976, or a ratio as text such as "24000/1001"')
    if err.validator == "pattern" and isinstance(value, str):
        if field == "name":
            return (f"{line}{where}: '{value}' is not a valid name (letters, digits and _, "
                    "starting with a letter or _; one path component)")
        if field == "frames":
            return f"{line}{where}: '{value}' is not a range; expected START-END such as 1001-1048"
    return f"{line}{where}: {err.message[:160]}"
