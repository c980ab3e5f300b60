"""Gaze layers over a character asset, through a rig profile (docs/design.md, "Rig profiles").

:func:`prepare_rig` opens the asset and checks everything the profile needs (eye prims,
their xform ops, the Skeleton, joints, blend shapes) before any synthesis; the
:class:`RigTarget` it returns builds the layer. The layer does not sublayer the asset
(docs/decisions/008): it holds ``over`` specs at the asset's own paths, so it composes over
the asset as a stronger sublayer, or referenced together with it under the same default
prim. Its only ``def`` specs are prims of its own: ``usdgaze_L`` / ``usdgaze_R`` channel
scopes, a ``usdgaze_EyeAnim`` SkelAnimation, a curves Scope.

Writes go through Sdf inside one ``Sdf.ChangeBlock``, time samples through
``map(layer.SetTimeSample, ...)`` as in :mod:`usdgaze.usd.writer`.
"""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass, field, replace
from itertools import repeat
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from usdgaze.errors import UsageError
from usdgaze.provenance import RigRecord, recorded_option
from usdgaze.rigs import RigProfile, load_profile
from usdgaze.rigs import mapping
from usdgaze.usd.contract import BLINK, PITCH, SIDES, UPPER_LID, YAW
from usdgaze.usd.opening import open_stage_sha256
from usdgaze.usd.schema import GAZE_API
from usdgaze.usd.writer import LayerTiming, vec3_values, write_gaze_channels

SCOPE_NAMES = {"left": "usdgaze_L", "right": "usdgaze_R"}
ANIM_NAME = "usdgaze_EyeAnim"
GAZE_OP = "xformOp:rotateXYZ:gaze"
_ROTATE3 = {
    UsdGeom.XformOp.TypeRotateXYZ: "XYZ", UsdGeom.XformOp.TypeRotateXZY: "XZY",
    UsdGeom.XformOp.TypeRotateYXZ: "YXZ", UsdGeom.XformOp.TypeRotateYZX: "YZX",
    UsdGeom.XformOp.TypeRotateZXY: "ZXY", UsdGeom.XformOp.TypeRotateZYX: "ZYX",
}
_TRANSLATE = UsdGeom.XformOp.TypeTranslate


@dataclass
class XformEye:
    prim: str
    op_name: str  # the rotate op that receives the samples
    order: str  # XYZ ...
    type_name: Any  # Sdf.ValueTypeName of the op
    new_op_order: list[str] | None  # xformOpOrder to author when the op is added
    pre_inv: np.ndarray  # inverse linear part of the ops before the rotate op (3x3)
    a_forward: np.ndarray  # the eye's forward as the rotate op sees it (unit 3-vector)


@dataclass
class SkelEye:
    joint: str
    translation: tuple
    rotation: np.ndarray  # rest rotation, quaternion x y z w
    scale: tuple


@dataclass
class RigTarget:
    """A checked (asset, profile, eyes): everything the layer needs, read from the asset."""

    profile: RigProfile
    asset: str  # as given
    asset_sha256: str
    root: str  # the asset's default prim path
    up_axis: str
    meters_per_unit: float
    existing: set[str]  # prim paths of the asset (a gaze layer only overs these)
    eyes: dict[str, str] = field(default_factory=dict)  # side -> prim path or joint path
    xform: dict[str, XformEye] = field(default_factory=dict)
    skeleton: str = ""
    skel_eyes: dict[str, SkelEye] = field(default_factory=dict)
    blend_shapes: list[tuple[str, str, str]] = field(default_factory=list)  # (side, role, name)
    channels_on_eyes: bool = False

    # -- what the layer records -------------------------------------------------------------
    def provenance(self) -> RigRecord:
        return RigRecord(self.profile.name, self.profile.sha256, self.profile.source,
                         self.profile.mode, self.asset, self.asset_sha256,
                         dict(self.eyes) if self.eyes else None)

    def constrain(self, spec):
        """The shot with the synthesis limits capped by the profile's ``limits_deg``."""
        opts = spec.options
        caps = {"yaw_limit_deg": self.profile.limit("yaw"),
                "pitch_up_limit_deg": self.profile.limit("pitch_up"),
                "pitch_down_limit_deg": self.profile.limit("pitch_down")}
        changes = {k: min(getattr(opts, k), v) for k, v in caps.items()
                   if v is not None and v < getattr(opts, k)}
        return replace(spec, options=replace(opts, **changes)) if changes else spec

    # -- the layer --------------------------------------------------------------------------
    def build_layer(self, eyes: Sequence[dict], provenance: dict[str, Any],
                    timing: LayerTiming) -> Sdf.Layer:
        closed = recorded_option(provenance, "lid_closed_deg")
        self._lid_closed = float(closed) if isinstance(closed, (int, float)) else 50.0
        layer = Sdf.Layer.CreateAnonymous(".usda")
        with Sdf.ChangeBlock():
            layer.defaultPrim = Sdf.Path(self.root).name
            layer.timeCodesPerSecond = timing.fps
            layer.framesPerSecond = timing.fps
            layer.startTimeCode = timing.frame_start
            layer.endTimeCode = timing.frame_end
            layer.pseudoRoot.SetInfo("upAxis", self.up_axis)
            layer.pseudoRoot.SetInfo("metersPerUnit", self.meters_per_unit)
            layer.customLayerData = {"usdgaze": provenance}
            root = Sdf.CreatePrimInLayer(layer, self.root)
            for side, samples in zip(SIDES, eyes):
                if self.channels_on_eyes:
                    prim = Sdf.CreatePrimInLayer(layer, self.eyes[side])
                else:
                    prim = Sdf.PrimSpec(root, SCOPE_NAMES[side], Sdf.SpecifierDef, "Scope")
                prim.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[GAZE_API]))
                prim.customData = {"usdgaze": provenance}
                write_gaze_channels(layer, prim, side, samples, rotate=False)
            mode = self.profile.mode
            if mode == "xform":
                self._write_xform(layer, eyes)
            elif mode in ("usdskel", "arkit"):
                self._write_skel(layer, root, eyes)
            elif mode == "metahuman":
                self._write_curves(layer, root, eyes)
        return layer

    def _angles(self, samples: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times = samples[YAW][0]
        yaw = self.profile.sign("yaw") * np.asarray(samples[YAW][1], np.float64)
        pitch = self.profile.sign("pitch") * np.asarray(samples[PITCH][1], np.float64)
        return times, yaw, pitch

    def _write_xform(self, layer: Sdf.Layer, eyes: Sequence[dict]) -> None:
        up, facing = self.profile.neutral("up"), self.profile.neutral("facing")
        for side, samples in zip(SIDES, eyes):
            eye = self.xform[side]
            times, yaw, pitch = self._angles(samples)
            d = mapping.gaze_directions(yaw, pitch, up, facing)
            b = d @ eye.pre_inv.T
            yb, pb = mapping.direction_angles(b, up, facing)
            ya, pa = mapping.direction_angles(eye.a_forward[None, :], up, facing)
            undo = np.linalg.inv(mapping.fick_matrices(ya, pa, up, facing)[0])
            rot = mapping.fick_matrices(yb, pb, up, facing) @ undo
            values = mapping.euler_from_matrices(rot, eye.order)
            spec = Sdf.CreatePrimInLayer(layer, eye.prim)
            attr = Sdf.AttributeSpec(spec, eye.op_name, eye.type_name)
            if eye.new_op_order is not None:
                order = Sdf.AttributeSpec(spec, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                                          Sdf.VariabilityUniform)
                order.default = eye.new_op_order
            _set_samples(layer, attr.path, times, vec3_values(values, eye.type_name))

    def _write_skel(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict]) -> None:
        anim = Sdf.PrimSpec(root, ANIM_NAME, Sdf.SpecifierDef, "SkelAnimation")
        times = eyes[0][YAW][0]
        types = Sdf.ValueTypeNames
        joints = [self.skel_eyes[s].joint for s in SIDES] if self.skel_eyes else []
        _uniform(anim, "joints", types.TokenArray, joints)
        if joints:
            up, facing = self.profile.neutral("up"), self.profile.neutral("facing")
            quats = []
            for side, samples in zip(SIDES, eyes):
                _, yaw, pitch = self._angles(samples)
                rest = mapping.quat_to_matrices(self.skel_eyes[side].rotation[None, :])[0]
                quats.append(mapping.quat_from_matrices(
                    mapping.fick_matrices(yaw, pitch, up, facing) @ rest))
            q = np.stack(quats, axis=1).astype(np.float32)  # (n, 2, 4) x y z w
            _varying(anim, "translations", types.Float3Array,
                     [self.skel_eyes[s].translation for s in SIDES])
            _varying(anim, "scales", types.Half3Array, [self.skel_eyes[s].scale for s in SIDES])
            rotations = Sdf.AttributeSpec(anim, "rotations", types.QuatfArray)
            _set_samples(layer, rotations.path, times, map(Vt.QuatfArray.FromNumpy, q))
        if self.blend_shapes:
            _uniform(anim, "blendShapes", types.TokenArray, [n for _, _, n in self.blend_shapes])
            per_side = {}
            for side, samples in zip(SIDES, eyes):
                per_side[side] = self._weights(side, samples)
            w = np.stack([per_side[s][role] for s, role, _ in self.blend_shapes],
                         axis=1).astype(np.float32)
            weights = Sdf.AttributeSpec(anim, "blendShapeWeights", types.FloatArray)
            _set_samples(layer, weights.path, times, map(Vt.FloatArray.FromNumpy, w))
        skel = Sdf.CreatePrimInLayer(layer, self.skeleton)
        skel.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
        rel = Sdf.RelationshipSpec(skel, "skel:animationSource", custom=False)
        rel.targetPathList.explicitItems = [anim.path]

    def _weights(self, side: str, samples: dict) -> dict[str, np.ndarray]:
        return eye_weights(self.profile, side, samples, getattr(self, "_lid_closed", 50.0))

    def _write_curves(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict]) -> None:
        prim = Sdf.PrimSpec(root, self.profile.curves_prim, Sdf.SpecifierDef, "Scope")
        prim.customData = {"usdgaze": {"rig": self.profile.name, "mode": "metahuman"}}
        for side, samples in zip(SIDES, eyes):
            times = samples[YAW][0]
            weights = self._weights(side, samples)
            for role, name in self.profile.channels(side).items():
                attr = Sdf.AttributeSpec(prim, name, Sdf.ValueTypeNames.Float)
                _set_samples(layer, attr.path, times,
                             weights[role].astype(np.float32).tolist())


def eye_weights(profile: RigProfile, side: str, samples: dict,
                lid_closed_deg: float = 50.0) -> dict[str, np.ndarray]:
    """Look (and lid) weights of one eye from its channels ``{name: (times, values)}``: the
    lid roles from the upper-lid channel's pitch-following part, when the layer has one
    (decision 011). What the rig writes, and what validation expects the rig to hold."""
    from usdgaze.synth.lids import lid_follow

    yaw = profile.sign("yaw") * np.asarray(samples[YAW][1], np.float64)
    pitch = profile.sign("pitch") * np.asarray(samples[PITCH][1], np.float64)
    follow = None
    if UPPER_LID in samples:
        follow = profile.sign("pitch") * lid_follow(samples[UPPER_LID][1], samples[BLINK][1],
                                                    lid_closed_deg)
    saturation = {k: profile.saturation(k) for k in ("up", "down", "sideways")}
    return mapping.look_weights(side, yaw, pitch, samples[BLINK][1], saturation, follow)


def _set_samples(layer: Sdf.Layer, path: Sdf.Path, times: np.ndarray, values) -> None:
    times = np.asarray(times).tolist()
    deque(map(layer.SetTimeSample, repeat(path, len(times)), times, values), maxlen=0)


def _uniform(prim, name, type_name, value) -> None:
    spec = Sdf.AttributeSpec(prim, name, type_name, Sdf.VariabilityUniform)
    spec.default = value


def _varying(prim, name, type_name, value) -> None:
    spec = Sdf.AttributeSpec(prim, name, type_name)
    spec.default = value


# -- reading and checking the asset -----------------------------------------------------------


def _root_prim(stage: Usd.Stage, asset: str) -> Usd.Prim:
    prim = stage.GetDefaultPrim()
    if prim and prim.IsValid():
        return prim
    roots = [p for p in stage.GetPseudoRoot().GetChildren() if p.IsDefined()]
    if len(roots) == 1:
        return roots[0]
    raise UsageError(f"--asset: {asset} has no defaultPrim and {len(roots)} root prims; set "
                     "its defaultPrim to the character's root")


def _abs_path(root: Usd.Prim, text: str, what: str) -> Sdf.Path:
    if not Sdf.Path.IsValidPathString(text):
        raise UsageError(f"{what}: '{text}' is not a prim path")
    path = Sdf.Path(text)
    if not path.IsAbsolutePath():
        path = path.MakeAbsolutePath(root.GetPath())
    if not path.IsPrimPath():
        raise UsageError(f"{what}: '{text}' is not a prim path")
    return path


def prepare_rig(asset: str | os.PathLike | None, rig: str | os.PathLike | RigProfile,
                eyes: Sequence[str] | None = None) -> RigTarget:
    """Check the asset against the profile (all before any work); raises UsageError (exit 2)
    naming a missing prim, joint or blend shape, ReadError (exit 4) for an unreadable asset."""
    profile = load_profile(rig)
    if profile.mode == "default":
        if asset is None:
            raise UsageError(f"--rig {profile.name}: a profile of mode 'default' is the built-in "
                             "character; use --rig default (or omit --rig)")
        raise UsageError("--rig default is the self-contained default character; it takes no "
                         "--asset (give --rig xform, usdskel, arkit, metahuman or a profile file)")
    if asset is None or str(asset) == "":
        raise UsageError(f"--rig {profile.name}: give the character asset with --asset")
    if eyes is not None:
        eyes = tuple(str(e) for e in eyes)
        if len(eyes) != 2 or not all(eyes):
            raise UsageError("--eyes: give two eyes, LEFT,RIGHT (the subject's left first)")
        if profile.mode not in ("xform", "usdskel"):
            raise UsageError(f"--eyes: the {profile.mode} rig drives blend shapes or curves, "
                             "not eye prims")
    stage, digest = open_stage_sha256(asset, "asset")
    root = _root_prim(stage, str(asset))
    up = UsdGeom.GetStageUpAxis(stage) if stage.HasAuthoredMetadata("upAxis") else "Y"
    mpu = (UsdGeom.GetStageMetersPerUnit(stage) if stage.HasAuthoredMetadata("metersPerUnit")
           else 0.01)
    existing = {str(p.GetPath()) for p in Usd.PrimRange.AllPrims(root)}
    target = RigTarget(profile, str(asset), digest, str(root.GetPath()), str(up), float(mpu),
                       existing)
    own = [f"{target.root}/{n}" for n in (*SCOPE_NAMES.values(), ANIM_NAME,
                                          profile.curves_prim)]
    taken = next((p for p in own if p in existing), None)
    if taken is not None:
        raise UsageError(f"--asset: {asset} already has a prim {taken}, which usdgaze writes "
                         "(is a gaze layer already composed into the asset?)")
    eye_names = eyes or profile.eyes
    if profile.mode in ("xform", "usdskel") and eye_names is None:
        raise UsageError(f"--rig {profile.name}: the profile names no eyes; give --eyes LEFT,RIGHT")
    what = "--eyes" if eyes else f"rig profile {profile.label} eyes"
    if profile.mode == "xform":
        _prepare_xform(stage, root, target, eye_names, what)
    elif profile.mode in ("usdskel", "arkit"):
        _prepare_skel(stage, root, target, eye_names if profile.mode == "usdskel" else None, what)
    return target


def _prepare_xform(stage, root, target: RigTarget, names, what: str) -> None:
    forward = np.asarray(target.profile.neutral("eye_forward"))
    for side, name in zip(SIDES, names):
        path = _abs_path(root, name, what)
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsValid():
            raise UsageError(f"{what}: the {side} eye prim {path} is not in {target.asset}")
        xf = UsdGeom.Xformable(prim)
        if not xf:
            raise UsageError(f"{what}: the {side} eye prim {path} is a "
                             f"{prim.GetTypeName() or 'typeless prim'}, not an Xformable")
        if xf.GetResetXformStack():
            raise UsageError(f"{path}: the eye resets the xform stack; usdgaze rotates eyes in "
                             "their parent's (the head's) space")
        ops = xf.GetOrderedXformOps()
        rotates = [i for i, op in enumerate(ops) if op.GetOpType() in _ROTATE3]
        if len(rotates) > 1:
            names3 = ", ".join(ops[i].GetOpName() for i in rotates)
            raise UsageError(f"{path}: the eye has {len(rotates)} three-axis rotate ops "
                             f"({names3}); usdgaze drives one")
        for op in ops:
            if op.GetOpType() != _TRANSLATE and op.GetNumTimeSamples() > 0 \
                    and (not rotates or op is not ops[rotates[0]]):
                raise UsageError(f"{path}: {op.GetOpName()} is animated; usdgaze needs the "
                                 "eye's other rotate / scale ops static")
        if rotates:
            k = rotates[0]
            op = ops[k]
            if op.IsInverseOp():
                raise UsageError(f"{path}: {op.GetOpName()} is an inverse op; usdgaze cannot "
                                 "drive it")
            pre, post = ops[:k], ops[k + 1:]
            op_name, order, type_name, new_order = (op.GetOpName(), _ROTATE3[op.GetOpType()],
                                                    op.GetAttr().GetTypeName(), None)
        else:
            pre, post = ops, []
            order_attr = xf.GetXformOpOrderAttr()
            current = [str(t) for t in (order_attr.Get() or [])]
            op_name, order, type_name = GAZE_OP, "XYZ", Sdf.ValueTypeNames.Float3
            new_order = current + [GAZE_OP]
        lin_pre, lin_post = _linear(pre), _linear(post)
        if abs(np.linalg.det(lin_pre)) < 1e-12 or abs(np.linalg.det(lin_post)) < 1e-12:
            raise UsageError(f"{path}: the eye's xform ops are degenerate (zero scale)")
        a = lin_post @ forward
        target.xform[side] = XformEye(str(path), op_name, order, type_name, new_order,
                                      np.linalg.inv(lin_pre), a / np.linalg.norm(a))
        target.eyes[side] = str(path)
    parents = {Sdf.Path(target.eyes[s]).GetParentPath() for s in SIDES}
    if target.eyes["left"] == target.eyes["right"]:
        raise UsageError(f"{what}: the left and right eye are the same prim")
    # validation pairs eyes by their parent prim; eyes under different parents keep their
    # channels on the usdgaze_L / usdgaze_R scopes instead
    target.channels_on_eyes = len(parents) == 1


def _linear(ops) -> np.ndarray:
    """The 3x3 linear part (column vectors) of a list of ops at their default time."""
    m = np.eye(3)
    for op in ops:
        row = np.array(op.GetOpTransform(Usd.TimeCode.EarliestTime()), dtype=np.float64)
        m = m @ row[:3, :3].T
    return m


def _prepare_skel(stage, root, target: RigTarget, names, what: str) -> None:
    profile = target.profile
    if profile.skeleton:
        path = _abs_path(root, profile.skeleton, f"rig profile {profile.label} skeleton")
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(path))
        if not skel:
            raise UsageError(f"rig profile {profile.label} skeleton: {path} is not a Skeleton "
                             f"in {target.asset}")
    else:
        skels = [UsdSkel.Skeleton(p) for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)]
        if not skels:
            raise UsageError(f"--asset: {target.asset} has no Skeleton under {root.GetPath()} "
                             f"(the {profile.mode} rig needs one)")
        if len(skels) > 1:
            raise UsageError(f"--asset: {target.asset} has {len(skels)} Skeletons; name one in "
                             "the rig profile's 'skeleton'")
        skel = skels[0]
    target.skeleton = str(skel.GetPath())
    source = UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets()
    if source:
        raise UsageError(f"{target.skeleton}: the Skeleton already has skel:animationSource "
                         f"{source[0]}; usdgaze would replace that animation")
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    if names is not None:
        rest = skel.GetRestTransformsAttr().Get()
        if rest is None or len(rest) != len(joints):
            raise UsageError(f"{target.skeleton}: restTransforms are missing or do not match "
                             "the joints (usdgaze animates only the eye joints)")
        for side, name in zip(SIDES, names):
            matches = [i for i, j in enumerate(joints) if j == name] or \
                      [i for i, j in enumerate(joints) if j.rsplit("/", 1)[-1] == name]
            if not matches:
                raise UsageError(f"{what}: the {side} eye joint '{name}' is not in "
                                 f"{target.skeleton}'s joints")
            if len(matches) > 1:
                raise UsageError(f"{what}: joint name '{name}' is ambiguous in "
                                 f"{target.skeleton}; give its joint path")
            i = matches[0]
            t, q, s = UsdSkel.DecomposeTransform(rest[i])
            quat = np.array([*q.GetImaginary(), q.GetReal()], dtype=np.float64)
            target.skel_eyes[side] = SkelEye(joints[i], tuple(t), quat, tuple(s))
            target.eyes[side] = joints[i]
        if target.eyes["left"] == target.eyes["right"]:
            raise UsageError(f"{what}: the left and right eye are the same joint")
    wanted = [(side, role, name) for side in SIDES
              for role, name in profile.channels(side).items()]
    if wanted:
        available = _blend_shapes(stage, root)
        missing = next((n for _, _, n in wanted if n not in available), None)
        if missing is not None:
            where = "no mesh has skel:blendShapes" if not available else \
                "not in any mesh's skel:blendShapes"
            raise UsageError(f"rig profile {profile.label}: blend shape '{missing}' is {where} "
                             f"in {target.asset}")
        target.blend_shapes = wanted


def _blend_shapes(stage, root) -> set[str]:
    names: set[str] = set()
    for prim in Usd.PrimRange(root):
        attr = prim.GetAttribute("skel:blendShapes")
        if attr and attr.HasValue():
            names.update(str(n) for n in attr.Get())
    return names


# -- audits -----------------------------------------------------------------------------------


def _numbers(value) -> np.ndarray | None:
    try:
        if hasattr(value, "GetReal"):
            return np.array([value.GetReal(), *value.GetImaginary()], dtype=np.float64)
        if len(value) and hasattr(value[0], "GetReal"):
            return np.array([[q.GetReal(), *q.GetImaginary()] for q in value], dtype=np.float64)
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None


def compare_rig_data(file_layer: Sdf.Layer, regenerated: Sdf.Layer,
                     tolerance: float) -> tuple[dict[str, Any] | None, float]:
    """Compare what the rig reads (every non-``usdgaze:`` attribute and relationship the
    regenerated layer authors) with the file. Returns (first difference or None, largest
    numeric difference within tolerance)."""
    worst = 0.0
    paths: list[Sdf.Path] = []
    regenerated.Traverse(Sdf.Path.absoluteRootPath,
                         lambda p: paths.append(p) if p.IsPropertyPath()
                         and not p.name.startswith("usdgaze:") else None)
    for path in sorted(paths):
        want = regenerated.GetObjectAtPath(path)
        got = file_layer.GetObjectAtPath(path)
        where = {"attribute": str(path)}
        if got is None:
            return {**where, "time": float("nan"), "reason": "missing from the file"}, worst
        if isinstance(want, Sdf.RelationshipSpec):
            if list(got.targetPathList.explicitItems) != list(want.targetPathList.explicitItems):
                return {**where, "time": float("nan"), "reason": "targets differ"}, worst
            continue
        pairs = [(None, got.default if got.HasDefaultValue() else None,
                  want.default if want.HasDefaultValue() else None)]
        t_got = file_layer.ListTimeSamplesForPath(path)
        t_want = regenerated.ListTimeSamplesForPath(path)
        if list(t_got) != list(t_want):
            return {**where, "time": float("nan"), "reason": "the time codes differ",
                    "file_samples": len(t_got),
                    "regenerated_samples": len(t_want)}, worst
        pairs += [(t, file_layer.QueryTimeSample(path, t), regenerated.QueryTimeSample(path, t))
                  for t in t_want]
        for t, a, b in pairs:
            if a == b:
                continue
            na, nb = _numbers(a), _numbers(b)
            diff = (float(np.max(np.abs(na - nb))) if na is not None and nb is not None
                    and na.shape == nb.shape and na.size else np.inf)
            if not diff <= tolerance:
                return {**where, "time": float("nan") if t is None else float(t),
                        "reason": "values differ", "file": str(a)[:80],
                        "regenerated": str(b)[:80]}, worst
            worst = max(worst, diff)
    return None, worst


def find_asset(recorded: str, layer_path: str | os.PathLike) -> Path | None:
    """The recorded asset path as given (relative to the current folder), else relative to
    the gaze layer's folder."""
    for candidate in (Path(recorded), Path(layer_path).parent / recorded):
        if candidate.is_file():
            return candidate
    return None
