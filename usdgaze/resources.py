"""Where shipped data lives, in a wheel and in a source checkout alike."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def schemas_dir() -> Path:
    """The ``schemas/`` folder: inside the installed package, or at the top of a checkout.

    The wheel force-includes the top-level ``schemas/`` as ``usdgaze/schemas``; an editable
    install keeps using the checkout's own folder.
    """
    for candidate in (_PACKAGE / "schemas", _PACKAGE.parent / "schemas"):
        if (candidate / "model.schema.json").is_file():
            return candidate
    raise FileNotFoundError("usdgaze's schemas/ folder is missing from this installation")


def builtin_models_dir() -> Path:
    """Folder of the built-in model JSON files (package data)."""
    return _PACKAGE / "model" / "builtin"
