"""Readers for eye-tracker recordings: one free function per format, all returning
:class:`~usdgaze.io.recording.Recording` objects in degrees.

Formats: the generic CSV (``t,x,y,valid``), pixel CSVs with screen geometry, Tobii Pro Lab
TSV exports, EyeLink ASC, Pupil Labs ``gaze_positions.csv``, the IRF ``.npy`` arrays, GazeBase
CSV, and fixation lists such as the Dembinsky 2024 conversation data. Every failure names the
file and line; nothing here writes anything.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from usdgaze.errors import InputError, ReadError, shown
from usdgaze.io.recording import Recording, ScreenGeometry, finish

MAX_RECORDING_BYTES = 2 * 1024**3
MAX_LINE_CHARS = 100_000
FORMATS = ("auto", "generic", "pixels", "tobii", "eyelink", "pupil", "irf", "gazebase",
           "fixations")
EYES = ("average", "left", "right")


# --- low-level helpers ------------------------------------------------------------------------


def _utf16(head: bytes) -> str | None:
    """'UTF-16 LE' / 'UTF-16 BE' when ``head`` is UTF-16 text (a byte-order mark, or NUL in
    every other byte of ASCII text, as Windows tools export), else None."""
    even, odd = head[0:64:2], head[1:64:2]
    if head[:2] == b"\xff\xfe" or (len(odd) >= 4 and not odd.strip(b"\0") and even.count(0) == 0):
        return "UTF-16 LE"
    if head[:2] == b"\xfe\xff" or (len(even) >= 4 and not even.strip(b"\0") and odd.count(0) == 0):
        return "UTF-16 BE"
    return None


def _not_text(path: Path, head: bytes) -> InputError:
    encoding = _utf16(head)
    if encoding:
        return InputError(f"{path}: {encoding} text; save the recording as UTF-8 (for example "
                          f"iconv -f UTF-16 -t UTF-8)")
    return InputError(f"{path}: binary data, expected a text recording")


def _scan_for_nul(path: Path) -> None:
    """Refuse a text recording holding NUL bytes anywhere (a file whose tail is zeros would
    otherwise be parsed as one enormous line): one pass in 1 MiB blocks, bounded memory."""
    try:
        with open(path, "rb") as handle:
            first = True
            while block := handle.read(1 << 20):
                if b"\0" in block:
                    raise _not_text(path, block if first else b"")
                first = False
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None


def _read_text(path: Path) -> str:
    _check_file(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if b"\0" in raw:
        raise _not_text(path, raw[:65536])
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: not UTF-8 text") from None


def _header(text: str, path: Path, delimiter: str) -> tuple[list[str], int]:
    """The header fields and the offset of the first data line."""
    end = text.find("\n")
    first = text if end < 0 else text[:end]
    if not first.strip():
        raise InputError(f"{path}: empty file" if not text.strip() else f"{path}: line 1: empty header")
    if len(first) > MAX_LINE_CHARS:
        raise InputError(f"{path}: line 1: longer than {MAX_LINE_CHARS} characters")
    fields = [f.strip().strip('"') for f in first.rstrip("\r").split(delimiter)]
    return fields, (len(text) if end < 0 else end + 1)


def _find_bad_line(path: Path, body: str, names: Sequence[str], delimiter: str,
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


def _check_file(path: Path) -> int:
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


def _head(path: Path) -> str:
    """The first 64 KiB, or a whole first line up to the limit, as text (for the header and
    a binary check)."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(max(65536, MAX_LINE_CHARS + 2))
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if b"\0" in raw:
        raise _not_text(path, raw)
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


def _no_infinity(path: Path, columns: dict[str, np.ndarray], first_line: int | None) -> None:
    """Refuse an infinite coordinate before a projection turns it into a finite angle."""
    for name, values in columns.items():
        inf = np.isinf(np.asarray(values, dtype=np.float64))
        if inf.any():
            i = int(np.argmax(inf))
            where = f"line {first_line + i}" if first_line is not None else f"sample {i}"
            raise InputError(f"{path}: {where}: {name} is infinite")


def _numeric_columns(path: Path, wanted: Sequence[str], delimiter: str = ",",
                     allow_empty: Sequence[str] = ()) -> tuple[dict[str, np.ndarray], int]:
    """Columns by name from a header-first numeric table; empty cells become NaN where
    ``allow_empty`` permits.

    The fast path is pyarrow's CSV reader (C++, two threads here: about 2.5x
    ``numpy.loadtxt``); a file it refuses goes to ``numpy.loadtxt`` and then to a text
    path that parses empty cells or finds and names the first bad line.
    """
    import warnings

    _check_file(path)
    header, _ = _header(_head(path), path, delimiter)
    _scan_for_nul(path)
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
        text = _read_text(path)
        _, start = _header(text, path, delimiter)
        body = text[start:]

        # Empty cells (allowed for gaze) defeat the fast path; the converter path is slower.
        def conv(s: str) -> float:
            s = s.strip()
            return float(s) if s else math.nan

        try:
            data = np.loadtxt(io.StringIO(body), delimiter=delimiter, usecols=cols, ndmin=2,
                              dtype=np.float64, comments=None, converters=conv)
        except ValueError:
            _find_bad_line(path, body, header, delimiter, 2, allow_empty)
            raise InputError(f"{path}: not a table of numbers") from None
        for name in wanted:
            if name not in allow_empty and np.isnan(data[:, wanted.index(name)]).any():
                _find_bad_line(path, body, header, delimiter, 2, allow_empty)
    if data.shape[0] == 0:
        raise InputError(f"{path}: header only, no samples")
    return {name: data[:, k] for k, name in enumerate(wanted)}, 2


# --- generic and pixel CSV ----------------------------------------------------------------------


def lost_pixels(x_px, y_px) -> np.ndarray:
    """Samples at exactly (0, 0) px: the corner of the screen is how EyeLink and Tobii
    exports code a lost eye (with the pupil size 0), not a place anyone looks at."""
    x_px, y_px = np.asarray(x_px, dtype=float), np.asarray(y_px, dtype=float)
    return (x_px == 0) & (y_px == 0)


def read_generic_csv(path: str | os.PathLike) -> Recording:
    """``t,x,y,valid[,pupil]``: seconds, degrees (x + right, y + up), 1/0, optional pupil
    size. Empty or NaN x / y, or a pupil size of 0, marks a sample invalid whatever
    ``valid`` says."""
    path = Path(path)
    _check_file(path)
    extra = ["pupil"] if "pupil" in _header(_head(path), path, ",")[0] else []
    cols, first = _numeric_columns(path, ["t", "x", "y", "valid"] + extra,
                                   allow_empty=("x", "y", "pupil"))
    return finish(str(path), "generic", cols["t"], cols["x"], cols["y"], cols["valid"] != 0,
                  first_line=first, pupil=cols.get("pupil"))


def read_pixel_csv(path: str | os.PathLike, geometry: ScreenGeometry | None) -> Recording:
    """``t,x_px,y_px[,valid][,pupil]`` in screen pixels (origin top-left, y down); a sample
    at exactly (0, 0) px is a lost eye, as EyeLink and Tobii exports code it."""
    path = Path(path)
    if geometry is None:
        raise InputError(f"{path}: pixel coordinates need --screen-px W H --screen-mm W H "
                         "--distance-mm D")
    _check_file(path)
    header, _ = _header(_head(path), path, ",")
    wanted = ["t", "x_px", "y_px"] + [c for c in ("valid", "pupil") if c in header]
    cols, first = _numeric_columns(path, wanted, allow_empty=("x_px", "y_px", "pupil"))
    _no_infinity(path, {k: cols[k] for k in ("x_px", "y_px")}, first)
    x, y = geometry.degrees(cols["x_px"], cols["y_px"])
    valid = cols["valid"] != 0 if "valid" in cols else np.ones(x.size, bool)
    valid &= ~lost_pixels(cols["x_px"], cols["y_px"])
    return finish(str(path), "pixels", cols["t"], x, y, valid, first_line=first,
                  pupil=cols.get("pupil"))


# --- GazeBase, IRF ------------------------------------------------------------------------------


def read_gazebase_csv(path: str | os.PathLike) -> Recording:
    """GazeBase: ``n`` (ms), ``x``, ``y`` (degrees), ``val`` (non-zero = invalid), ``dP``
    (pupil), ..."""
    path = Path(path)
    _check_file(path)
    extra = ["dP"] if "dP" in _header(_head(path), path, ",")[0] else []
    cols, first = _numeric_columns(path, ["n", "x", "y", "val"] + extra,
                                   allow_empty=("x", "y", "dP"))
    return finish(str(path), "gazebase", cols["n"] / 1000.0, cols["x"], cols["y"],
                  cols["val"] == 0, first_line=first, pupil=cols.get("dP"))


def read_irf_npy(path: str | os.PathLike) -> Recording:
    """IRF structured array: ``t`` (s), ``x``, ``y`` (deg), ``status``, ``evt`` (human labels:
    0 undefined, 1 fixation, 2 saccade, 3 PSO, 4 pursuit, 5 blink)."""
    path = Path(path)
    _check_npy_header(path, _check_file(path))  # the size limit holds for arrays too
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ReadError(f"{path}: file not found") from None
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a readable numpy array ({str(exc)[:80]})") from None
    names = data.dtype.names or ()
    if data.ndim != 1 and names:
        raise InputError(f"{path}: a {data.ndim}-D array; expected one row per sample")
    bad = [n for n in ("t", "x", "y", "status", "evt") if n in names
           and (data.dtype[n].kind not in "biuf" or data.dtype[n].shape)]
    if bad:
        raise InputError(f"{path}: field '{bad[0]}' holds {data.dtype[bad[0]]}, not numbers")
    missing = [n for n in ("t", "x", "y", "status") if n not in names]
    if missing:
        raise InputError(f"{path}: the array has no field {', '.join(missing)} "
                         "(expected t, x, y, status[, evt])")
    events = None
    if "evt" in names:
        evt = np.asarray(data["evt"])
        with np.errstate(invalid="ignore"):
            bad = ~((evt >= 0) & (evt <= 5) & (evt == np.round(evt)))  # NaN is bad too
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"{path}: sample {i}: evt {evt[i].item()!r:.20} is not an event label "
                             "(0 undefined, 1 fixation, 2 saccade, 3 PSO, 4 pursuit, 5 blink)")
        events = evt.astype(np.int16)
    return finish(str(path), "irf", data["t"], data["x"], data["y"], data["status"],
                  first_line=None, events=events)


def _check_npy_header(path: Path, size: int) -> None:
    """The shape a ``.npy`` header declares must fit the bytes the file holds: numpy would
    otherwise allocate the declared size first (a 64-byte file may declare 10^12 rows)."""
    from numpy.lib import format as npy_format

    try:
        with open(path, "rb") as handle:
            version = npy_format.read_magic(handle)
            if version == (1, 0):
                shape, _, dtype = npy_format.read_array_header_1_0(handle)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = npy_format._read_array_header(handle, version)
            else:
                raise ValueError(f"numpy file version {version}")
            offset = handle.tell()
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    except (ValueError, EOFError, SyntaxError, TypeError) as exc:
        raise InputError(f"{path}: not a readable numpy array ({str(exc)[:80]})") from None
    if dtype.hasobject:
        return  # np.load refuses it (allow_pickle=False) with its own message
    count = math.prod(shape)
    if count * dtype.itemsize != size - offset:
        raise InputError(f"{path}: the header declares {count} values of {dtype.itemsize} "
                         f"bytes ({'x'.join(map(str, shape)) or 'a scalar'}) but the file holds "
                         f"{size - offset} bytes of data")


# --- Tobii Pro Lab ------------------------------------------------------------------------------

_TOBII_TIME = re.compile(r"^Recording timestamp(?: \[(?P<unit>.+)\])?$")


def read_tobii_tsv(path: str | os.PathLike, geometry: ScreenGeometry | None,
                   eye: str = "average") -> Recording:
    """A Tobii Pro Lab data export (TSV): ``Recording timestamp [μs|ms]``, gaze points in
    display pixels (``Gaze point X``/``Y``, or the per-eye ``Gaze point left X`` ...), and
    ``Validity left`` / ``Validity right`` (``Valid`` / ``Invalid``), optionally ``Pupil
    diameter left`` / ``right`` (kept, the mean of the valid eyes). A gaze point at (0, 0)
    px is a lost eye. Rows of other sensors (``Sensor`` not ``Eye Tracker``) are skipped."""
    path = Path(path)
    if geometry is None:
        raise InputError(f"{path}: Tobii gaze points are display pixels; give --screen-px W H "
                         "--screen-mm W H --distance-mm D")
    text = _read_text(path)
    reader = csv.reader(io.StringIO(text), delimiter="\t")
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{path}: empty file") from None
    if sum(map(len, header)) + len(header) - 1 > MAX_LINE_CHARS:
        raise InputError(f"{path}: line 1: longer than {MAX_LINE_CHARS} characters")
    time_col = next((i for i, h in enumerate(header) if _TOBII_TIME.match(h)), None)
    if time_col is None:
        raise InputError(f"{path}: line 1: no 'Recording timestamp' column; not a Tobii Pro Lab export")
    unit = _TOBII_TIME.match(header[time_col]).group("unit") or "ms"
    scale = {"ms": 1e-3, "μs": 1e-6, "us": 1e-6, "µs": 1e-6, "s": 1.0}.get(unit)
    if scale is None:
        raise InputError(f"{path}: line 1: unknown time unit '{unit}'")

    def col(prefix: str) -> int | None:
        return next((i for i, h in enumerate(header) if h.startswith(prefix)), None)

    sides = {"left": (col("Gaze point left X"), col("Gaze point left Y"), col("Validity left")),
             "right": (col("Gaze point right X"), col("Gaze point right Y"), col("Validity right"))}
    combined = (col("Gaze point X"), col("Gaze point Y"))
    pupil_cols = {"left": col("Pupil diameter left"), "right": col("Pupil diameter right")}
    sensor = col("Sensor")
    use = [s for s in ("left", "right") if None not in sides[s][:2]] if eye == "average" else [eye]
    if eye != "average" and None in sides[eye][:2]:
        raise InputError(f"{path}: line 1: no 'Gaze point {eye} X/Y' columns for --eye {eye}")
    if eye == "average" and None not in combined:
        use = []
    if eye == "average" and not use and None in combined:
        raise InputError(f"{path}: line 1: no 'Gaze point X/Y' columns")

    t, xs, ys, valid, pupils = [], [], [], [], []
    needed = 1 + max(i for i in (time_col, sensor, *combined, *sides["left"], *sides["right"])
                     if i is not None)
    for k, row in enumerate(reader, start=2):
        if row and sum(map(len, row)) + len(row) - 1 > MAX_LINE_CHARS:
            raise InputError(f"{path}: line {k}: longer than {MAX_LINE_CHARS} characters")
        if row and len(row) < needed:
            raise InputError(f"{path}: line {k}: {len(row)} fields, expected {len(header)}")
        if not row or (sensor is not None and len(row) > sensor and row[sensor]
                       and row[sensor] != "Eye Tracker"):
            continue
        try:
            stamp = float(row[time_col])
        except (ValueError, IndexError):
            raise InputError(f"{path}: line {k}: Recording timestamp is not a number") from None

        def num(i):
            if i is None or i >= len(row) or not row[i].strip():
                return math.nan
            try:
                return float(row[i].replace(",", "."))
            except ValueError:
                raise InputError(f"{path}: line {k}: '{header[i]}' is not a number") from None

        if use:
            px = [(num(sides[s][0]), num(sides[s][1]),
                   sides[s][2] is None or row[sides[s][2]].strip() == "Valid") for s in use]
            ok = [(a, b) for a, b, v in px if v and math.isfinite(a) and math.isfinite(b)]
            x = sum(a for a, _ in ok) / len(ok) if ok else math.nan
            y = sum(b for _, b in ok) / len(ok) if ok else math.nan
        else:
            x, y = num(combined[0]), num(combined[1])
        sizes = [num(pupil_cols[s]) for s in (use or ("left", "right"))
                 if pupil_cols[s] is not None]
        sizes = [v for v in sizes if math.isfinite(v) and v > 0]
        t.append(stamp * scale)
        xs.append(x)
        ys.append(y)
        pupils.append(sum(sizes) / len(sizes) if sizes else math.nan)
        valid.append(math.isfinite(x) and math.isfinite(y) and (x, y) != (0.0, 0.0))
    t = np.asarray(t)
    if t.size:
        t = t - t[0]
    _no_infinity(path, {"Gaze point X": xs, "Gaze point Y": ys}, None)
    dx, dy = geometry.degrees(np.asarray(xs), np.asarray(ys))
    return finish(str(path), "tobii", t, dx, dy, valid, first_line=None,
                  pupil=pupils if any(p == p for p in pupils) else None)


# --- EyeLink ASC --------------------------------------------------------------------------------


def read_eyelink_asc(path: str | os.PathLike, geometry: ScreenGeometry | None,
                     eye: str = "average") -> Recording:
    """EyeLink ASC (``edf2asc``): sample lines ``time x y pupil`` (monocular) or
    ``time xl yl pl xr yr pr`` (binocular), ``.`` for missing; ``SAMPLES`` / ``START`` lines
    say which eyes; ``EBLINK`` events mark the samples inside as invalid, and so do samples
    at (0, 0) px or with pupil 0 (how some exports code a lost eye); screen pixels need
    the geometry flags (``GAZE_COORDS`` messages give the pixel size if not). The pupil
    size is kept (the mean of the eyes used)."""
    path = Path(path)
    text = _read_text(path)
    t, xs, ys, pupils = [], [], [], []
    blinks: list[tuple[float, float]] = []
    eyes = None
    coords = None
    for k, line in enumerate(text.splitlines(), start=1):
        if not line or len(line) > MAX_LINE_CHARS:
            if line:
                raise InputError(f"{path}: line {k}: longer than {MAX_LINE_CHARS} characters")
            continue
        c = line[0]
        if c.isdigit():
            parts = line.split()
            try:
                stamp = float(parts[0])
            except ValueError:
                raise InputError(f"{path}: line {k}: sample time '{parts[0]}' is not a number") from None
            vals = []
            for p in parts[1:7]:
                if p in (".", "..."):
                    vals.append(math.nan)
                    continue
                try:
                    vals.append(float(p))
                except ValueError:
                    break  # flags such as '...' or 'C.R.' end the numeric part
            binocular = eyes == ("left", "right") or (eyes is None and len(vals) >= 6)
            if binocular and len(vals) >= 6:
                left, right = (vals[0], vals[1], vals[2]), (vals[3], vals[4], vals[5])
                pick = {"left": [left], "right": [right], "average": [left, right]}[eye]
                # an eye is lost when its sample is missing, at (0, 0) px or has pupil 0
                ok = [p for p in pick if all(map(math.isfinite, p[:2])) and p[:2] != (0, 0)
                      and not p[2] <= 0]
                x = sum(p[0] for p in ok) / len(ok) if ok else math.nan
                y = sum(p[1] for p in ok) / len(ok) if ok else math.nan
                size = sum(p[2] for p in ok) / len(ok) if ok else math.nan
            elif len(vals) >= 2:
                x, y = vals[0], vals[1]
                size = vals[2] if len(vals) >= 3 else math.nan
            else:
                raise InputError(f"{path}: line {k}: a sample line needs time, x and y")
            t.append(stamp / 1000.0)
            xs.append(x)
            ys.append(y)
            pupils.append(size)
            continue
        parts = line.split()
        if not parts:
            continue
        head = parts[0]
        if head in ("SAMPLES", "START"):
            found = tuple(s for s in ("LEFT", "RIGHT") if s in parts)
            if found:
                eyes = tuple(s.lower() for s in found)
                if eye != "average" and eye not in eyes:
                    raise InputError(f"{path}: line {k}: --eye {eye} but the file records {', '.join(eyes)}")
        elif head == "EBLINK" and len(parts) >= 4:
            try:
                blinks.append((float(parts[2]) / 1000.0, float(parts[3]) / 1000.0))
            except ValueError:
                raise InputError(f"{path}: line {k}: EBLINK times are not numbers") from None
        elif head == "MSG" and "GAZE_COORDS" in parts:
            try:
                i = parts.index("GAZE_COORDS")
                coords = [float(v) for v in parts[i + 1 : i + 5]]
            except (ValueError, IndexError):
                pass
    if not t:
        raise InputError(f"{path}: no sample lines; not an EyeLink ASC file with samples")
    if geometry is None:
        raise InputError(f"{path}: EyeLink samples are screen pixels; give --screen-px W H "
                         "--screen-mm W H --distance-mm D"
                         + (f" (GAZE_COORDS says {coords[2] - coords[0] + 1:g} x "
                            f"{coords[3] - coords[1] + 1:g} px)" if coords else ""))
    t = np.asarray(t)
    valid = np.isfinite(xs) & np.isfinite(ys) & ~lost_pixels(xs, ys)
    for start, end in blinks:
        valid[(t >= start) & (t <= end)] = False
    _no_infinity(path, {"x": xs, "y": ys}, None)
    x, y = geometry.degrees(np.asarray(xs), np.asarray(ys))
    return finish(str(path), "eyelink", t - t[0], x, y, valid, first_line=None,
                  meta={"eyes": list(eyes or ())}, pupil=pupils)


# --- Pupil Labs ---------------------------------------------------------------------------------


def read_pupil_csv(path: str | os.PathLike, min_confidence: float = 0.6) -> Recording:
    """Pupil Labs Core ``gaze_positions.csv``: ``gaze_timestamp`` (s), ``confidence``, and the
    3-D gaze point in the scene camera (x right, y down, z forward), from which the angles
    come; samples below ``min_confidence`` (Pupil Labs' own advice: 0.6) are invalid."""
    path = Path(path)
    cols, first = _numeric_columns(
        path, ["gaze_timestamp", "confidence", "gaze_point_3d_x", "gaze_point_3d_y",
                     "gaze_point_3d_z"],
        allow_empty=("gaze_point_3d_x", "gaze_point_3d_y", "gaze_point_3d_z"))
    gx, gy, gz = cols["gaze_point_3d_x"], cols["gaze_point_3d_y"], cols["gaze_point_3d_z"]
    _no_infinity(path, {k: cols[k] for k in cols if k.startswith("gaze_point")}, first)
    x = np.degrees(np.arctan2(gx, gz))
    y = np.degrees(np.arctan2(-gy, np.hypot(gx, gz)))
    t = cols["gaze_timestamp"]
    return finish(str(path), "pupil", t - t[0], x, y,
                  (cols["confidence"] >= min_confidence) & (gz > 0), first_line=first)


# --- fixation lists -------------------------------------------------------------------------------

MAX_FIXATION_MS = 60_000.0  # a fixation of a minute is already far beyond a real one
FIXATION_COLUMNS = ("participant", "label", "segment", "duration_ms", "pause_after_ms",
                    "center_x_px", "center_y_px")


def parse_id_range(text: str) -> tuple[int, int]:
    m = re.match(r"^\s*(\d+)\s*(?:-\s*(\d+))?\s*$", str(text))
    if not m:
        raise InputError(f"--participants: '{text}' is not an id range such as 0-9")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) else a
    if b < a:
        raise InputError(f"--participants: end {b} is before start {a}")
    return a, b


def read_fixations_csv(path: str | os.PathLike, geometry: ScreenGeometry | None,
                       label: str | None = None, participants: tuple[int, int] | None = None,
                       rate_hz: float = 60.0, max_gap_s: float = 1.0) -> list[Recording]:
    """A fixation list (one row per fixation; the Dembinsky 2024 layout) as recordings.

    The rows of one participant and label, in segment order, are one stretch of time: each
    row's ``pause_after_ms`` is the gap *before* its fixation (the first row of every segment
    carries the long pause that separated it from the previous one; decision 005). A gap
    up to ``max_gap_s`` is eye movement the list does not resolve (saccades, short
    fixations, blinks): its first half keeps the earlier centre, its second half the next
    one. A longer gap is a loss and starts a new recording, so no blink is invented. The
    result is sampled at ``rate_hz``; times are rebuilt from durations and pauses.
    """
    path = Path(path)
    if geometry is None:
        raise InputError(f"{path}: fixation centres are pixels; give --screen-px W H "
                         "--screen-mm W H --distance-mm D")
    text = _read_text(path)
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{path}: empty file") from None
    missing = [c for c in FIXATION_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: line 1: no column {', '.join(missing)}; not a fixation list")
    idx = {c: header.index(c) for c in FIXATION_COLUMNS}
    groups: dict[tuple, list] = {}
    for k, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) < len(header):
            raise InputError(f"{path}: line {k}: {len(row)} fields, expected {len(header)}")
        if label is not None and row[idx["label"]] != label:
            continue
        try:
            pid = int(row[idx["participant"]])
        except ValueError:
            raise InputError(f"{path}: line {k}: participant '{row[idx['participant']]}' is not an id") from None
        if participants is not None and not participants[0] <= pid <= participants[1]:
            continue
        try:
            values = [float(row[idx[c]]) for c in FIXATION_COLUMNS[3:]]
        except ValueError:
            raise InputError(f"{path}: line {k}: a duration, pause or centre is not a number") from None
        if not all(map(math.isfinite, values)) or values[0] <= 0 or values[1] < 0:
            raise InputError(f"{path}: line {k}: durations must be positive finite numbers")
        if values[0] > MAX_FIXATION_MS:
            raise InputError(f"{path}: line {k}: duration_ms {values[0]:.6g} is longer than any "
                             f"fixation (at most {MAX_FIXATION_MS:g} ms)")
        groups.setdefault((pid, row[idx["label"]]), []).append(
            (_segkey(row[idx["segment"]]), k, values))
    if not groups:
        raise InputError(f"{path}: no fixations match the --label / --participants filters")
    out = []
    for (pid, lab), rows in sorted(groups.items()):
        rows.sort(key=lambda r: (r[0], r[1]))
        arr = np.asarray([v for _, _, v in rows])
        # A gap longer than max_gap_s is a loss, not eye movement: a new recording starts.
        cuts = np.flatnonzero(arr[1:, 1] / 1000.0 > max_gap_s) + 1
        for i, piece in enumerate(np.split(arr, cuts)):
            rec = _fixations_to_samples(path, piece, geometry, rate_hz, lab, str(pid), str(i))
            if rec is not None:
                out.append(rec)
    if not out:
        raise InputError(f"{path}: no stretch long enough to analyse (at least two nodes)")
    return out


def _fixations_to_samples(path, arr, geometry, rate_hz, label, participant, segment):
    from usdgaze.io.recording import MAX_RECORDING_S

    dur = arr[:, 0] / 1000.0
    gap_before = np.concatenate([[0.0], arr[1:, 1] / 1000.0])
    cx, cy = geometry.degrees(arr[:, 2], arr[:, 3])
    starts = np.cumsum(gap_before + np.concatenate([[0.0], dur[:-1]]))
    ends = starts + dur
    total = ends[-1]
    if total > MAX_RECORDING_S:  # bounded before the samples are allocated
        raise InputError(f"{path}: participant {participant}, {label}: the fixations span "
                         f"{total:.6g} s without a break, more than a day ({MAX_RECORDING_S:g} s)")
    if total * rate_hz < 12:  # shorter than two nodes: nothing to analyse
        return None
    t = np.arange(0.0, total, 1.0 / rate_hz)
    k = np.searchsorted(starts, t, side="right") - 1
    nxt = np.minimum(k + 1, len(starts) - 1)
    second_half = (t >= ends[k]) & (t >= (ends[k] + starts[nxt]) / 2) & (k + 1 < len(starts))
    x = np.where(second_half, cx[nxt], cx[k])
    y = np.where(second_half, cy[nxt], cy[k])
    return finish(str(path), "fixations", t, x, y, np.ones(t.size, bool), first_line=None,
                  label=label, participant=participant, segment=segment)


def _segkey(seg: str):
    try:
        return (0, int(seg), "")
    except ValueError:
        return (1, 0, seg)


# --- dispatch -------------------------------------------------------------------------------------


def sniff_format(path: Path) -> str:
    """Guess the format from the extension and the first line."""
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return "irf"
    if suffix == ".asc":
        return "eyelink"
    try:
        with open(path, "rb") as handle:
            raw = handle.readline(MAX_LINE_CHARS)
            if b"\0" in raw or raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
                raise _not_text(path, raw + handle.read(64))
            first = raw.decode("utf-8-sig", "replace").strip()
    except FileNotFoundError:
        raise ReadError(f"{path}: file not found") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    fields = [f.strip().strip('"') for f in re.split(r"[,\t]", first)]
    if "Recording timestamp" in first:
        return "tobii"
    if "gaze_timestamp" in fields:
        return "pupil"
    if set(FIXATION_COLUMNS) <= set(fields):
        return "fixations"
    if {"n", "x", "y", "val"} <= set(fields):
        return "gazebase"
    if {"t", "x_px", "y_px"} <= set(fields):
        return "pixels"
    if {"t", "x", "y", "valid"} <= set(fields):
        return "generic"
    if not first:
        raise InputError(f"{path}: empty file")
    raise InputError(f"{path}: line 1: unknown recording format; give --format "
                     f"({', '.join(FORMATS[1:])})")


def read_recordings(path: str | os.PathLike, fmt: str = "auto",
                    geometry: ScreenGeometry | None = None, eye: str = "average",
                    label: str | None = None, participants: tuple[int, int] | None = None
                    ) -> list[Recording]:
    """Read one file as a list of recordings (fixation lists give one per segment)."""
    path = Path(path)
    if fmt not in FORMATS:
        raise InputError(f"--format: '{shown(fmt)}' is not one of {', '.join(FORMATS)}")
    if eye not in EYES:
        raise InputError(f"--eye: '{shown(eye)}' is not one of {', '.join(EYES)}")
    if not path.exists():
        raise ReadError(f"{path}: file not found")
    if fmt == "auto":
        fmt = sniff_format(path)
    readers: dict[str, Callable[[], list[Recording]]] = {
        "generic": lambda: [read_generic_csv(path)],
        "pixels": lambda: [read_pixel_csv(path, geometry)],
        "tobii": lambda: [read_tobii_tsv(path, geometry, eye)],
        "eyelink": lambda: [read_eyelink_asc(path, geometry, eye)],
        "pupil": lambda: [read_pupil_csv(path)],
        "irf": lambda: [read_irf_npy(path)],
        "gazebase": lambda: [read_gazebase_csv(path)],
        "fixations": lambda: read_fixations_csv(path, geometry, label, participants),
    }
    return readers[fmt]()
