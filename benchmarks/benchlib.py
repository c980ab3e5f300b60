"""What the benchmarks share: timed child processes with their peak memory, alternating runs
(a shared machine slows both sides alike), rows with medians and ranges, the table, and the
growth exponent of a scaling series.

Every bench_*.py and run_all.py imports this module from the same folder.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import sysconfig
import time
from pathlib import Path


# Every child runs from bytecode, as an installed package does (pip compiles a wheel's
# modules at install): a shell with PYTHONDONTWRITEBYTECODE set (this machine's) would make
# each usdgaze process compile its ~100 modules again, 40-50 ms no user pays. The cache goes
# to a folder of its own, never into the source tree; the first round fills it.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
os.environ.setdefault("PYTHONPYCACHEPREFIX", os.path.join(
    os.environ.get("TMPDIR", "/tmp"), f"usdgaze-bench-pycache-{os.getuid()}"))


def usdgaze_script() -> str:
    return str(Path(sysconfig.get_path("scripts")) / "usdgaze")


# Runs argv[1:] with stdout discarded and prints its wall seconds, peak resident KiB and exit
# code. A child's peak from wait4 counts the memory of the process it was forked from (exec
# records the old address space's high-water mark), so the benchmark, with pxr and data
# loaded, spawns through this small process instead of directly.
_LAUNCH = """
import os, sys, time
null = os.open(os.devnull, os.O_WRONLY)
t0 = time.perf_counter()
pid = os.posix_spawnp(sys.argv[1], sys.argv[1:], os.environ,
                      file_actions=[(os.POSIX_SPAWN_DUP2, null, 1)])
_, status, usage = os.wait4(pid, 0)
print(time.perf_counter() - t0, usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def run_child(cmd) -> tuple[float, float]:
    """Run ``cmd`` (stdout discarded); its wall seconds and peak resident memory in MiB: the
    larger of its own and that of its waited-for descendants (a batch's workers)."""
    out = subprocess.run([sys.executable, "-S", "-c", _LAUNCH, *map(str, cmd)], check=True,
                         stdout=subprocess.PIPE, text=True).stdout.split()
    seconds, peak_kib, code = float(out[-3]), int(out[-2]), int(out[-1])
    if code:
        raise subprocess.CalledProcessError(code, cmd)
    return seconds, peak_kib / 1024.0


class Child:
    """A command to time as a whole process; remembers the largest peak memory it saw."""

    def __init__(self, cmd):
        self.cmd = list(cmd)
        self.peak_mib = 0.0

    def __call__(self) -> float:
        seconds, peak = run_child(self.cmd)
        self.peak_mib = max(self.peak_mib, peak)
        return seconds


def alternate(repeat: int, *fns) -> list[list[float]]:
    """Seconds of every ``fn``, called in turn for ``repeat`` rounds (one list per fn). A fn
    that returns a number (a :class:`Child`) gives its own time, the launcher's excluded."""
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for fn, out in zip(fns, times):
            t0 = time.perf_counter()
            own = fn()
            out.append(own if isinstance(own, float) else time.perf_counter() - t0)
    return times


def meets(value: float, target: str) -> bool:
    """``target`` is ">= X" or "<= X" (a unit after X is ignored)."""
    op, number = target.split()[:2]
    return value >= float(number) if op == ">=" else value <= float(number)


def row(stage: str, work: str, ours: list[float], floor: str, floors: list[float],
        target: str, peak_mib: float | None = None, **extra) -> dict:
    """One result. Ratios pair the runs of a round: for a ">=" target the floor's time over
    ours (a throughput ratio, higher is better), for "<=" ours over the floor's."""
    if target.startswith(">="):
        ratios = [f / o for o, f in zip(ours, floors)]
    else:
        ratios = [o / f for o, f in zip(ours, floors)]
    ratio = statistics.median(ratios)
    out = {"stage": stage, "work": work,
           "usdgaze_s": statistics.median(ours), "usdgaze_range": [min(ours), max(ours)],
           "floor": floor, "floor_s": statistics.median(floors),
           "floor_range": [min(floors), max(floors)],
           "ratio": ratio, "ratio_range": [min(ratios), max(ratios)], "runs": len(ratios),
           "usdgaze_runs": list(ours), "floor_runs": list(floors),
           "target": target, "meets": meets(ratio, target), "peak_mib": peak_mib}
    out.update(extra)
    return out


def value_row(stage: str, work: str, value: float, target: str, **extra) -> dict:
    """A result that is one number against its target (peak memory, a growth exponent)."""
    out = {"stage": stage, "work": work, "usdgaze_s": None, "floor": "", "floor_s": None,
           "ratio": value, "target": target, "meets": meets(value, target), "peak_mib": None}
    out.update(extra)
    return out


def growth_exponent(sizes, times) -> float:
    """Least-squares slope of log(time) against log(size): 1 is linear growth."""
    xs = [math.log(s) for s in sizes]
    ys = [math.log(t) for t in times]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    return (sum((x - mx) * (y - my) for x, y in zip(xs, ys))
            / sum((x - mx) ** 2 for x in xs))


def _seconds(v) -> str:
    return "" if v is None else f"{v:.3f}"


def print_table(rows: list[dict]) -> None:
    head = (f"{'stage':<26} {'work':<34} {'usdgaze s':>9} {'floor':<30} {'floor s':>8} "
            f"{'ratio':>6} {'(range)':<11} {'target':<11} {'meets':<5} {'peak MiB':>8}")
    print(head)
    print("-" * len(head))
    for r in rows:
        spread = (f"{r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f}"
                  if r.get("ratio_range") and r.get("runs", 1) > 1 else "")
        peak = "" if r.get("peak_mib") is None else f"{r['peak_mib']:.0f}"
        if r.get("memory_meets") is False:
            peak += " (over)"
        print(f"{r['stage']:<26} {r['work'][:34]:<34} {_seconds(r['usdgaze_s']):>9} "
              f"{r['floor'][:30]:<30} {_seconds(r['floor_s']):>8} {r['ratio']:6.2f} "
              f"{spread:<11} {r['target']:<11} {'yes' if r['meets'] else 'NO':<5} {peak:>8}")
