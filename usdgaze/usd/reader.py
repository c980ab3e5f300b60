"""The contract's view of a gaze layer (:class:`GazeLayer`), over the one bulk reader
:mod:`usdgaze.usd.gaze_data`; the spec-level helpers both use are :mod:`usdgaze.usd.specs`."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from usdgaze.errors import InputError
from usdgaze.usd.contract import FLOAT_CHANNELS, SIDE, SIDES, STATE
from usdgaze.usd.gaze_data import read_gaze


@dataclass(frozen=True)
class GazeLayer:
    path: str
    provenance: dict[str, Any]
    eye_paths: dict[str, str]  # side -> prim path
    channels: dict[str, dict[str, tuple[np.ndarray, np.ndarray | list]]]  # side -> channel
    time_codes_per_second: float
    start_time_code: float
    end_time_code: float

    def eyes(self) -> list[dict]:
        """Channels per eye in the contract's order (left, right)."""
        return [self.channels[side] for side in SIDES]


def read_gaze_layer(path: str | os.PathLike) -> GazeLayer:
    """The contract's view of a gaze layer: each eye's channels, float32 as written.

    A thin view over :func:`usdgaze.usd.gaze_data.read_gaze`, the one bulk reader.
    """
    data = read_gaze(path)
    missing = [side for side in SIDES if data.eye(side) is None]
    if missing:
        raise InputError(f"{path}: no {' or '.join(missing)} eye prim (an attribute {SIDE})")
    channels: dict[str, dict] = {}
    for side in SIDES:
        eye = data.eye(side)
        per = {}
        for name in FLOAT_CHANNELS:
            attr = eye.attributes.get(name)
            per[name] = ((attr.times, np.asarray(attr.values, dtype=np.float32)) if attr else
                         (np.empty(0), np.empty(0, dtype=np.float32)))
        state = eye.attributes.get(STATE)
        per[STATE] = (state.times, [str(t) for t in state.values]) if state else (np.empty(0), [])
        channels[side] = per
    return GazeLayer(
        path=str(path),
        provenance=dict(data.provenance or {}),
        eye_paths={side: data.eye(side).path for side in SIDES},
        channels=channels,
        time_codes_per_second=data.fps,
        start_time_code=data.start,
        end_time_code=data.end,
    )
