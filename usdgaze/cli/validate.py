"""usdgaze validate: check a gaze layer, a composed shot stage or a usdgaze JSON file.

example:
  usdgaze validate sh010_gaze.usda
  usdgaze validate shot.usda --json --strict
  usdgaze validate talking.json

USD files get usdgaze's rules (schemas/gaze_rules.json; also registered in
pxr.UsdValidation under the keyword 'usdgaze') and USD's own validators. JSON files are
checked against their schema by kind (model, shot manifest, rig profile, rules).
Exit 0 clean, 3 when any error-severity finding (warnings too with --strict), 2 bad usage,
4 unreadable input.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("validate", help="check gaze layers, shot stages and JSON files",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", metavar="PATH")
    p.add_argument("--json", action="store_true", help="machine-readable report on stdout")
    p.add_argument("--strict", action="store_true", help="warnings fail too")
    p.add_argument("--no-usd-validators", action="store_true",
                   help="skip USD's built-in validators")
    p.set_defaults(run=run)


def run(args) -> int:
    # a failure's --json report (a farm reading stdout still gets one) is cli.json_report's
    from usdgaze.errors import ReadError, UsageError

    path = Path(args.path)
    if not path.exists():
        raise ReadError(f"{path}: file not found")
    if path.suffix.lower() == ".json":
        from usdgaze.validate.json_files import validate_json_file

        kind, findings = validate_json_file(path)
    elif path.suffix.lower() in (".yaml", ".yml", ".csv"):
        from usdgaze.validate.json_files import validate_manifest_file

        kind, findings = validate_manifest_file(path)
    else:
        from usdgaze.io.paths import has_control_character, shown

        if not args.no_usd_validators and has_control_character(str(path)):
            raise UsageError(f"{shown(str(path))}: the name has a control character (newline, "
                             "tab ...), which USD's validators cannot take as an asset path; "
                             "rename the file, or give --no-usd-validators")
        kind, findings = _validate_usd(path, not args.no_usd_validators)
    errors = sum(f.severity == "error" for f in findings)
    warnings = sum(f.severity == "warning" for f in findings)
    failed = errors > 0 or (args.strict and warnings > 0)
    if args.json:
        from usdgaze.cli.json_report import emit

        emit({"path": str(path), "kind": kind, "status": "fail" if failed else "pass",
              "errors": errors, "warnings": warnings,
              "findings": [f.as_dict() for f in findings]})
    else:
        for f in findings:
            print(f"{f.severity.upper():7} {f.rule:<12} {f.describe()}")
        print(f"{path}: {kind}: {'FAIL' if failed else 'ok'} - {errors} error(s), "
              f"{warnings} warning(s)")
    return 3 if failed else 0


def _validate_usd(path: Path, with_usd: bool):
    from usdgaze.validate.data import open_stage, read_gaze
    from usdgaze.validate.rules import apply_rules

    data = read_gaze(path)
    findings = apply_rules(data)
    if with_usd:
        from usdgaze.validate.usd_validators import usd_builtin_findings

        stage = data.stage if data.stage is not None else open_stage(path)
        findings += usd_builtin_findings(stage)
    return ("gaze layer" if data.mode == "layer" else "shot stage"), findings
