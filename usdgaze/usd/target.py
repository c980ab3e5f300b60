"""Look-at targets from a scene: a prim's world position, frame by frame, in head space
(docs/decisions/010-look-at-target.md).

The target prim is found in ``--target-stage`` if given, else in the ``--asset`` stage. Its
world position is read with one ``UsdGeom.XformCache`` per stage at every whole frame of the
shot (time codes scaled by the stage's ``timeCodesPerSecond`` against the shot's fps), taken
into the character's head space and interpolated linearly to the layer's sub-frame time
codes in numpy.

Head space: the default character's head sits at the world origin facing +Z (Y up, its eyes
at (+-interocular/2, 2.5 cm, 7.6 cm)); a rigged character's head is its eyes' parent prim,
with the profile's ``neutral.up`` / ``neutral.facing`` axes (decision 008), read from the
target stage when that stage composes the character at the asset's paths (so a character
moving in the shot is followed), else from the asset.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdgaze.errors import UsageError, ref
from usdgaze.provenance import TargetRecord
from usdgaze.rigs import mapping
from usdgaze.synth.reference import ReferenceTrack, interpolate
from usdgaze.usd.opening import open_stage_sha256

DEFAULT_MPU = 0.01  # the default character is in centimetres
DEFAULT_EYE_HEIGHT_CM, DEFAULT_EYE_DEPTH_CM = 2.5, 7.6  # usdgaze.usd.writer.EYE_CENTRES_CM


def _stage_info(stage: Usd.Stage) -> tuple[str, float, float]:
    up = str(UsdGeom.GetStageUpAxis(stage)) if stage.HasAuthoredMetadata("upAxis") else "Y"
    mpu = (float(UsdGeom.GetStageMetersPerUnit(stage))
           if stage.HasAuthoredMetadata("metersPerUnit") else DEFAULT_MPU)
    return up, mpu, float(stage.GetTimeCodesPerSecond())


def _prim(stage: Usd.Stage, text: str, where: str) -> Usd.Prim:
    if not text or not Sdf.Path.IsValidPathString(text):
        raise UsageError(f"'{text}' is not a prim path", field="target")
    path = Sdf.Path(text)
    if not path.IsAbsolutePath():
        root = stage.GetDefaultPrim()
        if not root:
            raise UsageError(f"'{text}' is relative and {where} has no defaultPrim; "
                             "give an absolute prim path", field="target")
        path = path.MakeAbsolutePath(root.GetPath())
    if not path.IsPrimPath():
        raise UsageError(f"'{text}' is not a prim path", field="target")
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsValid() or not prim.IsActive():
        raise UsageError(f"prim {path} is not in {where}", field="target")
    return prim


def _matrices(prims: list[Usd.Prim], times: np.ndarray) -> np.ndarray:
    """(len(prims), N, 4, 4) local-to-world matrices (row vectors, USD's convention) at the
    stage time codes ``times``: one XformCache, one call per prim and frame."""
    out = np.empty((len(prims), times.size, 4, 4))
    cache = UsdGeom.XformCache()
    for k, t in enumerate(times.tolist()):
        cache.SetTime(Usd.TimeCode(t))
        for i, prim in enumerate(prims):
            out[i, k] = cache.GetLocalToWorldTransform(prim)
    return out


@dataclass
class HeadFrame:
    """Where the character's head is: a stage and the head / eye prims, or the default
    character at the origin."""

    stage: Usd.Stage | None
    head: str = ""
    eyes: tuple[str, str] = ("", "")
    up: tuple = (0.0, 1.0, 0.0)
    facing: tuple = (0.0, 0.0, 1.0)
    source: str = "default"  # default | asset | target-stage
    skeleton: str = ""  # usdskel: the Skeleton prim; then head / eyes are joint paths
    joints: np.ndarray | None = None  # usdskel: (3, 4, 4) skel-space rest of head, eye L, R

    def positions(self, frames: np.ndarray, fps: float, interocular_mm: float):
        """Per frame: head world matrices (N, 4, 4), eye centres in head coordinates
        (2, N, 3), the stage's metres per unit and up axis."""
        if self.stage is None:
            n = frames.size
            half = 0.05 * interocular_mm  # mm -> cm, halved
            eyes = np.array([[half, DEFAULT_EYE_HEIGHT_CM, DEFAULT_EYE_DEPTH_CM],
                             [-half, DEFAULT_EYE_HEIGHT_CM, DEFAULT_EYE_DEPTH_CM]])
            return (np.broadcast_to(np.eye(4), (n, 4, 4)), np.repeat(eyes[:, None], n, axis=1),
                    DEFAULT_MPU, "Y")
        up, mpu, tcps = _stage_info(self.stage)
        if self.joints is not None:  # rest pose joints carried by the Skeleton's xform
            skel = _matrices([self.stage.GetPrimAtPath(self.skeleton)], frames * tcps / fps)[0]
            m = np.einsum("jab,nbc->jnac", self.joints, skel)
        else:
            prims = [self.stage.GetPrimAtPath(p) for p in (self.head, *self.eyes)]
            m = _matrices(prims, frames * tcps / fps)
        head_inv = np.linalg.inv(m[0])
        eye_origin = m[1:, :, 3, :]  # the eyes' world origins (row 3 of a row-vector matrix)
        eyes = np.einsum("enj,nji->eni", eye_origin, head_inv)[..., :3]
        return m[0], eyes, mpu, up


@dataclass
class LookAtTarget:
    """A checked look-at target: everything :meth:`track` needs and the provenance."""

    prim: str
    stage_path: str  # as given
    stage_sha256: str
    source: str  # "target-stage" or "asset"
    stage: Usd.Stage
    head: HeadFrame = field(default_factory=lambda: HeadFrame(None))

    def provenance(self) -> TargetRecord:
        return TargetRecord(self.prim, self.stage_path, self.stage_sha256, self.source,
                            self.head.source)

    def track(self, time_codes: np.ndarray, spec) -> ReferenceTrack:
        """The target relative to the point between the eyes, in head axes (L, U, F) and
        metres, at the layer's ``time_codes`` (frames)."""
        fps = float(spec.fps.value)
        frames = np.arange(spec.frame_start, spec.frame_end + 1, dtype=float)
        up, mpu, tcps = _stage_info(self.stage)
        target = _matrices([self.stage.GetPrimAtPath(self.prim)], frames * tcps / fps)[0]
        head_m, eyes, head_mpu, head_up = self.head.positions(frames, fps,
                                                              spec.options.interocular_mm)
        if up != head_up:
            raise UsageError(f"{self.stage_path} is {up}-up but the character is "
                             f"{head_up}-up; give the target in a stage with the character's "
                             "up axis", field="target")
        world = target[:, 3, :].copy()
        world[:, :3] *= mpu / head_mpu  # into the head stage's units
        point = np.einsum("nj,nji->ni", world, np.linalg.inv(head_m))[:, :3]
        centre = eyes.mean(axis=0)
        basis = mapping.head_basis(self.head.up, self.head.facing)  # columns L, U, F
        point_luf = ((point - centre) @ basis) * head_mpu
        eyes_luf = ((eyes - centre[None]) @ basis) * head_mpu
        tc = np.asarray(time_codes, dtype=float)
        if tc.size == frames.size and np.array_equal(tc, frames):
            return ReferenceTrack(point_luf, eyes_luf)
        return ReferenceTrack(interpolate(tc, frames, point_luf),
                              np.stack([interpolate(tc, frames, e) for e in eyes_luf]))


def prepare_target(target: str | None, target_stage: str | os.PathLike | None,
                   asset: str | os.PathLike | None, rig_target=None) -> LookAtTarget | None:
    """Check the target before any synthesis: None without ``target``; UsageError (exit 2)
    for no stage or a missing prim, ReadError (exit 4) for an unreadable stage."""
    if target is None:
        if target_stage is not None:
            raise UsageError(f"give the look-at prim with {ref('target')} PRIM",
                             field="target_stage")
        return None
    if target_stage is not None:
        stage, digest = open_stage_sha256(target_stage, "stage")
        stage_path, source = str(target_stage), "target-stage"
    elif asset is not None:
        stage, digest = open_stage_sha256(asset, "asset")
        stage_path, source = str(asset), "asset"
    else:
        raise UsageError(f"{ref('target')} {target}: give the stage it is in with "
                         f"{ref('target_stage')} SHOT.usd (or {ref('asset')})")
    prim = _prim(stage, str(target), stage_path)
    look = LookAtTarget(str(prim.GetPath()), stage_path, digest, source, stage)
    if rig_target is not None:  # the rig's mode knows where its head is
        look.head = rig_target.rig.head(rig_target, stage, source)
    return look
