"""How fast `usdgaze generate` writes, against floors measured in the same run.

Prints three ratios (see the README for the figures):

* write throughput of the writer against the bare Sdf floor: the same samples written with
  ``Sdf.Layer.SetTimeSample`` inside one ``Sdf.ChangeBlock`` (target >= 0.8x);
* the same against ``Usd.Attribute.Set`` per sample, the naive API (target >= 3x);
* a 240-frame shot's whole ``usdgaze generate`` process against
  ``python -c "from pxr import Usd, Sdf; import numpy"`` (target <= 1.5x).

usage: python benchmarks/bench_generate.py [--frames N] [--repeat N] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from pxr import Sdf, Usd

from usdgaze.generate import shot_channels
from usdgaze.model.builtin import load_builtin
from usdgaze.shot import FrameRate, ShotSpec, synthesize_shot
from usdgaze.usd import writer
from usdgaze.usd.contract import FLOAT_CHANNELS, STATE


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def the_samples(frames: int):
    spec = ShotSpec(shot="bench", character="Character", seed=1, emotion="happy",
                    model=load_builtin("happy"), frame_start=1001, frame_end=1000 + frames,
                    fps=FrameRate.parse("24"))
    result = synthesize_shot(spec)
    return shot_channels(result)


def writer_run(eyes) -> None:
    timing = writer.LayerTiming(1001, 1000 + len(eyes[0][FLOAT_CHANNELS[0]][0]), 24.0)
    writer.build_default_layer("Character", eyes, {"bench": 1}, timing)


def triples(eyes):
    """(attribute, type, [(time, value), ...]) for every channel the writer writes."""
    out = []
    for i, eye in enumerate(eyes):
        times = eye[FLOAT_CHANNELS[0]][0].tolist()
        for name in FLOAT_CHANNELS:
            out.append((f"/E{i}.{name}", Sdf.ValueTypeNames.Float,
                        list(zip(times, eye[name][1].tolist()))))
        yaw, pitch = eye[FLOAT_CHANNELS[0]][1].tolist(), eye[FLOAT_CHANNELS[1]][1].tolist()
        out.append((f"/E{i}.xformOp:rotateXYZ", Sdf.ValueTypeNames.Float3,
                    [(t, (-p, y, 0.0)) for t, y, p in zip(times, yaw, pitch)]))
        st_times, tokens = eye[STATE]
        out.append((f"/E{i}.{STATE}", Sdf.ValueTypeNames.Token,
                    list(zip(st_times.tolist(), tokens))))
    return out


def sdf_floor(samples) -> None:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with Sdf.ChangeBlock():
        specs = []
        for attr_path, type_name, values in samples:
            path = Sdf.Path(attr_path)
            prim = Sdf.CreatePrimInLayer(layer, path.GetPrimPath())
            prim.specifier = Sdf.SpecifierDef
            spec = Sdf.AttributeSpec(prim, path.name, type_name)
            specs.append((spec.path, values))
        for path, values in specs:
            for t, v in values:
                layer.SetTimeSample(path, t, v)


def usd_set_naive(samples) -> None:
    stage = Usd.Stage.CreateInMemory()
    for attr_path, type_name, values in samples:
        path = Sdf.Path(attr_path)
        prim = stage.DefinePrim(path.GetPrimPath())
        attr = prim.CreateAttribute(path.name, type_name)
        for t, v in values:
            attr.Set(v, t)


def whole_process(frames: int, repeat: int) -> tuple[float, float]:
    script = Path(sysconfig.get_path("scripts")) / "usdgaze"
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sh010_gaze.usda")
        gen = [str(script), "generate", "--emotion", "sad", "--seed", "7",
               "--frames", f"1001-{1000 + frames}", "--fps", "24", "-o", out, "--quiet"]
        floor = [sys.executable, "-c", "from pxr import Usd, Sdf; import numpy"]
        subprocess.run(gen, check=True)  # warm the file cache once
        subprocess.run(floor, check=True)
        # Interleave the two so a busy machine slows both alike; medians of many runs.
        gen_times, floor_times = [], []
        for _ in range(max(repeat, 9)):
            for cmd, times in ((gen, gen_times), (floor, floor_times)):
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True)
                times.append(time.perf_counter() - t0)
    return statistics.median(gen_times), statistics.median(floor_times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24000, help="long-shot length for writes")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)

    eyes = the_samples(args.frames)
    samples = triples(eyes)
    n = sum(len(values) for _, _, values in samples)
    t_writer = best_of(args.repeat, lambda: writer_run(eyes))
    t_floor = best_of(args.repeat, lambda: sdf_floor(samples))
    t_naive = best_of(max(1, args.repeat // 2), lambda: usd_set_naive(samples))
    t_gen, t_import = whole_process(240, args.repeat)

    rows = [
        {"stage": "generate write", "work": f"{args.frames} frames, {n} samples",
         "usdgaze_s": t_writer, "floor": "Sdf SetTimeSample", "floor_s": t_floor,
         "ratio": t_floor / t_writer, "target": ">= 0.8", "meets": t_floor / t_writer >= 0.8},
        {"stage": "generate write", "work": f"{args.frames} frames, {n} samples",
         "usdgaze_s": t_writer, "floor": "Usd.Attribute.Set", "floor_s": t_naive,
         "ratio": t_naive / t_writer, "target": ">= 3", "meets": t_naive / t_writer >= 3.0},
        {"stage": "generate process", "work": "240 frames",
         "usdgaze_s": t_gen, "floor": "import pxr + numpy", "floor_s": t_import,
         "ratio": t_gen / t_import, "target": "<= 1.5", "meets": t_gen / t_import <= 1.5},
    ]
    print(f"{'stage':<17} {'work':<28} {'usdgaze s':>9} {'floor':<19} {'floor s':>8} "
          f"{'ratio':>6} {'target':>7} meets")
    for r in rows:
        print(f"{r['stage']:<17} {r['work']:<28} {r['usdgaze_s']:9.3f} {r['floor']:<19} "
              f"{r['floor_s']:8.3f} {r['ratio']:6.2f} {r['target']:>7} {'yes' if r['meets'] else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
