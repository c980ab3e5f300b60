"""The ``metahuman`` rig: curves. ``def Scope <root>/usdgaze_Curves`` (the profile's
``curves_prim``) holds one time-sampled ``float`` attribute per curve, named exactly as the
curve (``eyeLookUpL`` ...), so an importer maps them 1:1 (decision 008)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from pxr import Sdf

from usdgaze.usd.contract import SIDES, YAW
from usdgaze.usd.rig_modes.base import (
    ReadBack,
    RigMode,
    RigState,
    check_channels,
    eye_weights,
    set_samples,
)
from usdgaze.usd.rig_outputs import Mismatch, check_weights, samples_at

#: the roles a metahuman profile names for each eye (one of each tuple)
REQUIRED_ROLES = (("blink",), ("lookUp",), ("lookDown",), ("lookLeft", "lookIn"),
                  ("lookRight", "lookOut"))


class CurvesState(RigState):
    """Nothing to find on the asset: the curves Scope is the layer's own prim."""

    def write(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict],
              lid_closed_deg: float) -> None:
        prim = Sdf.PrimSpec(root, self.profile.curves_prim, Sdf.SpecifierDef, "Scope")
        prim.customData = {"usdgaze": {"rig": self.profile.name, "mode": "metahuman"}}
        for side, samples in zip(SIDES, eyes):
            times = samples[YAW][0]
            weights = eye_weights(self.profile, side, samples, lid_closed_deg)
            for role, name in self.profile.channels(side).items():
                attr = Sdf.AttributeSpec(prim, name, Sdf.ValueTypeNames.Float)
                set_samples(layer, attr.path, times,
                            weights[role].astype(np.float32).tolist())


class MetahumanMode(RigMode):
    name = "metahuman"
    profile_keys = frozenset({"channels", "saturation_deg", "curves_prim", "signs",
                              "limits_deg"})

    def check_profile(self, data: dict[str, Any], where: str) -> None:
        check_channels(data, where, self.name, REQUIRED_ROLES)

    def prepare(self, stage, root, target, names, what: str) -> CurvesState:
        return CurvesState(target.profile)

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        if ctx.root is None:
            return []
        prim = ctx.stage.GetPrimAtPath(ctx.root.AppendChild(ctx.profile.curves_prim))
        where = str(prim.GetPath()) if prim else str(ctx.root)

        def at(name, times):
            attr = prim.GetAttribute(name) if prim else None
            if not attr or not attr.HasAuthoredValue():
                return None
            return samples_at(attr, times)
        out = []
        for side, s in ctx.samples.items():
            found = check_weights(side, s, ctx.profile, ctx.provenance, at, where, lambda n: n)
            if found is not None:
                out.append(found)
        return out


MODE = MetahumanMode()
