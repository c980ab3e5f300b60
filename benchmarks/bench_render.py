"""How fast `usdgaze render` makes check EXRs, against bare OpenImageIO writes.

Renders N frames of a generated layer in-process (one job), burn-in and EXR writing
included, and compares the rate with writing the same number of precomputed frames of the
same size and channels with OpenImageIO alone (same compression). Target: >= 0.6x.

usage: python benchmarks/bench_render.py [--frames N] [--size WxH] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from usdgaze.generate import generate_to_file
from usdgaze.model.builtin import load_builtin
from usdgaze.render.frames import DATA_CHANNELS, render_layer
from usdgaze.shot import FrameRate, ShotSpec


def bare_writes(folder: Path, n: int, w: int, h: int) -> float:
    """The floor: the same number of EXRs of a precomputed eye image (so they compress like
    real frames), with constant data channels, written by OpenImageIO alone."""
    from usdgaze.render.eyes import EyeRenderer

    frame = np.empty((h, w, 4 + len(DATA_CHANNELS)), dtype=np.float32)
    frame[..., :4] = EyeRenderer(w, h).render({"left": 8, "right": 9}, {"left": -3, "right": -3},
                                              {"left": 0, "right": 0})
    frame[..., 4:] = np.arange(len(DATA_CHANNELS), dtype=np.float32)
    spec = oiio.ImageSpec(w, h, frame.shape[2], oiio.TypeHalf)
    spec.channelnames = ("R", "G", "B", "A", *DATA_CHANNELS)
    spec.channelformats = (oiio.TypeHalf,) * 4 + (oiio.TypeFloat,) * len(DATA_CHANNELS)
    spec.attribute("compression", "zip")
    t0 = time.perf_counter()
    for k in range(n):
        out = oiio.ImageOutput.create(str(folder / f"bare.{k:04d}.exr"))
        out.open(str(folder / f"bare.{k:04d}.exr"), spec)
        out.write_image(frame)
        out.close()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        layer = tmp / "bench.usda"
        generate_to_file(ShotSpec(shot="bench", character="Character", seed=1, emotion="happy",
                                  model=load_builtin("happy"), frame_start=1001,
                                  frame_end=1000 + args.frames, fps=FrameRate.parse("24")), layer)
        render_layer(layer, tmp / "warm", (1001, 1002), size=(w, h))  # imports, fonts
        t0 = time.perf_counter()
        render_layer(layer, tmp / "r", size=(w, h))
        t_render = time.perf_counter() - t0
        (tmp / "bare").mkdir()
        t_bare = bare_writes(tmp / "bare", args.frames, w, h)
    ratio = t_bare / t_render
    row = {"stage": "render", "work": f"{args.frames} frames {w}x{h}", "usdgaze_s": t_render,
           "floor": "bare OpenImageIO EXR writes", "floor_s": t_bare, "ratio": ratio,
           "target": ">= 0.6", "meets": ratio >= 0.6}
    print(f"{'stage':<7} {'work':<22} {'usdgaze s':>9} {'floor s':>8} {'ratio':>6} target meets")
    print(f"render  {row['work']:<22} {t_render:9.2f} {t_bare:8.2f} {ratio:6.2f} {'>= 0.6':>6} "
          f"{'yes' if row['meets'] else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps([row], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
