"""Gaze layers over a character asset, through a rig profile (docs/design.md, "Rig profiles").

:func:`prepare_rig` opens the asset and checks everything the profile needs before any
synthesis; the profile's mode (:mod:`usdgaze.usd.rig_modes`: eye prims and their xform
ops, the Skeleton, joints, blend shapes) finds what it drives, and the :class:`RigTarget`
it returns builds the layer: the channels here, the rig data by the mode. The layer does
not sublayer the asset (docs/decisions/008): it holds ``over`` specs at the asset's own
paths, so it composes over the asset as a stronger sublayer, or referenced together with it
under the same default prim. Its only ``def`` specs are prims of its own: ``usdgaze_L`` /
``usdgaze_R`` channel scopes, a ``usdgaze_EyeAnim`` SkelAnimation, a curves Scope.

Writes go through Sdf inside one ``Sdf.ChangeBlock``, time samples through
``map(layer.SetTimeSample, ...)`` as in :mod:`usdgaze.usd.writer`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdgaze.errors import UsageError, ref
from usdgaze.provenance import RigRecord, recorded_option
from usdgaze.rigs import RigProfile, load_profile
from usdgaze.usd.contract import SIDES
from usdgaze.usd.opening import open_stage_sha256
from usdgaze.usd.rig_modes import RigState, rig_mode
from usdgaze.usd.rig_modes.base import ANIM_NAME, GAZE_OP  # noqa: F401 - GAZE_OP for callers
from usdgaze.usd.schema import GAZE_API
from usdgaze.usd.writer import LayerTiming, new_layer, write_gaze_channels

SCOPE_NAMES = {"left": "usdgaze_L", "right": "usdgaze_R"}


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
    #: what the profile's mode found on the asset (its own state: eyes, joints, shapes)
    rig: RigState | None = field(default=None)

    @property
    def eyes(self) -> dict[str, str]:
        """side -> the eye prim or joint path the rig drives (none for blend shapes)."""
        return self.rig.eyes if self.rig is not None else {}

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
        lid_closed = float(closed) if isinstance(closed, (int, float)) else 50.0
        layer = new_layer()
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
                if self.rig.channels_on_eyes:
                    prim = Sdf.CreatePrimInLayer(layer, self.eyes[side])
                else:
                    prim = Sdf.PrimSpec(root, SCOPE_NAMES[side], Sdf.SpecifierDef, "Scope")
                prim.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[GAZE_API]))
                prim.customData = {"usdgaze": provenance}
                write_gaze_channels(layer, prim, side, samples, rotate=False)
            self.rig.write(layer, root, eyes, lid_closed)
        return layer


# -- reading and checking the asset -----------------------------------------------------------


def _root_prim(stage: Usd.Stage, asset: str) -> Usd.Prim:
    prim = stage.GetDefaultPrim()
    if prim and prim.IsValid():
        return prim
    roots = [p for p in stage.GetPseudoRoot().GetChildren() if p.IsDefined()]
    if len(roots) == 1:
        return roots[0]
    raise UsageError(f"{asset} has no defaultPrim and {len(roots)} root prims; set "
                     "its defaultPrim to the character's root", field="asset")


def prepare_rig(asset: str | os.PathLike | None, rig: str | os.PathLike | RigProfile,
                eyes: Sequence[str] | None = None) -> RigTarget:
    """Check the asset against the profile (all before any work); raises UsageError (exit 2)
    naming a missing prim, joint or blend shape, ReadError (exit 4) for an unreadable asset."""
    profile = load_profile(rig)
    mode = rig_mode(profile.mode)
    mode.check_request(profile, asset)
    if asset is None or str(asset) == "":
        raise UsageError(f"{ref('rig')} {profile.name}: give the character asset with "
                         f"{ref('asset')}")
    if eyes is not None:
        eyes = tuple(str(e) for e in eyes)
        if len(eyes) != 2 or not all(eyes):
            raise UsageError("give two eyes, LEFT,RIGHT (the subject's left first)", field="eyes")
        if not mode.takes_eyes:
            raise UsageError(f"the {profile.mode} rig drives blend shapes or curves, "
                             "not eye prims", field="eyes")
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
        raise UsageError(f"{asset} already has a prim {taken}, which usdgaze writes "
                         "(is a gaze layer already composed into the asset?)", field="asset")
    eye_names = eyes or profile.eyes
    if mode.takes_eyes and eye_names is None:
        raise UsageError(f"{ref('rig')} {profile.name}: the profile names no eyes; give "
                         f"{ref('eyes')} LEFT,RIGHT")
    what = ref("eyes") if eyes else f"rig profile {profile.label} eyes"
    target.rig = mode.prepare(stage, root, target, eye_names, what)
    return target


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
