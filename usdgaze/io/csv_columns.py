"""The text-file machinery every tracker reader shares: size and encoding checks, header
lines, and numeric columns by name (pyarrow's CSV reader first, then ``numpy.loadtxt``, then
an exact text path that names the first bad line).

Nothing here knows a tracker format; :mod:`usdgaze.io.trackers` holds the readers and their
registry. Every failure names the file and line; nothing here writes anything.
"""

from __future__ import annotations

import io
import math
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from usdgaze.errors import InputError, ReadError

MAX_RECORDING_BYTES = 2 * 1024**3
MAX_LINE_CHARS = 100_000



def _utf16(head: bytes) -> str | None:
    """'UTF-16 LE' / 'UTF-16 BE' when ``head`` is UTF-16 text (a byte-order mark, or NUL in
    every other byte of ASCII text, as Windows tools export), else None."""
    even, odd = head[0:64:2], head[1:64:2]
    if head[:2] == b"\xff\xfe" or (len(odd) >= 4 and not odd.strip(b"\0") and even.count(0) == 0):
        return "UTF-16 LE"
    if head[:2] == b"\xfe\xff" or (len(even) >= 4 and not even.strip(b"\0") and odd.count(0) == 0):
        return "UTF-16 BE"
    return None


def not_text(path: Path, head: bytes) -> InputError:
    encoding = _utf16(head)
    if encoding:
        return InputError(f"{path}: {encoding} text; save the recording as UTF-8 (for example "
                          f"iconv -f UTF-16 -t UTF-8)")
    return InputError(f"{path}: binary data, expected a text recording")


def scan_for_nul(path: Path) -> None:
    """Refuse a text recording holding NUL bytes anywhere (a file whose tail is zeros would
    otherwise be parsed as one enormous line): one pass in 1 MiB blocks, bounded memory."""
    try:
        with open(path, "rb") as handle:
            first = True
            while block := handle.read(1 << 20):
                if b"\0" in block:
                    raise not_text(path, block if first else b"")
                first = False
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None


def read_text(path: Path) -> str:
    check_file(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if b"\0" in raw:
        raise not_text(path, raw[:65536])
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: not UTF-8 text") from None


def header_fields(text: str, path: Path, delimiter: str) -> tuple[list[str], int]:
    """The header fields and the offset of the first data line."""
    end = text.find("\n")
    first = text if end < 0 else text[:end]
    if not first.strip():
        raise InputError(f"{path}: empty file" if not text.strip() else f"{path}: line 1: empty header")
    if len(first) > MAX_LINE_CHARS:
        raise InputError(f"{path}: line 1: longer than {MAX_LINE_CHARS} characters")
    fields = [f.strip().strip('"') for f in first.rstrip("\r").split(delimiter)]
    return fields, (len(text) if end < 0 else end + 1)


def find_bad_line(path: Path, body: str, names: Sequence[str], delimiter: str,
                   first_line: int, allow_empty: Sequence[str] = ()) -> None:
    """Raise an InputError naming the first line that is not numbers (slow path)."""
    n = len(names)
    for k, line in enumerate(body.splitlines()):
        if not line.strip():
            continue
        if len(line) > MAX_LINE_CHARS:
            raise InputError(f"{path}: line {first_line + k}: longer than {MAX_LINE_CHARS} characters")
        fields = line.split(delimiter)
        if len(fields) < n:
            raise InputError(f"{path}: line {first_line + k}: {len(fields)} fields, expected {n}")
        for name, value in zip(names, fields):
            value = value.strip()
            if value == "" and name in allow_empty:
                continue
            try:
                float(value)
            except ValueError:
                raise InputError(
                    f"{path}: line {first_line + k}: {name} '{value[:40]}' is not a number"
                ) from None


def check_file(path: Path) -> int:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ReadError(f"{path}: file not found") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if path.is_dir():
        raise ReadError(f"{path}: is a folder, expected a recording")
    if size > MAX_RECORDING_BYTES:
        raise InputError(f"{path}: {size} bytes is larger than a recording may be (2 GiB)")
    return size


def head_text(path: Path) -> str:
    """The first 64 KiB, or a whole first line up to the limit, as text (for the header and
    a binary check)."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(max(65536, MAX_LINE_CHARS + 2))
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if b"\0" in raw:
        raise not_text(path, raw)
    return raw.decode("utf-8-sig", errors="replace")


def _arrow_columns(path: Path, header: Sequence[str], wanted: Sequence[str],
                   delimiter: str) -> dict[str, np.ndarray] | None:
    """The wanted columns through pyarrow's multi-threaded CSV reader, or ``None`` when the
    file is not a clean table of numbers (the caller then takes the slower, exact paths).

    Empty cells become NaN (they are nulls to arrow); ``nan`` / ``inf`` spellings parse as
    numbers exactly as ``float()`` would, and the checks after reading decide about them.
    """
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:  # pragma: no cover - a declared dependency; loadtxt still works
        return None
    if len(set(header)) != len(header):
        return None  # duplicate column names: let the index-based loadtxt path handle it
    try:
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(column_names=list(header), skip_rows=1,
                                           encoding="utf8"),
            parse_options=pacsv.ParseOptions(delimiter=delimiter, quote_char=False,
                                             newlines_in_values=False),
            convert_options=pacsv.ConvertOptions(
                column_types={name: pa.float64() for name in wanted},
                include_columns=list(wanted), null_values=[""], strings_can_be_null=False,
                quoted_strings_can_be_null=False),
        )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, UnicodeDecodeError, ValueError):
        return None
    # to_numpy joins each column's chunks into one new numpy array (the only copy), after
    # which arrow's buffers go back to its pool before the analysis allocates.
    columns = {name: table.column(name).to_numpy(zero_copy_only=False) for name in wanted}
    del table
    pa.default_memory_pool().release_unused()
    return columns


def no_infinity(path: Path, columns: dict[str, np.ndarray], first_line: int | None) -> None:
    """Refuse an infinite coordinate before a projection turns it into a finite angle."""
    for name, values in columns.items():
        inf = np.isinf(np.asarray(values, dtype=np.float64))
        if inf.any():
            i = int(np.argmax(inf))
            where = f"line {first_line + i}" if first_line is not None else f"sample {i}"
            raise InputError(f"{path}: {where}: {name} is infinite")


def numeric_columns(path: Path, wanted: Sequence[str], delimiter: str = ",",
                     allow_empty: Sequence[str] = ()) -> tuple[dict[str, np.ndarray], int]:
    """Columns by name from a header-first numeric table; empty cells become NaN where
    ``allow_empty`` permits.

    The fast path is pyarrow's CSV reader (C++, two threads here: about 2.5x
    ``numpy.loadtxt``); a file it refuses goes to ``numpy.loadtxt`` and then to a text
    path that parses empty cells or finds and names the first bad line.
    """
    check_file(path)
    header, _ = header_fields(head_text(path), path, delimiter)
    scan_for_nul(path)
    index = {}
    for name in wanted:
        if name not in header:
            raise InputError(
                f"{path}: line 1: no column '{name}' in the header (found: {', '.join(header[:12])})"
            )
        index[name] = header.index(name)
    columns = _arrow_columns(path, header, wanted, delimiter)
    if columns is not None:
        for name in wanted:
            values = columns[name]
            if name not in allow_empty and np.isnan(values).any():
                i = int(np.argmax(np.isnan(values)))
                raise InputError(f"{path}: line {2 + i}: {name} is empty or not a number")
        n = next(iter(columns.values())).size
        if n == 0:
            raise InputError(f"{path}: header only, no samples")
        return columns, 2
    cols = [index[n] for n in wanted]
    data = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": handled below
            data = np.loadtxt(path, delimiter=delimiter, usecols=cols, ndmin=2, skiprows=1,
                              dtype=np.float64, comments=None, encoding="utf-8-sig")
    except (ValueError, UnicodeDecodeError):
        data = None
    if data is None:
        text = read_text(path)
        _, start = header_fields(text, path, delimiter)
        body = text[start:]

        # Empty cells (allowed for gaze) defeat the fast path; the converter path is slower.
        def conv(s: str) -> float:
            s = s.strip()
            return float(s) if s else math.nan

        try:
            data = np.loadtxt(io.StringIO(body), delimiter=delimiter, usecols=cols, ndmin=2,
                              dtype=np.float64, comments=None, converters=conv)
        except ValueError:
            find_bad_line(path, body, header, delimiter, 2, allow_empty)
            raise InputError(f"{path}: not a table of numbers") from None
        for name in wanted:
            if name not in allow_empty and np.isnan(data[:, wanted.index(name)]).any():
                find_bad_line(path, body, header, delimiter, 2, allow_empty)
    if data.shape[0] == 0:
        raise InputError(f"{path}: header only, no samples")
    return {name: data[:, k] for k, name in enumerate(wanted)}, 2
