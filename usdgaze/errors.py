"""One exception family: every user-facing failure is one of these.

Each class carries the process exit code documented in the README, so the CLI maps a failure
to its code in one place. A message says what is wrong and where (file, field or line) in one
line; anything that is not a ``UsdgazeError`` is a bug and keeps its traceback.
"""

from __future__ import annotations


class UsdgazeError(Exception):
    """Base of all expected failures."""

    exit_code = 1


class UsageError(UsdgazeError):
    """Bad command-line usage or a bad value given on it (exit 2)."""

    exit_code = 2


class InputError(UsageError):
    """An input file is malformed: wrong structure, bad values (exit 2)."""

    exit_code = 2


class ModelError(InputError):
    """A model file or model dictionary breaks the model format (exit 2)."""


class CheckFailed(UsdgazeError):
    """A check (validation, audit) found problems (exit 3)."""

    exit_code = 3


class ReadError(UsdgazeError):
    """An input exists but could not be read (exit 4)."""

    exit_code = 4


class WriteError(UsdgazeError):
    """An output could not be written (exit 4)."""

    exit_code = 4
