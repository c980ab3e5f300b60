"""Spec-level reading of a layer through Sdf: a spec's time samples in time order, the eye
prims a layer marks. The bottom of the USD readers: it imports no other reader."""

from __future__ import annotations

import os

import numpy as np
from pxr import Sdf, Tf, Vt

from usdgaze.usd.contract import SIDE, SIDES


def time_samples(spec) -> tuple[np.ndarray, list]:
    """An attribute spec's time samples in time order: (times, values); none for a missing
    spec or one without samples."""
    samples = spec.GetInfo("timeSamples") if spec is not None and spec.HasInfo(
        "timeSamples") else {}
    times = np.fromiter(samples.keys(), np.float64, count=len(samples))
    values = list(samples.values())
    if times.size < 2 or bool(np.all(times[1:] > times[:-1])):
        return times, values  # USD's sample map is ordered: the usual case, no reordering
    order = np.argsort(times, kind="stable")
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


def vector_samples(layer_path: str | os.PathLike, path: str
                   ) -> tuple[np.ndarray, np.ndarray | None]:
    """The time samples of the 3-vector attribute ``path`` in the layer file: (times, values
    as an (n, 3) float64 array), values None when they are not float3 vectors."""
    from usdgaze.usd.opening import open_layer

    layer = open_layer(layer_path)  # held while its spec is read: a spec dies with its layer
    times, values = time_samples(layer.GetAttributeAtPath(path))
    if not values:
        return times, np.empty((0, 3))
    try:
        return times, np.asarray(Vt.Vec3fArray(values), np.float64)
    except (TypeError, Tf.ErrorException):
        return times, None
