"""One strict JSON loader for every file usdgaze reads as JSON (models, manifests, rigs).

Strict means: no ``NaN`` / ``Infinity`` constants, no key twice in one object, no nesting
deep enough to exhaust the interpreter; and linear in the text's size (the duplicate check
is one dictionary insert per key, never a scan of the keys so far).
"""

from __future__ import annotations

import json
from typing import Any


class StrictJSONError(ValueError):
    """The text is not strict JSON; ``line`` is 1-based where the decoder knows it."""

    def __init__(self, message: str, line: int | None = None):
        super().__init__(message)
        self.line = line


def _no_constants(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            shown = key if len(key) <= 60 else key[:57] + "..."
            raise ValueError(f"duplicate key '{shown}': it appears twice in one object")
        out[key] = value
    return out


def loads(text: str | bytes, *, allow_constants: bool = False) -> Any:
    """Parse ``text``; every failure is a :class:`StrictJSONError` with a one-line message."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates,
                          **({} if allow_constants else {"parse_constant": _no_constants}))
    except json.JSONDecodeError as exc:
        raise StrictJSONError(f"line {exc.lineno}: not valid JSON ({exc.msg})", exc.lineno) from None
    except RecursionError:
        raise StrictJSONError("JSON nested too deeply") from None
    except ValueError as exc:  # a duplicate key, a constant, an integer of thousands of digits
        raise StrictJSONError(f"not valid JSON ({str(exc)[:120]})") from None
