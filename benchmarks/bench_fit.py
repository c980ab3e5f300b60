"""How fast `usdgaze fit` reads and fits an hour of 1000 Hz recording, against loadtxt.

Writes one hour of generic CSV (t,x,y,valid at 1000 Hz, synthesized from the built-in
talking model so it holds real-looking saccades and blinks), then times, as whole
processes, ``usdgaze fit`` on it and ``python -c "numpy.loadtxt(...)"`` of the same file.
Target: fit <= 1.5x loadtxt.

usage: python benchmarks/bench_fit.py [--minutes N] [--repeat N] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np


def write_recording(path: Path, minutes: float) -> int:
    from usdgaze.analysis.evaluate import motion_recording
    from usdgaze.model.builtin import load_builtin

    rec = motion_recording(load_builtin("talking"), minutes / 60.0, seed=5, rate_hz=1000.0)
    x = np.where(rec.valid, rec.x, np.nan)
    y = np.where(rec.valid, rec.y, np.nan)
    table = np.column_stack([rec.t, x, y, rec.valid.astype(float)])
    np.savetxt(path, table, fmt=["%.4f", "%.4f", "%.4f", "%d"], delimiter=",",
               header="t,x,y,valid", comments="")
    return rec.t.size


def timed(cmd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)
    script = Path(sysconfig.get_path("scripts")) / "usdgaze"
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "hour.csv"
        n = write_recording(rec, args.minutes)
        fit = [str(script), "fit", str(rec), "--emotion", "bench", "-o", str(Path(tmp) / "m.json")]
        floor = [sys.executable, "-c",
                 f"import numpy; numpy.loadtxt({str(rec)!r}, delimiter=',', skiprows=1)"]
        fit_times, floor_times = [], []
        for _ in range(args.repeat):  # interleaved, so a busy machine slows both alike
            fit_times.append(timed(fit))
            floor_times.append(timed(floor))
    t_fit, t_floor = statistics.median(fit_times), statistics.median(floor_times)
    row = {"stage": "fit", "work": f"{args.minutes:g} min at 1000 Hz ({n} samples)",
           "usdgaze_s": t_fit, "floor": "numpy.loadtxt (whole process)", "floor_s": t_floor,
           "ratio": t_fit / t_floor, "target": "<= 1.5", "meets": t_fit / t_floor <= 1.5}
    print(f"{'stage':<6} {'work':<36} {'usdgaze s':>9} {'floor s':>8} {'ratio':>6} target meets")
    print(f"{row['stage']:<6} {row['work']:<36} {t_fit:9.2f} {t_floor:8.2f} {row['ratio']:6.2f} "
          f"{row['target']:>6} {'yes' if row['meets'] else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps([row], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
