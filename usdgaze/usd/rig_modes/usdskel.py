"""The ``usdskel`` rig: a ``SkelAnimation`` of the two eye joints (decision 008).

``def SkelAnimation <root>/usdgaze_EyeAnim`` animates only the eye joints (``joints`` = the
two eye joints, ``translations`` / ``scales`` their rest values as defaults, ``quatf[]
rotations`` sampled), optionally the lids as ``blendShapes`` / ``blendShapeWeights``; an
``over`` on the Skeleton binds it (``SkelBindingAPI``, ``skel:animationSource``). The
usdgaze channels go on the usdgaze_L / usdgaze_R scopes. The ``arkit`` mode
(:mod:`usdgaze.usd.rig_modes.arkit`) is this animation with blend shapes only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf, Usd, UsdSkel, Vt

from usdgaze.errors import InputError, UsageError
from usdgaze.rigs import RigProfile, mapping
from usdgaze.usd.contract import PITCH, SIDES, YAW
from usdgaze.usd.opening import MAX_ASSET_BYTES, open_stage
from usdgaze.usd.rig_modes.base import (
    ANIM_NAME,
    ReadBack,
    RigMode,
    RigState,
    abs_path,
    eye_weights,
    set_samples,
    signed_angles,
    uniform,
    varying,
)
from usdgaze.usd.rig_outputs import Mismatch, angle_deg, check_weights, samples_at, turned_elsewhere
from usdgaze.usd.target import HeadFrame

#: the roles a usdskel profile may map to blend shapes (the lids)
LID_ROLES = ("blink", "upperLidUp", "upperLidDown")


@dataclass
class SkelEye:
    joint: str
    translation: tuple
    rotation: np.ndarray  # rest rotation, quaternion x y z w
    scale: tuple


class SkelState(RigState):
    """The Skeleton, its eye joints' rest values and the blend shapes the animation drives."""

    def __init__(self, profile: RigProfile, skeleton: str, skel_eyes: dict[str, SkelEye],
                 blend_shapes: list[tuple[str, str, str]]) -> None:
        super().__init__(profile, {side: eye.joint for side, eye in skel_eyes.items()})
        self.skeleton = skeleton
        self.skel_eyes = skel_eyes
        self.blend_shapes = blend_shapes  # (side, role, name)

    def write(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict],
              lid_closed_deg: float) -> None:
        anim = Sdf.PrimSpec(root, ANIM_NAME, Sdf.SpecifierDef, "SkelAnimation")
        times = eyes[0][YAW][0]
        types = Sdf.ValueTypeNames
        joints = [self.skel_eyes[s].joint for s in SIDES] if self.skel_eyes else []
        uniform(anim, "joints", types.TokenArray, joints)
        if joints:
            up, facing = self.profile.neutral("up"), self.profile.neutral("facing")
            quats = []
            for side, samples in zip(SIDES, eyes):
                _, yaw, pitch = signed_angles(self.profile, samples)
                rest = mapping.quat_to_matrices(self.skel_eyes[side].rotation[None, :])[0]
                quats.append(mapping.quat_from_matrices(
                    mapping.fick_matrices(yaw, pitch, up, facing) @ rest))
            q = np.stack(quats, axis=1).astype(np.float32)  # (n, 2, 4) x y z w
            varying(anim, "translations", types.Float3Array,
                    [self.skel_eyes[s].translation for s in SIDES])
            varying(anim, "scales", types.Half3Array, [self.skel_eyes[s].scale for s in SIDES])
            rotations = Sdf.AttributeSpec(anim, "rotations", types.QuatfArray)
            set_samples(layer, rotations.path, times, map(Vt.QuatfArray.FromNumpy, q))
        if self.blend_shapes:
            uniform(anim, "blendShapes", types.TokenArray, [n for _, _, n in self.blend_shapes])
            per_side = {}
            for side, samples in zip(SIDES, eyes):
                per_side[side] = eye_weights(self.profile, side, samples, lid_closed_deg)
            w = np.stack([per_side[s][role] for s, role, _ in self.blend_shapes],
                         axis=1).astype(np.float32)
            weights = Sdf.AttributeSpec(anim, "blendShapeWeights", types.FloatArray)
            set_samples(layer, weights.path, times, map(Vt.FloatArray.FromNumpy, w))
        skel = Sdf.CreatePrimInLayer(layer, self.skeleton)
        skel.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
        rel = Sdf.RelationshipSpec(skel, "skel:animationSource", custom=False)
        rel.targetPathList.explicitItems = [anim.path]

    def head(self, target, target_stage: Usd.Stage, source: str) -> HeadFrame:
        """Head space is the eye joints' parent joint at rest (the Skeleton has no animation
        of its own: decision 008), carried by the Skeleton prim's world transform."""
        if not self.skel_eyes:  # blend shapes only (arkit)
            return super().head(target, target_stage, source)
        left, right = (self.eyes[s] for s in ("left", "right"))
        head = left.rsplit("/", 1)[0] if "/" in left else ""
        if (right.rsplit("/", 1)[0] if "/" in right else "") != head or not head:
            raise UsageError(f"the eye joints {left} and {right} need one parent "
                             "joint (the head) to aim from", field="target")
        profile = self.profile
        composes = bool(target_stage.GetPrimAtPath(self.skeleton))
        if source == "target-stage" and composes:
            stage, where = target_stage, "target-stage"
        else:
            stage, where = open_stage(target.asset, "asset", MAX_ASSET_BYTES), "asset"
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(self.skeleton))
        joints = [str(j) for j in skel.GetJointsAttr().Get()]
        if head not in joints:
            raise UsageError(f"the head joint {head} is not in {self.skeleton}'s "
                             "joints", field="target")
        rest = skel.GetRestTransformsAttr().Get()
        skel_space = UsdSkel.ConcatJointTransforms(UsdSkel.Topology(joints), rest)
        mats = np.array([np.array(skel_space[joints.index(j)]) for j in (head, left, right)])
        return HeadFrame(stage, head, (left, right), profile.neutral("up"),
                         profile.neutral("facing"), where, self.skeleton, mats)


class UsdSkelMode(RigMode):
    name = "usdskel"
    profile_keys = frozenset({"eyes", "skeleton", "channels", "neutral", "signs", "limits_deg"})
    takes_eyes = True

    def check_profile(self, data: dict[str, Any], where: str) -> None:
        if "channels" in data:
            extra = [r for s in SIDES for r in data["channels"][s] if r not in LID_ROLES]
            if extra:
                raise InputError(f"{where}: channels/{extra[0]}: a usdskel profile maps only "
                                 "the lids ('blink', 'upperLidUp', 'upperLidDown') as blend "
                                 "shapes")

    def prepare(self, stage, root, target, names, what: str) -> SkelState:
        return prepare_skel(stage, root, target, names, what)

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        if ctx.root is None:
            return []
        return read_skel(ctx)


def prepare_skel(stage, root, target, names, what: str) -> SkelState:
    """The Skeleton (the profile's, else the only one), its eye joints ``names`` (None: no
    joints, blend shapes only) and the profile's blend shapes, checked on the asset."""
    profile = target.profile
    skel = _skeleton(stage, root, target)
    skeleton = str(skel.GetPath())
    source = UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets()
    if source:
        raise UsageError(f"{skeleton}: the Skeleton already has skel:animationSource "
                         f"{source[0]}; usdgaze would replace that animation")
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    skel_eyes: dict[str, SkelEye] = {}
    if names is not None:
        rest = skel.GetRestTransformsAttr().Get()
        if rest is None or len(rest) != len(joints):
            raise UsageError(f"{skeleton}: restTransforms are missing or do not match "
                             "the joints (usdgaze animates only the eye joints)")
        for side, name in zip(SIDES, names):
            matches = [i for i, j in enumerate(joints) if j == name] or \
                      [i for i, j in enumerate(joints) if j.rsplit("/", 1)[-1] == name]
            if not matches:
                raise UsageError(f"{what}: the {side} eye joint '{name}' is not in "
                                 f"{skeleton}'s joints")
            if len(matches) > 1:
                raise UsageError(f"{what}: joint name '{name}' is ambiguous in "
                                 f"{skeleton}; give its joint path")
            i = matches[0]
            t, q, s = UsdSkel.DecomposeTransform(rest[i])
            quat = np.array([*q.GetImaginary(), q.GetReal()], dtype=np.float64)
            skel_eyes[side] = SkelEye(joints[i], tuple(t), quat, tuple(s))
        if skel_eyes["left"].joint == skel_eyes["right"].joint:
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
    return SkelState(profile, skeleton, skel_eyes, wanted)


def _skeleton(stage, root, target) -> UsdSkel.Skeleton:
    profile = target.profile
    if profile.skeleton:
        path = abs_path(root, profile.skeleton, f"rig profile {profile.label} skeleton")
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(path))
        if not skel:
            raise UsageError(f"rig profile {profile.label} skeleton: {path} is not a Skeleton "
                             f"in {target.asset}")
        return skel
    skels = [UsdSkel.Skeleton(p) for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)]
    if not skels:
        raise UsageError(f"{target.asset} has no Skeleton under {root.GetPath()} "
                         f"(the {profile.mode} rig needs one)", field="asset")
    if len(skels) > 1:
        raise UsageError(f"{target.asset} has {len(skels)} Skeletons; name one in "
                         "the rig profile's 'skeleton'", field="asset")
    return skels[0]


def _blend_shapes(stage, root) -> set[str]:
    names: set[str] = set()
    for prim in Usd.PrimRange(root):
        attr = prim.GetAttribute("skel:blendShapes")
        if attr and attr.HasValue():
            names.update(str(n) for n in attr.Get())
    return names


def read_skel(ctx: ReadBack) -> list[Mismatch]:
    """The animation's eye-joint rotations (Fick(yaw, pitch) x rest) and blend-shape weights
    against the channels."""
    stage, root, profile, tol = ctx.stage, ctx.root, ctx.profile, ctx.tolerance_deg
    anim_prim = stage.GetPrimAtPath(root.AppendChild(ANIM_NAME))
    anim = UsdSkel.Animation(anim_prim)
    if not anim:
        return []
    out = []
    skel = next((UsdSkel.Skeleton(p) for p in Usd.PrimRange(stage.GetPrimAtPath(root),
                                                            Usd.TraverseInstanceProxies())
                 if p.IsA(UsdSkel.Skeleton) and anim_prim.GetPath() in
                 UsdSkel.BindingAPI(p).GetAnimationSourceRel().GetTargets()), None)
    joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    shapes = [str(n) for n in (anim.GetBlendShapesAttr().Get() or [])]
    if skel is None:
        return [Mismatch(str(anim_prim.GetPath()), "skel:animationSource", float("nan"), None,
                         f"a Skeleton under {root} bound to {anim_prim.GetPath()}", 1,
                         "no Skeleton plays usdgaze's eye animation")]
    skel_joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    rest = skel.GetRestTransformsAttr().Get()
    neutral = {k: profile.neutral(k) for k in ("up", "facing")}
    eyes = ctx.recorded_eyes
    for side, samples in ctx.samples.items():
        times, yaw, pitch = samples[YAW][0], samples[YAW][1], samples[PITCH][1]
        joint = eyes.get(side)
        if joint in joints and joint in skel_joints and rest is not None:
            i = joints.index(joint)
            _, q, _ = UsdSkel.DecomposeTransform(rest[skel_joints.index(joint)])
            rest_m = mapping.quat_to_matrices(np.array([[*q.GetImaginary(), q.GetReal()]]))[0]
            quats = samples_at(anim.GetRotationsAttr(), times)[:, i, :]  # x y z w
            fick = mapping.quat_to_matrices(quats) @ np.linalg.inv(rest_m)
            facing = np.asarray(neutral["facing"], np.float64)
            got = fick @ (facing / np.linalg.norm(facing))
            want = mapping.gaze_directions(profile.sign("yaw") * yaw,
                                           profile.sign("pitch") * pitch, neutral["up"],
                                           neutral["facing"])
            with np.errstate(invalid="ignore"):
                angle = angle_deg(got, want)
            bad = ~(angle <= tol)
            if bad.any():
                out.append(turned_elsewhere(times, bad, angle, yaw, pitch, tol,
                                            str(anim_prim.GetPath()), f"rotations[{joint}]",
                                            f"the {side} eye joint's rotation turns it"))
        if shapes:
            table = samples_at(anim.GetBlendShapeWeightsAttr(), times)  # (n, shapes)

            def at(name, times, table=table):
                return table[:, shapes.index(name)] if name in shapes else None
            found = check_weights(side, samples, profile, ctx.provenance, at,
                                  str(anim_prim.GetPath()),
                                  lambda n: f"blendShapeWeights[{n}]")
            if found is not None:
                out.append(found)
    return out


MODE = UsdSkelMode()
