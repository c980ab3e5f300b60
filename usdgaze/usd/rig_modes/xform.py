"""The ``xform`` rig: eye prims turned by a three-axis rotate op (decision 008).

Time samples go on the eye's own rotate op (any of the six orders, its precision kept), else
on a ``float3 xformOp:rotateXYZ:gaze`` appended to the composed asset's ``xformOpOrder``;
the usdgaze channels go on the eye prims, or on the usdgaze_L / usdgaze_R scopes when the
two eyes have different parents.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdgaze.errors import UsageError
from usdgaze.rigs import DEFAULT_NEUTRAL, RigProfile, mapping
from usdgaze.usd.contract import SIDES
from usdgaze.usd.opening import MAX_ASSET_BYTES, open_stage
from usdgaze.usd.rig_modes.base import (
    GAZE_OP,
    ROTATE3,
    ReadBack,
    RigMode,
    RigState,
    abs_path,
    set_samples,
    signed_angles,
)
from usdgaze.usd.rig_outputs import Mismatch, check_xform_eye
from usdgaze.usd.target import HeadFrame
from usdgaze.usd.writer import vec3_values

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


class XformState(RigState):
    """The two eye prims and how their rotate op receives the gaze."""

    def __init__(self, profile: RigProfile, xform: dict[str, XformEye],
                 channels_on_eyes: bool) -> None:
        super().__init__(profile, {side: eye.prim for side, eye in xform.items()})
        self.xform = xform
        self.channels_on_eyes = channels_on_eyes

    def write(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict],
              lid_closed_deg: float) -> None:
        up, facing = self.profile.neutral("up"), self.profile.neutral("facing")
        for side, samples in zip(SIDES, eyes):
            eye = self.xform[side]
            times, yaw, pitch = signed_angles(self.profile, samples)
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
            set_samples(layer, attr.path, times, vec3_values(values, eye.type_name))

    def head(self, target, target_stage: Usd.Stage, source: str) -> HeadFrame:
        """Head space is the eyes' parent prim, read from the target stage when it composes
        the character at the asset's paths, else from the asset."""
        left, right = (self.eyes[s] for s in ("left", "right"))
        head = Sdf.Path(left).GetParentPath()
        if Sdf.Path(right).GetParentPath() != head:
            raise UsageError(f"the eyes {left} and {right} have different parents; "
                             "look-at targets need both eyes under one head prim", field="target")
        profile = self.profile
        frame = HeadFrame(None, str(head), (left, right), profile.neutral("up"),
                          profile.neutral("facing"))
        composes = all(target_stage.GetPrimAtPath(p) for p in (str(head), left, right))
        if source == "target-stage" and composes:
            frame.stage, frame.source = target_stage, "target-stage"
        else:
            frame.stage = open_stage(target.asset, "asset", MAX_ASSET_BYTES)
            frame.source = "asset"
        return frame


class XformMode(RigMode):
    name = "xform"
    profile_keys = frozenset({"eyes", "neutral", "signs", "limits_deg"})
    takes_eyes = True
    orders_ops = True

    def prepare(self, stage, root, target, names, what: str) -> XformState:
        forward = np.asarray(target.profile.neutral("eye_forward"))
        xform: dict[str, XformEye] = {}
        for side, name in zip(SIDES, names):
            path = abs_path(root, name, what)
            xform[side] = _eye(stage, path, side, target.asset, forward, what)
        if xform["left"].prim == xform["right"].prim:
            raise UsageError(f"{what}: the left and right eye are the same prim")
        # validation pairs eyes by their parent prim; eyes under different parents keep their
        # channels on the usdgaze_L / usdgaze_R scopes instead
        parents = {Sdf.Path(xform[s].prim).GetParentPath() for s in SIDES}
        return XformState(target.profile, xform, len(parents) == 1)

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        paths = {side: str(ctx.map_path(Sdf.Path(str(ctx.recorded_eyes.get(side, "")))))
                 for side in ctx.samples}
        return read_eyes(ctx, paths)


def read_eyes(ctx: ReadBack, paths: dict[str, str], lids=None) -> list[Mismatch]:
    """Each eye prim's composed xform ops against its channels (and, with ``lids``, what
    ``lids(stage, path, side, samples)`` finds of the lids beside it)."""
    profile = ctx.profile
    neutral = DEFAULT_NEUTRAL if profile is None else {
        k: profile.neutral(k) for k in ("up", "facing", "eye_forward")}
    signs = (1.0, 1.0) if profile is None else (profile.sign("yaw"), profile.sign("pitch"))
    out: list[Mismatch] = []
    for side, s in ctx.samples.items():
        path = paths[side]
        prim = ctx.stage.GetPrimAtPath(path) if Sdf.Path.IsValidPathString(path) else None
        found = check_xform_eye(prim, s, neutral, signs, ctx.tolerance_deg) if prim else None
        if found is not None:
            out.append(found)
        if prim and lids is not None:
            out += lids(ctx.stage, path, side, s)
    return out


def _eye(stage, path: Sdf.Path, side: str, asset: str, forward: np.ndarray,
         what: str) -> XformEye:
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsValid():
        raise UsageError(f"{what}: the {side} eye prim {path} is not in {asset}")
    xf = UsdGeom.Xformable(prim)
    if not xf:
        raise UsageError(f"{what}: the {side} eye prim {path} is a "
                         f"{prim.GetTypeName() or 'typeless prim'}, not an Xformable")
    if xf.GetResetXformStack():
        raise UsageError(f"{path}: the eye resets the xform stack; usdgaze rotates eyes in "
                         "their parent's (the head's) space")
    ops = xf.GetOrderedXformOps()
    rotates = [i for i, op in enumerate(ops) if op.GetOpType() in ROTATE3]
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
        op_name, order, type_name, new_order = (op.GetOpName(), ROTATE3[op.GetOpType()],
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
    return XformEye(str(path), op_name, order, type_name, new_order, np.linalg.inv(lin_pre),
                    a / np.linalg.norm(a))


def _linear(ops) -> np.ndarray:
    """The 3x3 linear part (column vectors) of a list of ops at their default time."""
    m = np.eye(3)
    for op in ops:
        row = np.array(op.GetOpTransform(Usd.TimeCode.EarliestTime()), dtype=np.float64)
        m = m @ row[:3, :3].T
    return m


MODE = XformMode()
