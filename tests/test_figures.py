"""The README's figures are what their commands make (docs/figures/make_figures.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


def make_figures():
    spec = importlib.util.spec_from_file_location("make_figures", FIGURES / "make_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pixels(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, f"{path}: {buf.geterror()}"
    return buf.get_pixels(oiio.FLOAT)


def differs(made: Path, committed: Path) -> str:
    """'' when ``made`` matches ``committed`` within what another numpy, libpng or font
    rasteriser may change: same size, at most 0.2 % of pixels off by more than 2/255."""
    a, b = pixels(made), pixels(committed)
    if a.shape != b.shape:
        return f"{committed.name}: {b.shape[1]}x{b.shape[0]}x{b.shape[2]}, the command makes " \
               f"{a.shape[1]}x{a.shape[0]}x{a.shape[2]}"
    off = (np.abs(a - b).max(axis=-1) > 2.5 / 255).mean()
    return "" if off <= 0.002 else f"{committed.name}: {off:.2%} of pixels differ"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    module = make_figures()
    out = tmp_path_factory.mktemp("figures")
    return module, out, module.readme_figures(out)


def test_the_readme_curve_plots_and_contact_sheet_match_their_commands(made):
    _, _, written = made
    assert sorted(p.name for p in written) == ["sh010_contact.png", "sh010_happy_curves.png",
                                               "sh010_sad_curves.png"]
    problems = [d for d in (differs(p, FIGURES / p.name) for p in written) if d]
    assert not problems, "; ".join(problems) + " (python docs/figures/make_figures.py)"


def test_the_emotion_intensity_figure_matches_its_command(made, tmp_path):
    pytest.importorskip("matplotlib", reason="the figure is drawn with matplotlib")
    module, out, _ = made
    path = module.emotion_intensity(str(tmp_path), out)
    assert differs(path, FIGURES / path.name) == ""


def test_the_comparison_fails_on_a_figure_that_no_longer_matches(made, tmp_path):
    import OpenImageIO as oiio

    _, _, written = made
    sheet = next(p for p in written if p.name == "sh010_contact.png")
    img = pixels(sheet)
    img[200:260, 300:400, :3] = 1.0 - img[200:260, 300:400, :3]  # a tile drawn otherwise
    buf = oiio.ImageBuf(oiio.ImageSpec(img.shape[1], img.shape[0], img.shape[2], oiio.UINT8))
    buf.set_pixels(oiio.ROI(0, img.shape[1], 0, img.shape[0], 0, 1, 0, img.shape[2]), img)
    assert buf.write(str(tmp_path / "edited.png"))
    assert "differ" in differs(tmp_path / "edited.png", FIGURES / "sh010_contact.png")
