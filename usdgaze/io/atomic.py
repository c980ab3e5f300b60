"""Atomic outputs: a uniquely named temporary file beside the target, then a rename.

(``tempfile`` is not used: its imports cost every one-shot farm task a few milliseconds.)
"""

from __future__ import annotations

import glob
import os
import re
import zlib
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from usdgaze.errors import WriteError


def output_folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    try:
        if not folder.is_dir():
            why = "is not a folder" if folder.exists() else "does not exist"
            raise WriteError(f"{path}: cannot write: folder '{folder}' {why}")
    except OSError as exc:  # a name too long, a loop of symlinks
        raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
    return folder


#: this machine, in temporary names: a process of another host sharing the folder is never
#: taken for a dead one of this host (the name is a temporary's only, never in an output)
HOST_TAG = format(zlib.crc32(os.uname().nodename.encode("utf-8", "replace")), "08x")
_TEMPORARY = re.compile(r"\.(?P<pid>\d+)-\d+(?:@(?P<host>[0-9a-f]{8}))?\.tmp")


def temporary_name(path: Path, attempt: int, pid: int | None = None) -> str:
    """``.<stem>.<pid>-<n>@<host>.tmp<suffix>``; USD's own temporary for it starts the same."""
    return f".{path.stem}.{os.getpid() if pid is None else pid}-{attempt}@{HOST_TAG}.tmp{path.suffix}"


def _process_is_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError, OSError):
        return False  # another user's process (alive), or no way to tell: keep its files
    return False


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporaries of ``path`` that a killed writer left (``SIGKILL``, a power
    cut): ours and USD's, of this host only, and only when their process is gone."""
    folder = path.parent if str(path.parent) else Path(".")
    removed = []
    try:
        entries = list(folder.glob(glob.escape(f".{path.stem}.") + "*-*.tmp*"))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMPORARY.match(entry.name, len(path.stem) + 1)
        if match is None or match.group("host") not in (None, HOST_TAG):
            continue
        if _process_is_gone(int(match.group("pid"))):
            try:
                entry.unlink()
                removed.append(entry)
            except OSError:
                pass  # removed meanwhile, or not ours to remove: leave it
    return removed


#: this process's temporaries being written: a signal can stop a ``with`` block in the very
#: bytecode that would have run its cleanup, so interruption handlers remove these too
_LIVE: set[Path] = set()


def remove_live_temporaries() -> None:
    """Remove every temporary this process is writing (and USD's beside each one)."""
    for tmp in list(_LIVE):
        stem = tmp.name[: -len(tmp.suffix)] if tmp.suffix else tmp.name
        try:
            for sibling in tmp.parent.glob(glob.escape(stem) + ".*"):
                sibling.unlink(missing_ok=True)
        except OSError:
            pass
        _LIVE.discard(tmp)


def reserve_temporary(path: Path) -> Path:
    """Create an empty, uniquely named file beside ``path`` with the same extension (after
    removing the stale temporaries of ``path`` that killed writers left)."""
    folder = output_folder(path)
    remove_stale_temporaries(path)
    for attempt in range(100):
        tmp = folder / temporary_name(path, attempt)
        # known as live before it exists: a signal arriving the moment the file appears
        # must find it (the name holds this process's id, so no other writer owns it)
        _LIVE.add(tmp)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
        except OSError as exc:
            _LIVE.discard(tmp)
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
        _LIVE.discard(tmp)


@contextmanager
def new_folder(path: str | os.PathLike, what: str = "") -> Iterator[Path]:
    """Create ``path`` (and missing parents) for the outputs written inside the block; when
    the block fails, the folders this created are removed again if they are still empty,
    so a refused or failed command leaves no empty output folder behind."""
    path = Path(path)
    created: list[Path] = []
    folder = path
    while not folder.exists() and folder != folder.parent:
        created.append(folder)
        folder = folder.parent
    if path.exists() and not path.is_dir():
        raise WriteError(f"{what or path}: '{path}' exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"{what or path}: cannot create the folder '{path}' "
                         f"({exc.strerror})") from None
    try:
        yield path
    except BaseException:
        for made in created:  # deepest first
            try:
                made.rmdir()
            except OSError:
                break  # not empty (something else wrote there) or gone: leave it
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    path = Path(path)
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
                handle.write(text)
        except OSError as exc:
            raise WriteError(f"{path}: cannot write ({exc.strerror})") from None
