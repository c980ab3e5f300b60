"""Realism at the fixation level: the outsider's view of written gaze (issue 15).

A plain, Tobii-like fixation detector, kept apart from the synthesis code on purpose: it
knows nothing of sequences, timelines or models, only samples (time, per-eye yaw / pitch,
blink). It is the way the conversation fixation lists were made (docs/method.md sec. 6):

* cyclopean gaze = the mean of the two eyes' yaw and pitch;
* a sample is lost while the lid covers the pupil (blink >= 0.5);
* I-VT: an inter-sample interval is a fixation interval when its angular velocity is below
  30 deg/s; runs of them are fixations;
* fixations separated by less than 75 ms whose centres lie less than 0.5 deg apart merge;
* fixations shorter than 60 ms are dropped.

The same measures then run on detected fixations and on the real lists, so synthetic and
real are compared on one footing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

IVT_DEG_PER_S = 30.0
MERGE_GAP_S = 0.075
MERGE_ANGLE_DEG = 0.5
MIN_FIXATION_S = 0.060
NEAR_PARTNER_DEG = 2.0
LONG_FIXATION_S = 1.0
SMALL_SHIFT_DEG = (0.5, 2.0)
#: a large gaze shift (an outside review: real speakers make 30 % of their shifts over it)
LARGE_SHIFT_DEG = 10.0
POSITION_SHIFT_DEG = 1.0
SECTOR_DEG = 45.0
#: the real lists' screen: 2250 x 1500 px, 637 x 439 mm at 675 mm
CONVERSATION_GEOMETRY = (2250, 1500, 637, 439, 675)
#: a loss longer than this separates two stretches of a real list (decision 005)
MAX_GAP_S = 1.0


@dataclass(frozen=True)
class Fixations:
    """Fixations of one stretch of time, in order: start, end (s), centre (deg)."""

    start_s: np.ndarray
    end_s: np.ndarray
    x_deg: np.ndarray
    y_deg: np.ndarray
    span_s: float  # the observed time (what fixations per minute divide by)
    group: str = ""  # stretches of one group (a participant) share one reference
    sample_step_s: float = 0.0  # the clock durations were counted on (0: continuous)

    @property
    def duration_s(self) -> np.ndarray:
        return self.end_s - self.start_s


#: samples of a step-angle computation at once: an hour at 1000 Hz in pieces, not in
#: 3-vector arrays of the whole recording (a fit's peak memory)
ANGLE_CHUNK = 1 << 18


def angle_deg(x0, y0, x1, y1) -> np.ndarray:
    """Angle between gaze directions given as (yaw, pitch) in degrees."""
    x0, y0, x1, y1 = np.broadcast_arrays(*(np.radians(np.asarray(v, dtype=float))
                                           for v in (x0, y0, x1, y1)))
    a = np.stack([np.sin(x0) * np.cos(y0), np.sin(y0), np.cos(x0) * np.cos(y0)])
    b = np.stack([np.sin(x1) * np.cos(y1), np.sin(y1), np.cos(x1) * np.cos(y1)])
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b, axis=0), axis=0),
                                 np.sum(a * b, axis=0)))


def step_angles_deg(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """:func:`angle_deg` between each sample and the next (``n - 1`` angles), the same
    numbers with each direction's sines and cosines computed once, a piece at a time."""
    n = yaw.size
    out = np.empty(max(n - 1, 0))
    for k in range(0, n - 1, ANGLE_CHUNK):
        x, y = np.radians(yaw[k : k + ANGLE_CHUNK + 1]), np.radians(pitch[k : k + ANGLE_CHUNK + 1])
        cy = np.cos(y)
        v = (np.sin(x) * cy, np.sin(y), np.cos(x) * cy)
        a, b = [c[:-1] for c in v], [c[1:] for c in v]
        c0 = a[1] * b[2] - a[2] * b[1]
        c1 = a[2] * b[0] - a[0] * b[2]
        c2 = a[0] * b[1] - a[1] * b[0]
        out[k : k + ANGLE_CHUNK] = np.degrees(np.arctan2(
            np.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a[0] * b[0] + a[1] * b[1] + a[2] * b[2]))
    return out


def _angle_of(x0: float, y0: float, x1: float, y1: float) -> float:
    """:func:`angle_deg` of one pair, without numpy's per-call cost (the merge loop's)."""
    x0, y0, x1, y1 = map(math.radians, (x0, y0, x1, y1))
    a = (math.sin(x0) * math.cos(y0), math.sin(y0), math.cos(x0) * math.cos(y0))
    b = (math.sin(x1) * math.cos(y1), math.sin(y1), math.cos(x1) * math.cos(y1))
    cross = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return math.degrees(math.atan2(math.sqrt(sum(c * c for c in cross)),
                                   a[0] * b[0] + a[1] * b[1] + a[2] * b[2]))


def detect_fixations(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray,
                     lost: np.ndarray, min_fixation_s: float = MIN_FIXATION_S) -> Fixations:
    """I-VT fixations of cyclopean samples at times ``t`` (s, increasing, any spacing).

    ``lost``: samples the tracker would not see (closed lids). Centres are time-weighted
    means of the samples over each fixation's intervals. Merged fixations shorter than
    ``min_fixation_s`` are dropped (the issue's detector: 60 ms; the real lists' own
    tracker: 10 samples at 90 Hz, which :func:`lists_floor_s` matches; decision 039).
    """
    t = np.asarray(t, dtype=float)
    yaw, pitch = np.asarray(yaw, dtype=float), np.asarray(pitch, dtype=float)
    lost = np.asarray(lost, dtype=bool)
    dt = np.diff(t)
    speed = step_angles_deg(yaw, pitch) / np.where(dt > 0, dt, np.inf)
    slow = (speed < IVT_DEG_PER_S) & ~lost[:-1] & ~lost[1:] & (dt > 0)
    edges = np.diff(np.concatenate([[0], slow.astype(np.int8), [0]]))
    run_start = np.flatnonzero(edges == 1)
    run_end = np.flatnonzero(edges == -1)  # interval indices [start, end)
    # time-weighted centre of each run: trapezoid over its intervals
    w = dt * slow
    cx = np.concatenate([[0.0], np.cumsum(w * 0.5 * (yaw[:-1] + yaw[1:]))])
    cy = np.concatenate([[0.0], np.cumsum(w * 0.5 * (pitch[:-1] + pitch[1:]))])
    cw = np.concatenate([[0.0], np.cumsum(w)])
    # the runs as Python floats (the merge below is sequential; numpy scalars would cost
    # a micro-second per access on a 1000 Hz recording's hundreds of thousands of runs)
    fixes = zip(t[run_start].tolist(), t[run_end].tolist(),
                (cx[run_end] - cx[run_start]).tolist(), (cy[run_end] - cy[run_start]).tolist(),
                (cw[run_end] - cw[run_start]).tolist())
    merged = _merged(fixes)
    arr = np.asarray([m for m in merged if m[1] - m[0] >= min_fixation_s]).reshape(-1, 5)
    # observed time: the intervals a tracker would see (neither end lost), as on the real
    # lists' sample clock (decision 024)
    span = float(np.sum(dt * (~lost[:-1] & ~lost[1:]))) if t.size else 0.0
    return Fixations(arr[:, 0], arr[:, 1], arr[:, 2] / arr[:, 4], arr[:, 3] / arr[:, 4], span)


def _merged(items) -> list[list[float]]:
    """The merge rule: (start, end, weighted x, weighted y, weight) items in order, each
    joined to the one before when less than :data:`MERGE_GAP_S` apart in time and
    :data:`MERGE_ANGLE_DEG` between their weighted centres (the joined one spans the gap)."""
    merged: list[list[float]] = []
    for f in items:
        if merged:
            p = merged[-1]
            if (f[0] - p[1] < MERGE_GAP_S
                    and _angle_of(p[2] / p[4], p[3] / p[4], f[2] / f[4], f[3] / f[4])
                    < MERGE_ANGLE_DEG):
                p[1] = f[1]
                p[2] += f[2]
                p[3] += f[3]
                p[4] += f[4]
                continue
        merged.append(list(f))
    return merged


def real_fixations(path, label: str, participants: tuple[int, int] | None = None) -> list[Fixations]:
    """The conversation lists of ``label`` (SPEAK / LISTEN): one :class:`Fixations` per
    stretch of a participant's time, cut at losses longer than :data:`MAX_GAP_S`.

    Each row's ``pause_after_ms`` places its fixation in time: inside a segment it runs
    from the previous fixation's onset, at a segment's first row it is the gap before it
    (:func:`usdgaze.io.trackers.gaps_before_ms`, decision 033). A stretch's observed time (``span_s``, what fixations per minute
    divide by) is its tracked time on the list's own sample clock instead (decision 024):
    its fixations' durations plus the ``start_idx`` gaps between successive fixations of
    one segment, at the list's rate (``duration_ms`` / ``length_samples``); the gaps between
    segments are losses and count nothing."""
    import csv

    from usdgaze.errors import InputError
    from usdgaze.io.recording import ScreenGeometry
    from usdgaze.io.trackers import _segkey, gaps_before_ms

    path = Path(path)
    geometry = ScreenGeometry(*map(float, CONVERSATION_GEOMETRY))
    rows: dict[int, list] = {}
    try:
        with open(path, newline="") as fh:
            for k, row in enumerate(csv.DictReader(fh), start=2):
                if row["label"] != label:
                    continue
                pid = int(row["participant"])
                if participants and not participants[0] <= pid <= participants[1]:
                    continue
                rows.setdefault(pid, []).append(
                    (_segkey(row["segment"]), k, float(row["duration_ms"]),
                     float(row["pause_after_ms"]), float(row["center_x_px"]),
                     float(row["center_y_px"]), float(row["start_idx"]),
                     float(row["length_samples"])))
    except (KeyError, ValueError) as exc:
        raise InputError(f"{path}: not a conversation fixation list ({exc})") from None
    every = np.asarray([v[2:] for r in rows.values() for v in r], dtype=float).reshape(-1, 6)
    counted = (every[:, 5] > 0) & (every[:, 0] > 0)
    if not counted.any():
        raise InputError(f"{path}: no fixation of label {label} has a length in samples")
    rate_hz = float(np.median(1000.0 * every[counted, 5] / every[counted, 0]))
    out = []
    for pid in sorted(rows):
        r = sorted(rows[pid], key=lambda v: (v[0], v[1]))
        arr = np.asarray([v[2:] for v in r], dtype=float)
        arr[:, 1] = gaps_before_ms(arr[:, 0], arr[:, 1], [v[0] for v in r])
        same_segment = np.asarray([a[0] == b[0] for a, b in zip(r[:-1], r[1:])], dtype=bool)
        # tracked time between a fixation and the next of its segment, on the sample clock
        between = np.where(same_segment,
                           np.maximum(arr[1:, 4] - arr[:-1, 4] - arr[:-1, 5], 0.0) / rate_hz, 0.0)
        cuts = np.flatnonzero(arr[1:, 1] / 1000.0 > MAX_GAP_S) + 1
        for piece, inner in zip(np.split(arr, cuts), np.split(np.append(between, 0.0), cuts)):
            dur = piece[:, 0] / 1000.0
            gap = np.concatenate([[0.0], piece[1:, 1] / 1000.0])
            start = np.cumsum(gap + np.concatenate([[0.0], dur[:-1]]))
            x, y = geometry.degrees(piece[:, 2], piece[:, 3])
            tracked = float(dur.sum() + inner[:-1].sum())
            out.append(Fixations(start, start + dur, x, y, tracked, str(pid), 1.0 / rate_hz))
    return out


def _sector(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    a = np.degrees(np.arctan2(dy, dx)) % 360.0
    return (np.floor((a + SECTOR_DEG / 2) / SECTOR_DEG) % (360 / SECTOR_DEG)).astype(int)


def fixation_measures(stretches: list[Fixations], reference: str = "median") -> dict:
    """The issue's table over stretches of fixations.

    ``reference``: ``median`` takes each group's median fixation centre as the partner
    (what the real lists allow); ``zero`` the origin (a layer's offsets from the reference).
    """
    durations, shifts, positions, same, near_time, total_time, span = [], [], [], [], 0.0, 0.0, 0.0
    away_shifts = []  # between successive fixations of one aversion
    sectors_all = []
    count = 0
    centres: dict[str, tuple[float, float]] = {}
    for g in {f.group for f in stretches}:
        xs = np.concatenate([f.x_deg for f in stretches if f.group == g])
        ys = np.concatenate([f.y_deg for f in stretches if f.group == g])
        centres[g] = (float(np.median(xs)), float(np.median(ys))) if xs.size else (0.0, 0.0)
    for f in stretches:
        n = f.start_s.size
        span += f.span_s
        count += n
        if n == 0:
            continue
        d = f.duration_s
        durations.append(d)
        rx, ry = centres[f.group] if reference == "median" else (0.0, 0.0)
        if n > 1:
            shifts.append(angle_deg(f.x_deg[:-1], f.y_deg[:-1], f.x_deg[1:], f.y_deg[1:]))
        ecc = angle_deg(rx, ry, f.x_deg, f.y_deg)
        near = ecc < NEAR_PARTNER_DEG
        near_time += float(d[near].sum())
        total_time += float(d.sum())
        # aversions: runs of fixations away from the partner
        edges = np.diff(np.concatenate([[0], (~near).astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        prev = None
        for a, b in zip(starts, ends):
            if b - a > 1:
                hop = angle_deg(f.x_deg[a:b - 1], f.y_deg[a:b - 1], f.x_deg[a + 1:b], f.y_deg[a + 1:b])
                positions.append(1 + int(np.sum(hop >= POSITION_SHIFT_DEG)))
                away_shifts.append(hop)
            else:
                positions.append(1)
            # an aversion's direction: its time-weighted mean offset from the partner
            w = d[a:b]
            dx = float(np.sum(w * (f.x_deg[a:b] - rx)) / w.sum())
            dy = float(np.sum(w * (f.y_deg[a:b] - ry)) / w.sum())
            s = int(_sector(np.asarray(dx), np.asarray(dy)))
            sectors_all.append(s)
            if prev is not None:
                same.append(s == prev)
            prev = s
    d = np.concatenate(durations) if durations else np.empty(0)
    sh = np.concatenate(shifts) if shifts else np.empty(0)
    away = np.concatenate(away_shifts) if away_shifts else np.empty(0)
    p = np.bincount(np.asarray(sectors_all, dtype=int), minlength=8) / max(len(sectors_all), 1)
    return {
        "fixations": int(count),
        "fixations_per_min": 60.0 * count / span if span else math.nan,
        "median_fixation_ms": 1000.0 * float(np.median(d)) if d.size else math.nan,
        "share_time_in_long_fixations": float(d[d > LONG_FIXATION_S].sum() / d.sum()) if d.size else math.nan,
        "share_small_shifts": float(np.mean((sh >= SMALL_SHIFT_DEG[0]) & (sh < SMALL_SHIFT_DEG[1]))) if sh.size else math.nan,
        "share_large_shifts": float(np.mean(sh > LARGE_SHIFT_DEG)) if sh.size else math.nan,
        "median_aversion_shift_deg": float(np.median(away)) if away.size else math.nan,
        "positions_per_aversion": float(np.mean(positions)) if positions else math.nan,
        # how often the gaze leaves the partner (real speakers and listeners: 31 a minute)
        "aversions_per_min": 60.0 * len(positions) / span if span else math.nan,
        "same_sector_next_aversion": float(np.mean(same)) if same else math.nan,
        "same_sector_pairs": (int(np.sum(same)), len(same)),
        "same_sector_chance": float(np.sum(p * p)),
        "share_time_near_partner": near_time / total_time if total_time else math.nan,
        "durations_s": d,
        "shifts_deg": sh,
    }


def longest_constant_open_s(t: np.ndarray, channels: list[np.ndarray], blink: np.ndarray) -> float:
    """Longest time any channel keeps exactly one value while the lid is open (blink == 0)."""
    t = np.asarray(t, dtype=float)
    open_ = np.asarray(blink) == 0
    best = 0.0
    for c in channels:
        c = np.asarray(c)
        still = (c[1:] == c[:-1]) & open_[1:] & open_[:-1]
        edges = np.diff(np.concatenate([[0], still.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            best = max(best, float(t[b] - t[a]))
    return best


def blink_measures(t: np.ndarray, left: np.ndarray, right: np.ndarray) -> dict:
    """Blinks of the lid channels: per minute, duration CV (lid moving), share that never
    close fully (peak closure < 0.95), and whether left and right curves are identical."""
    t = np.asarray(t, dtype=float)
    left, right = np.asarray(left, dtype=float), np.asarray(right, dtype=float)
    moving = left > 0
    edges = np.diff(np.concatenate([[0], moving.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    durations, peaks = [], []
    for a, b in zip(starts, ends):
        t0 = t[a - 1] if a > 0 else t[a]
        t1 = t[b] if b < t.size else t[b - 1]
        durations.append(t1 - t0)
        peaks.append(float(left[a:b].max()))
    durations, peaks = np.asarray(durations), np.asarray(peaks)
    minutes = (t[-1] - t[0]) / 60.0 if t.size > 1 else math.nan
    return {
        "blinks_per_min": starts.size / minutes if minutes else math.nan,
        "blink_duration_cv": float(durations.std() / durations.mean()) if durations.size > 1 else math.nan,
        "incomplete_blink_share": float(np.mean(peaks < 0.95)) if peaks.size else math.nan,
        "left_right_identical": bool(np.array_equal(left, right)),
    }


#: kinematics: losses widened by this either side (a lid or a lost pupil moves the signal)
KINEMATICS_LOSS_MARGIN_S = 0.05
#: kinematics: positions smoothed by a moving average of this many samples (at 1 kHz a
#: tracker's noise would otherwise read as speed; the same on synthetic curves)
KINEMATICS_SMOOTH_SAMPLES = 3


def _widened(t: np.ndarray, lost: np.ndarray, margin_s: float) -> np.ndarray:
    """``lost`` grown by ``margin_s`` either side (any sample spacing)."""
    lost = np.asarray(lost, dtype=bool)
    if not lost.any() or margin_s <= 0:
        return lost
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    starts, ends = t[np.flatnonzero(edges == 1)], t[np.flatnonzero(edges == -1) - 1]
    out = np.zeros(t.size, dtype=np.int64)
    np.add.at(out, np.searchsorted(t, starts - margin_s, side="left"), 1)
    stop = np.searchsorted(t, ends + margin_s, side="right")
    np.add.at(out, stop[stop < t.size], -1)
    return np.cumsum(out) > 0


def saccade_kinematics(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, lost: np.ndarray,
                       min_amplitude_deg: float = 1.0, points: int = 21,
                       max_amplitude_deg: float = math.inf, max_peak: float = math.inf) -> dict:
    """Saccades of densely sampled cyclopean gaze (runs above the I-VT threshold): amplitude,
    duration, peak velocity, and how alike their normalised velocity profiles are.

    One measure for synthetic curves and real recordings alike: positions smoothed over
    :data:`KINEMATICS_SMOOTH_SAMPLES` samples, losses widened by
    :data:`KINEMATICS_LOSS_MARGIN_S`. ``max_amplitude_deg`` / ``max_peak`` leave out
    saccades beyond them (a real recording's artefacts; off for synthetic curves, whose
    largest peak is reported whole)."""
    t = np.asarray(t, dtype=float)
    lost = _widened(t, lost, KINEMATICS_LOSS_MARGIN_S)
    from usdgaze.analysis.events import moving_average

    yaw = moving_average(np.asarray(yaw, dtype=float), KINEMATICS_SMOOTH_SAMPLES)
    pitch = moving_average(np.asarray(pitch, dtype=float), KINEMATICS_SMOOTH_SAMPLES)
    dt = np.diff(t)
    speed = step_angles_deg(yaw, pitch) / np.where(dt > 0, dt, np.inf)
    fast = (speed >= IVT_DEG_PER_S) & ~lost[:-1] & ~lost[1:]
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    amps, durs, peaks, profiles = [], [], [], []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        amp = float(angle_deg(yaw[a], pitch[a], yaw[b], pitch[b]))
        if amp < min_amplitude_deg or b - a < 4 or amp > max_amplitude_deg:
            continue
        v = speed[a:b]
        if v.max() > max_peak:
            continue
        tm = 0.5 * (t[a:b] + t[a + 1:b + 1])
        u = (tm - t[a]) / (t[b] - t[a])
        profiles.append(np.interp(np.linspace(0, 1, points), u, v / v.max()))
        amps.append(amp)
        durs.append(float(t[b] - t[a]))
        peaks.append(float(v.max()))
    return _kinematics_summary(np.asarray(amps), np.asarray(durs), np.asarray(peaks),
                               np.asarray(profiles).reshape(-1, points))


def _kinematics_summary(amps: np.ndarray, durs: np.ndarray, peaks: np.ndarray,
                        profiles: np.ndarray) -> dict:
    """The figures of saccades given as amplitude (deg), duration (s), peak velocity and
    normalised velocity profile (one row each)."""
    out = {"saccades": int(amps.size), "amplitude_deg": amps, "duration_s": durs,
           "peak_velocity": peaks, "profiles": profiles}
    if amps.size >= 3:
        mean = profiles.mean(axis=0)
        corr = np.array([np.corrcoef(p, mean)[0, 1] for p in profiles])
        out["profile_correlation_median"] = float(np.median(corr))
        out["profile_correlation_p10"] = float(np.percentile(corr, 10))
        out["profile_peak_at"] = float(np.median(np.argmax(profiles, axis=1)
                                                 / (profiles.shape[1] - 1)))
        slope, intercept = np.polyfit(amps, durs, 1)
        out["duration_slope_ms_per_deg"] = 1000.0 * float(slope)
        out["duration_intercept_ms"] = 1000.0 * float(intercept)
        out["peak_velocity_max"] = float(peaks.max())
        out["main_sequence_v_c"] = _fit_main_sequence(amps, peaks)
        out["main_sequence_bins"] = main_sequence_bins(out)
    return out


#: amplitude bins (deg) of the main-sequence table: median peak velocity and duration each
MAIN_SEQUENCE_BINS = ((1.0, 3.0), (3.0, 6.0), (6.0, 10.0), (10.0, 16.0), (16.0, 25.0))
#: the real 1 kHz recordings the kinematics are compared with (``../shared/data``)
KINEMATICS_RECORDINGS = tuple(f"irf_lookAtPoint_EL/lookAtPoint_EL_S{k}.npy" for k in range(1, 7)) \
    + ("gazebase_vd1/S_1001_S1_VD1.csv",)
#: a real saccade beyond these is an artefact (a lost pupil's jump), not a saccade
REAL_MAX_AMPLITUDE_DEG = 25.0
REAL_MAX_PEAK_DEG_PER_S = 1000.0


def main_sequence_bins(kin: dict) -> list[dict]:
    """Median amplitude, peak velocity and duration per :data:`MAIN_SEQUENCE_BINS` bin."""
    a, d, p = kin["amplitude_deg"], kin["duration_s"], kin["peak_velocity"]
    rows = []
    for lo, hi in MAIN_SEQUENCE_BINS:
        m = (a >= lo) & (a < hi)
        rows.append({"bin_deg": [lo, hi], "saccades": int(m.sum()),
                     "amplitude_deg": float(np.median(a[m])) if m.any() else math.nan,
                     "peak_velocity": float(np.median(p[m])) if m.any() else math.nan,
                     "duration_ms": 1000.0 * float(np.median(d[m])) if m.any() else math.nan})
    return rows


def real_kinematics(data_dir) -> dict | None:
    """The saccade kinematics of the real 1 kHz recordings (EyeLink, IRF; GazeBase), pooled,
    on :func:`saccade_kinematics`'s measure; None when they are not there."""
    from usdgaze.io.trackers import read_recordings

    paths = [Path(data_dir) / rel for rel in KINEMATICS_RECORDINGS]
    if not all(p.is_file() for p in paths):
        return None
    parts = []
    for path in paths:
        for rec in read_recordings(path):
            parts.append(saccade_kinematics(
                np.asarray(rec.t, float), np.asarray(rec.x, float), np.asarray(rec.y, float),
                ~np.asarray(rec.valid, bool), max_amplitude_deg=REAL_MAX_AMPLITUDE_DEG,
                max_peak=REAL_MAX_PEAK_DEG_PER_S))
    pooled = {k: np.concatenate([p[k] for p in parts])
              for k in ("amplitude_deg", "duration_s", "peak_velocity", "profiles")}
    out = _kinematics_summary(pooled["amplitude_deg"], pooled["duration_s"],
                              pooled["peak_velocity"], pooled["profiles"])
    out["recordings"] = [p.name for p in paths]
    return out


#: microsaccades (Engbert & Kliegl 2003): velocity beyond LAMBDA median-based SDs per axis
#: for at least MIN_MS, smaller than MAX_DEG, inside a fixation
MICROSACCADE_LAMBDA = 6.0
MICROSACCADE_MIN_S = 0.006
MICROSACCADE_MAX_DEG = 1.0
MICROSACCADE_BLINK_S = 0.15


def microsaccade_rate(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray,
                      lost: np.ndarray) -> dict:
    """Microsaccades per second of fixation time in densely sampled (about 1 kHz)
    cyclopean gaze, the usual definition of the rate (Engbert & Kliegl 2003; Martinez-Conde
    et al. 2004): fixations by the I-VT above; inside them, runs where the velocity (five-
    sample differences) lies outside the ellipse of ``MICROSACCADE_LAMBDA`` median-based
    SDs per axis for at least ``MICROSACCADE_MIN_S``, under ``MICROSACCADE_MAX_DEG``, and
    not touching the fixation's ends (there the saccade before or after it slows down),
    away from blinks; fixation time counts the same samples."""
    t = np.asarray(t, dtype=float)
    x, y = np.asarray(yaw, dtype=float), np.asarray(pitch, dtype=float)
    fix = detect_fixations(t, x, y, lost)
    inside = np.zeros(t.size, dtype=bool)
    for a, b in zip(np.searchsorted(t, fix.start_s), np.searchsorted(t, fix.end_s)):
        inside[a:b] = True
    dt = float(np.median(np.diff(t)))
    v = np.zeros((2, t.size))
    for k, c in enumerate((x, y)):
        v[k, 2:-2] = (c[4:] + c[3:-1] - c[1:-3] - c[:-4]) / (6.0 * dt)
    # the lids' closing and reopening move the eye too (not a microsaccade): the samples
    # within MICROSACCADE_BLINK_S of a loss are left out, as usual around blinks
    inside &= ~_widened(t, lost, MICROSACCADE_BLINK_S)
    inside[:2] = inside[-2:] = False
    if not inside.any():
        return {"microsaccades": 0, "fixation_s": 0.0, "microsaccades_per_s": math.nan}
    vi = v[:, inside]
    eta = MICROSACCADE_LAMBDA * np.sqrt(np.maximum(
        np.median(vi**2, axis=1) - np.median(vi, axis=1) ** 2, 1e-12))
    fast = ((v[0] / eta[0]) ** 2 + (v[1] / eta[1]) ** 2 > 1.0) & inside
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    count = 0
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        # a run touching a fixation's edge is the slow end of the saccade next to it
        if t[b - 1] - t[a] + dt < MICROSACCADE_MIN_S or not (inside[a - 1] and inside[b]):
            continue
        if float(angle_deg(x[a], y[a], x[b - 1], y[b - 1])) < MICROSACCADE_MAX_DEG:
            count += 1
    seconds = float(np.sum(inside) * dt)
    return {"microsaccades": count, "fixation_s": seconds,
            "microsaccades_per_s": count / seconds if seconds else math.nan}


def _fit_main_sequence(amps: np.ndarray, peaks: np.ndarray) -> tuple[float, float]:
    """Least-squares V, C of peak = V (1 - exp(-A / C)), C on a grid (plain, no optimiser)."""
    best = (math.inf, math.nan, math.nan)
    for c in np.linspace(1.0, 30.0, 291):
        g = 1.0 - np.exp(-amps / c)
        v = float(np.dot(g, peaks) / np.dot(g, g))
        err = float(np.sum((peaks - v * g) ** 2))
        if err < best[0]:
            best = (err, v, float(c))
    return best[1], best[2]


def _integrated_cdf(sorted_values: np.ndarray, cumsum: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The integral of the empirical CDF up to each ``u``: mean of max(u - value, 0)."""
    k = np.searchsorted(sorted_values, u, side="left")
    return (k * u - np.concatenate([[0.0], cumsum])[k]) / sorted_values.size


def smoothed_cdf(values, step: float, x: np.ndarray, left: bool = False) -> np.ndarray:
    """The CDF at ``x`` of ``values`` each spread evenly over [v - step/2, v + step/2] (a
    duration a tracker counts in samples of ``step`` s is known only to a sample, centred:
    samples x step). ``step`` 0: the plain empirical CDF (``left``: its left limits)."""
    v = np.sort(np.asarray(values, dtype=float))
    x = np.asarray(x, dtype=float)
    if step <= 0:
        return np.searchsorted(v, x, side="left" if left else "right") / v.size
    c = np.cumsum(v)
    return (_integrated_cdf(v, c, x + step / 2) - _integrated_cdf(v, c, x - step / 2)) / step


def smoothed_ks_distance(a, step_a: float, b, step_b: float) -> float:
    """KS distance between two duration samples counted on different clocks, each value
    spread over its own clock's sample (``step`` 0: a continuous one; decision 040). The
    real lists count 90 Hz samples while a layer's durations are nearly continuous (its
    sub-frame samples at every gaze shift), which a plain KS reads as a difference. Exact:
    both CDFs are piecewise linear or steps, so the largest gap lies at a breakpoint."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0 or b.size == 0:
        return math.nan
    x = np.unique(np.concatenate([a - step_a / 2, a + step_a / 2, b - step_b / 2, b + step_b / 2]))
    gap = np.abs(smoothed_cdf(a, step_a, x) - smoothed_cdf(b, step_b, x))
    if step_a <= 0 or step_b <= 0:  # a step function: its left limits too
        gap = np.maximum(gap, np.abs(smoothed_cdf(a, step_a, x, left=True)
                                     - smoothed_cdf(b, step_b, x, left=True)))
    return float(gap.max())


def made_continuous(durations, step: float, floor_s: float, seed: int = 0) -> np.ndarray:
    """``durations`` counted in samples of ``step`` s as the true durations they stand for
    (each uniform within half a sample either side; fixed ``seed``, so reproducible), those
    from ``floor_s`` on: what a perfect model of the lists would show on a layer, whose
    detected durations are nearly continuous."""
    d = np.asarray(durations, dtype=float)
    true = d + np.random.default_rng(seed).uniform(-step / 2, step / 2, d.size)
    return true[true >= floor_s]


def lists_floor_s(real: dict) -> float:
    """The shortest fixation a layer's detector keeps to match the lists (decision 039):
    their tracker kept counts of at least 10 samples, and a fixation counts 10 samples at a
    random phase from 9 samples on, half the time at 9.5: the shortest listed duration less
    half a sample. Without the lists' clock, :data:`MIN_FIXATION_S`."""
    shortest, step = real.get("shortest_fixation_s"), real.get("sample_step_s")
    if shortest is None:
        return MIN_FIXATION_S
    return float(shortest) - 0.5 * float(step or 0.0)


def ks_distance(a, b) -> float:
    a, b = np.sort(np.asarray(a, float)), np.sort(np.asarray(b, float))
    if not a.size or not b.size:
        return math.nan
    grid = np.concatenate([a, b])
    return float(np.max(np.abs(np.searchsorted(a, grid, side="right") / a.size
                               - np.searchsorted(b, grid, side="right") / b.size)))


#: model -> the real list it is compared with
REAL_LABEL = {"talking": "SPEAK", "happy": "SPEAK", "listening": "LISTEN"}

TABLE_ROWS = (
    ("fixations_per_min", "fixations per minute", "{:.0f}"),
    ("median_fixation_ms", "median fixation (ms)", "{:.0f}"),
    ("share_time_in_long_fixations", "share of fixation time in fixations > 1 s", "{:.2f}"),
    ("share_small_shifts", "share of fixation-to-fixation shifts of 0.5-2 deg", "{:.2f}"),
    ("share_large_shifts", "share of fixation-to-fixation shifts over 10 deg", "{:.2f}"),
    ("median_aversion_shift_deg", "median shift between fixations of one aversion (deg)", "{:.1f}"),
    ("positions_per_aversion", "gaze positions per aversion (shifts >= 1 deg + 1)", "{:.2f}"),
    ("aversions_per_min", "aversions per minute (runs of fixations beyond 2 deg)", "{:.1f}"),
    ("same_sector_next_aversion", "next aversion in the same 45 deg sector", "{:.2f}"),
    ("share_time_near_partner", "fixation time within 2 deg of the partner", "{:.2f}"),
)


def real_stretches(every: list[Fixations], minutes: float) -> list[list[Fixations]]:
    """The real lists cut into stretches of at least ``minutes`` of tracked time: whole
    participants in id order, one after another (the last, if shorter, joins the one
    before). What real people's figures do over a shot's length: one person in a list
    holds 1-11 minutes, so a stretch is several people."""
    by_group: dict[str, list[Fixations]] = {}
    for f in every:
        by_group.setdefault(f.group, []).append(f)
    out: list[list[Fixations]] = []
    current: list[Fixations] = []
    for g in sorted(by_group, key=lambda v: (len(v), v)):
        current += by_group[g]
        if sum(f.span_s for f in current) >= 60.0 * minutes:
            out.append(current)
            current = []
    if current:
        if out:
            out[-1] += current
        else:
            out.append(current)
    return out


#: the figures also given for the real lists as listed (unmerged): a quarter to a third of
#: their successive fixations lie under 0.5 deg apart, split by the tracker's filter
LISTED_KEYS = ("fixations_per_min", "median_fixation_ms", "share_time_in_long_fixations",
               "share_small_shifts")


def merged_like_the_detector(f: Fixations) -> Fixations:
    """``f`` with successive fixations merged as :func:`detect_fixations` merges its runs:
    less than :data:`MERGE_GAP_S` apart in time and :data:`MERGE_ANGLE_DEG` in place (the
    centre weighted by duration; the merged one spans the gap)."""
    out = _merged([a, b, (b - a) * x, (b - a) * y, b - a] for a, b, x, y in zip(
        f.start_s.tolist(), f.end_s.tolist(), f.x_deg.tolist(), f.y_deg.tolist()))
    arr = np.asarray(out, dtype=float).reshape(-1, 5)
    return Fixations(arr[:, 0], arr[:, 1], arr[:, 2] / arr[:, 4], arr[:, 3] / arr[:, 4],
                     f.span_s, f.group, f.sample_step_s)


def detected_real_fixations(path, label: str) -> list[Fixations]:
    """The real lists as the detector on a layer would have found them: every stretch of
    :func:`real_fixations` merged by :func:`merged_like_the_detector` (decision 034). What
    layers are compared with, and what the built-ins' fixation level is fitted on."""
    return [merged_like_the_detector(f) for f in real_fixations(path, label)]


#: the figures that depend on how long a stretch runs (runs of fixations are cut at its ends)
CUT_KEYS = ("aversions_per_min", "positions_per_aversion", "same_sector_next_aversion",
            "share_time_in_long_fixations")


def cut_like_the_lists(f: Fixations, lengths_s: np.ndarray, gap_s: float = MAX_GAP_S
                       ) -> list[Fixations]:
    """``f`` cut as the real lists are cut by their losses: pieces as long as the lists'
    stretches, in a fixed shuffled order (cycled), a loss of ``gap_s`` between two, the
    fixations that do not lie whole inside a piece left out; each piece's tracked time is
    its share of ``f``'s. Deterministic. The lists' stretches are short (speaking: median
    3.3 s), so a run of fixations there is often cut where a layer's runs on (decision 041)."""
    lengths = np.asarray(lengths_s, dtype=float)
    lengths = lengths[lengths > 0]
    lengths = lengths[np.random.default_rng(0).permutation(lengths.size)]
    if f.start_s.size == 0 or lengths.size == 0:
        return [f]
    t0, t1 = float(f.start_s[0]), float(f.end_s[-1])
    rate = f.span_s / (t1 - t0) if t1 > t0 else 0.0
    out, at, k = [], t0, 0
    while at < t1:
        end = at + lengths[k % lengths.size]
        inside = (f.start_s >= at) & (f.end_s <= end)
        if inside.any():
            out.append(Fixations(f.start_s[inside], f.end_s[inside], f.x_deg[inside],
                                 f.y_deg[inside], (min(end, t1) - at) * rate, f.group,
                                 f.sample_step_s))
        at, k = end + gap_s, k + 1
    return out


def real_reference(fixations_csv, label: str, stretch_minutes: float = 10.0) -> dict:
    """The real lists' measures for ``label``, merged as the detector merges (decision 034),
    the two-halves fixation-duration KS, ``stretch_ranges``: each table figure's (min,
    max) over :func:`real_stretches` of ``stretch_minutes`` (how far real 10-minute samples
    spread), and ``listed``: the figures of :data:`LISTED_KEYS` on the lists unmerged."""
    as_listed = real_fixations(fixations_csv, label)  # read once: a stretch is one person's
    every = [merged_like_the_detector(f) for f in as_listed]
    first = [f for f in every if int(f.group) <= 9]
    second = [f for f in every if 10 <= int(f.group) <= 18]
    m = fixation_measures(every)
    halves = [fixation_measures(h)["durations_s"] for h in (first, second)]
    m["ks_halves_fixation_duration"] = ks_distance(*halves)
    chunks = real_stretches(every, stretch_minutes)
    parts = [fixation_measures(c) for c in chunks]
    for k, part in enumerate(parts):  # against the lists without the stretch itself
        rest = [f.duration_s for j, c in enumerate(chunks) if j != k for f in c]
        part["ks_fixation_duration"] = ks_distance(part["durations_s"], np.concatenate(rest))
    m["stretch_minutes"] = stretch_minutes
    # each stretch's scalar measures: what the targets say of real people over a shot's length
    m["stretch_measures"] = [{k: v for k, v in part.items() if not isinstance(v, np.ndarray)}
                             for part in parts]
    m["stretch_ranges"] = {key: (min(x[key] for x in parts), max(x[key] for x in parts))
                           for key, _, _ in TABLE_ROWS}
    m["stretches"] = len(parts)
    listed = fixation_measures(as_listed)
    m["listed"] = {key: listed[key] for key in LISTED_KEYS}
    # the lists' own floor: their tracker kept no fixation under 10 samples (decision 039)
    m["shortest_fixation_s"] = float(listed["durations_s"].min())
    m["sample_step_s"] = step = float(np.median([f.sample_step_s for f in as_listed]))
    # how long the lists' stretches run between losses (a layer is cut so for CUT_KEYS)
    m["stretch_lengths_s"] = np.asarray([f.end_s[-1] - f.start_s[0] for f in every
                                         if f.start_s.size], dtype=float)
    m["ks_halves_smoothed"] = smoothed_ks_distance(halves[0], step, halves[1], step)
    # a perfect model: the lists' own durations as the true ones they stand for, measured
    # as a layer is (decision 040) - the scale of the plain KS's clock effect
    perfect = made_continuous(m["durations_s"], step, lists_floor_s(m))
    m["ks_perfect_model"] = ks_distance(perfect, m["durations_s"])
    m["ks_perfect_model_smoothed"] = smoothed_ks_distance(perfect, 0.0, m["durations_s"], step)
    return m


def layer_fixations(t: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, blink: np.ndarray,
                    min_fixation_s: float) -> Fixations:
    """A layer's fixations as the detector finds them: on the cyclopean gaze (the mean of
    both eyes' yaw / pitch, each (2, N)), a sample lost while either lid covers the pupil."""
    return detect_fixations(t, yaw.mean(axis=0), pitch.mean(axis=0),
                            blink.max(axis=0) >= 0.5, min_fixation_s)


def compare_shot(samples: dict, real: dict, dense: dict | None = None,
                 min_fixation_s: float | None = None) -> dict:
    """Measures of one written shot against the real ones.

    ``samples``: ``t`` (s), ``yaw`` / ``pitch`` (2, N) as read back from the layer (left,
    right), ``blink`` (2, N). ``dense``: the same keys at a lab tracker's rate, for the
    saccade kinematics (a layer at 24-60 fps holds too few samples inside a saccade).
    ``min_fixation_s``: the detector's shortest fixation; by default the one that matches
    the real lists' floor of 10 samples (:func:`lists_floor_s`, 105.5 ms; decision 039)."""
    t, yaw, pitch, blink = samples["t"], samples["yaw"], samples["pitch"], samples["blink"]
    if min_fixation_s is None:
        min_fixation_s = lists_floor_s(real)
    fix = layer_fixations(t, yaw, pitch, blink, min_fixation_s)
    m = fixation_measures([fix])
    m["min_fixation_s"] = float(min_fixation_s)
    m["ks_fixation_duration"] = ks_distance(m["durations_s"], real["durations_s"])
    # the lists count 90 Hz samples, a layer's durations are nearly continuous (decision 040)
    real_step = real.get("sample_step_s")
    m["ks_fixation_duration_smoothed"] = smoothed_ks_distance(
        m["durations_s"], 0.0, real["durations_s"], real_step) if real_step else math.nan
    lengths = real.get("stretch_lengths_s")
    if lengths is not None and len(lengths):
        cut = fixation_measures(cut_like_the_lists(fix, lengths))
        m["cut_like_the_lists"] = {k: cut[k] for k in CUT_KEYS}
    m["longest_constant_open_s"] = longest_constant_open_s(
        t, [yaw[0], yaw[1], pitch[0], pitch[1]], blink.max(axis=0))
    m.update(blink_measures(t, blink[0], blink[1]))
    if dense is not None:
        dl = dense["blink"].max(axis=0) >= 0.05
        m["kinematics"] = saccade_kinematics(dense["t"], dense["yaw"].mean(axis=0),
                                             dense["pitch"].mean(axis=0), dl)
        m["kinematics"].update(microsaccade_rate(
            dense["t"], dense["yaw"].mean(axis=0), dense["pitch"].mean(axis=0),
            dense["blink"].max(axis=0) >= 0.5))
    return m


def table_lines(results: dict) -> list[str]:
    """The issue's table as text: one column pair (synthetic, real) per model."""
    names = list(results)
    head = "| figure | " + " | ".join(f"{n} | real {results[n]['label']}" for n in names) + " |"
    lines = [head, "|---|" + "---|---|" * len(names)]
    for key, title, fmt in TABLE_ROWS:
        cells = []
        for n in names:
            r = results[n]
            cells.append(_range(r["seeds"], key, fmt))
            spread = r["real"].get("stretch_ranges", {}).get(key)
            listed = r["real"].get("listed", {}).get(key)
            note = [f"{fmt.format(spread[0])}-{fmt.format(spread[1])}"] if spread else []
            note += [f"as listed {fmt.format(listed)}"] if listed is not None else []
            cells.append(fmt.format(r["real"][key]) + (f" ({'; '.join(note)})" if note else ""))
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    titles = {key: (title, fmt) for key, title, fmt in TABLE_ROWS}
    cut = all("cut_like_the_lists" in s for n in names for s in results[n]["seeds"])
    for key in CUT_KEYS if cut else ():  # decision 041
        title, fmt = titles[key]
        cells = []
        for n in names:
            r = results[n]
            cells.append(_span([s["cut_like_the_lists"][key] for s in r["seeds"]], fmt))
            cells.append(fmt.format(r["real"][key]))
        lines.append(f"| {title}, the layer cut as the lists are | " + " | ".join(cells) + " |")
    extra = (
        ("ks_fixation_duration", "fixation-duration KS to the real lists", "{:.3f}",
         "ks_halves_fixation_duration", "halves {:.3f}"),
        ("ks_fixation_duration_smoothed", "fixation-duration KS, the lists' durations spread "
         "over their 90 Hz sample", "{:.3f}", "ks_halves_smoothed", "halves {:.3f}"),
        (None, "the two KS for a perfect model (the lists' durations made continuous)",
         "{:.3f}", ("ks_perfect_model", "ks_perfect_model_smoothed"), "{:.3f} / {:.3f}"),
        ("same_sector_chance", "same-sector chance (sum of squared sector shares)", "{:.2f}",
         "same_sector_chance", "{:.2f}"),
        ("longest_constant_open_s", "longest constant open-eye channel (s)", "{:.2f}", None, "-"),
        ("blinks_per_min", "blinks per minute", "{:.1f}", None, "-"),
        ("blink_duration_cv", "blink duration CV", "{:.2f}", None, "-"),
        ("incomplete_blink_share", "incomplete blinks (peak closure < 0.95)", "{:.2f}", None, "-"),
        ("left_right_identical", "left and right blink curves identical", "{}", None, "-"),
    )
    for key, title, fmt, real_key, real_fmt in extra:
        cells = []
        for n in names:
            r = results[n]
            cells.append(_range(r["seeds"], key, fmt) if key else "-")
            if isinstance(real_key, tuple):
                cells.append(real_fmt.format(*(r["real"][k] for k in real_key)))
            else:
                cells.append(real_fmt.format(r["real"][real_key]) if real_key else real_fmt)
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    if all("kinematics" in s for n in names for s in results[n]["seeds"]):
        lines += _kinematics_lines(results, names)
    return lines


KINEMATICS_ROWS = (
    ("profile_correlation_median", "velocity profile: median correlation with the mean", "{:.3f}"),
    ("peak_velocity_max", "largest saccade peak velocity (deg/s)", "{:.0f}"),
    ("duration_slope_ms_per_deg", "duration slope (ms/deg)", "{:.2f}"),
    ("duration_intercept_ms", "duration intercept (ms)", "{:.1f}"),
    ("microsaccades_per_s", "microsaccades per second of fixation time", "{:.2f}"),
)


def _kinematics_lines(results: dict, names: list) -> list[str]:
    """The saccade rows: each model's seeds against the real 1 kHz recordings (the same
    measure, :func:`saccade_kinematics`), where ``results[name]["real_kinematics"]``."""
    def real_cell(n, get, fmt):
        rk = results[n].get("real_kinematics")
        value = get(rk) if rk else None
        return "-" if value is None or value != value else fmt.format(value)

    lines = []
    for key, title, fmt in KINEMATICS_ROWS:
        cells = []
        for n in names:
            vals = [s["kinematics"].get(key, math.nan) for s in results[n]["seeds"]]
            cells += [_span(vals, fmt), real_cell(n, lambda k: k.get(key), fmt)]
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    cells = []
    for n in names:
        vc = [s["kinematics"].get("main_sequence_v_c", (math.nan, math.nan)) for s in results[n]["seeds"]]
        cells += [_span([v for v, _ in vc], "{:.0f}") + " (1-e^(-A/" + _span([c for _, c in vc], "{:.1f}") + "))",
                  real_cell(n, lambda k: k["main_sequence_v_c"][0], "{:.0f}") + " (1-e^(-A/"
                  + real_cell(n, lambda k: k["main_sequence_v_c"][1], "{:.1f}") + "))"]
    lines.append("| main sequence: peak = V (1 - e^(-A/C)) | " + " | ".join(cells) + " |")
    for i, (lo, hi) in enumerate(MAIN_SEQUENCE_BINS):
        for key, what, fmt in (("peak_velocity", "median peak velocity (deg/s)", "{:.0f}"),
                               ("duration_ms", "median duration (ms)", "{:.0f}")):
            cells = []
            for n in names:
                vals = [s["kinematics"]["main_sequence_bins"][i][key]
                        for s in results[n]["seeds"] if "main_sequence_bins" in s["kinematics"]]
                cells += [_span(vals, fmt),
                          real_cell(n, lambda k: k["main_sequence_bins"][i][key], fmt)]
            lines.append(f"| saccades of {lo:g}-{hi:g} deg: {what} | " + " | ".join(cells) + " |")
    return lines


def _bins_within(seed: dict, real_kin: dict | None, share: float = 0.15) -> bool | None:
    """Median peak velocity per amplitude bin within ``share`` of the real recordings' (bins
    up to 16 deg holding at least 20 saccades in the shot); None without the recordings."""
    if not real_kin or "main_sequence_bins" not in seed.get("kinematics", {}):
        return None
    pairs = [(o, r) for o, r in zip(seed["kinematics"]["main_sequence_bins"],
                                    real_kin["main_sequence_bins"])
             if o["saccades"] >= 20 and o["bin_deg"][1] <= 16]
    return bool(pairs) and all(abs(o["peak_velocity"] / r["peak_velocity"] - 1) <= share
                               for o, r in pairs)


#: issue 15's targets for one 10-minute shot: (name, test of (seed, real, real kinematics,
#: real list label) -> bool, or None where the shot or the data cannot say)
TARGETS = (
    ("fixations per minute 0.8-1.25x real",
     lambda s, r, k, label: 0.8 <= s["fixations_per_min"] / r["fixations_per_min"] <= 1.25),
    ("median fixation within 20 % of real",
     lambda s, r, k, label: abs(s["median_fixation_ms"] / r["median_fixation_ms"] - 1) <= 0.2),
    ("fixation-duration KS <= 2x the real halves'",
     lambda s, r, k, label: s["ks_fixation_duration"] <= 2 * r["ks_halves_fixation_duration"]),
    ("time in fixations > 1 s <= 3x real or <= 0.06",
     lambda s, r, k, label: s["share_time_in_long_fixations"]
     <= max(3 * r["share_time_in_long_fixations"], 0.06)),
    ("shifts of 0.5-2 deg >= 0.6x real",
     lambda s, r, k, label: s["share_small_shifts"] >= 0.6 * r["share_small_shifts"]),
    ("positions per aversion >= 1 + 0.6 (real - 1)",
     lambda s, r, k, label: s["positions_per_aversion"] >= 1 + 0.6 * (r["positions_per_aversion"] - 1)),
    ("time near the partner within 0.07 of real",
     lambda s, r, k, label: abs(s["share_time_near_partner"] - r["share_time_near_partner"]) <= 0.07),
    ("persistence >= 0.9x real and > 1.5x chance",
     lambda s, r, k, label: s["same_sector_next_aversion"] >= 0.9 * r["same_sector_next_aversion"]
     and s["same_sector_next_aversion"] > 1.5 * s["same_sector_chance"]),
    ("no open-eye channel constant for 1 s",
     lambda s, r, k, label: s["longest_constant_open_s"] < 1.0),
    ("blinks: L and R differ, CV >= 0.2, 5-25 % incomplete",
     lambda s, r, k, label: not s["left_right_identical"] and s["blink_duration_cv"] >= 0.2
     and 0.05 <= s["incomplete_blink_share"] <= 0.25),
    ("blinks per minute 20-32 (talking shots)",
     lambda s, r, k, label: 20 <= s["blinks_per_min"] <= 32 if label == "SPEAK" else None),
    ("velocity profiles: median correlation <= 0.985; peak < 700 deg/s",
     lambda s, r, k, label: s["kinematics"]["profile_correlation_median"] <= 0.985
     and s["kinematics"]["peak_velocity_max"] < 700 if "kinematics" in s else None),
    ("microsaccades within 15 % of 1.5 per second of fixation",
     lambda s, r, k, label: abs(s["kinematics"]["microsaccades_per_s"] / 1.5 - 1) <= 0.15
     if "kinematics" in s else None),
    ("saccade peak velocity per size within 15 % of the real recordings",
     lambda s, r, k, label: _bins_within(s, k)),
)


class _Seen(dict):
    """A shot's measures that remember which were read (a verdict on a NaN is no verdict)."""

    def __init__(self, values: dict) -> None:
        super().__init__(values)
        self.read: list = []

    def __getitem__(self, key):
        value = super().__getitem__(key)
        self.read.append(value)
        return value


def _verdict(test, s: dict, r: dict, k, label) -> bool | None:
    seen = _Seen(s)
    try:
        v = test(seen, r, k, label)
    except (KeyError, TypeError, ZeroDivisionError):
        return None
    if any(isinstance(x, float) and math.isnan(x) for x in seen.read):
        return None  # not measured (e.g. no aversion in a short shot): neither met nor missed
    return v


def target_verdicts(results: dict) -> dict[str, dict[str, dict]]:
    """Per model and target, the seeds meeting it and those missing it (``met``, ``missed``;
    a target a shot cannot say anything about, or measured NaN, is left out), and
    ``real_stretches``: how many of the real lists' stretches of ``--minutes`` meet the same
    target against the pooled lists (``met``, ``of``; the targets the lists can say anything
    about). Real people's own 10-minute records spread wider than some targets allow
    (decision 038)."""
    out: dict[str, dict[str, dict]] = {}
    for n, r in results.items():
        out[n] = {}
        stretches = r["real"].get("stretch_measures", [])
        for name, test in TARGETS:
            met, missed = [], []
            for s in r["seeds"]:
                v = _verdict(test, s, r["real"], r.get("real_kinematics"), r.get("label"))
                if v is not None:
                    (met if v else missed).append(s.get("seed"))
            if met or missed:
                out[n][name] = {"met": met, "missed": missed}
                real = [_verdict(test, s, r["real"], None, r.get("label")) for s in stretches]
                real = [v for v in real if v is not None]
                if real:
                    out[n][name]["real_stretches"] = {"met": sum(real), "of": len(real)}
    return out


def verdict_lines(results: dict) -> list[str]:
    """The targets as a table: seeds meeting each, the seeds missing it named; beside each
    model, how many of the real lists' stretches of the same length meet it."""
    verdicts = target_verdicts(results)
    names = list(results)
    heads = []
    for n in names:
        heads += [n, f"real {results[n].get('label') or n} stretches"]
    lines = ["| target | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for name, _ in TARGETS:
        cells = []
        for n in names:
            v = verdicts[n].get(name)
            if v is None:
                cells += ["-", "-"]
                continue
            total = len(v["met"]) + len(v["missed"])
            cell = f"{len(v['met'])} of {total}"
            if v["missed"]:
                cell += (" (missed: seed" + ("s " if len(v["missed"]) > 1 else " ")
                         + ", ".join(str(x) for x in v["missed"]) + ")")
            real = v.get("real_stretches")
            cells += [cell, f"{real['met']} of {real['of']}" if real else "-"]
        if any(c != "-" for c in cells):
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _span(values, fmt: str) -> str:
    vals = [v for v in values if not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return "-"
    lo, hi = min(vals), max(vals)
    return fmt.format(lo) if lo == hi else f"{fmt.format(lo)}-{fmt.format(hi)}"


def _range(seeds: list[dict], key: str, fmt: str) -> str:
    values = [s[key] for s in seeds]
    if isinstance(values[0], bool):
        return "/".join(sorted({str(v) for v in values}))
    return _span(values, fmt)


def plot(results: dict, out_path) -> None:
    """Fixation-duration and shift-amplitude histograms and the main-sequence scatter,
    synthetic over real, one row per model (needs matplotlib: ``pip install '.[plots]'``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    fig, axes = plt.subplots(len(names), 3, figsize=(13, 3.6 * len(names)), squeeze=False)
    for row, n in zip(axes, names):
        r = results[n]
        synth_d = np.concatenate([s["durations_s"] for s in r["seeds"]])
        synth_s = np.concatenate([s["shifts_deg"] for s in r["seeds"]])
        bins = np.geomspace(0.06, 5.0, 40)
        row[0].hist(r["real"]["durations_s"], bins=bins, density=True, alpha=0.5, label=f"real {r['label']}")
        row[0].hist(synth_d, bins=bins, density=True, histtype="step", lw=2, label=n)
        row[0].set_xscale("log")
        row[0].set_xlabel("fixation duration (s)")
        row[0].legend()
        sb = np.linspace(0, 25, 51)
        row[1].hist(r["real"]["shifts_deg"], bins=sb, density=True, alpha=0.5, label=f"real {r['label']}")
        row[1].hist(synth_s, bins=sb, density=True, histtype="step", lw=2, label=n)
        row[1].set_xlabel("fixation-to-fixation shift (deg)")
        row[1].legend()
        for j, s in enumerate(r["seeds"]):
            k = s.get("kinematics")
            if k is not None:
                row[2].scatter(k["amplitude_deg"], k["peak_velocity"], s=3, alpha=0.3,
                               color="tab:orange", label=n if j == 0 else None)
        rk = r.get("real_kinematics")
        if rk:
            row[2].scatter(rk["amplitude_deg"], rk["peak_velocity"], s=5, alpha=0.6,
                           color="tab:blue", label="real 1 kHz recordings")
        a = np.linspace(0.1, 30, 100)
        row[2].plot(a, 575 * (1 - np.exp(-a / 7.8)), "k--", lw=1,
                    label="literature 575 (1 - e^(-A/7.8))")
        row[2].set_xlabel("saccade amplitude (deg)")
        row[2].set_ylabel("peak velocity (deg/s)")
        row[2].set_title(f"{n}: main sequence")
        row[2].legend()
    fig.tight_layout()
    out_path = Path(out_path)
    tmp = out_path.with_name(f".{out_path.name}.tmp")
    try:
        fig.savefig(tmp, dpi=90, format="png")
        tmp.replace(out_path)  # never a half-written picture
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
