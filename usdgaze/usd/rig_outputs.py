"""Do the rig outputs that turn the eyes agree with the ``usdgaze:*`` channels?

Renders, validation and audits read ``usdgaze:yaw`` / ``pitch`` / ``blink``; a DCC plays the
rig outputs (the eye's xform ops, a SkelAnimation's rotations and blend-shape weights, the
MetaHuman curves). An edit of the latter alone would go unseen, so the composed rig outputs
(what the stage plays) are checked against what the rig profile maps the channels to:

* xform ops (the default character, the ``xform`` rig): the eye's composed local
  transformation turns the profile's ``eye_forward`` onto the gaze direction of (yaw, pitch)
  in the parent's frame (decision 008), whatever the ops are;
* ``usdskel``: the animation's rotation of each eye joint is Fick(yaw, pitch) x its rest;
* blend-shape weights and curves: the weights of
  :func:`usdgaze.usd.rig_modes.base.eye_weights`.

Each mode reads back its own outputs (``read_back`` in :mod:`usdgaze.usd.rig_modes`) with
the helpers here; this module finds the layers, their channels and the stage. A rigged
layer read alone holds only overs; it is composed over its recorded asset (found as audits
find it) and not checked when the asset is not there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, Vt

from usdgaze.errors import UsdgazeError
from usdgaze.provenance import profile_of, recorded_option, recorded_rig, rig_value
from usdgaze.rigs import mapping
from usdgaze.usd.contract import BLINK, NAMESPACE, PITCH, SIDES, UPPER_LID, YAW
from usdgaze.usd.specs import time_samples


@dataclass
class Mismatch:
    prim: str
    attribute: str
    time: float
    value: Any
    expected: str
    count: int
    message: str


def _provenance(layer: Sdf.Layer) -> dict | None:
    try:
        value = layer.customLayerData.get(NAMESPACE)
    except UnicodeDecodeError:
        return None
    return dict(value) if isinstance(value, dict) else None


def _profile(prov: dict):
    from usdgaze.rigs import find_profile

    rig = recorded_rig(prov)
    if rig is None:
        return None
    try:
        return find_profile(*profile_of(rig))
    except (UsdgazeError, OSError):
        return None


def _samples(eye) -> dict | None:
    out = {}
    for name in (YAW, PITCH, BLINK, UPPER_LID):
        attr = eye.attributes.get(name)
        if attr is not None and isinstance(attr.values, np.ndarray) and attr.values.ndim == 1:
            out[name] = (attr.times, attr.values)
    if not all(n in out for n in (YAW, PITCH, BLINK)) or out[YAW][0].size == 0:
        return None
    if not (np.array_equal(out[YAW][0], out[PITCH][0])
            and np.array_equal(out[YAW][0], out[BLINK][0])):
        return None  # GZ007 reports it
    return out


def turned_elsewhere(times, bad, angle, yaw, pitch, tol, prim, attribute,
                     what) -> Mismatch:
    """The first sample where ``what`` turns the eye ``angle`` degrees off the channels."""
    k = int(np.argmax(bad))
    return Mismatch(prim, attribute, float(times[k]), round(float(angle[k]), 4),
                    f"the direction of yaw {yaw[k]:.4g}, pitch {pitch[k]:.4g} (within "
                    f"{tol:g} deg)", int(bad.sum()),
                    f"{what} elsewhere than usdgaze:yaw / usdgaze:pitch (degrees off)")


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles between rows; ``b`` unit already (gaze directions)."""
    dot = np.einsum("ij,ij->i", a, b) / np.sqrt(np.einsum("ij,ij->i", a, a))
    return np.degrees(np.arccos(np.clip(dot, -1.0, 1.0)))


def check_xform_eye(prim: Usd.Prim | None, samples: dict, neutral, signs, tol,
                    layer: Sdf.Layer | None = None, path: str = "") -> Mismatch | None:
    """``prim`` in a stage, or (``layer``, ``path``) for the default character's own layer."""
    times, yaw, pitch = samples[YAW][0], samples[YAW][1], samples[PITCH][1]
    forward = np.asarray(neutral["eye_forward"], np.float64)
    got = _layer_forward(layer, path, times, forward) if layer is not None else None
    if got is not None:
        names = ", ".join(str(t) for t in layer.GetAttributeAtPath(f"{path}.xformOpOrder").default)
    else:
        if layer is not None:
            prim = stage_for_layer(layer, None).GetPrimAtPath(path)
        xf = UsdGeom.Xformable(prim) if prim else None
        if not xf:
            return None
        ops = xf.GetOrderedXformOps()
        got = _turned_forward(ops, times, forward)
        names = ", ".join(op.GetOpName() for op in ops) or "no xform ops"
        path = str(prim.GetPath())
    want = mapping.gaze_directions(signs[0] * yaw, signs[1] * pitch, neutral["up"],
                                   neutral["facing"])
    with np.errstate(invalid="ignore"):
        angle = angle_deg(got, want)
    bad = ~(angle <= tol) & np.isfinite(want).all(axis=1)
    if not bad.any():
        return None
    return turned_elsewhere(times, bad, angle, yaw, pitch, tol, path, names,
                            "the eye's xform ops turn it")


def _winning_samples(attr: Usd.Attribute) -> tuple[np.ndarray, list]:
    """(stage times, values in time order) of the layer whose samples win, when its samples
    map one to one onto the stage's times; else (the stage's times, [])."""
    spec = next((s for s in attr.GetPropertyStack()
                 if s.HasDefaultValue() or s.layer.GetNumTimeSamplesForPath(s.path)), None)
    keys, values = time_samples(spec)
    # the stage's own root layer plays its samples at their own times (no offset to ask for)
    own = spec is not None and spec.layer == attr.GetStage().GetRootLayer()
    stage_times = keys if own else np.asarray(attr.GetTimeSamples(), np.float64)
    return stage_times, values if values and len(values) == stage_times.size else []


def _vec3_at(attr: Usd.Attribute, times: np.ndarray) -> np.ndarray:
    """(n, 3) values of a time-sampled vector attribute at ``times`` (stage time codes).

    Read in one call from the layer whose samples win (its sample times map one to one and in
    order onto the stage's, whatever the offset); a time between samples is asked of USD."""
    out = np.full((times.size, 3), np.nan)
    exact = np.zeros(times.size, dtype=bool)
    stage_times, raw = _winning_samples(attr)
    if raw:
        try:  # through a VtArray's buffer: ten times faster than numpy on Gf vectors
            values = np.asarray(Vt.Vec3fArray(raw), np.float64)
        except (TypeError, Tf.ErrorException):
            values = np.array(raw, np.float64)
        idx = np.clip(np.searchsorted(stage_times, times), 0, stage_times.size - 1)
        exact = stage_times[idx] == times
        out[exact] = values[idx[exact]]
    query = Usd.AttributeQuery(attr)
    for k in np.flatnonzero(~exact):
        out[k] = tuple(query.Get(float(times[k])))
    return out


def _euler_turn(angles_deg: np.ndarray, order: str, v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` turned by a USD ``rotate<order>`` op's values, axis by axis (the first
    letter turns first), without building matrices."""
    v = np.array(v, np.float64)
    angles = np.radians(angles_deg)
    for axis in order:
        i = "XYZ".index(axis)
        a, b = (i + 1) % 3, (i + 2) % 3
        c, s = np.cos(angles[:, i]), np.sin(angles[:, i])
        v[:, a], v[:, b] = c * v[:, a] - s * v[:, b], s * v[:, a] + c * v[:, b]
    return v


_ORDERS = {f"rotate{o}": o for o in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")}


def _layer_forward(layer: Sdf.Layer, prim: str, times: np.ndarray,
                   forward: np.ndarray) -> np.ndarray | None:
    """The default character's eye read from its own layer (translates and one animated
    three-axis rotate op, as the writer makes it), without composing a stage; None for any
    other stack, which then goes through USD."""
    order = layer.GetAttributeAtPath(f"{prim}.xformOpOrder")
    if order is None or not order.HasDefaultValue():
        return None
    rotate = None
    for name in (str(t) for t in order.default):
        parts = name.split(":")
        spec = layer.GetAttributeAtPath(f"{prim}.{name}") if Sdf.Path.IsValidNamespacedIdentifier(
            name) else None
        if len(parts) < 2 or parts[0] != "xformOp" or spec is None:
            return None  # an inverse op, a missing one: USD's way
        if parts[1] == "translate":
            continue
        if parts[1] not in _ORDERS or rotate is not None or \
                not layer.GetNumTimeSamplesForPath(spec.path):
            return None
        rotate = (spec, _ORDERS[parts[1]])
    if rotate is None:
        return None
    spec, axes = rotate
    samples = spec.GetInfo("timeSamples")
    keys = np.fromiter(samples.keys(), np.float64, count=len(samples))
    if keys.size != times.size or not np.array_equal(np.sort(keys), times):
        return None
    try:
        values = np.asarray(Vt.Vec3fArray(list(samples.values())), np.float64)
    except (TypeError, Tf.ErrorException):
        return None
    values = values[np.argsort(keys, kind="stable")]
    return _euler_turn(values, axes, np.broadcast_to(forward, (times.size, 3)))


def _static_linear(ops) -> np.ndarray:
    m = np.eye(3)
    for op in ops:
        if op.GetOpType() != UsdGeom.XformOp.TypeTranslate:
            m = m @ np.array(op.GetOpTransform(Usd.TimeCode.Default()), np.float64)[:3, :3].T
    return m


def _turned_forward(ops, times: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(n, 3) the eye's forward in its parent's frame at each time. The usual stack (static
    ops around one animated three-axis rotate op, as the writers make it) turns the vector
    axis by axis; any other stack goes through :func:`_linear_parts`."""
    from usdgaze.usd.rig_modes.base import ROTATE3

    animated = [i for i, op in enumerate(ops)
                if op.GetOpType() != UsdGeom.XformOp.TypeTranslate and op.GetNumTimeSamples()]
    if len(animated) == 1 and ops[animated[0]].GetOpType() in ROTATE3 \
            and not ops[animated[0]].IsInverseOp():
        k = animated[0]
        op = ops[k]
        v = np.broadcast_to(_static_linear(ops[k + 1:]) @ forward, (times.size, 3))
        v = _euler_turn(_vec3_at(op.GetAttr(), times), ROTATE3[op.GetOpType()], v)
        return v @ _static_linear(ops[:k]).T
    return np.einsum("nij,j->ni", _linear_parts(ops, times), forward)


def samples_at(attr: Usd.Attribute, times: np.ndarray) -> np.ndarray:
    """Values of a time-sampled attribute at ``times`` (stage time codes) as one array
    (n, ...): from the winning layer's samples in one call where its times map one to one
    onto the stage's, else asked of USD per time. Arrays (joint rotations, weights) come
    through their buffers (quaternions as x y z w)."""
    stage_times, values = _winning_samples(attr)
    if values:
        idx = np.clip(np.searchsorted(stage_times, times), 0, stage_times.size - 1)
        if np.array_equal(stage_times[idx], times):
            if isinstance(values[0], float):  # a scalar channel (lid angles): one array op
                return np.asarray(values, np.float64)[idx]
            return np.stack([np.asarray(values[k], np.float64) for k in idx])
    return np.stack([np.asarray(attr.Get(float(t)), np.float64) for t in times])


def _linear_parts(ops, times: np.ndarray) -> np.ndarray:
    """(n, 3, 3) linear part (column vectors) of the ops' composed transformation at each
    time: op1 @ op2 @ ... as the order lists them. Static ops are evaluated once and an
    animated three-axis rotate op from its values in one pass (per-sample
    GetLocalTransformation costs more than the rest of a validation)."""
    from usdgaze.usd.rig_modes.base import ROTATE3

    n = times.size
    lin = np.broadcast_to(np.eye(3), (n, 3, 3))
    for op in ops:
        kind = op.GetOpType()
        if kind == UsdGeom.XformOp.TypeTranslate:
            continue  # no linear part
        if op.GetNumTimeSamples() == 0:
            m = np.array(op.GetOpTransform(Usd.TimeCode.Default()), np.float64)[:3, :3].T
            lin = lin @ m
        elif kind in ROTATE3 and not op.IsInverseOp():
            lin = lin @ mapping.matrices_from_euler(_vec3_at(op.GetAttr(), times),
                                                    ROTATE3[kind])
        else:  # rare: an animated scale, orient or matrix
            lin = lin @ np.array([np.array(op.GetOpTransform(float(t)))[:3, :3].T
                                  for t in times], np.float64)
    return lin


def check_weights(side, samples, profile, prov, weights_at, where, attribute) -> Mismatch | None:
    from usdgaze.usd.rig_modes.base import eye_weights

    from usdgaze.provenance import recorded
    from usdgaze.synth.lids import closes_linearly

    closed = recorded_option(prov, "lid_closed_deg")
    closed = float(closed) if isinstance(closed, (int, float)) else 50.0
    want = eye_weights(profile, side, samples, closed,
                       closes_linearly(recorded(prov, "version", str, "")))
    times = samples[YAW][0]
    for role, name in profile.channels(side).items():
        got = weights_at(name, times)
        if got is None:
            continue
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(got - want[role].astype(np.float32)) <= 1e-4)
        if bad.any():
            k = int(np.argmax(bad))
            return Mismatch(where, attribute(name), float(times[k]), float(got[k]),
                            f"{float(want[role][k]):.6g} ({role} of the channels)",
                            int(bad.sum()), f"the {side} eye's {role} weight disagrees with "
                            "the usdgaze channels")
    return None


def check(data, tolerance_deg: float) -> list[Mismatch]:
    """Every rig output of ``data`` (a GazeData) that disagrees with its channels.

    Rig data USD cannot evaluate (an op of the wrong type, a hand-edited array of another
    length) is left to the type and range rules and to ``audit``: this check reports only
    what it can compute."""
    with np.errstate(all="ignore"):
        try:
            return _check(data, tolerance_deg)
        except (Tf.ErrorException, TypeError, ValueError, IndexError, AttributeError,
                np.linalg.LinAlgError):
            return []


def _check(data, tolerance_deg: float) -> list[Mismatch]:
    from usdgaze.usd.composed import path_map
    # the modes read back with this module's helpers, so they are imported when used
    from usdgaze.usd.rig_modes import rig_mode
    from usdgaze.usd.rig_modes.base import ReadBack

    if data.mode == "stage":
        stage = data.stage
        layers = list(data.gaze_layers)
    else:
        stage, layers = None, [data.source]
    out: list[Mismatch] = []
    for layer_path in layers:
        layer = Sdf.Layer.FindOrOpen(layer_path)
        if data.mode == "layer":  # read already, with the layer
            prov = data.provenance if isinstance(data.provenance, dict) else None
        else:
            prov = _provenance(layer) if layer is not None else None
        if prov is None:
            continue
        eyes = [e for e in data.eyes if data.mode == "layer" or e.layer == layer_path]
        by_side = {e.side: e for e in eyes if e.side in SIDES}
        samples = {s: _samples(e) for s, e in by_side.items()}
        samples = {s: v for s, v in samples.items() if v is not None}
        if not samples:
            continue
        rig = recorded_rig(prov)
        mode = rig_mode(str(rig_value(rig, "mode")) if rig else "default")
        profile = _profile(prov) if rig else None
        if mode is None or (rig and profile is None):
            continue  # a mode or profile this usdgaze lacks: nothing to map the channels with
        paths = {side: e.path for side, e in by_side.items()}
        if stage is None:
            found = mode.read_alone(layer, samples, paths, prov, tolerance_deg)
            if found is not None:  # the layer is the whole character
                out += found
                continue
            stage = stage_for_layer(layer, rig)
            if stage is None:
                continue
        mapping_fn = (path_map(data.eyes, layer_path) if data.mode == "stage"
                      else (lambda p: p))
        if mapping_fn is None:
            continue
        root = mapping_fn(Sdf.Path(f"/{layer.defaultPrim}")) if layer.defaultPrim else None
        recorded = rig_value(rig, "eyes") if rig else None
        recorded = recorded if isinstance(recorded, dict) else {}
        out += mode.read_back(ReadBack(stage, root, profile, samples, paths, recorded, prov,
                                       tolerance_deg, mapping_fn))
        if data.mode == "layer":
            stage = None
    return out


def stage_for_layer(layer: Sdf.Layer, rig: dict | None) -> Usd.Stage | None:
    """The layer as it plays: alone (the default character), or over its recorded asset."""
    import usdgaze.usd.schema  # noqa: F401 - GazeAPI known before the stage composes

    if rig is None:
        return Usd.Stage.Open(layer)
    from usdgaze.usd.rigs import find_asset

    asset = find_asset(str(rig_value(rig, "asset", "")), layer.realPath)
    if asset is None:
        return None
    shot = Sdf.Layer.CreateAnonymous(".usda")
    shot.subLayerPaths = [layer.identifier, str(Path(asset).resolve())]
    shot.timeCodesPerSecond = layer.timeCodesPerSecond
    try:
        return Usd.Stage.Open(shot)
    except Tf.ErrorException:  # an asset USD cannot compose: the rig cannot be checked
        return None


__all__ = ["Mismatch", "check"]


def dropped_ops(data) -> list[Mismatch]:
    try:
        return _dropped_ops(data)
    except (Tf.ErrorException, TypeError, ValueError, AttributeError):
        return []  # an order USD cannot read: the type rules and audit report it


def _dropped_ops(data) -> list[Mismatch]:
    """Eye prims whose composed ``xformOpOrder`` comes from a gaze layer (an ``xform`` rig
    that appended its op) and no longer lists the ops the weaker layers (the asset) order:
    an asset edited after generation whose new ops the gaze layer's copy of the order
    silently drops, or an op it orders that the asset no longer has."""
    from usdgaze.usd.rig_modes import rig_mode  # as in _check

    if data.mode == "stage":
        stages = [(data.stage, set(data.gaze_layers))]
    else:
        prov = data.provenance if isinstance(data.provenance, dict) else None
        rig = recorded_rig(prov)
        mode = rig_mode(str(rig_value(rig, "mode"))) if rig is not None else None
        if mode is None or not mode.orders_ops:
            return []
        layer = Sdf.Layer.FindOrOpen(data.source)
        stage = stage_for_layer(layer, rig)
        stages = [(stage, {layer.realPath})] if stage is not None else []
    out = []
    for stage, gaze_layers in stages:
        seen = set()
        for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
            attr = prim.GetAttribute(UsdGeom.Tokens.xformOpOrder)
            if not attr or not attr.HasAuthoredValue():
                continue
            specs = [s for s in attr.GetPropertyStack() if s.HasDefaultValue()]
            if len(specs) < 2 or (specs[0].layer.realPath or specs[0].layer.identifier) \
                    not in gaze_layers:
                continue
            key = (specs[0].layer.identifier, str(specs[0].path))
            if key in seen:
                continue
            seen.add(key)
            strong = [str(t) for t in specs[0].default]
            weak = [str(t) for t in specs[1].default]
            dropped = [op for op in weak if op not in strong]
            stale = [op for op in strong if op not in weak and not op.endswith(":gaze")]
            if dropped or stale:
                source = specs[1].layer.realPath or specs[1].layer.identifier
                what = (f"drops {', '.join(dropped)}" if dropped else
                        f"orders {', '.join(stale)}, which {source} no longer orders")
                out.append(Mismatch(str(prim.GetPath()), "xformOpOrder", float("nan"),
                                    ", ".join(strong), f"{', '.join(weak)} and usdgaze's op "
                                    f"(the order of {source})", 1,
                                    f"the gaze layer's xformOpOrder {what}: the asset changed "
                                    "after generation; regenerate the gaze layer"))
    return out
