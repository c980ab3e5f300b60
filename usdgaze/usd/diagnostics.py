"""USD's own diagnostics, caught: nothing of USD's reaches the console.

USD prints warnings ("Warning: in _ReportErrors at line ... of /opt/USD/...") straight to
stderr when no diagnostic delegate is installed. :func:`captured` installs one (USD's
``CoalescingDiagnosticDelegate``) and a ``Tf.Error.Mark`` for the calls inside it; the
caller gets the messages, cleaned to one line each, and decides what they mean (a
composition error is a ``ReadError`` naming the file, not a console line).
"""

from __future__ import annotations

import contextlib
import re
from typing import Iterator

_SUFFIX = re.compile(r"\s*\((?:instantiating stage|recomposing stage)[^)]*\)\s*$")


def clean(text: str, limit: int = 200) -> str:
    """One line of a USD message: no internal prefix, no trailing stage pointer."""
    text = " ".join(str(text).split())
    text = _SUFFIX.sub("", text)
    text = re.sub(r"pxrInternal_v\d+_\d+__pxrReserved__::", "", text)
    text = re.sub(r" <0x[0-9a-f]+>", "", text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Diagnostics(list):
    """The messages USD raised inside :func:`captured` (warnings and errors), in order;
    ``fatal`` holds those that mean the stage is not what its files say: errors, and the
    composition errors USD reports as warnings (a missing or unreadable layer, a cycle)."""

    def __init__(self) -> None:
        super().__init__()
        self.fatal: list[str] = []

    @property
    def first(self) -> str:
        return self.fatal[0] if self.fatal else (self[0] if self else "")


@contextlib.contextmanager
def captured() -> Iterator[Diagnostics]:
    """Collect USD's warnings and errors raised inside the block instead of printing them."""
    from pxr import Tf, UsdUtils

    found = Diagnostics()
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    mark = Tf.Error.Mark()
    try:
        yield found
    finally:
        try:
            for item in delegate.TakeUncoalescedDiagnostics():
                kind = str(item.diagnosticCodeString)
                if "STATUS" in kind:
                    continue
                found.append(clean(item.commentary))
                if "ERROR" in kind or str(item.sourceFunction).endswith("_ReportErrors"):
                    found.fatal.append(found[-1])
            for error in mark.GetErrors():
                found.append(clean(error.commentary))
                found.fatal.append(found[-1])
            mark.Clear()
        finally:
            del delegate
