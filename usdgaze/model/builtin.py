"""The built-in models shipped as package data (``usdgaze/model/builtin/*.json``)."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from usdgaze.errors import UsageError, ref, shown
from usdgaze.io.model_file import read_model
from usdgaze.model.markov import MarkovModel
from usdgaze.resources import builtin_models_dir

#: Names in the order ``usdgaze models`` lists them.
BUILTIN_NAMES = ("neutral", "happy", "angry", "sad", "talking", "listening")


class UnknownModel(UsageError):
    def __init__(self, name: str) -> None:
        super().__init__(
            f"unknown emotion '{shown(name)}'; built-in models are: {', '.join(BUILTIN_NAMES)} "
            f"(or give a model file with {ref('model')})"
        )
        self.name = name


@lru_cache(maxsize=None)
def load_builtin(name: str) -> MarkovModel:
    """A built-in model by name."""
    if name not in BUILTIN_NAMES:
        raise UnknownModel(name)
    return read_model(builtin_models_dir() / f"{name}.json")


def load_model(name_or_path: str | os.PathLike) -> MarkovModel:
    """A built-in model by name, else a model file by path (a file of that name wins).

    >>> load_model("sad").emotion
    'sad'
    """
    if str(name_or_path) in BUILTIN_NAMES and not Path(name_or_path).exists():
        return load_builtin(str(name_or_path))
    return read_model(name_or_path)


def builtin_by_sha256() -> dict[str, MarkovModel]:
    """Built-in models keyed by their canonical sha256 (for audits)."""
    return {model.sha256: model for model in map(load_builtin, BUILTIN_NAMES)}
