"""One exception family: every user-facing failure is one of these.

Each class carries the process exit code documented in the README, so the CLI maps a failure
to its code in one place. A message says what is wrong and where (file, field or line) in one
line; anything that is not a ``UsdgazeError`` is a bug and keeps its traceback.
"""

from __future__ import annotations

import re

#: The longest message a user sees: a value echoed from a file or the command line is cut in
#: the middle (a 100 000-character emotion name gives one short line, not 100 KB).
MAX_MESSAGE_CHARS = 500
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def one_line(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` as one printable line of at most ``limit`` characters: control characters
    (newlines, tabs, NUL) shown escaped, an over-long middle elided."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(text))
    if len(text) > limit:
        head = (limit * 2) // 3
        tail = limit - head - 30
        text = f"{text[:head]} ...[{len(text) - head - tail} characters]... {text[-tail:]}"
    return text


def shown(value: object, limit: int = 60) -> str:
    """A value echoed inside a message: one line, at most ``limit`` characters."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


_REF = re.compile("\x1e([A-Za-z0-9_]+)\x1f")


def ref(name: str) -> str:
    """A mention of the request field ``name`` inside a field error's message, spelled by
    whoever reports it: ``--emotion-timeline`` on the command line, ``emotion_timeline`` in a
    manifest (see ``UsdgazeError.spelled``)."""
    return f"\x1e{name}\x1f"


def field_name(name: str) -> str:
    """A field as the core names it (and ``str()`` of an error shows it): its own name."""
    return name


class UsdgazeError(Exception):
    """Base of all expected failures; its message is one line of bounded length.

    Code below the command line names the *field* a bad value came from, not a flag:
    ``UsageError("'two' is not a whole number", field="min_blinks")``, and mentions other
    fields with ``ref("emotion_timeline")``. ``str()`` shows the field names; the command
    line reports ``spelled(cli_flag)`` (``--min-blinks: ...``) and a manifest reader its keys.
    """

    exit_code = 1

    def __init__(self, *args: object, field: str | None = None) -> None:
        self.field = field
        self.template: str | None = None
        if len(args) == 1 and isinstance(args[0], str):
            self.template = args[0]
            args = (self.spelled(),)
        super().__init__(*args)

    def spelled(self, spell=field_name) -> str:
        """The message with its field and every mentioned field spelled by ``spell``."""
        if self.template is None:
            return super().__str__()
        body = _REF.sub(lambda m: spell(m.group(1)), self.template)
        return one_line(f"{spell(self.field)}: {body}" if self.field else body)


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
