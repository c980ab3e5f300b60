"""Regenerate the README figures from real gaze layers written by `usdgaze generate`.

usage: python docs/figures/make_figures.py [OUT_DIR]      (default: this folder)

Each figure is what the README's command makes:

* ``sh010_sad_curves.png`` / ``sh010_happy_curves.png``: the curve plot
  (``<shot>.curves.png``) that ``usdgaze render`` writes for
  ``usdgaze generate --emotion sad|happy --seed 7 --frames 1001-1240 --fps 24 -o sh010_gaze.usda``;
* ``sh010_contact.png``: the contact sheet ``usdgaze render sh010_gaze.usda -o renders/``
  writes for the sad layer (960x540 frames; the sheet is rendered from the same samples
  without the frames, usdgaze.render.frames.contact_sheet_of);
* ``emotion_intensity.png``: left-eye curves per emotion and intensity (matplotlib).

tests/test_figures.py regenerates the first three into a temporary folder and fails when a
committed figure no longer matches. ``realism.png`` is made by
``usdgaze evaluate realism --plots docs/figures`` (minutes; not regenerated here).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from usdgaze.cli import main
from usdgaze.render.frames import contact_sheet_of
from usdgaze.render.plot import plot_gaze_layer

HERE = Path(__file__).resolve().parent
TOUR = ["--seed", "7", "--frames", "1001-1240", "--fps", "24"]


def tour_layer(tmp: Path, emotion: str) -> Path:
    """The tour's layer: ``-o sh010_gaze.usda`` names the shot sh010_gaze."""
    folder = Path(tmp) / emotion
    folder.mkdir(parents=True, exist_ok=True)
    layer = folder / "sh010_gaze.usda"
    assert main(["generate", "--emotion", emotion, *TOUR, "-o", str(layer), "--quiet"]) == 0
    return layer


def readme_figures(out_dir: Path) -> list[Path]:
    """The curve plots and the contact sheet, written into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        for emotion in ("sad", "happy"):
            layer = tour_layer(Path(tmp), emotion)
            target = out_dir / f"sh010_{emotion}_curves.png"
            plot_gaze_layer(layer, target)
            written.append(target)
            if emotion == "sad":
                renders = Path(tmp) / "renders"
                renders.mkdir()
                contact_sheet_of(layer, renders, (960, 540))
                target = out_dir / "sh010_contact.png"
                shutil.copyfile(renders / "sh010_gaze.contact.png", target)
                written.append(target)
    return written


def emotion_intensity(tmp: str, out_dir: Path = HERE) -> Path:
    """Left-eye yaw and pitch of one seed per emotion and intensity, read from the layers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from usdgaze.usd.contract import PITCH, YAW
    from usdgaze.usd.gaze_data import read_gaze

    emotions, intensities = ("happy", "sad", "angry"), ("0", "1", "2")
    fig, axes = plt.subplots(len(emotions), len(intensities), figsize=(12, 6.5), sharex=True,
                             sharey=True)
    for i, emotion in enumerate(emotions):
        for j, alpha in enumerate(intensities):
            layer = Path(tmp) / f"{emotion}_{alpha}.usda"
            assert main(["generate", "--emotion", emotion, "--intensity", alpha, "--seed", "11",
                         "--shot", "sh010",
                         "--frames", "1-720", "--fps", "24", "-o", str(layer), "--quiet"]) == 0
            eye = read_gaze(layer).eye("left")
            ax = axes[i, j]
            for name, colour in ((YAW, "tab:red"), (PITCH, "tab:blue")):
                times, values = eye.attributes[name].times, eye.attributes[name].values
                ax.plot((times - 1) / 24, values, color=colour, lw=0.8,
                        label=name.split(":")[1])
            ax.axhline(0, color="0.8", lw=0.5)
            ax.set_title(f"{emotion}, intensity {alpha}" + (" (neutral)" if alpha == "0" else ""),
                         fontsize=9)
            if j == 0:
                ax.set_ylabel("degrees")
            if i == len(emotions) - 1:
                ax.set_xlabel("seconds")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle("usdgaze generate --emotion E --intensity A --seed 11 --shot sh010: left eye, 30 s (intensity 0 is the neutral base)", fontsize=10)
    fig.tight_layout()
    out = Path(out_dir) / "emotion_intensity.png"
    fig.savefig(out, dpi=90)
    return out


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE
    for path in readme_figures(target):
        print(path)
    with tempfile.TemporaryDirectory() as tmp:
        print(emotion_intensity(tmp, target))
