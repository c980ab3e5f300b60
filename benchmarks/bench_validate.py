"""How fast `usdgaze validate` checks a layer, against opening it and reading its samples.

A 2,400-frame, two-eye gaze layer (.usdc) is validated in-process as the command does it
(usdgaze's rules on the layer read in bulk through Sdf, then USD's own validators on the
stage) and compared with the floor: opening the layer and reading every sample of the eye
attributes, one Sdf GetInfo call each. Target: <= 3x.

usage: python benchmarks/bench_validate.py [--frames N] [--repeat N] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from pxr import Sdf

from usdgaze.generate import generate_to_file
from usdgaze.model.builtin import load_builtin
from usdgaze.shot import FrameRate, ShotSpec
from usdgaze.validate.data import read_gaze
from usdgaze.validate.rules import apply_rules

ATTRIBUTES = ("usdgaze:yaw", "usdgaze:pitch", "usdgaze:blink", "usdgaze:state",
              "usdgaze:side", "xformOp:rotateXYZ")


def floor(path: Path) -> int:
    """Open the layer and read every sample of the eyes' attributes, one GetInfo each."""
    layer = Sdf.Layer.OpenAsAnonymous(str(path))
    n = 0
    for eye in ("/Character/Head/Eye_L", "/Character/Head/Eye_R"):
        for name in ATTRIBUTES:
            spec = layer.GetAttributeAtPath(f"{eye}.{name}")
            if spec is not None and spec.HasInfo("timeSamples"):
                n += len(spec.GetInfo("timeSamples"))
    return n


def ours(path: Path) -> int:
    """What `usdgaze validate PATH` does: usdgaze's rules on the bulk-read layer, then USD's
    own validators on the opened stage."""
    from pxr import Usd

    from usdgaze.validate.usd_validators import usd_builtin_findings

    findings = apply_rules(read_gaze(path))
    findings += usd_builtin_findings(Usd.Stage.Open(str(path)))
    return len(findings)


def best(repeat, fn, *args) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2400)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.usdc"
        spec = ShotSpec(shot="bench", character="Character", seed=1, emotion="happy",
                        model=load_builtin("happy"), frame_start=1001,
                        frame_end=1000 + args.frames, fps=FrameRate.parse("24"))
        generate_to_file(spec, path)
        samples = floor(path)
        assert ours(path) == 0, "the benchmark layer should validate clean"
        t_floor = best(args.repeat, floor, path)
        t_ours = best(args.repeat, ours, path)
    row = {"stage": "validate", "work": f"{args.frames} frames, {samples} samples",
           "usdgaze_s": t_ours, "floor": "open + read all samples (Sdf)", "floor_s": t_floor,
           "ratio": t_ours / t_floor, "target": "<= 3", "meets": t_ours / t_floor <= 3.0}
    print(f"{'stage':<9} {'work':<28} {'usdgaze s':>9} {'floor s':>8} {'ratio':>6} target meets")
    print(f"{row['stage']:<9} {row['work']:<28} {t_ours:9.4f} {t_floor:8.4f} {row['ratio']:6.2f} "
          f"{row['target']:>6} {'yes' if row['meets'] else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps([row], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
