"""Reading and writing model JSON files (``schemas/model.schema.json``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from usdgaze.errors import ModelError, ReadError
from usdgaze.io import strict_json
from usdgaze.io.atomic import write_text_atomic
from usdgaze.model.markov import MarkovModel, model_from_dict, model_to_dict

MAX_MODEL_BYTES = 16 * 1024 * 1024  # a model is a few kB; anything this large is not one


def read_model(path: str | os.PathLike) -> MarkovModel:
    """Load and check a model file; every failure names the file and the field.

    A missing or unreadable model is a bad input given on the command line (exit 2).
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_MODEL_BYTES:
            raise ModelError(f"{path}: {size} bytes is too large for a model file")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ModelError(f"{path}: model file not found") from None
    except IsADirectoryError:
        raise ModelError(f"{path}: is a folder, expected a model JSON file") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read model file ({exc.strerror})") from None
    try:
        # NaN and infinity parse, so the model check names the field that holds them
        data = strict_json.loads(raw.decode("utf-8"), allow_constants=True)
    except UnicodeDecodeError:
        raise ModelError(f"{path}: not UTF-8 text, expected a model JSON file") from None
    except strict_json.StrictJSONError as exc:
        raise ModelError(f"{path}: {exc}") from None
    try:
        return model_from_dict(data)
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from None


def model_json_text(model: MarkovModel) -> str:
    """The human-readable file form: indented, sorted keys (its digest is the canonical one)."""
    return json.dumps(model_to_dict(model), indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_model(model: MarkovModel, path: str | os.PathLike) -> None:
    """Write a model atomically: a temporary file in the same folder, then a rename."""
    write_text_atomic(path, model_json_text(model))
