"""Plots of a model's tables (the [plots] extra: matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usdgaze.errors import UsageError, WriteError
from usdgaze.model.markov import ELEMENTS, STATES


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UsageError("needs matplotlib: pip install 'usdgaze[plots]'", field="plots") from None
    return plt


def write_model_plots(model, folder: Path) -> list[Path]:
    """Transition matrices, the saccade direction rose and duration histograms as PNGs."""
    plt = _pyplot()
    if not folder.is_dir():
        raise WriteError(f"{folder}: cannot write plots: not a folder")
    written = []

    def save(fig, name):
        path = folder / f"{model.name}_{name}.png"
        fig.savefig(path, dpi=110, metadata={"Software": None})
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    im = ax.imshow(model.transitions, vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(3), STATES)
    ax.set_yticks(range(3), STATES)
    ax.set_xlabel("next state")
    ax.set_title(f"{model.name}: state transitions")
    for i in range(3):
        for j in range(3):
            ax.text(j, i, f"{model.transitions[i, j]:.2f}", ha="center", va="center",
                    color="w" if model.transitions[i, j] < 0.5 else "k")
    fig.colorbar(im)
    fig.tight_layout()
    save(fig, "states")

    for state, names in ELEMENTS.items():
        n = len(names)
        fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 3.6))
        for ax, name in zip(np.atleast_1d(axes), names):
            c = model.element(state, name)
            ax.imshow(c.transitions, vmin=0, vmax=1, cmap="viridis")
            ax.set_title(f"{state}.{name}", fontsize=9)
            ax.set_xlabel("next class")
            ax.set_ylabel("class")
        fig.tight_layout()
        save(fig, f"{state}_transitions")

    c = model.element("saccade", "direction_deg")
    centres = np.radians(0.5 * (c.edges[:-1] + c.edges[1:]))
    fig = plt.figure(figsize=(4, 4))
    ax = fig.add_subplot(projection="polar")
    ax.bar(centres, c.initial, width=np.radians(np.diff(c.edges)) * 0.9, alpha=0.8)
    ax.set_title(f"{model.name}: saccade directions (0 = left, 90 = up)", fontsize=9)
    save(fig, "direction_rose")

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4))
    for ax, (state, name) in zip(axes, [("saccade", "duration_s"), ("fixation", "duration_s"),
                                        ("blink", "duration_s"), ("blink", "interval_s")]):
        c = model.element(state, name)
        ax.bar(range(c.n_classes), c.initial, color="tab:blue")
        ax.set_xticks(range(c.n_classes),
                      [f"{a:.2g}" for a in c.edges[:-1]], rotation=45, fontsize=7)
        ax.set_title(f"{state}.{name} (class from, s)", fontsize=9)
    fig.tight_layout()
    save(fig, "durations")
    return written
