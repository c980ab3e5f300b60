"""An outsider's check of written gaze layers: pxr and numpy only, no usdgaze import.

    python docs/figures/outsider_check.py LAYER.usdc [LAYER ...] [--frames] [--saccades]
        [--aversions] [--microsaccades] [--min-fixation-ms MS]

For each layer: the cyclopean gaze (mean of both eyes' usdgaze:yaw / usdgaze:pitch) at every
time sample (or, with --frames, at whole frames only, as a viewer or a frame-based tool
sees it), a sample lost while either eye's usdgaze:blink >= 0.5, I-VT at 30 deg/s,
fixations merged across gaps < 75 ms whose centres lie < 0.5 deg apart, kept from 60 ms
(issue 15's detector; --min-fixation-ms 105.5 matches the real lists' 10-sample floor);
then fixations per minute of tracked time, the median fixation and the share of fixation
time in fixations longer than 1 s (the way the conversation fixation lists were made; issue
15's table). With --saccades, the saccades as the layer plays them (I-VT 30 deg/s, the speed
of straight lines between samples, as a DCC interpolates): their rate, the main sequence
fitted to them and the peak speed of 4 deg saccades. With --aversions, the partner taken as
the median fixation centre (all the real lists allow): the share of fixation time within 2
deg of it, aversions (runs of fixations beyond 2 deg) per minute, and how often the next
aversion's direction (its time-weighted mean offset) lies in the same 45 deg sector as the
last one's (sectors centred on 0, 45, ... deg). With --microsaccades, the layer played as a
DCC plays it (straight lines between samples) at 1 kHz, and Engbert & Kliegl's (2003)
detector inside its fixations (as above): five-sample velocities beyond 6 median-based SDs per
axis for at least 6 ms, under 1 deg, not touching a fixation's ends, 150 ms either side of a
lost sample left out; microsaccades per second of that fixation time. It knows nothing of how the layer was made, on purpose: it is the yardstick
usdgaze's own detector (usdgaze/analysis/realism.py) is checked against.
"""

from __future__ import annotations

import sys

import numpy as np
from pxr import Sdf, Usd

IVT = 30.0
MERGE_GAP_S, MERGE_DEG, MIN_FIX_S = 0.075, 0.5, 0.060


def _direction(yaw, pitch):
    y, p = np.radians(yaw), np.radians(pitch)
    return np.stack([np.sin(y) * np.cos(p), np.sin(p), np.cos(y) * np.cos(p)])


def _angle(a, b):
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b, axis=0), axis=0),
                                 np.sum(a * b, axis=0)))


def read(path, frames_only=False):
    stage = Usd.Stage.Open(str(path))
    eyes = [p for p in stage.Traverse() if p.HasAttribute("usdgaze:yaw")]
    if len(eyes) < 2:
        raise SystemExit(f"{path}: no two eye prims with usdgaze:yaw")
    times = np.asarray(eyes[0].GetAttribute("usdgaze:yaw").GetTimeSamples(), dtype=float)
    if frames_only:
        times = times[times == np.round(times)]

    def channel(eye, name):
        attr = eye.GetAttribute(name)
        return np.asarray([attr.Get(float(t)) for t in times], dtype=float)

    yaw = np.mean([channel(e, "usdgaze:yaw") for e in eyes[:2]], axis=0)
    pitch = np.mean([channel(e, "usdgaze:pitch") for e in eyes[:2]], axis=0)
    blink = np.max([channel(e, "usdgaze:blink") for e in eyes[:2]], axis=0)
    return times / stage.GetTimeCodesPerSecond(), yaw, pitch, blink >= 0.5


def fixations(t, yaw, pitch, lost, min_fix_s=MIN_FIX_S):
    d = _direction(yaw, pitch)
    dt = np.diff(t)
    speed = _angle(d[:, :-1], d[:, 1:]) / np.where(dt > 0, dt, np.inf)
    slow = (speed < IVT) & ~lost[:-1] & ~lost[1:] & (dt > 0)
    out = []  # [start, end, sum w*yaw, sum w*pitch, sum w]
    i = 0
    n = slow.size
    while i < n:
        if not slow[i]:
            i += 1
            continue
        j = i
        while j < n and slow[j]:
            j += 1
        w = dt[i:j]
        out.append([t[i], t[j], float(np.sum(w * 0.5 * (yaw[i:j] + yaw[i + 1:j + 1]))),
                    float(np.sum(w * 0.5 * (pitch[i:j] + pitch[i + 1:j + 1]))), float(w.sum())])
        i = j
    merged = []
    for f in out:
        if merged:
            p = merged[-1]
            a = _direction(np.array([p[2] / p[4]]), np.array([p[3] / p[4]]))
            b = _direction(np.array([f[2] / f[4]]), np.array([f[3] / f[4]]))
            if f[0] - p[1] < MERGE_GAP_S and float(_angle(a, b)[0]) < MERGE_DEG:
                p[1] = f[1]
                for k in (2, 3, 4):
                    p[k] += f[k]
                continue
        merged.append(list(f))
    kept = [m for m in merged if m[1] - m[0] >= min_fix_s]
    dur = np.asarray([m[1] - m[0] for m in kept])
    tracked = float(np.sum(dt * (~lost[:-1] & ~lost[1:])))
    centres = np.asarray([(m[2] / m[4], m[3] / m[4]) for m in kept]).reshape(-1, 2)
    spans = np.asarray([(m[0], m[1]) for m in kept]).reshape(-1, 2)
    return dur, tracked, centres, spans


def aversions(dur, centres):
    """(share of fixation time within 2 deg of the median centre, aversions, the share of
    successive aversions in the same 45 deg sector)."""
    off = centres - np.median(centres, axis=0)
    far = np.hypot(off[:, 0], off[:, 1]) >= 2.0
    sectors, k = [], 0
    while k < far.size:
        if not far[k]:
            k += 1
            continue
        j = k
        while j < far.size and far[j]:
            j += 1
        w = dur[k:j]
        dx, dy = np.sum(w * off[k:j, 0]), np.sum(w * off[k:j, 1])
        sectors.append(int(np.floor((np.degrees(np.arctan2(dy, dx)) % 360.0 + 22.5) / 45.0)) % 8)
        k = j
    same = [a == b for a, b in zip(sectors[:-1], sectors[1:])]
    near = float(dur[~far].sum() / dur.sum()) if dur.size else float("nan")
    return near, len(sectors), float(np.mean(same)) if same else float("nan")


def saccades(t, yaw, pitch, lost):
    """I-VT saccades as the layer plays them (straight lines between its samples, as a DCC
    interpolates): amplitude (deg), peak speed of those lines (deg/s), duration (s)."""
    d = _direction(yaw, pitch)
    dt = np.diff(t)
    speed = _angle(d[:, :-1], d[:, 1:]) / np.where(dt > 0, dt, np.inf)
    fast = (speed > IVT) & ~lost[:-1] & ~lost[1:]
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    amp = _angle(d[:, starts], d[:, ends])
    peak = np.array([speed[a:b].max() for a, b in zip(starts, ends)])
    return amp, peak, t[ends] - t[starts]


def microsaccades(t, yaw, pitch, lost, spans, rate_hz=1000.0):
    """(microsaccades, seconds of fixation they were looked for in) inside the fixations
    ``spans`` (start, end s), on the layer played as straight lines between its samples at
    ``rate_hz``."""
    u = np.arange(t[0], t[-1], 1.0 / rate_hz)
    x, y = np.interp(u, t, yaw), np.interp(u, t, pitch)
    gone = np.interp(u, t, lost.astype(float)) > 0.0
    k = int(round(0.15 * rate_hz))  # 150 ms either side of a lost sample
    edges = np.diff(np.concatenate([[0], gone.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        gone[max(a - k, 0):b + k] = True
    d = _direction(x, y)
    inside = np.zeros(u.size, dtype=bool)
    for a, b in zip(np.searchsorted(u, spans[:, 0]), np.searchsorted(u, spans[:, 1])):
        inside[a:b] = True
    inside &= ~gone
    inside[:2] = inside[-2:] = False
    v = np.zeros((2, u.size))
    for axis, c in enumerate((x, y)):
        v[axis, 2:-2] = (c[4:] + c[3:-1] - c[1:-3] - c[:-4]) * rate_hz / 6.0
    vi = v[:, inside]
    eta = 6.0 * np.sqrt(np.maximum(np.median(vi**2, axis=1) - np.median(vi, axis=1) ** 2, 1e-12))
    fast = ((v[0] / eta[0]) ** 2 + (v[1] / eta[1]) ** 2 > 1.0) & inside
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    count = 0
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        if (b - a) / rate_hz < 0.006 or not (inside[a - 1] and inside[b]):
            continue
        if float(_angle(d[:, a:a + 1], d[:, b - 1:b])[0]) < 1.0:
            count += 1
    return count, float(inside.sum() / rate_hz)


def main_sequence(amp, peak, dur):
    """V and C of peak = V (1 - exp(-A / C)) on saccades >= 2 deg (grid least squares), the
    duration line over 2-20 deg (ms/deg, ms), and the median peak of 3.5-4.5 deg saccades."""
    big = amp >= 2.0
    v_grid, c_grid = np.arange(300.0, 900.0, 5.0), np.arange(2.0, 20.0, 0.25)
    err = [[np.sum((peak[big] - v * (1 - np.exp(-amp[big] / c))) ** 2) for c in c_grid]
           for v in v_grid]
    i, j = np.unravel_index(np.argmin(err), (v_grid.size, c_grid.size))
    line = (amp >= 2.0) & (amp <= 20.0)
    slope, intercept = np.polyfit(amp[line], 1000.0 * dur[line], 1)
    at4 = peak[(amp > 3.5) & (amp < 4.5)]
    return v_grid[i], c_grid[j], slope, intercept, float(np.median(at4)) if at4.size else np.nan


def main(argv):
    frames_only = "--frames" in argv
    with_saccades = "--saccades" in argv
    with_aversions = "--aversions" in argv
    with_micro = "--microsaccades" in argv
    min_fix_s, rest = MIN_FIX_S, []
    args = iter(argv)
    for a in args:
        if a == "--min-fixation-ms":
            try:
                min_fix_s = float(next(args)) / 1000.0
            except (StopIteration, ValueError):
                print("--min-fixation-ms: give a duration in ms", file=sys.stderr)
                return 2
        else:
            rest.append(a)
    paths = [a for a in rest if a not in ("--frames", "--saccades", "--aversions",
                                          "--microsaccades")]
    if not paths:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    Sdf.Layer  # noqa: B018 (pxr is the only USD reader used)
    for path in paths:
        samples = read(path, frames_only)
        dur, tracked, centres, spans = fixations(*samples, min_fix_s)
        long_share = float(dur[dur > 1.0].sum() / dur.sum()) if dur.size else float("nan")
        print(f"{path}: {dur.size} fixations, {60.0 * dur.size / tracked:.0f} per minute of "
              f"tracked time, median {1000 * np.median(dur):.0f} ms, share of fixation time "
              f"in fixations > 1 s {long_share:.3f}")
        if with_aversions:
            near, count, same = aversions(dur, centres)
            print(f"{path}: fixation time within 2 deg of the median centre {near:.3f}, "
                  f"{60.0 * count / tracked:.1f} aversions per minute, next aversion in the "
                  f"same 45 deg sector {same:.3f}")
        if with_micro:
            count, seconds = microsaccades(*samples, spans)
            print(f"{path}: {count} microsaccades in {seconds:.0f} s of fixation, "
                  f"{count / seconds:.2f} per second")
        if with_saccades:
            amp, peak, sdur = saccades(*samples)
            v, c, slope, intercept, at4 = main_sequence(amp, peak, sdur)
            minutes = tracked / 60.0
            print(f"{path}: {amp.size} saccades ({np.sum(amp >= 2) / minutes:.0f} per minute "
                  f">= 2 deg), main sequence V {v:.0f} deg/s C {c:.2f} deg, duration "
                  f"{slope:.2f} ms/deg + {intercept:.1f} ms, peak of 4 deg saccades {at4:.0f} "
                  f"deg/s, largest peak {peak.max():.0f} deg/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
