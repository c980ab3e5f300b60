"""A gaze recording in degrees, the common form every tracker reader returns.

Convention (docs/method.md sec. 2 and the generic CSV): ``x`` positive toward the subject's
right, ``y`` positive up, degrees of visual angle from the screen or scene centre; ``t`` in
seconds. Analysis turns ``x`` into yaw (positive toward the subject's left) itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usdgaze.errors import InputError

MIN_RATE_HZ = 30.0
MAX_GAZE_DEG = 90.0  # degrees of visual angle from the centre: beyond this the eye looks back
MAX_RECORDING_S = 24 * 3600.0  # one recording spans at most a day (what analysis resamples)
MAX_TIME_S = 1e12  # any clock (Unix time in seconds is about 2e9)


@dataclass(frozen=True, eq=False)
class Recording:
    """Samples of one continuous recording (or one segment of a longer one)."""

    source: str
    format: str
    t: np.ndarray  # seconds, strictly increasing
    x: np.ndarray  # degrees, + = subject's right
    y: np.ndarray  # degrees, + = up
    valid: np.ndarray  # bool; False where the tracker lost the eye
    label: str | None = None
    participant: str | None = None
    segment: str | None = None
    events: np.ndarray | None = None  # per-sample human labels, where the format has them
    meta: dict[str, Any] = field(default_factory=dict)
    sample_rate_hz: float = 0.0  # the median rate, computed once by ``finish``
    pupil: np.ndarray | None = None  # pupil size (tracker units), where the format has it

    @property
    def rate_hz(self) -> float:
        if self.sample_rate_hz > 0:
            return self.sample_rate_hz
        return 1.0 / float(np.median(np.diff(self.t)))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def name(self) -> str:
        parts = [self.source]
        if self.participant is not None:
            parts.append(f"participant {self.participant}")
        if self.segment is not None:
            parts.append(f"segment {self.segment}")
        return ", ".join(parts)


def finish(source: str, fmt: str, t, x, y, valid, *, first_line: int | None = 2,
           check_rate: bool = True, pupil=None, **kw) -> Recording:
    """Check the arrays every reader produces and build the recording.

    ``first_line`` is the file line of sample 0, so errors can name the line; ``None``
    for formats without lines (numpy files). ``pupil`` (optional) is the pupil size per
    sample; a size of zero or less is how trackers code a lost eye, so it marks the sample
    invalid (NaN says nothing).
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)

    def where(i: int) -> str:
        return f"line {first_line + i}" if first_line is not None else f"sample {i}"

    if t.size == 0:
        raise InputError(f"{source}: no samples")
    if t.size < 2:
        raise InputError(f"{source}: only one sample; a recording needs at least two")
    bad = ~np.isfinite(t)
    if bad.any():
        raise InputError(f"{source}: {where(int(np.argmax(bad)))}: time is not a finite number")
    bad = np.abs(t) > MAX_TIME_S
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{source}: {where(i)}: time {t[i]:.6g} s is beyond any clock "
                         f"(at most {MAX_TIME_S:g} s)")
    finite = {}
    for name, values in (("x", x), ("y", y)):
        finite[name] = np.isfinite(values)
        if not finite[name].all():  # NaN marks an invalid sample; infinity is an error
            inf = np.isinf(values)
            if inf.any():
                raise InputError(f"{source}: {where(int(np.argmax(inf)))}: {name} is infinite")
    step = np.diff(t)
    back = step <= 0
    if back.any():
        i = int(np.argmax(back)) + 1
        raise InputError(
            f"{source}: {where(i)}: time {t[i]:.6g} s does not increase (previous {t[i-1]:.6g} s)"
        )
    valid = valid & finite["x"] & finite["y"]
    if pupil is not None:
        pupil = np.asarray(pupil, dtype=np.float64)
        if pupil.shape != t.shape:
            raise InputError(f"{source}: {pupil.size} pupil sizes for {t.size} samples")
        valid &= ~(pupil <= 0)
    for name, values in (("x", x), ("y", y)):
        with np.errstate(invalid="ignore"):
            far = valid & (np.abs(values) > MAX_GAZE_DEG)
        if far.any():
            i = int(np.argmax(far))
            raise InputError(f"{source}: {where(i)}: {name} {values[i]:.6g} degrees is outside "
                             f"+-{MAX_GAZE_DEG:g} (degrees of visual angle from the centre)")
    span = float(t[-1] - t[0])
    if span > MAX_RECORDING_S:
        i = int(np.argmax(step)) + 1
        raise InputError(f"{source}: {where(i)}: time jumps by {step[i - 1]:.6g} s; the recording "
                         f"spans {span:.6g} s, more than a day ({MAX_RECORDING_S:g} s)")
    # The median step of at most ~100k evenly spread intervals: the rate to well within 1 %.
    rate = 1.0 / float(np.median(step[:: max(1, step.size // 100_000)]))
    if check_rate and rate < MIN_RATE_HZ:
        raise InputError(
            f"{source}: sampling rate {rate:.3g} Hz is below the {MIN_RATE_HZ:g} Hz analysis needs"
        )
    if not valid.any():
        raise InputError(f"{source}: no valid samples (the tracker never saw the eye)")
    if not math.isfinite(rate):
        raise InputError(f"{source}: time stamps do not advance")
    # one pass each, into new contiguous arrays (the inputs may be strided table columns)
    x = np.where(valid, x, np.nan)
    y = np.where(valid, y, np.nan)
    return Recording(source=source, format=fmt, t=t, x=x, y=y, valid=valid,
                     sample_rate_hz=rate, pupil=pupil, **kw)


@dataclass(frozen=True)
class ScreenGeometry:
    """What turns screen pixels into degrees: screen size in pixels and mm, eye distance."""

    width_px: float
    height_px: float
    width_mm: float
    height_mm: float
    distance_mm: float

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px", "width_mm", "height_mm", "distance_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"screen geometry: {name} must be a positive number, got {value}")

    def degrees(self, x_px: np.ndarray, y_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (origin top-left, y down) -> degrees from the screen centre (y up).

        Horizontal angle first, then the elevation of the point seen from the eye (the same
        yaw-then-pitch convention as the gaze curves).
        """
        mx = (np.asarray(x_px, dtype=float) - self.width_px / 2) * (self.width_mm / self.width_px)
        my = (self.height_px / 2 - np.asarray(y_px, dtype=float)) * (self.height_mm / self.height_px)
        d = self.distance_mm
        return np.degrees(np.arctan2(mx, d)), np.degrees(np.arctan2(my, np.hypot(mx, d)))
