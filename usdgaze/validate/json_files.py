"""usdgaze's JSON files (models, manifests, rig profiles, rules) against their schemas."""

from __future__ import annotations

import json
from pathlib import Path

from usdgaze.errors import ReadError
from usdgaze.resources import schemas_dir
from usdgaze.validate.rules import ERROR, Finding

KINDS = {
    "usdgaze-model": "model.schema.json",
    "usdgaze-rig-profile": "rig_profile.schema.json",
    "usdgaze-gaze-rules": "gaze_rules.schema.json",
}
MANIFEST_SCHEMA = "shots.schema.json"
MAX_BYTES = 64 * 1024 * 1024


def kind_of(data) -> str | None:
    if isinstance(data, dict):
        fmt = data.get("format")
        if isinstance(fmt, str) and fmt in KINDS:
            return fmt
        if "shots" in data:
            return "manifest"
    return None


def validate_json_file(path: Path) -> tuple[str, list[Finding]]:
    """(kind, findings) for one JSON file; unreadable files raise ReadError."""
    import jsonschema

    try:
        if path.stat().st_size > MAX_BYTES:
            return "unknown", [Finding(ERROR, "JSON", f"{path.stat().st_size} bytes is too large")]
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ReadError(f"{path}: file not found") from None
    except UnicodeDecodeError:
        return "unknown", [Finding(ERROR, "JSON", "not UTF-8 text")]
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    def no_constants(name: str):
        raise ValueError(f"{name} is not a number JSON allows")

    try:
        data = json.loads(text, parse_constant=no_constants)
    except (ValueError, RecursionError) as exc:
        return "unknown", [Finding(ERROR, "JSON", f"not valid JSON ({str(exc)[:100]})")]
    kind = kind_of(data)
    if kind is None:
        return "unknown", [Finding(ERROR, "JSON", "not a usdgaze file: no known 'format' and no "
                                   "'shots'", expected=", ".join([*KINDS, "a shot manifest"]))]
    schema_file = KINDS.get(kind, MANIFEST_SCHEMA)
    schema = json.loads((schemas_dir() / schema_file).read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    findings = []
    for err in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.path))):
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        findings.append(Finding(ERROR, f"SCHEMA:{schema_file}", err.message[:200],
                                attribute=where))
    if kind == "manifest" and not findings:
        findings += manifest_findings(path)
    if kind == "usdgaze-model" and not findings:
        from usdgaze.errors import ModelError
        from usdgaze.model.markov import model_from_dict

        try:
            model_from_dict(data)
        except ModelError as exc:
            findings.append(Finding(ERROR, "MODEL", str(exc)))
    if kind == "usdgaze-rig-profile" and not findings:
        findings += _profile_findings(data, path)
    return kind, findings


def _profile_findings(data: dict, path: Path) -> list[Finding]:
    """What ``generate --rig`` checks of a profile beyond its schema (its mode's own keys, a
    zero axis ...), as a finding: a profile that validates is one generate takes."""
    from usdgaze.errors import InputError
    from usdgaze.rigs import profile_from_dict

    try:
        profile_from_dict(data, str(path), str(path))
    except InputError as exc:
        message, prefix = str(exc), f"{path}: "
        return [Finding(ERROR, "RIG", message.removeprefix(prefix), attribute=path.name)]
    return []


MANIFEST_SUFFIXES = (".yaml", ".yml", ".csv")


def manifest_findings(path: Path) -> list[Finding]:
    """Everything ``batch`` checks before any shot runs (schema, names, escapes, models,
    assets, rigs, targets), as findings: the manifest either runs or says why not."""
    from usdgaze.batch import load_manifest
    from usdgaze.errors import UsdgazeError

    try:
        load_manifest(path)
    except UsdgazeError as exc:
        message = str(exc)
        prefix = f"{path}: "
        return [Finding(ERROR, "MANIFEST", message[len(prefix):] if message.startswith(prefix)
                        else message, attribute=path.name)]
    return []


def validate_manifest_file(path: Path) -> tuple[str, list[Finding]]:
    """A YAML or CSV shot manifest, checked as ``batch`` would check it."""
    return "manifest", manifest_findings(path)
