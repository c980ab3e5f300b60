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
from pxr import Sdf

# Usd (and the GazeAPI registration with it) is imported only to compose stages: reading a
# gaze layer needs Sdf alone, which keeps renders of a layer 9 MiB lighter.
from usdgaze.errors import InputError, ReadError
from usdgaze.usd.contract import (
    FLOAT_CHANNELS,
    HASHED_CHANNELS,
    NAMESPACE,
    OPTIONAL_CHANNELS,
    SIDE,
    SIDES,
    STATE,
)
from usdgaze.usd.precheck import MAX_NESTING  # noqa: F401 - read from here too
from usdgaze.usd.opening import open_layer, open_stage
from usdgaze.usd.specs import all_eye_prims, find_eye_prims, time_samples

CHANNELS = (*FLOAT_CHANNELS, SIDE, STATE, *OPTIONAL_CHANNELS)
# Per attribute: a gaze layer holds one sample per frame, so twice MAX_FRAMES (1e6) is beyond
# any shot; reading is bounded before the samples become Python values (~100 B each).
MAX_SAMPLES = 2_000_000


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
    active: bool = True
    specifier: str = "def"  # def | over | class
    layer: str = ""  # in a stage: the gaze layer whose samples the eye shows
    layer_path: str = ""  # ... and the eye's path in that layer

    @property
    def parent(self) -> str:
        return self.path.rsplit("/", 1)[0] or "/"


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

    layer_meta: dict[str, Any] = field(default_factory=dict)
    provenance_layer: str = ""  # in a stage: the gaze layer the provenance came from
    #: in a stage: every gaze layer the eyes' samples come from -> its timeCodesPerSecond
    gaze_layers: dict[str, float] = field(default_factory=dict)

    def eye(self, side: str) -> Eye | None:
        return next((e for e in self.eyes if e.side == side), None)

    def pairs(self) -> list[tuple[str, Eye | None, Eye | None]]:
        """(parent path, left, right) per character: eyes grouped by their parent prim."""
        groups: dict[str, dict[str, Eye]] = {}
        for e in self.eyes:
            groups.setdefault(e.parent, {}).setdefault(e.side, e)
        return [(parent, g.get("left"), g.get("right")) for parent, g in sorted(groups.items())]


def _plain(value: Any) -> Any:
    """VtDictionary values as plain Python (bytes that are not UTF-8 stay as repr)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _variability(spec) -> str:
    return "uniform" if spec.variability == Sdf.VariabilityUniform else "varying"


def _layer_attribute(layer: Sdf.Layer, spec) -> Attribute:
    n = layer.GetNumTimeSamplesForPath(spec.path)
    if n > MAX_SAMPLES:
        raise ReadError(f"{layer.identifier}: {spec.path} has {n} samples, more than a shot "
                        f"holds ({MAX_SAMPLES})")
    try:
        times, raw = time_samples(spec)
        default = spec.default if spec.HasDefaultValue() else None
    except UnicodeDecodeError:
        raise ReadError(f"{layer.identifier}: {spec.path} holds text that is not UTF-8") from None
    return Attribute(str(spec.typeName), _variability(spec), times,
                     _values(raw, str(spec.typeName)), default)


def _values(raw: list, type_name: str) -> Any:
    """float64 for numeric channels (a blocked or non-numeric sample becomes NaN, which the
    finite rule reports); tokens as strings."""
    if type_name in ("float", "double", "half"):
        if set(map(type, raw)) <= {float, int}:  # every sample a number (bool is its own type)
            return np.array(raw, dtype=np.float64)
        return np.asarray([float(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                           else np.nan for v in raw], dtype=np.float64)
    try:
        return np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        return [str(v) for v in raw]


_SPECIFIERS = {Sdf.SpecifierDef: "def", Sdf.SpecifierOver: "over", Sdf.SpecifierClass: "class"}


def _custom(getter, where: str):
    try:
        data = getter()
    except UnicodeDecodeError:
        raise ReadError(f"{where}: metadata holds text that is not UTF-8") from None
    value = data.get(NAMESPACE) if hasattr(data, "get") else None
    return _plain(value) if isinstance(value, dict) else None


def read_layer(path: Path, layer: Sdf.Layer) -> GazeData:
    eyes = []
    for side, prim_path in all_eye_prims(layer):
        prim = layer.GetPrimAtPath(prim_path)
        attrs = {}
        for name in CHANNELS:
            spec = layer.GetAttributeAtPath(Sdf.Path(prim_path).AppendProperty(name))
            if spec is not None:
                attrs[name] = _layer_attribute(layer, spec)
        api = list(prim.GetInfo("apiSchemas").GetAddedOrExplicitItems()) if prim.HasInfo(
            "apiSchemas") else []
        eyes.append(Eye(side, prim_path, [str(a) for a in api], attrs,
                        active=prim.active if prim.HasInfo("active") else True,
                        specifier=_SPECIFIERS.get(prim.specifier, "def")))
    provenance, where = _custom(lambda: layer.customLayerData, str(path)), "customLayerData"
    if provenance is None:
        for eye in eyes:
            prim = layer.GetPrimAtPath(eye.path)
            provenance = _custom(lambda: prim.customData, str(path))
            if provenance is not None:
                where = f"customData of {eye.path}"
                break
    meta = {"timeCodesPerSecond": layer.timeCodesPerSecond,
            "framesPerSecond": layer.framesPerSecond,
            "startTimeCode": layer.startTimeCode if layer.HasStartTimeCode() else None,
            "endTimeCode": layer.endTimeCode if layer.HasEndTimeCode() else None}
    return GazeData(str(path), "layer", eyes, provenance, where if provenance else "",
                    layer.timeCodesPerSecond, layer.startTimeCode, layer.endTimeCode,
                    layer_meta=meta)


def _gaze_source(prim) -> tuple[Sdf.Layer | None, str]:
    """The strongest gaze layer (one recording usdgaze provenance) holding time samples of
    the eye's yaw, wherever composition found it (a sublayer, a reference, a payload, a
    variant, an instance's prototype), and the eye's path in that layer."""
    attr = prim.GetAttribute(FLOAT_CHANNELS[0])
    if not attr:
        return None, ""
    for spec in attr.GetPropertyStack():
        layer = spec.layer
        if layer.GetNumTimeSamplesForPath(spec.path) and \
                _custom(lambda layer=layer: layer.customLayerData, layer.identifier) is not None:
            return layer, str(spec.path.GetPrimPath())
    return None, ""


def _layer_file(layer: Sdf.Layer) -> str:
    return layer.realPath or layer.identifier


def read_stage(path: Path, stage: Usd.Stage | None = None) -> GazeData:
    from pxr import Usd

    stage = open_stage(path) if stage is None else stage
    eyes = []
    gaze_layers: dict[str, Sdf.Layer] = {}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
        side_attr = prim.GetAttribute(SIDE)
        if not side_attr:
            continue
        side = str(side_attr.Get())
        attrs = {}
        for name in CHANNELS:
            attr = prim.GetAttribute(name)
            if not attr or not attr.IsAuthored():
                continue
            count = attr.GetNumTimeSamples()  # counted before the times are read
            if count > MAX_SAMPLES:
                raise ReadError(f"{path}: {attr.GetPath()} has {count} samples, more than "
                                f"validation reads ({MAX_SAMPLES})")
            times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
            query = Usd.AttributeQuery(attr)
            try:
                raw = [query.Get(float(t)) for t in times]
                default = attr.Get()
            except UnicodeDecodeError:
                raise ReadError(f"{path}: {attr.GetPath()} holds text that is not UTF-8") from None
            type_name = str(attr.GetTypeName())
            attrs[name] = Attribute(type_name,
                                    "uniform" if attr.GetVariability() == Sdf.VariabilityUniform
                                    else "varying", times, _values(raw, type_name), default)
        spec = {Sdf.SpecifierDef: "def", Sdf.SpecifierOver: "over",
                Sdf.SpecifierClass: "class"}.get(prim.GetSpecifier(), "def")
        # the authored list: a stage composed before the GazeAPI plugin was registered (a
        # host that set no PXR_PLUGINPATH_NAME) leaves it out of GetAppliedSchemas()
        api = prim.GetPrimTypeInfo().GetAppliedAPISchemas()
        source, source_path = _gaze_source(prim)
        if source is not None:
            gaze_layers.setdefault(_layer_file(source), source)
        eyes.append(Eye(side, str(prim.GetPath()), [str(a) for a in api],
                        attrs, active=prim.IsActive(), specifier=spec,
                        layer=_layer_file(source) if source is not None else "",
                        layer_path=source_path))
    provenance, where, provenance_layer = None, "", ""
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        data = _custom(lambda: layer.customLayerData, str(path))
        if data is not None:
            provenance, where = data, f"customLayerData of {Path(layer.identifier).name}"
            provenance_layer = layer.realPath
            break
    if provenance is None:  # referenced, payloaded ...: the layer the eyes' samples come from
        for source in gaze_layers.values():
            data = _custom(lambda source=source: source.customLayerData, str(path))
            if data is not None:
                provenance, where = data, f"customLayerData of {Path(source.identifier).name}"
                provenance_layer = source.realPath
                break
    if provenance is None:
        for eye in eyes:
            prim = stage.GetPrimAtPath(eye.path)
            data = _custom(lambda: prim.GetCustomData(), str(path))
            if data is not None:
                provenance, where = data, f"customData of {eye.path}"
                break
    root = stage.GetRootLayer()
    meta = {"timeCodesPerSecond": stage.GetTimeCodesPerSecond(),
            "framesPerSecond": stage.GetFramesPerSecond(),
            "startTimeCode": stage.GetStartTimeCode() if root.HasStartTimeCode() else None,
            "endTimeCode": stage.GetEndTimeCode() if root.HasEndTimeCode() else None}
    return GazeData(str(path), "stage", sorted(eyes, key=lambda e: e.path), provenance, where,
                    stage.GetTimeCodesPerSecond(), stage.GetStartTimeCode(),
                    stage.GetEndTimeCode(), stage=stage, layer_meta=meta,
                    provenance_layer=provenance_layer if provenance_layer != root.realPath else "",
                    gaze_layers={k: float(v.timeCodesPerSecond) for k, v in
                                 sorted(gaze_layers.items())})


def read_gaze(path: str | os.PathLike) -> GazeData:
    """A gaze layer (read in bulk) or a composed shot stage (read through Usd)."""
    path = Path(path)
    layer = open_layer(path)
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


def hashed_channels(data) -> list[dict]:
    """Both eyes' hashed channels as ``{name: (times, values)}`` (what ``samplesSha256``
    covers: :data:`HASHED_CHANNELS`, then the optional ones where an eye has them)."""
    eyes = []
    for side in SIDES:
        e = data.eye(side)
        if e is None:
            raise InputError(f"{data.source}: no {side} eye prim")
        per = {}
        for name in HASHED_CHANNELS:
            attr = e.attributes.get(name)
            if attr is None:
                raise InputError(f"{data.source}: {e.path} has no {name}")
            per[name] = (attr.times, attr.values)
        for name in OPTIONAL_CHANNELS:  # the upper lid, where the layer has it
            attr = e.attributes.get(name)
            if attr is not None:
                per[name] = (attr.times, attr.values)
        eyes.append(per)
    return eyes
