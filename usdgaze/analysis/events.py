"""Sample-level event edges: velocity saccades, PSOs, blinks with their lid phases.

Nodes of 100 ms time events to within a node; trackers at hundreds of Hz can do far better.
Two detectors (``AnalysisOptions.detector``):

* ``pso`` (default): edges where human coders put them (Nystrom & Holmqvist 2010; scored
  by ``usdgaze evaluate detection``). Saccade cores are runs where the angular velocity
  leaves the recording's own noise ellipse (Engbert & Kliegl 2003: lambda times a
  median-based spread per axis). A saccade starts with its core and ends where the eye
  stops moving toward its target (the velocity along the saccade's direction reaches
  zero): what follows, until the speed settles under the noise level (median + 3 MAD of
  the recording's speed for 5 ms), is the post-saccadic oscillation (PSO, a glissade),
  an event of its own whose time belongs to the fixation that follows. A blink is a run of
  lost samples (merged across short recoveries) widened by the lid phases on either side,
  where the signal is still valid but distorted: out to where the speed settles under
  median + 8 MAD for 5 ms and, where the reader carries the pupil size, the pupil is
  back above 80 % of its median.
* ``ek2003``: the original detector (velocity runs merged across 15 ms, PSOs absorbed into
  the saccades; blinks = the lost samples only). The built-in models were fitted with it.

With a fixed or median reference, the node boundaries between aversion and fixation move to
where the sample-level θ crosses the threshold, and the blinks are cut in with their edges.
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

PSO = 3  # an event of detection only, not a model state
DETECTORS = ("pso", "ek2003")
CORE_MERGE_GAP_S = 0.003  # a core's speed may dip for a sample or two at its peak
PSO_NOISE_MADS = 3.0  # a PSO ends where the speed settles under median + 3 MAD ...
SETTLE_S = 0.005  # ... for this long
PSO_MIN_S = 0.003
PSO_MAX_S = 0.06
LID_NOISE_MADS = 8.0  # lid phases: the signal settles under median + 8 MAD
LID_PUPIL_SHARE = 0.8  # and the pupil is back above 80 % of its median
LID_BEFORE_MAX_S = 0.1
LID_AFTER_MAX_S = 0.2
NEW_GUARD_S = 0.01  # with the lid phases inside the blink, a short guard is enough
MIN_NOISE_SPEED_DEG_S = 5.0  # floors under the settle thresholds (noise-free signals)
MIN_LID_SPEED_DEG_S = 20.0


@dataclass(frozen=True)
class Event:
    state: int
    i_start: int  # first sample
    i_end: int  # one past the last sample
    t_start: float
    t_end: float
    amplitude_deg: float = math.nan
    direction_deg: float = math.nan
    covered_s: float = math.nan  # blinks: the time the tracker lost the eye (lid phases not)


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


def _step(t: np.ndarray) -> float:
    """The median sample interval (of at most ~100k evenly spread intervals)."""
    d = np.diff(t[:: max(1, t.size // 100_000)]) / max(1, t.size // 100_000)
    return float(np.median(d))


def blink_runs(t: np.ndarray, valid: np.ndarray, dt: float | None = None) -> list[tuple[int, int]]:
    runs = _merge(_runs(~valid), t, BLINK_MERGE_GAP_S)
    dt = _step(t) if dt is None else dt
    return [(a, b) for a, b in runs if (t[b - 1] - t[a]) + dt >= MIN_BLINK_S]


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """``values`` averaged over ``width`` samples, the ends padded with their own values."""
    if width <= 1:
        return values
    kernel = np.ones(width) / width
    pad = width // 2
    padded = np.pad(values, (pad, width - 1 - pad), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def velocity(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis angular velocity (deg/s) from lightly smoothed positions, central differences
    over +/- 2 samples (about a 5 ms span at 1000 Hz)."""
    rate = 1.0 / _step(t)
    width = max(1, int(round(0.003 * rate)))
    y, p = moving_average(yaw, width), moving_average(pitch, width)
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
    dt = _step(t)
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


def speed_noise(speed: np.ndarray) -> tuple[float, float]:
    """Median and median absolute deviation of the finite speeds (of at most ~1M evenly
    spread samples: the level to well within a per cent)."""
    v = speed[:: max(1, speed.size // 1_000_000)]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 0.0
    med = float(np.median(v))
    return med, float(np.median(np.abs(v - med)))


def _settled(calm: np.ndarray, n: int) -> np.ndarray:
    """``out[i]``: samples i .. i + n - 1 are all calm (``out`` has ``calm.size - n + 1``)."""
    c = np.concatenate([[0], np.cumsum(~calm)])
    return (c[n:] - c[:-n]) == 0


def lid_blinks(t, valid, speed, noise, dt, pupil=None) -> list[tuple[int, int, float]]:
    """Blinks (first sample, one past the last, seconds lost) as runs of lost samples
    widened by the lid phases: out to where the gaze speed has settled and, with a pupil
    size, the pupil is back above ``LID_PUPIL_SHARE`` of its level just outside the blink
    (pupil size drifts with the scene's light, so the level is local)."""
    runs = blink_runs(t, valid, dt)
    if not runs:
        return []
    med, mad = noise
    calm = speed < max(med + LID_NOISE_MADS * mad, MIN_LID_SPEED_DEG_S)
    n = max(2, int(round(SETTLE_S / dt)))
    before, after = int(round(LID_BEFORE_MAX_S / dt)), int(round(LID_AFTER_MAX_S / dt))
    level_span = int(round(0.2 / dt))
    p = None if pupil is None else np.where(valid, np.asarray(pupil, dtype=float), np.nan)

    def window_calm(lo: int, hi: int, level_lo: int, level_hi: int) -> np.ndarray:
        c = calm[lo:hi]
        if p is not None:
            ref = p[max(0, level_lo): max(0, level_hi)]
            ref = ref[np.isfinite(ref) & (ref > 0)]
            if ref.size:
                with np.errstate(invalid="ignore"):
                    c = c & (p[lo:hi] >= LID_PUPIL_SHARE * float(np.median(ref)))
        return c

    out: list[list] = []
    for a, b in runs:
        lost = float(t[b - 1] - t[a]) + dt
        # before: the last settled stretch of n samples ending before the loss
        lo = max(0, a - before)
        c = window_calm(lo, a, lo - level_span, lo)
        ok = _settled(c, n) if c.size >= n else np.zeros(0, bool)
        starts = np.flatnonzero(ok)
        i0 = lo + int(starts[-1]) + n if starts.size else lo
        # after: the first settled stretch after it
        hi = min(t.size, b + after + n)
        c = window_calm(b, hi, hi, hi + level_span)
        ok = _settled(c, n) if c.size >= n else np.zeros(0, bool)
        ends = np.flatnonzero(ok)
        i1 = b + int(ends[0]) if ends.size else hi
        i0, i1 = min(i0, a), max(i1, b)
        if out and i0 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], i1)
            out[-1][2] += lost
        else:
            out.append([i0, i1, lost])
    return [(a, b, c) for a, b, c in out]


def detect_edges(t, yaw, pitch, valid, min_amplitude_deg: float, pupil=None
                 ) -> tuple[list[Event], list[Event], list[Event]]:
    """The ``pso`` detector (module docstring): (saccades, PSOs, blinks)."""
    from usdgaze.analysis.pipeline import direction_deg, theta_deg

    dt = _step(t)
    filled_y = np.where(valid, yaw, np.nan)
    filled_p = np.where(valid, pitch, np.nan)
    vy, vp = velocity(t, filled_y, filled_p)
    speed = np.hypot(vy, vp)
    noise = speed_noise(speed)
    blinks = [Event(BLINK, a, b, float(t[a]), float(t[b - 1] + dt), covered_s=lost)
              for a, b, lost in lid_blinks(t, valid, speed, noise, dt, pupil)]
    ok = np.isfinite(speed)
    if ok.sum() < 10:
        return [], [], blinks

    def spread(v):
        v = v[ok]
        return max(math.sqrt(max(float(np.median(v * v) - np.median(v) ** 2), 0.0)), 1e-6)

    sy, sp = spread(vy), spread(vp)
    ellipse = (vy / (VELOCITY_LAMBDA * sy)) ** 2 + (vp / (VELOCITY_LAMBDA * sp)) ** 2
    fast = ok & (ellipse > 1.0) & (speed > MIN_SPEED_DEG_S)
    cores = _merge(_runs(fast), t, CORE_MERGE_GAP_S)
    calm = speed < max(noise[0] + PSO_NOISE_MADS * noise[1], MIN_NOISE_SPEED_DEG_S)
    n_settle = max(2, int(round(SETTLE_S / dt)))
    settled = _settled(calm, n_settle) if calm.size >= n_settle else np.zeros(0, bool)
    pso_max, pso_min = int(round(PSO_MAX_S / dt)), max(1, int(round(PSO_MIN_S / dt)))
    # blinks are in time order and apart: a core meets one when the first guard ending
    # after the core's start begins before its end
    guard_lo = np.array([e.t_start - NEW_GUARD_S for e in blinks])
    guard_hi = np.array([e.t_end + NEW_GUARD_S for e in blinks])
    saccades, psos = [], []
    busy_until = 0  # the samples of the last saccade and its PSO
    n = t.size
    reach = int(round(0.1 / dt))  # how far past its core a saccade may still be landing
    for a, b in cores:
        if a < busy_until or t[b - 1] - t[a] + dt < MIN_SACCADE_S:
            continue
        g = int(np.searchsorted(guard_hi, t[a]))
        if g < guard_lo.size and guard_lo[g] <= t[b - 1]:
            continue
        i0 = max(a - 1, 0)
        if not valid[i0] or b >= n or not valid[b]:
            continue
        d_yaw, d_pitch = yaw[b] - yaw[i0], pitch[b] - pitch[i0]
        norm = math.hypot(d_yaw, d_pitch)
        if norm == 0:
            continue
        peak = a + int(np.argmax(speed[a:b]))
        w = min(n, b + reach)
        along = (vy[peak:w] * d_yaw + vp[peak:w] * d_pitch) / norm  # velocity toward the target
        stop = np.flatnonzero(~(along > 0))
        c = peak + (int(stop[0]) if stop.size else w - peak)
        c = min(max(c, peak + 1), n - 1)
        end = c
        if c < settled.size:
            ends = np.flatnonzero(settled[c: c + pso_max])
            end = c + (int(ends[0]) if ends.size else min(pso_max, settled.size - c))
        busy_until = max(end, c)
        if not valid[c]:
            continue
        amp = float(theta_deg(yaw[i0], pitch[i0], yaw[c], pitch[c]))
        if not amp >= min_amplitude_deg:
            continue
        saccades.append(Event(SACCADE, a, c, float(t[a]), float(t[c]), amp,
                              direction_deg(yaw[c] - yaw[i0], pitch[c] - pitch[i0])))
        if end - c >= pso_min:
            psos.append(Event(PSO, c, end, float(t[c]), float(t[end - 1] + dt)))
    return saccades, psos, blinks


def sample_events(rec, opts) -> list[Event]:
    """Saccades (>= the threshold), PSOs (``pso`` detector) and blinks at sample level, in
    time order."""
    from usdgaze.analysis.pipeline import to_yaw_pitch

    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    dt = 1.0 / rec.rate_hz
    if opts.detector == "ek2003":
        blinks = blink_runs(rec.t, rec.valid, dt)
        events = [Event(BLINK, a, b, float(rec.t[a]), float(rec.t[b - 1] + dt))
                  for a, b in blinks]
        events += detect_saccades(rec.t, yaw, pitch, rec.valid, opts.threshold_deg, blinks)
        return sorted(events, key=lambda e: e.t_start)
    saccades, psos, blinks = detect_edges(rec.t, yaw, pitch, rec.valid, opts.threshold_deg,
                                          rec.pupil)
    return sorted(blinks + saccades + psos, key=lambda e: e.t_start)


def refine_sequences(rec, opts, nodes, sequences, ref, extra: dict | None = None):
    """Sequences with sample-level edges (see the module docstring).

    With a fixed or median reference: the node-level gaze sequences (blinks taken out, a
    blink's nodes split between its neighbours) get their boundaries moved to where the
    sample-level θ crosses the threshold; then every sample-level blink (a run of invalid
    samples) is cut into the gaze timeline with its exact edges, short ones included.
    """
    from usdgaze.analysis.pipeline import Sequence, theta_deg, to_yaw_pitch

    if opts.reference == "node":
        events = sample_events(rec, opts)
        if extra is not None:
            extra["pso"] = [(e.t_start, e.t_end) for e in events if e.state == PSO]
        return _sequences_from_events(rec, [e for e in events if e.state != PSO])
    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    t = rec.t
    dt = 1.0 / rec.rate_hz
    gaze = _gaze_only(sequences)
    if not gaze:
        return sequences
    node = opts.node_s
    # Sample level reaches the recording's own ends (nodes drop a last partial node).
    edges = [float(t[0])] + [g.t_start for g in gaze[1:]] + [float(t[-1] + dt)]
    for k in range(1, len(gaze)):
        tb = edges[k]
        lo, hi = np.searchsorted(t, [tb - node, tb + node])
        # θ only where a boundary can move: within one node of it
        seg = theta_deg(yaw[lo:hi], pitch[lo:hi], ref[0], ref[1]) - opts.threshold_deg
        good = np.isfinite(seg)
        cross = np.flatnonzero(good[:-1] & good[1:] & (np.sign(seg[:-1]) != np.sign(seg[1:])))
        if cross.size:
            ct = t[lo + cross + 1]
            edges[k] = float(ct[np.argmin(np.abs(ct - tb))])
    timeline = []
    for k, g in enumerate(gaze):
        t0, t1 = edges[k], edges[k + 1]
        if t1 <= t0:
            continue
        if timeline and timeline[-1].state == g.state:
            timeline[-1] = _joined(timeline[-1], Sequence(g.state, t0, t1, g.magnitude_deg,
                                                          g.direction_deg))
            continue
        timeline.append(Sequence(g.state, t0, t1, g.magnitude_deg, g.direction_deg))
    # Lost samples only: the θ timeline is the fitting view, whose blink duration is the
    # time the lid covers the pupil (decision 006); the lid phases stay in the gaze.
    blinks = [(float(t[a]), float(t[b - 1] + dt)) for a, b in blink_runs(t, rec.valid, dt)]
    return _fix_intervals(_cut_blinks(timeline, blinks))


def _joined(a, b):
    from usdgaze.analysis.pipeline import Sequence

    wa, wb = a.duration_s, b.duration_s
    return Sequence(a.state, a.t_start, b.t_end,
                    (a.magnitude_deg * wa + b.magnitude_deg * wb) / (wa + wb),
                    a.direction_deg if wa >= wb else b.direction_deg)


def _gaze_only(sequences):
    """Node-level sequences without blinks; a blink's time goes half to each neighbour,
    and neighbours of one state join."""
    from usdgaze.analysis.pipeline import Sequence

    out = []
    seqs = list(sequences)
    for k, s in enumerate(seqs):
        if s.state == BLINK:
            continue
        t0, t1 = s.t_start, s.t_end
        if k > 0 and seqs[k - 1].state == BLINK:
            t0 = seqs[k - 1].t_start + seqs[k - 1].duration_s / 2 if k > 1 else seqs[0].t_start
        if k + 1 < len(seqs) and seqs[k + 1].state == BLINK:
            nb = seqs[k + 1]
            t1 = nb.t_start + nb.duration_s / 2 if k + 2 < len(seqs) else nb.t_end
        cur = Sequence(s.state, t0, t1, s.magnitude_deg, s.direction_deg)
        if out and out[-1].state == s.state:
            out[-1] = _joined(out[-1], cur)
        else:
            out.append(cur)
    return out


def _cut_blinks(timeline, blinks):
    """Insert blink intervals into a gap-free gaze timeline, cutting what they overlap."""
    from usdgaze.analysis.pipeline import Sequence

    if not blinks:
        return timeline
    out = []
    bi = 0
    for g in timeline:
        start = g.t_start
        while bi < len(blinks) and blinks[bi][0] < g.t_end:
            b0, b1 = blinks[bi]
            if b1 <= start:
                bi += 1
                continue
            if b0 > start:
                out.append(Sequence(g.state, start, b0, g.magnitude_deg, g.direction_deg))
            if not out or out[-1].state != BLINK or out[-1].t_end < b0:
                out.append(Sequence(BLINK, max(b0, g.t_start if not out else b0), b1))
            start = max(start, b1)
            if b1 > g.t_end:
                break
            bi += 1
        if start < g.t_end:
            out.append(Sequence(g.state, start, g.t_end, g.magnitude_deg, g.direction_deg))
    return out


def _fix_intervals(seqs):
    from usdgaze.analysis.pipeline import Sequence

    out, last = [], math.nan
    for s in seqs:
        if s.state == BLINK:
            s = Sequence(s.state, s.t_start, s.t_end, interval_s=s.t_start - last,
                         covered_s=s.covered_s)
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
            out.append(Sequence(BLINK, e.t_start, e.t_end, covered_s=e.covered_s))
        cursor_t, cursor_i = e.t_end, e.i_end
    dt = 1.0 / rec.rate_hz
    fixation(cursor_i, rec.t.size, cursor_t, float(rec.t[-1] + dt))
    return _fix_intervals(out)
