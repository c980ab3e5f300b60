"""Read a gaze layer back in bulk through Sdf (what validation, renders and audits see)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf

from usdgaze.errors import InputError, ReadError
from usdgaze.usd.contract import FLOAT_CHANNELS, SIDE, SIDES, STATE, tf_message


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


def open_layer(path: str | os.PathLike) -> Sdf.Layer:
    """Open a layer for reading; every failure is one ReadError line (exit 4)."""
    from usdgaze.usd.gaze_data import check_before_open

    path = Path(path)
    check_before_open(path)
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as exc:
        raise ReadError(f"{path}: not a readable USD layer ({tf_message(exc)})") from None
    if layer is None:
        raise ReadError(f"{path}: not a readable USD layer")
    return layer


def time_samples(layer: Sdf.Layer, attr_path: Sdf.Path) -> tuple[np.ndarray, list]:
    """All samples of one attribute in one call (no per-time queries)."""
    spec = layer.GetAttributeAtPath(attr_path)
    samples = spec.GetInfo("timeSamples") if spec is not None else {}
    times = sorted(samples)
    return np.asarray(times, dtype=np.float64), [samples[t] for t in times]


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
    layer = open_layer(path)
    eyes = find_eye_prims(layer)
    missing = [side for side in SIDES if side not in eyes]
    if missing:
        raise InputError(f"{path}: no {' or '.join(missing)} eye prim (an attribute {SIDE})")
    channels: dict[str, dict] = {}
    for side, prim_path in eyes.items():
        prim = Sdf.Path(prim_path)
        per = {}
        for name in FLOAT_CHANNELS:
            times, values = time_samples(layer, prim.AppendProperty(name))
            per[name] = (times, np.asarray(values, dtype=np.float32))
        times, tokens = time_samples(layer, prim.AppendProperty(STATE))
        per[STATE] = (times, [str(t) for t in tokens])
        channels[side] = per
    data = layer.customLayerData.get("usdgaze", {})
    return GazeLayer(
        path=str(path),
        provenance=dict(data) if isinstance(data, dict) else {},
        eye_paths=eyes,
        channels=channels,
        time_codes_per_second=layer.timeCodesPerSecond,
        start_time_code=layer.startTimeCode,
        end_time_code=layer.endTimeCode,
    )
