"""Readers for eye-tracker recordings, all returning
:class:`~usdgaze.io.recording.Recording` objects in degrees, and their registry.

Formats: the generic CSV (``t,x,y,valid``), pixel CSVs with screen geometry, Tobii Pro Lab
TSV exports, EyeLink ASC, Pupil Labs ``gaze_positions.csv``, the IRF ``.npy`` arrays, GazeBase
CSV, and fixation lists such as the Dembinsky 2024 conversation data. Each has one parser
here, a ``read_<name>(path, options)`` of the one signature, and one entry in the registry
(:data:`usdgaze.io.readers.READERS`: its name, how to sniff it, that function), as
OpenTimelineIO lists its adapters; ``--format``, ``--format auto`` and the help text come
from the registry (docs/extending.md). The text machinery they share is
:mod:`usdgaze.io.csv_columns`. Every failure names the file and line; nothing here writes
anything.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from usdgaze.errors import InputError, ReadError, ref, shown
from usdgaze.io.csv_columns import (
    MAX_LINE_CHARS,
    MAX_RECORDING_BYTES,  # noqa: F401 - the limit, where callers have always found it
    check_file,
    header_fields,
    head_text,
    no_infinity,
    not_text,
    numeric_columns,
    read_text,
)
from usdgaze.io.readers import (  # noqa: F401 - the registry, where readers are found
    FIXATION_COLUMNS,
    FORMATS,
    READERS,
    Reader,
    ReadOptions,
)
from usdgaze.io.recording import MAX_RECORDING_S, Recording, ScreenGeometry, finish

#: The options that turn screen pixels into degrees, as a message names them.
GEOMETRY_FLAGS = f"{ref('screen_px')} W H {ref('screen_mm')} W H {ref('distance_mm')} D"

EYES = ("average", "left", "right")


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
    check_file(path)
    extra = ["pupil"] if "pupil" in header_fields(head_text(path), path, ",")[0] else []
    cols, first = numeric_columns(path, ["t", "x", "y", "valid"] + extra,
                                   allow_empty=("x", "y", "pupil"))
    return finish(str(path), "generic", cols["t"], cols["x"], cols["y"], cols["valid"] != 0,
                  first_line=first, pupil=cols.get("pupil"))


def read_pixel_csv(path: str | os.PathLike, geometry: ScreenGeometry | None) -> Recording:
    """``t,x_px,y_px[,valid][,pupil]`` in screen pixels (origin top-left, y down); a sample
    at exactly (0, 0) px is a lost eye, as EyeLink and Tobii exports code it."""
    path = Path(path)
    if geometry is None:
        raise InputError(f"{path}: pixel coordinates need {GEOMETRY_FLAGS}")
    check_file(path)
    header, _ = header_fields(head_text(path), path, ",")
    wanted = ["t", "x_px", "y_px"] + [c for c in ("valid", "pupil") if c in header]
    cols, first = numeric_columns(path, wanted, allow_empty=("x_px", "y_px", "pupil"))
    no_infinity(path, {k: cols[k] for k in ("x_px", "y_px")}, first)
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
    check_file(path)
    extra = ["dP"] if "dP" in header_fields(head_text(path), path, ",")[0] else []
    cols, first = numeric_columns(path, ["n", "x", "y", "val"] + extra,
                                   allow_empty=("x", "y", "dP"))
    return finish(str(path), "gazebase", cols["n"] / 1000.0, cols["x"], cols["y"],
                  cols["val"] == 0, first_line=first, pupil=cols.get("dP"))


def read_irf_npy(path: str | os.PathLike) -> Recording:
    """IRF structured array: ``t`` (s), ``x``, ``y`` (deg), ``status``, ``evt`` (human labels:
    0 undefined, 1 fixation, 2 saccade, 3 PSO, 4 pursuit, 5 blink)."""
    path = Path(path)
    _check_npy_header(path, check_file(path))  # the size limit holds for arrays too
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
        raise InputError(f"{path}: Tobii gaze points are display pixels; give {GEOMETRY_FLAGS}")
    reader = csv.reader(io.StringIO(read_text(path)), delimiter="\t")
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{path}: empty file") from None
    cols = _TobiiColumns(path, header, eye)
    t, xs, ys, valid, pupils = [], [], [], [], []
    for k, row in enumerate(reader, start=2):
        sample = cols.sample(row, k)
        if sample is None:
            continue
        stamp, x, y, size = sample
        t.append(stamp)
        xs.append(x)
        ys.append(y)
        pupils.append(size)
        valid.append(math.isfinite(x) and math.isfinite(y) and (x, y) != (0.0, 0.0))
    t = np.asarray(t)
    if t.size:
        t = t - t[0]
    no_infinity(path, {"Gaze point X": xs, "Gaze point Y": ys}, None)
    dx, dy = geometry.degrees(np.asarray(xs), np.asarray(ys))
    return finish(str(path), "tobii", t, dx, dy, valid, first_line=None,
                  pupil=pupils if any(p == p for p in pupils) else None)


class _TobiiColumns:
    """Where a Tobii export's header puts time, gaze, validity, pupil and sensor, and one row
    read through it."""

    def __init__(self, path: Path, header: list[str], eye: str) -> None:
        self.path, self.header = path, header
        if sum(map(len, header)) + len(header) - 1 > MAX_LINE_CHARS:
            raise InputError(f"{path}: line 1: longer than {MAX_LINE_CHARS} characters")
        self.time = next((i for i, h in enumerate(header) if _TOBII_TIME.match(h)), None)
        if self.time is None:
            raise InputError(f"{path}: line 1: no 'Recording timestamp' column; not a Tobii "
                             "Pro Lab export")
        unit = _TOBII_TIME.match(header[self.time]).group("unit") or "ms"
        self.scale = {"ms": 1e-3, "μs": 1e-6, "us": 1e-6, "µs": 1e-6, "s": 1.0}.get(unit)
        if self.scale is None:
            raise InputError(f"{path}: line 1: unknown time unit '{unit}'")
        col = self._col
        self.sides = {s: (col(f"Gaze point {s} X"), col(f"Gaze point {s} Y"),
                          col(f"Validity {s}")) for s in ("left", "right")}
        self.combined = (col("Gaze point X"), col("Gaze point Y"))
        self.pupil = {s: col(f"Pupil diameter {s}") for s in ("left", "right")}
        self.sensor = col("Sensor")
        if eye != "average" and None in self.sides[eye][:2]:
            raise InputError(f"{path}: line 1: no 'Gaze point {eye} X/Y' columns for "
                             f"{ref('eye')} {eye}")
        if eye != "average":
            self.use = [eye]
        elif None not in self.combined:
            self.use = []
        else:
            self.use = [s for s in ("left", "right") if None not in self.sides[s][:2]]
            if not self.use:
                raise InputError(f"{path}: line 1: no 'Gaze point X/Y' columns")
        self.needed = 1 + max(i for i in (self.time, self.sensor, *self.combined,
                                          *self.sides["left"], *self.sides["right"])
                              if i is not None)

    def _col(self, prefix: str) -> int | None:
        return next((i for i, h in enumerate(self.header) if h.startswith(prefix)), None)

    def sample(self, row: list[str], k: int) -> tuple[float, float, float, float] | None:
        """(time s, x px, y px, pupil) of line ``k``; None for a row of another sensor."""
        path = self.path
        if row and sum(map(len, row)) + len(row) - 1 > MAX_LINE_CHARS:
            raise InputError(f"{path}: line {k}: longer than {MAX_LINE_CHARS} characters")
        if row and len(row) < self.needed:
            raise InputError(f"{path}: line {k}: {len(row)} fields, expected {len(self.header)}")
        if not row or (self.sensor is not None and len(row) > self.sensor and row[self.sensor]
                       and row[self.sensor] != "Eye Tracker"):
            return None
        try:
            stamp = float(row[self.time])
        except (ValueError, IndexError):
            raise InputError(f"{path}: line {k}: Recording timestamp is not a number") from None

        def num(i):
            if i is None or i >= len(row) or not row[i].strip():
                return math.nan
            try:
                return float(row[i].replace(",", "."))
            except ValueError:
                raise InputError(f"{path}: line {k}: '{self.header[i]}' is not a number") \
                    from None

        if self.use:
            px = [(num(self.sides[s][0]), num(self.sides[s][1]), self.sides[s][2] is None
                   or row[self.sides[s][2]].strip() == "Valid") for s in self.use]
            ok = [(a, b) for a, b, v in px if v and math.isfinite(a) and math.isfinite(b)]
            x = sum(a for a, _ in ok) / len(ok) if ok else math.nan
            y = sum(b for _, b in ok) / len(ok) if ok else math.nan
        else:
            x, y = num(self.combined[0]), num(self.combined[1])
        sizes = [num(self.pupil[s]) for s in (self.use or ("left", "right"))
                 if self.pupil[s] is not None]
        sizes = [v for v in sizes if math.isfinite(v) and v > 0]
        return stamp * self.scale, x, y, (sum(sizes) / len(sizes) if sizes else math.nan)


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
    asc = _AscLines(path, eye)
    for k, line in enumerate(read_text(path).splitlines(), start=1):
        if len(line) > MAX_LINE_CHARS:
            raise InputError(f"{path}: line {k}: longer than {MAX_LINE_CHARS} characters")
        if line and line[0].isdigit():
            asc.sample(line.split(), k)
        elif line.strip():
            asc.event(line.split(), k)
    if not asc.t:
        raise InputError(f"{path}: no sample lines; not an EyeLink ASC file with samples")
    coords = asc.coords
    if geometry is None:
        raise InputError(f"{path}: EyeLink samples are screen pixels; give {GEOMETRY_FLAGS}"
                         + (f" (GAZE_COORDS says {coords[2] - coords[0] + 1:g} x "
                            f"{coords[3] - coords[1] + 1:g} px)" if coords else ""))
    t, xs, ys = np.asarray(asc.t), asc.xs, asc.ys
    valid = np.isfinite(xs) & np.isfinite(ys) & ~lost_pixels(xs, ys)
    for start, end in asc.blinks:
        valid[(t >= start) & (t <= end)] = False
    no_infinity(path, {"x": xs, "y": ys}, None)
    x, y = geometry.degrees(np.asarray(xs), np.asarray(ys))
    return finish(str(path), "eyelink", t - t[0], x, y, valid, first_line=None,
                  meta={"eyes": list(asc.eyes or ())}, pupil=asc.pupils)


class _AscLines:
    """What an ASC file's lines say, one line at a time: samples, blinks, eyes, pixel size."""

    def __init__(self, path: Path, eye: str) -> None:
        self.path, self.eye = path, eye
        self.t: list[float] = []
        self.xs: list[float] = []
        self.ys: list[float] = []
        self.pupils: list[float] = []
        self.blinks: list[tuple[float, float]] = []
        self.eyes: tuple[str, ...] | None = None
        self.coords: list[float] | None = None

    def sample(self, parts: list[str], k: int) -> None:
        """``time x y pupil`` or ``time xl yl pl xr yr pr``: the eye(s) asked for."""
        try:
            stamp = float(parts[0])
        except ValueError:
            raise InputError(f"{self.path}: line {k}: sample time '{parts[0]}' is not a "
                             "number") from None
        vals = []
        for p in parts[1:7]:
            if p in (".", "..."):
                vals.append(math.nan)
                continue
            try:
                vals.append(float(p))
            except ValueError:
                break  # flags such as '...' or 'C.R.' end the numeric part
        binocular = self.eyes == ("left", "right") or (self.eyes is None and len(vals) >= 6)
        if binocular and len(vals) >= 6:
            left, right = (vals[0], vals[1], vals[2]), (vals[3], vals[4], vals[5])
            pick = {"left": [left], "right": [right], "average": [left, right]}[self.eye]
            # an eye is lost when its sample is missing, at (0, 0) px or has pupil 0
            ok = [p for p in pick if all(map(math.isfinite, p[:2])) and p[:2] != (0, 0)
                  and not p[2] <= 0]
            x, y, size = ([sum(p[i] for p in ok) / len(ok) for i in range(3)] if ok
                          else [math.nan] * 3)
        elif len(vals) >= 2:
            x, y = vals[0], vals[1]
            size = vals[2] if len(vals) >= 3 else math.nan
        else:
            raise InputError(f"{self.path}: line {k}: a sample line needs time, x and y")
        self.t.append(stamp / 1000.0)
        self.xs.append(x)
        self.ys.append(y)
        self.pupils.append(size)

    def event(self, parts: list[str], k: int) -> None:
        """``SAMPLES`` / ``START`` (which eyes), ``EBLINK``, ``MSG ... GAZE_COORDS``."""
        head = parts[0]
        if head in ("SAMPLES", "START"):
            found = tuple(s for s in ("LEFT", "RIGHT") if s in parts)
            if found:
                self.eyes = tuple(s.lower() for s in found)
                if self.eye != "average" and self.eye not in self.eyes:
                    raise InputError(f"{self.path}: line {k}: {ref('eye')} {self.eye} but the "
                                     f"file records {', '.join(self.eyes)}")
        elif head == "EBLINK" and len(parts) >= 4:
            try:
                self.blinks.append((float(parts[2]) / 1000.0, float(parts[3]) / 1000.0))
            except ValueError:
                raise InputError(f"{self.path}: line {k}: EBLINK times are not numbers") from None
        elif head == "MSG" and "GAZE_COORDS" in parts:
            try:
                i = parts.index("GAZE_COORDS")
                self.coords = [float(v) for v in parts[i + 1 : i + 5]]
            except (ValueError, IndexError):
                pass


# --- Pupil Labs ---------------------------------------------------------------------------------


def read_pupil_csv(path: str | os.PathLike, min_confidence: float = 0.6) -> Recording:
    """Pupil Labs Core ``gaze_positions.csv``: ``gaze_timestamp`` (s), ``confidence``, and the
    3-D gaze point in the scene camera (x right, y down, z forward), from which the angles
    come; samples below ``min_confidence`` (Pupil Labs' own advice: 0.6) are invalid."""
    path = Path(path)
    cols, first = numeric_columns(
        path, ["gaze_timestamp", "confidence", "gaze_point_3d_x", "gaze_point_3d_y",
                     "gaze_point_3d_z"],
        allow_empty=("gaze_point_3d_x", "gaze_point_3d_y", "gaze_point_3d_z"))
    gx, gy, gz = cols["gaze_point_3d_x"], cols["gaze_point_3d_y"], cols["gaze_point_3d_z"]
    no_infinity(path, {k: cols[k] for k in cols if k.startswith("gaze_point")}, first)
    x = np.degrees(np.arctan2(gx, gz))
    y = np.degrees(np.arctan2(-gy, np.hypot(gx, gz)))
    t = cols["gaze_timestamp"]
    return finish(str(path), "pupil", t - t[0], x, y,
                  (cols["confidence"] >= min_confidence) & (gz > 0), first_line=first)


# --- fixation lists -------------------------------------------------------------------------------

MAX_FIXATION_MS = 60_000.0  # a fixation of a minute is already far beyond a real one


def parse_id_range(text: str) -> tuple[int, int]:
    m = re.match(r"^\s*(\d+)\s*(?:-\s*(\d+))?\s*$", str(text))
    if not m:
        raise InputError(f"'{text}' is not an id range such as 0-9", field="participants")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) else a
    if b < a:
        raise InputError(f"end {b} is before start {a}", field="participants")
    return a, b


def read_fixations_csv(path: str | os.PathLike, geometry: ScreenGeometry | None,
                       label: str | None = None, participants: tuple[int, int] | None = None,
                       rate_hz: float = 60.0, max_gap_s: float = 1.0) -> list[Recording]:
    """A fixation list (one row per fixation; the Dembinsky 2024 layout) as recordings.

    The rows of one participant and label, in segment order, are one stretch of time. Inside
    a segment a row's ``pause_after_ms`` is the time from the previous fixation's *onset*
    (it equals the ``start_idx`` step at the list's rate, to 0.03 ms), so the gap before the
    fixation is that pause less the previous duration; the first row of a segment carries
    the pause that separated it from the previous segment, taken as the gap (decisions 005,
    033). A gap
    up to ``max_gap_s`` is eye movement the list does not resolve (saccades, short
    fixations, blinks): its first half keeps the earlier centre, its second half the next
    one. A longer gap is a loss and starts a new recording, so no blink is invented. The
    result is sampled at ``rate_hz``; times are rebuilt from durations and pauses.
    """
    path = Path(path)
    if geometry is None:
        raise InputError(f"{path}: fixation centres are pixels; give {GEOMETRY_FLAGS}")
    text = read_text(path)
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
        raise InputError(f"{path}: no fixations match the {ref('label')} / "
                         f"{ref('participants')} filters")
    out = []
    for (pid, lab), rows in sorted(groups.items()):
        rows.sort(key=lambda r: (r[0], r[1]))
        arr = np.asarray([v for _, _, v in rows])
        arr[:, 1] = gaps_before_ms(arr[:, 0], arr[:, 1], [r[0] for r in rows])
        # A gap longer than max_gap_s is a loss, not eye movement: a new recording starts.
        cuts = np.flatnonzero(arr[1:, 1] / 1000.0 > max_gap_s) + 1
        for i, piece in enumerate(np.split(arr, cuts)):
            rec = _fixations_to_samples(path, piece, geometry, rate_hz, lab, str(pid), str(i))
            if rec is not None:
                out.append(rec)
    if not out:
        raise InputError(f"{path}: no stretch long enough to analyse (at least two nodes)")
    return out


def gaps_before_ms(duration_ms, pause_ms, segments) -> np.ndarray:
    """The gap before each fixation of a list in order (the first: 0): inside a segment the
    pause less the previous fixation's duration (the pause runs onset to onset), at a
    segment's first row the pause itself (decision 033)."""
    duration_ms, pause_ms = np.asarray(duration_ms, float), np.asarray(pause_ms, float)
    same = np.asarray([a == b for a, b in zip(segments[:-1], segments[1:])], dtype=bool)
    gaps = np.zeros(pause_ms.size)
    gaps[1:] = np.where(same, np.maximum(pause_ms[1:] - duration_ms[:-1], 0.0), pause_ms[1:])
    return gaps


def _fixations_to_samples(path, arr, geometry, rate_hz, label, participant, segment):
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


# --- the registry's readers: one signature, read(path, options) -> [Recording] -----------------


def read_generic(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_generic_csv(path)]


def read_pixels(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_pixel_csv(path, options.geometry)]


def read_tobii(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_tobii_tsv(path, options.geometry, options.eye)]


def read_eyelink(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_eyelink_asc(path, options.geometry, options.eye)]


def read_pupil(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_pupil_csv(path)]


def read_irf(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_irf_npy(path)]


def read_gazebase(path: Path, options: ReadOptions) -> list[Recording]:
    return [read_gazebase_csv(path)]


def read_fixations(path: Path, options: ReadOptions) -> list[Recording]:
    return read_fixations_csv(path, options.geometry, options.label, options.participants)


# --- dispatch -------------------------------------------------------------------------------------


def sniff_format(path: Path) -> str:
    """Guess the format from the extension, else the first line (the registry's sniffs)."""
    suffix = path.suffix.lower()
    for reader in READERS.values():
        if suffix in reader.suffixes:
            return reader.name
    try:
        with open(path, "rb") as handle:
            raw = handle.readline(MAX_LINE_CHARS)
            if b"\0" in raw or raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
                raise not_text(path, raw + handle.read(64))
            first = raw.decode("utf-8-sig", "replace").strip()
    except FileNotFoundError:
        raise ReadError(f"{path}: file not found") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    fields = {f.strip().strip('"') for f in re.split(r"[,\t]", first)}
    sniffers = sorted((r for r in READERS.values() if r.sniff), key=lambda r: r.sniff_rank)
    for reader in sniffers:
        if reader.sniff(first, fields):
            return reader.name
    if not first:
        raise InputError(f"{path}: empty file")
    raise InputError(f"{path}: line 1: unknown recording format; give {ref('format')} "
                     f"({', '.join(READERS)})")


def read_recordings(path: str | os.PathLike, fmt: str = "auto",
                    geometry: ScreenGeometry | None = None, eye: str = "average",
                    label: str | None = None, participants: tuple[int, int] | None = None
                    ) -> list[Recording]:
    """Read one file as a list of recordings (fixation lists give one per segment)."""
    path = Path(path)
    if fmt != "auto" and fmt not in READERS:
        raise InputError(f"'{shown(fmt)}' is not one of auto, {', '.join(READERS)}",
                         field="format")
    if eye not in EYES:
        raise InputError(f"'{shown(eye)}' is not one of {', '.join(EYES)}", field="eye")
    if not path.exists():
        raise ReadError(f"{path}: file not found")
    if fmt == "auto":
        fmt = sniff_format(path)
    return READERS[fmt].read(path, ReadOptions(geometry, eye, label, participants))
