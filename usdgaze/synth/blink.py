"""The blink: its lid waveform and every named constant of it, in one place.

Closure runs 0 (open) ... 1 (closed). The lids close in the first quarter of the blink and
open in the rest, each half a raised cosine (closing about a third of the opening time:
V Trutoiu et al. 2011). A tracker loses the pupil while closure >= 0.5: that stretch is
what a model's blink duration measures (models are fitted on tracker recordings), and the
lids move over a longer time around it (:func:`lid_duration_s`).

Not every blink closes: a share of spontaneous blinks stops short (incomplete blinks; a
sizeable minority in the literature, task dependent). Such a blink peaks below 1 and
lasts longer, so that it still covers the pupil for the model's duration.
"""

from __future__ import annotations

import math

import numpy as np

#: lids open at least this long between two blinks
MIN_BLINK_GAP_S = 0.05
#: the lids close in this share of the blink and open in the rest
CLOSING_FRACTION = 0.25
#: the tracker loses the pupil at closure >= this
OCCLUDING_CLOSURE = 0.5
#: share of a full blink with closure >= OCCLUDING_CLOSURE (both halves raised cosines)
OCCLUDED_FRACTION = 0.5
#: share of blinks that do not close fully, and the range of their peak closure
INCOMPLETE_SHARE = 0.15  # assumption inside the 5-25 % of issue 15 (S blink literature)
INCOMPLETE_PEAK = (0.6, 0.9)
#: the right lid leads or lags the left by up to this (near-synchronous: a few ms) and, in
#: an incomplete blink, closes up to this share less or more (S lid-kinematics studies); in
#: a complete blink both lids meet
SIDE_OFFSET_MAX_S = 0.004
SIDE_PEAK_DIFFERENCE_MAX = 0.04
#: blink-associated eye movement (Collewijn, van der Steen & Steinman 1985; Bour et al.
#: 2000): the eyes turn down and nasally while the lids close, by a size that varies from
#: blink to blink (this factor range on the option's size) and with the gaze: larger when
#: the eye looks up, smaller when it looks down (the down turn scales by 1 + pitch / this,
#: inside MOVEMENT_GAZE_SCALE)
MOVEMENT_FACTOR = (0.6, 1.4)
MOVEMENT_PITCH_DEG = 20.0
MOVEMENT_GAZE_SCALE = (0.4, 2.0)


def blink_waveform(u: np.ndarray, peak: np.ndarray | float = 1.0) -> np.ndarray:
    """Lid closure at normalised time u in [0, 1] of a blink peaking at ``peak``; 0 outside."""
    u = np.asarray(u, dtype=float)
    c = CLOSING_FRACTION
    closing = 0.5 - 0.5 * np.cos(np.pi * np.clip(u / c, 0.0, 1.0))
    opening = 0.5 + 0.5 * np.cos(np.pi * np.clip((u - c) / (1.0 - c), 0.0, 1.0))
    out = np.where(u < c, closing, opening)
    if not (np.isscalar(peak) and peak == 1.0):
        out = out * peak
    return np.where((u >= 0.0) & (u <= 1.0), out, 0.0)


def occluded_fraction(peak: float = 1.0) -> float:
    """Share of a blink peaking at ``peak`` with closure >= OCCLUDING_CLOSURE (0 if never)."""
    q = OCCLUDING_CLOSURE / peak
    if q > 1.0:
        return 0.0
    if peak == 1.0:
        return OCCLUDED_FRACTION
    # raised cosine halves: closure >= q for a share acos(2q - 1) / pi of each half
    return math.acos(2.0 * q - 1.0) / math.pi


def occluded_span(lid_duration_s: float, peak: float = 1.0) -> tuple[float, float] | None:
    """When, from a blink's onset, its closure is >= OCCLUDING_CLOSURE (the tracker has lost
    the pupil): (start, end) in seconds, None if it never is."""
    q = OCCLUDING_CLOSURE / peak
    if q > 1.0:
        return None
    c = CLOSING_FRACTION
    # each half a raised cosine: the closing one reaches q at c acos(1 - 2q) / pi, the
    # opening one leaves it at c + (1 - c) acos(2q - 1) / pi
    return (lid_duration_s * c * math.acos(1.0 - 2.0 * q) / math.pi,
            lid_duration_s * (c + (1.0 - c) * math.acos(2.0 * q - 1.0) / math.pi))


def lid_duration_s(duration_s: float, peak: float = 1.0) -> float:
    """How long the lids move for a blink that covers the pupil for ``duration_s``."""
    return duration_s / occluded_fraction(peak)


def draw_sides(stream) -> tuple[float, float]:
    """The right lid's (onset offset s, peak factor) for one blink, from two uniforms; the
    factor applies to an incomplete blink only (:func:`right_peak`)."""
    u, v = stream.uniforms(2)
    return (float(SIDE_OFFSET_MAX_S * (2.0 * u - 1.0)),
            float(1.0 + SIDE_PEAK_DIFFERENCE_MAX * (2.0 * v - 1.0)))


def right_peak(peak: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """The right lid's peak closure: the left's in a complete blink (the lids meet), else
    the left's times the blink's side factor, at most 1."""
    peak = np.asarray(peak, dtype=float)
    return np.where(peak >= 1.0, peak, np.minimum(peak * np.asarray(factor, dtype=float), 1.0))


def draw_movement(stream) -> float:
    """One blink's eye-movement factor (inside :data:`MOVEMENT_FACTOR`), from one uniform."""
    lo, hi = MOVEMENT_FACTOR
    return float(lo + (hi - lo) * stream.uniform())


def movement_gaze_scale(pitch_deg: np.ndarray) -> np.ndarray:
    """How the down turn of a blink scales with the eye's pitch (degrees, + up)."""
    lo, hi = MOVEMENT_GAZE_SCALE
    return np.clip(1.0 + np.asarray(pitch_deg, dtype=float) / MOVEMENT_PITCH_DEG, lo, hi)


def draw_peak(stream) -> float:
    """A blink's peak closure: 1, or for :data:`INCOMPLETE_SHARE` of blinks one inside
    :data:`INCOMPLETE_PEAK` (two uniforms of ``stream`` either way)."""
    u, v = stream.uniforms(2)
    if u >= INCOMPLETE_SHARE:
        return 1.0
    lo, hi = INCOMPLETE_PEAK
    return float(lo + v * (hi - lo))
