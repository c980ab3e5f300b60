"""The registry of tracker formats: one :class:`Reader` per ``--format`` name.

A reader is a name, how ``--format auto`` recognises the file (an extension, or a test of
its first line) and the function that reads it, ``read(path, options) -> [Recording]``,
named as ``"module:function"`` and imported when first used, as OpenTimelineIO's adapter
manifest names its adapters: building the command line (its ``--format`` names and help
come from here) stays free of numpy. The parsers are in :mod:`usdgaze.io.trackers`; adding a
format is one parser there and one entry here (docs/extending.md).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

FIXATION_COLUMNS = ("participant", "label", "segment", "duration_ms", "pause_after_ms",
                    "center_x_px", "center_y_px")


@dataclass(frozen=True)
class ReadOptions:
    """What a reader may need besides the file; each reader takes what applies to it."""

    geometry: object = None  # usdgaze.io.recording.ScreenGeometry, for pixel formats
    eye: str = "average"  # binocular formats: average, left or right
    label: str | None = None  # fixation lists
    participants: tuple[int, int] | None = None  # fixation lists


@dataclass(frozen=True)
class Reader:
    """One tracker format.

    ``reads`` is the reading function or its ``"module:function"`` name; it returns the
    file's recordings (a list: a fixation list gives one per stretch).
    """

    name: str
    reads: str | Callable[[Path, ReadOptions], list]
    suffixes: tuple[str, ...] = ()  # an extension that alone says the format (lower case)
    sniff: Callable[[str, set[str]], bool] | None = None  # (first line, its fields) -> is it
    sniff_rank: int = 0  # header sniffs run in rank order: a more specific header first

    def read(self, path: Path, options: ReadOptions) -> list:
        function = self.reads
        if isinstance(function, str):
            module, name = function.split(":")
            function = getattr(importlib.import_module(module), name)
        return function(path, options)


def _columns(*names: str) -> Callable[[str, set[str]], bool]:
    return lambda line, fields: set(names) <= fields


_T = "usdgaze.io.trackers:"
# Listed in the order --format's help and messages name them.
READERS: dict[str, Reader] = {r.name: r for r in (
    Reader("generic", _T + "read_generic", sniff=_columns("t", "x", "y", "valid"),
           sniff_rank=6),
    Reader("pixels", _T + "read_pixels", sniff=_columns("t", "x_px", "y_px"), sniff_rank=5),
    Reader("tobii", _T + "read_tobii", sniff=lambda line, fields: "Recording timestamp" in line,
           sniff_rank=1),
    Reader("eyelink", _T + "read_eyelink", suffixes=(".asc",)),
    Reader("pupil", _T + "read_pupil", sniff=_columns("gaze_timestamp"), sniff_rank=2),
    Reader("irf", _T + "read_irf", suffixes=(".npy",)),
    Reader("gazebase", _T + "read_gazebase", sniff=_columns("n", "x", "y", "val"), sniff_rank=4),
    Reader("fixations", _T + "read_fixations", sniff=_columns(*FIXATION_COLUMNS), sniff_rank=3),
)}
FORMATS = ("auto", *READERS)  # as the registry was at import; code reads READERS itself
