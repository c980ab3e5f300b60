"""Read a gaze layer back in bulk through Sdf (what validation, renders and audits see)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf

from usdgaze.errors import InputError
from usdgaze.usd.contract import FLOAT_CHANNELS, SIDE, SIDES, STATE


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


def time_samples(spec) -> tuple[np.ndarray, list]:
    """An attribute spec's time samples in time order: (times, values); none for a missing
    spec or one without samples."""
    samples = spec.GetInfo("timeSamples") if spec is not None and spec.HasInfo(
        "timeSamples") else {}
    times = np.fromiter(samples.keys(), np.float64, count=len(samples))
    order = np.argsort(times, kind="stable")
    values = list(samples.values())
    return times[order], [values[k] for k in order]


def all_eye_prims(layer: Sdf.Layer) -> list[tuple[str, str]]:
    """(side, prim path) of every prim carrying ``usdgaze:side``, in path order; a side
    that is not left / right is reported as given."""
    found: list[tuple[str, str]] = []

    def visit(path: Sdf.Path) -> None:
        if path.IsPropertyPath() and path.name == SIDE:
            spec = layer.GetAttributeAtPath(path)
            side = spec.default if spec is not None else None
            found.append((str(side), str(path.GetPrimPath())))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return sorted(found, key=lambda e: e[1])


def find_eye_prims(layer: Sdf.Layer) -> dict[str, str]:
    """The first prim of each side carrying ``usdgaze:side``, keyed by side."""
    found: dict[str, str] = {}
    for side, path in all_eye_prims(layer):
        if side in SIDES:
            found.setdefault(side, path)
    return found


def read_gaze_layer(path: str | os.PathLike) -> GazeLayer:
    """The contract's view of a gaze layer: each eye's channels, float32 as written.

    A thin view over :func:`usdgaze.usd.gaze_data.read_gaze`, the one bulk reader.
    """
    from usdgaze.usd.gaze_data import read_gaze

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
