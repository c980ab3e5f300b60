"""Sample-level event edges: velocity saccades, tracker-loss blinks, threshold crossings.

Nodes of 100 ms time events to within a node; trackers at hundreds of Hz can do far better.
Blinks are runs of invalid samples (merged across short recoveries); saccades are runs where
the angular velocity leaves the recording's own noise ellipse (Engbert & Kliegl 2003:
λ times a median-based spread per axis), merged across post-saccadic oscillations. With a
fixed or median reference, the node boundaries between aversion and fixation move to where
the sample-level θ crosses the threshold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdgaze.model.markov import BLINK, FIXATION, SACCADE

VELOCITY_LAMBDA = 6.0
MIN_SPEED_DEG_S = 25.0  # floor under the adaptive threshold (very quiet recordings)
MERGE_GAP_S = 0.015  # post-saccadic oscillations re-cross the threshold within ~15 ms
MIN_SACCADE_S = 0.006
BLINK_MERGE_GAP_S = 0.05
MIN_BLINK_S = 0.03
BLINK_GUARD_S = 0.03  # saccade-like lid artefacts this close to a blink belong to it


@dataclass(frozen=True)
class Event:
    state: int
    i_start: int  # first sample
    i_end: int  # one past the last sample
    t_start: float
    t_end: float
    amplitude_deg: float = math.nan
    direction_deg: float = math.nan


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _merge(runs: list[tuple[int, int]], t: np.ndarray, gap_s: float) -> list[tuple[int, int]]:
    out: list[list[int]] = []
    for a, b in runs:
        if out and t[a] - t[out[-1][1] - 1] <= gap_s:
            out[-1][1] = b
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def blink_runs(t: np.ndarray, valid: np.ndarray) -> list[tuple[int, int]]:
    runs = _merge(_runs(~valid), t, BLINK_MERGE_GAP_S)
    dt = float(np.median(np.diff(t)))
    return [(a, b) for a, b in runs if (t[b - 1] - t[a]) + dt >= MIN_BLINK_S]


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return values
    kernel = np.ones(width) / width
    pad = width // 2
    padded = np.pad(values, (pad, width - 1 - pad), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def velocity(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis angular velocity (deg/s) from lightly smoothed positions, central differences
    over +/- 2 samples (about a 5 ms span at 1000 Hz)."""
    rate = 1.0 / float(np.median(np.diff(t)))
    width = max(1, int(round(0.003 * rate)))
    y, p = _smooth(yaw, width), _smooth(pitch, width)
    k = max(1, int(round(0.002 * rate)))
    vy = np.full(y.size, np.nan)
    vp = np.full(p.size, np.nan)
    span = t[2 * k :] - t[: -2 * k]
    vy[k:-k] = (y[2 * k :] - y[: -2 * k]) / span
    vp[k:-k] = (p[2 * k :] - p[: -2 * k]) / span
    return vy, vp


def detect_saccades(t, yaw, pitch, valid, min_amplitude_deg: float,
                    blinks: list[tuple[int, int]] = ()) -> list[Event]:
    """Velocity saccades of at least ``min_amplitude_deg``, away from blinks."""
    filled_y = np.where(valid, yaw, np.nan)
    filled_p = np.where(valid, pitch, np.nan)
    vy, vp = velocity(t, filled_y, filled_p)
    ok = np.isfinite(vy) & np.isfinite(vp)
    if ok.sum() < 10:
        return []

    def spread(v):
        v = v[ok]
        return max(math.sqrt(max(float(np.median(v * v) - np.median(v) ** 2), 0.0)), 1e-6)

    sy, sp = spread(vy), spread(vp)
    ellipse = (vy / (VELOCITY_LAMBDA * sy)) ** 2 + (vp / (VELOCITY_LAMBDA * sp)) ** 2
    fast = ok & (ellipse > 1.0) & (np.hypot(vy, vp) > MIN_SPEED_DEG_S)
    runs = _merge(_runs(fast), t, MERGE_GAP_S)
    dt = float(np.median(np.diff(t)))
    guard = []
    for a, b in blinks:
        guard.append((t[a] - BLINK_GUARD_S, t[b - 1] + BLINK_GUARD_S))
    events = []
    for a, b in runs:
        if t[b - 1] - t[a] + dt < MIN_SACCADE_S:
            continue
        if any(lo <= t[b - 1] and t[a] <= hi for lo, hi in guard):
            continue
        i0, i1 = max(a - 1, 0), min(b, t.size - 1)
        if not (valid[i0] and valid[i1]):
            continue
        from usdgaze.analysis.pipeline import direction_deg, theta_deg

        amp = float(theta_deg(yaw[i0], pitch[i0], yaw[i1], pitch[i1]))
        if amp < min_amplitude_deg:
            continue
        events.append(Event(SACCADE, a, b, float(t[a]), float(t[b - 1] + dt), amp,
                            direction_deg(yaw[i1] - yaw[i0], pitch[i1] - pitch[i0])))
    return events


def sample_events(rec, opts) -> list[Event]:
    """Saccades (>= the threshold) and blinks at sample level, in time order."""
    from usdgaze.analysis.pipeline import to_yaw_pitch

    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    blinks = blink_runs(rec.t, rec.valid)
    dt = float(np.median(np.diff(rec.t)))
    events = [Event(BLINK, a, b, float(rec.t[a]), float(rec.t[b - 1] + dt)) for a, b in blinks]
    events += detect_saccades(rec.t, yaw, pitch, rec.valid, opts.threshold_deg, blinks)
    return sorted(events, key=lambda e: e.t_start)


def refine_sequences(rec, opts, nodes, sequences, ref):
    """Sequences with sample-level edges (see the module docstring)."""
    from usdgaze.analysis.pipeline import Sequence, theta_deg, to_yaw_pitch

    if opts.reference == "node":
        return _sequences_from_events(rec, sample_events(rec, opts))
    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    t = rec.t
    theta = theta_deg(yaw, pitch, ref[0], ref[1])
    blinks = blink_runs(t, rec.valid)
    dt = float(np.median(np.diff(t)))
    blink_t = [(float(t[a]), float(t[b - 1] + dt)) for a, b in blinks]
    node = opts.node_s
    out = []
    edges = [s.t_start for s in sequences] + [sequences[-1].t_end]
    new_edges = list(edges)
    for k in range(1, len(sequences)):
        a, b = sequences[k - 1], sequences[k]
        tb = edges[k]
        if BLINK in (a.state, b.state):
            near = [(lo, hi) for lo, hi in blink_t if lo <= tb + node and hi >= tb - node]
            if near:
                new_edges[k] = near[0][0] if b.state == BLINK else near[-1][1]
            continue
        lo, hi = np.searchsorted(t, [tb - node, tb + node])
        seg = theta[lo:hi] - opts.threshold_deg
        good = np.isfinite(seg)
        cross = np.flatnonzero(good[:-1] & good[1:] & (np.sign(seg[:-1]) != np.sign(seg[1:])))
        if cross.size:
            ct = t[lo + cross + 1]
            new_edges[k] = float(ct[np.argmin(np.abs(ct - tb))])
    for k, s in enumerate(sequences):
        t0, t1 = new_edges[k], new_edges[k + 1]
        if t1 - t0 <= 0:
            continue
        out.append(Sequence(s.state, t0, t1, s.magnitude_deg, s.direction_deg, s.interval_s))
    return _fix_intervals(out)


def _fix_intervals(seqs):
    from usdgaze.analysis.pipeline import Sequence

    out, last = [], math.nan
    for s in seqs:
        if s.state == BLINK:
            s = Sequence(s.state, s.t_start, s.t_end, interval_s=s.t_start - last)
            last = s.t_start
        out.append(s)
    return out


def _sequences_from_events(rec, events):
    """Free viewing: saccades and blinks as detected; fixations fill the time between."""
    from usdgaze.analysis.pipeline import Sequence, theta_deg, to_yaw_pitch

    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    out = []
    cursor_t, cursor_i = float(rec.t[0]), 0

    def fixation(i0, i1, t0, t1):
        if t1 - t0 <= 0 or i1 <= i0:
            return
        v = rec.valid[i0:i1]
        if v.sum() == 0:
            return
        ym, pm = float(np.nanmedian(yaw[i0:i1][v])), float(np.nanmedian(pitch[i0:i1][v]))
        mag = float(np.median(theta_deg(yaw[i0:i1][v], pitch[i0:i1][v], ym, pm)))
        out.append(Sequence(FIXATION, t0, t1, mag))

    for e in events:
        if e.t_start < cursor_t:  # overlapping detections: keep the earlier
            continue
        fixation(cursor_i, e.i_start, cursor_t, e.t_start)
        if e.state == SACCADE:
            out.append(Sequence(SACCADE, e.t_start, e.t_end, e.amplitude_deg, e.direction_deg))
        else:
            out.append(Sequence(BLINK, e.t_start, e.t_end))
        cursor_t, cursor_i = e.t_end, e.i_end
    dt = float(np.median(np.diff(rec.t)))
    fixation(cursor_i, rec.t.size, cursor_t, float(rec.t[-1] + dt))
    return _fix_intervals(out)
