"""Curve plots of a gaze layer (yaw, pitch, blink over time, with state bands).

Drawn with numpy and labelled with OpenImageIO's ``render_text`` so the plot needs no
plotting library; the samples come from the written layer, never from memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from usdgaze.provenance import recorded

BACKGROUND = (1.0, 1.0, 1.0)
AXIS = (0.35, 0.35, 0.35)
GRID = (0.88, 0.88, 0.88)
TEXT = (0.1, 0.1, 0.1)
LEFT_EYE, RIGHT_EYE = (0.80, 0.25, 0.15), (0.15, 0.35, 0.80)
STATE_COLOURS = {"saccade": (1.0, 0.90, 0.75), "fixation": (0.86, 0.95, 0.86),
                 "blink": (0.85, 0.85, 0.85)}


@dataclass(frozen=True)
class Panel:
    title: str
    series: Sequence[tuple[np.ndarray, np.ndarray, tuple[float, float, float]]]  # t, v, rgb
    y_range: tuple[float, float]


def _line(img: np.ndarray, xs: np.ndarray, ys: np.ndarray, colour, width: int = 2) -> None:
    """Draw a polyline by dense sampling of its segments (anti-aliasing is not needed here)."""
    h, w, _ = img.shape
    if xs.size < 2:
        return
    steps = np.maximum(np.ceil(np.hypot(np.diff(xs), np.diff(ys))).astype(int), 1)
    seg = np.repeat(np.arange(xs.size - 1), steps)
    frac = np.concatenate([np.arange(s) / s for s in steps])
    px = xs[seg] + (xs[seg + 1] - xs[seg]) * frac
    py = ys[seg] + (ys[seg + 1] - ys[seg]) * frac
    for dx in range(-(width // 2), width - width // 2):
        for dy in range(-(width // 2), width - width // 2):
            x = np.clip(np.round(px).astype(int) + dx, 0, w - 1)
            y = np.clip(np.round(py).astype(int) + dy, 0, h - 1)
            img[y, x] = colour


def _envelope(xs: np.ndarray, ys: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """At most two points per pixel column (its lowest and highest value): a line of
    millions of samples costs what one of a few thousand does. ``xs`` ascend."""
    if xs.size <= 4 * width:
        return xs, ys
    col = np.clip(np.floor(xs), 0, width - 1).astype(np.int64)
    starts = np.flatnonzero(np.concatenate([[True], col[1:] != col[:-1]]))
    lo = np.minimum.reduceat(ys, starts)
    hi = np.maximum.reduceat(ys, starts)
    return np.repeat(col[starts].astype(float), 2), np.column_stack([lo, hi]).ravel()


def plot_panels(panels: Sequence[Panel], t_range: tuple[float, float],
                bands: Sequence[tuple[float, float, str]] = (), title: str = "",
                x_label: str = "frame", size: tuple[int, int] = (1200, 640)):
    """An OpenImageIO ImageBuf (RGB float) with one panel per row."""
    import OpenImageIO as oiio

    w, h = size
    img = np.empty((h, w, 3), dtype=np.float32)
    img[:] = BACKGROUND
    left, right, top, bottom = 90, 20, 40 if title else 16, 40
    gap = 28
    ph = (h - top - bottom - gap * (len(panels) - 1)) // len(panels)
    t0, t1 = t_range
    span = max(t1 - t0, 1e-9)

    def x_of(t):
        return left + (np.asarray(t, dtype=float) - t0) / span * (w - left - right - 1)

    labels = []
    for i, panel in enumerate(panels):
        y_top = top + i * (ph + gap)
        lo, hi = panel.y_range
        for start, end, state in bands:
            a, b = int(x_of(start)), int(np.ceil(x_of(end)))
            img[y_top : y_top + ph, max(a, left) : min(b, w - right)] = STATE_COLOURS.get(
                state, GRID)
        for frac in (0.0, 0.5, 1.0):
            y = int(y_top + (1 - frac) * (ph - 1))
            img[y, left : w - right] = GRID if frac == 0.5 else AXIS
            labels.append((8, y + 5, f"{lo + frac * (hi - lo):g}", 14))
        img[y_top : y_top + ph, left] = AXIS
        for t, v, colour in panel.series:
            ys = y_top + (1 - (np.asarray(v, dtype=float) - lo) / (hi - lo)) * (ph - 1)
            _line(img, *_envelope(x_of(t), np.clip(ys, y_top, y_top + ph - 1), w), colour)
        labels.append((left + 8, y_top + 18, panel.title, 16))
    for frac in np.linspace(0, 1, 6):
        x = int(x_of(t0 + frac * span))
        labels.append((x - 14, h - bottom + 22, f"{t0 + frac * span:.0f}", 14))
    labels.append((w // 2 - 20, h - 6, x_label, 14))
    if title:
        labels.append((left, 26, title, 18))

    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 3), img)
    del img  # the ImageBuf holds its own copy: one fewer image at the text's peak
    for x, y, text, fontsize in labels:
        oiio.ImageBufAlgo.render_text(buf, int(x), int(y), text, fontsize, "DroidSans", TEXT)
    return buf


def state_bands(times: np.ndarray, tokens: Sequence[str], end: float):
    """(start, end, state) spans from held token samples."""
    times = list(map(float, times)) + [float(end)]
    return [(times[i], times[i + 1], tokens[i]) for i in range(len(tokens))]


def plot_gaze_layer(path: str | Path, out_png: str | Path, title: str | None = None) -> None:
    """Plot a gaze layer's curves (read back from the file) to a PNG."""
    from usdgaze.errors import InputError, WriteError
    from usdgaze.usd.contract import BLINK, PITCH, STATE, YAW
    from usdgaze.usd.gaze_data import read_gaze

    from usdgaze.render.frames import check_layout

    data = read_gaze(path)  # a gaze layer or a composed shot, as the frames were read
    check_layout(data)

    def channels(side):
        eye = data.eye(side)
        if eye is None or any(n not in eye.attributes for n in (YAW, PITCH, BLINK)):
            raise InputError(f"{path}: no {side} eye with yaw, pitch and blink")
        out = {n: (eye.attributes[n].times, eye.attributes[n].values) for n in (YAW, PITCH, BLINK)}
        st = eye.attributes.get(STATE)
        out[STATE] = (st.times, st.values) if st is not None else (np.array([out[YAW][0][0]]),
                                                                    ["fixation"])
        return out

    left, right = channels("left"), channels("right")
    t = left[YAW][0]
    prov = data.provenance or {}
    yaw_all = np.concatenate([left[YAW][1], right[YAW][1]])
    pitch_all = np.concatenate([left[PITCH][1], right[PITCH][1]])
    ylim = max(5.0, float(np.ceil(np.abs(yaw_all).max() / 5) * 5))
    plim = max(5.0, float(np.ceil(np.abs(pitch_all).max() / 5) * 5))
    panels = [
        Panel("yaw (deg)  left eye red, right eye blue", [(t, left[YAW][1], LEFT_EYE),
                                                           (t, right[YAW][1], RIGHT_EYE)],
              (-ylim, ylim)),
        Panel("pitch (deg)", [(t, left[PITCH][1], LEFT_EYE), (t, right[PITCH][1], RIGHT_EYE)],
              (-plim, plim)),
        Panel("blink (0 open, 1 closed)", [(t, left[BLINK][1], AXIS)], (0.0, 1.0)),
    ]
    bands = state_bands(left[STATE][0], left[STATE][1], t[-1])
    if title is None:
        said = {name: recorded(prov, name, default="") for name in
                ("shot", "emotion", "seed", "frame_start", "frame_end", "fps")}
        title = (f"{said['shot']}  {said['emotion']}  seed {said['seed']}"
                 f"  frames {said['frame_start']}-{said['frame_end']} at "
                 f"{said['fps']} fps   bands: aversion orange, fixation green, blink grey")
    buf = plot_panels(panels, (float(t[0]), float(t[-1])), bands, title)
    if not buf.write(str(out_png)):
        raise WriteError(f"{out_png}: cannot write ({buf.geterror() or 'disk full?'})")
