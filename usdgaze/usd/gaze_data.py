"""What validation, renders and audits read: the eyes' channels, types and provenance.

A single gaze layer is read in bulk through Sdf (one call per attribute). A composed shot
stage (a shot layer that sublayers or references gaze layers) is read through Usd, so layer
offsets and time scaling apply; its provenance comes from the gaze sublayer's
``customLayerData`` or, failing that, the eye prims' ``customData``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf, Usd

import usdgaze.usd.schema  # noqa: F401 - registers GazeAPI
from usdgaze.errors import ReadError
from usdgaze.usd.contract import FLOAT_CHANNELS, NAMESPACE, SIDE, SIDES, STATE, tf_message
from usdgaze.usd.reader import find_eye_prims

CHANNELS = (*FLOAT_CHANNELS, SIDE, STATE)
MAX_SAMPLES = 50_000_000  # per attribute: beyond any shot, and beyond what memory holds


@dataclass
class Attribute:
    type_name: str
    variability: str  # "varying" | "uniform"
    times: np.ndarray = field(default_factory=lambda: np.empty(0))
    values: Any = None  # float64 array for float channels, list of tokens otherwise
    default: Any = None


@dataclass
class Eye:
    side: str
    path: str
    api_schemas: list[str]
    attributes: dict[str, Attribute]


@dataclass
class GazeData:
    source: str
    mode: str  # "layer" or "stage"
    eyes: list[Eye]
    provenance: dict[str, Any] | None
    provenance_source: str
    fps: float
    start: float
    end: float
    stage: Usd.Stage | None = None
    notes: list[str] = field(default_factory=list)

    def eye(self, side: str) -> Eye | None:
        return next((e for e in self.eyes if e.side == side), None)


def _open_layer(path: Path) -> Sdf.Layer:
    if not path.exists():
        raise ReadError(f"{path}: file not found")
    if path.is_dir():
        raise ReadError(f"{path}: is a folder, expected a USD layer")
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as exc:
        raise ReadError(f"{path}: not a readable USD layer ({tf_message(exc)})") from None
    if layer is None:
        raise ReadError(f"{path}: not a readable USD layer")
    return layer


def _plain(value: Any) -> Any:
    """VtDictionary values as plain Python (bytes that are not UTF-8 stay as repr)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _variability(spec) -> str:
    return "uniform" if spec.variability == Sdf.VariabilityUniform else "varying"


def _layer_attribute(layer: Sdf.Layer, spec) -> Attribute:
    samples = spec.GetInfo("timeSamples") if spec.HasInfo("timeSamples") else {}
    if len(samples) > MAX_SAMPLES:
        raise ReadError(f"{layer.identifier}: {spec.path} has {len(samples)} samples, more "
                        f"than validation reads ({MAX_SAMPLES})")
    times = np.fromiter(samples.keys(), dtype=np.float64, count=len(samples))
    order = np.argsort(times, kind="stable")
    times = times[order]
    raw = list(samples.values())
    raw = [raw[i] for i in order]
    return Attribute(str(spec.typeName), _variability(spec), times, _values(raw),
                     spec.default if spec.HasDefaultValue() else None)


def _values(raw: list) -> Any:
    try:
        return np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        return [str(v) for v in raw]


def read_layer(path: Path, layer: Sdf.Layer) -> GazeData:
    eyes = []
    for side, prim_path in sorted(find_eye_prims(layer).items()):
        prim = layer.GetPrimAtPath(prim_path)
        attrs = {}
        for name in CHANNELS:
            spec = layer.GetAttributeAtPath(Sdf.Path(prim_path).AppendProperty(name))
            if spec is not None:
                attrs[name] = _layer_attribute(layer, spec)
        api = list(prim.GetInfo("apiSchemas").GetAddedOrExplicitItems()) if prim.HasInfo(
            "apiSchemas") else []
        eyes.append(Eye(side, prim_path, [str(a) for a in api], attrs))
    data = layer.customLayerData.get(NAMESPACE)
    return GazeData(str(path), "layer", eyes, _plain(data) if isinstance(data, dict) else None,
                    "customLayerData" if isinstance(data, dict) else "", layer.timeCodesPerSecond,
                    layer.startTimeCode, layer.endTimeCode)


def open_stage(path: Path) -> Usd.Stage:
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise ReadError(f"{path}: cannot compose the stage ({tf_message(exc)})") from None
    if stage is None:
        raise ReadError(f"{path}: cannot compose the stage")
    return stage


def read_stage(path: Path, stage: Usd.Stage | None = None) -> GazeData:
    stage = open_stage(path) if stage is None else stage
    eyes = []
    for prim in stage.TraverseAll():
        side_attr = prim.GetAttribute(SIDE)
        if not side_attr:
            continue
        side = side_attr.Get()
        if side not in SIDES or any(e.side == side for e in eyes):
            continue
        attrs = {}
        for name in CHANNELS:
            attr = prim.GetAttribute(name)
            if not attr or not attr.IsAuthored():
                continue
            times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
            if times.size > MAX_SAMPLES:
                raise ReadError(f"{path}: {attr.GetPath()} has {times.size} samples, more than "
                                f"validation reads ({MAX_SAMPLES})")
            query = Usd.AttributeQuery(attr)
            raw = [query.Get(float(t)) for t in times]
            attrs[name] = Attribute(str(attr.GetTypeName()),
                                    "uniform" if attr.GetVariability() == Sdf.VariabilityUniform
                                    else "varying", times, _values(raw), attr.Get())
        eyes.append(Eye(str(side), str(prim.GetPath()), [str(a) for a in prim.GetAppliedSchemas()],
                        attrs))
    provenance, where = None, ""
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        data = layer.customLayerData.get(NAMESPACE)
        if isinstance(data, dict):
            provenance, where = _plain(data), f"customLayerData of {Path(layer.identifier).name}"
            break
    if provenance is None:
        for eye in eyes:
            data = stage.GetPrimAtPath(eye.path).GetCustomDataByKey(NAMESPACE)
            if isinstance(data, dict):
                provenance, where = _plain(data), f"customData of {eye.path}"
                break
    return GazeData(str(path), "stage", sorted(eyes, key=lambda e: e.side), provenance, where,
                    stage.GetTimeCodesPerSecond(), stage.GetStartTimeCode(),
                    stage.GetEndTimeCode(), stage=stage)


def read_gaze(path: str | os.PathLike) -> GazeData:
    """A gaze layer (read in bulk) or a composed shot stage (read through Usd)."""
    path = Path(path)
    layer = _open_layer(path)
    eyes = find_eye_prims(layer)
    if len(eyes) == len(SIDES):
        return read_layer(path, layer)
    return read_stage(path)


def read_from_stage(stage: Usd.Stage) -> GazeData:
    """The same, for a stage USD's validation framework hands us."""
    root = stage.GetRootLayer()
    if len(find_eye_prims(root)) == len(SIDES):
        return read_layer(Path(root.identifier), root)
    return read_stage(Path(root.identifier), stage)
