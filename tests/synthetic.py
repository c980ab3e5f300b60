"""Synthetic recordings that the fitting accepts (fixations, aversions, a blink now and then)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def a_fittable_recording(path: Path, seed: int = 4, seconds: float = 120.0) -> Path:
    """A generic CSV at 60 Hz: fixations of 0.6-2 s, aversions of 0.4-1.2 s, some blinks."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / 60)
    x = np.zeros_like(t)
    y = np.zeros_like(t)
    valid = np.ones(t.size, dtype=int)
    k = 0
    while k < t.size:
        k += int(rng.uniform(36, 120))
        n = int(rng.uniform(24, 72))
        x[k:k + n] = rng.uniform(3, 10) * rng.choice([-1, 1])
        y[k:k + n] = rng.uniform(-5, 5)
        if rng.random() < 0.3:
            valid[k + n:k + n + 9] = 0
        k += n + 9
    rows = "\n".join(f"{a:.5f},{b:.3f},{c:.3f},{v}" for a, b, c, v in zip(t, x, y, valid))
    path.write_text("t,x,y,valid\n" + rows + "\n")
    return path


def a_fast_tracker_recording(path: Path, rate: float, seed: int = 6, seconds: float = 60.0,
                             pixels: bool = False, blink_every_s: float = 4.0) -> Path:
    """Free viewing at a fast tracker's rate: fixations of 0.2-0.6 s with 0.02 deg noise,
    saccades of 3-12 deg on the main sequence (at 300 Hz the shortest last 3 samples), a
    blink (120 ms lost) every ``blink_every_s``. ``pixels``: a pixel CSV (1920 x 1080,
    533 x 301 mm, 565 mm) whose lost samples are coded as EyeLink exports do: x = y = 0,
    pupil 0; otherwise the generic CSV with NaN and valid 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / rate)
    x = np.zeros(t.size)
    y = np.zeros(t.size)
    pos = np.zeros(2)
    k = int(rng.uniform(0.2, 0.6) * rate)
    while k < t.size:
        amp = rng.uniform(3, 12)
        angle = rng.uniform(0, 2 * np.pi)
        target = np.clip(pos + amp * np.array([np.cos(angle), np.sin(angle)]), -12, 12)
        n = max(3, int(round((0.021 + 0.0022 * amp) * rate)))
        s = np.linspace(0, 1, n + 1)[1:]
        ramp = 10 * s**3 - 15 * s**4 + 6 * s**5
        seg = slice(k, min(k + n, t.size))
        x[seg] = (pos[0] + (target[0] - pos[0]) * ramp)[: seg.stop - seg.start]
        y[seg] = (pos[1] + (target[1] - pos[1]) * ramp)[: seg.stop - seg.start]
        pos = target
        k += n
        hold = int(rng.uniform(0.2, 0.6) * rate)
        x[k:k + hold], y[k:k + hold] = pos
        k += hold
    x += rng.normal(0, 0.02, t.size)
    y += rng.normal(0, 0.02, t.size)
    valid = np.ones(t.size, bool)
    for b0 in np.arange(blink_every_s / 2, seconds - 0.5, blink_every_s):
        valid[(t >= b0) & (t < b0 + 0.12)] = False
    pupil = np.where(valid, 1000.0, 0.0)
    if pixels:
        mm = 565 * np.tan(np.radians(x)), 565 * np.tan(np.radians(y)) / np.cos(np.radians(x))
        px = np.where(valid, mm[0] * 1920 / 533 + 960, 0.0)
        py = np.where(valid, 540 - mm[1] * 1080 / 301, 0.0)
        rows = "\n".join(f"{a:.5f},{b:.3f},{c:.3f},{p:.0f}" for a, b, c, p in zip(t, px, py, pupil))
        path.write_text("t,x_px,y_px,pupil\n" + rows + "\n")
    else:
        rows = "\n".join(f"{a:.5f},{b:.4f},{c:.4f},{int(v)}" if v else f"{a:.5f},,,0"
                         for a, b, c, v in zip(t, x, y, valid))
        path.write_text("t,x,y,valid\n" + rows + "\n")
    return path
