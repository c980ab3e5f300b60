"""Strict JSON (RFC 8259) on standard output for every ``--json`` report, failures too.

Python's ``json`` writes ``NaN`` and ``Infinity`` by default, which strict parsers (and
farm dashboards built on them) reject; a number that is not finite is written as ``null``.
A command that fails before its report is written still prints one JSON object saying so
(:func:`failure`), so a farm reading stdout always gets a document.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

#: commands whose ``--json`` flag prints a report on standard output
COMMANDS = ("validate", "audit", "batch", "models")
_state = {"printed": False}


def strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (numpy scalars as Python)."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):  # numpy values
        value = value.tolist()
        if isinstance(value, list):
            return [strict(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs) -> str:
    return json.dumps(strict(value), allow_nan=False, **kwargs)


def emit(value: Any) -> None:
    """Print one report: strict JSON, indented, then a newline."""
    sys.stdout.write(dumps(value, indent=2) + "\n")
    _state["printed"] = True


def reset() -> None:
    _state["printed"] = False


def failure(command: str | None, subject: dict[str, Any], message: str, code: int) -> None:
    """The report of a command that failed before printing its own (once per run)."""
    if _state["printed"]:
        return
    emit({"command": command, **subject, "status": "error", "error": message,
          "exit_code": code})
