"""Regenerate the README figures from real gaze layers written by `usdgaze generate`.

usage: python docs/figures/make_figures.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from usdgaze.cli import main
from usdgaze.render.plot import plot_gaze_layer

HERE = Path(__file__).resolve().parent


def run() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for emotion in ("sad", "happy"):
            layer = Path(tmp) / f"sh010_{emotion}.usda"
            code = main(["generate", "--emotion", emotion, "--seed", "7", "--frames",
                         "1001-1240", "--fps", "24", "-o", str(layer), "--shot", "sh010_gaze",
                         "--quiet"])
            assert code == 0
            plot_gaze_layer(layer, HERE / f"sh010_{emotion}_curves.png")
            print(HERE / f"sh010_{emotion}_curves.png")


if __name__ == "__main__":
    run()
