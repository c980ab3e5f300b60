"""No command destroys an input: the one check every writing command makes first.

Before a command writes anything it hands :func:`check_writes` every path it will write and
every file it reads (recordings, models, manifests, assets, target stages, rig profiles,
templates, layers). Paths are compared as files -- real paths with every symlink resolved,
folders included, and the device and inode of files that exist (hard links) -- so
``alias/x.usda`` with ``alias -> .`` is ``x.usda``. An output that is an input, or two
outputs that are one file, are refused with one line naming both (exit 2), before any work.
"""

from __future__ import annotations

import os
import re
from typing import Iterable

from usdgaze import errors
from usdgaze.errors import UsageError

#: (what, path): ``what`` says where the path came from, e.g. ``"-o"`` or ``"the asset"``
Named = tuple[str, "str | os.PathLike"]


def real_path(path: str | os.PathLike) -> str:
    """The path with every symlink resolved (also of folders), absolute and normalised."""
    return os.path.realpath(os.path.abspath(os.fspath(path)))


def _identity(path: str | os.PathLike) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return (st.st_dev, st.st_ino)


#: what file systems allow: bytes per path component (NAME_MAX) and per path (PATH_MAX)
NAME_MAX_BYTES, PATH_MAX_BYTES = 255, 4095
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def shown(text: str, limit: int = 120) -> str:
    """A path as a message echoes it (``usdgaze.errors.shown`` with room for a path)."""
    return errors.shown(text, limit)


def has_control_character(text: str) -> bool:
    return _CONTROL.search(text) is not None


def check_output_name(what: str, path: str | os.PathLike) -> None:
    """An output path a file system takes and every tool can name: no control characters
    (a newline or tab in a file name breaks USD's validators and every line-based tool), no
    component over ``NAME_MAX_BYTES`` bytes as the file system counts them (UTF-8), no path
    over ``PATH_MAX_BYTES``."""
    text = os.fspath(path)
    if _CONTROL.search(text):
        raise UsageError(f"{what}: '{shown(text)}' has a control character (newline, tab, "
                         "NUL ...) in it; name outputs with printable characters")
    encoded = os.fsencode(text)
    if len(encoded) > PATH_MAX_BYTES:
        raise UsageError(f"{what}: '{shown(text)}' is {len(encoded)} bytes long; a path may "
                         f"have at most {PATH_MAX_BYTES}")
    for part in encoded.split(b"/"):
        if len(part) > NAME_MAX_BYTES:
            raise UsageError(f"{what}: '{shown(text)}' has a name of {len(part)} bytes; a file "
                             f"name may have at most {NAME_MAX_BYTES} (UTF-8 letters count 2-4)")


def check_writes(outputs: Iterable[Named], inputs: Iterable[Named] = ()) -> None:
    """Refuse an output that is one of the inputs, or that another output writes too, or a
    name no file system takes (:func:`check_output_name`).

    Linear in the number of paths; raises :class:`UsageError` (exit 2) naming both paths."""
    by_path: dict[str, Named] = {}
    by_inode: dict[tuple[int, int], Named] = {}
    for what, path in outputs:
        if path is None:
            continue
        check_output_name(what, path)
        key = real_path(path)
        ident = _identity(path)
        other = by_path.get(key) or (by_inode.get(ident) if ident else None)
        if other is not None:
            raise UsageError(f"{what}: '{shown(path)}' is the same file as {other[0]} "
                             f"'{shown(other[1])}'; one would replace the other")
        by_path[key] = (what, path)
        if ident:
            by_inode[ident] = (what, path)
    for what, path in inputs:
        if path is None:
            continue
        ident = _identity(path)
        hit = by_path.get(real_path(path)) or (by_inode.get(ident) if ident else None)
        if hit is not None:
            raise UsageError(f"{hit[0]}: '{shown(hit[1])}' is {what} '{shown(path)}'; "
                             "writing it would replace that input")


__all__ = ["check_output_name", "has_control_character", "check_writes", "real_path", "shown"]
