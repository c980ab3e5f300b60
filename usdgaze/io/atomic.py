"""Atomic outputs: a uniquely named temporary file beside the target, then a rename.

(``tempfile`` is not used: its imports cost every one-shot farm task a few milliseconds.)
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from usdgaze.errors import WriteError


def output_folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WriteError(f"{path}: cannot write: folder '{folder}' does not exist")
    return folder


def reserve_temporary(path: Path) -> Path:
    """Create an empty, uniquely named file beside ``path`` with the same extension."""
    folder = output_folder(path)
    for attempt in range(100):
        tmp = folder / f".{path.stem}.{os.getpid()}-{attempt}.tmp{path.suffix}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
        os.close(fd)
        return tmp
    raise WriteError(f"{path}: cannot write (no free temporary name in {folder})")


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``, on any failure
    (or interruption) it is removed, so no partial output is ever left."""
    path = Path(path)
    tmp = reserve_temporary(path)
    try:
        yield tmp
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    path = Path(path)
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
                handle.write(text)
        except OSError as exc:
            raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
