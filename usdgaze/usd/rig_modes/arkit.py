"""The ``arkit`` rig: the usdskel animation with blend shapes only, the 14 ARKit eye shapes
(names from the profile's ``channels``), weights from the channels over ``saturation_deg``
(decision 008)."""

from __future__ import annotations

from typing import Any

from usdgaze.usd.rig_modes.base import ReadBack, RigMode, check_channels
from usdgaze.usd.rig_modes.usdskel import SkelState, prepare_skel, read_skel
from usdgaze.usd.rig_outputs import Mismatch

#: the roles an arkit profile names for each eye (one of each tuple)
REQUIRED_ROLES = (("blink",), ("lookUp",), ("lookDown",), ("lookIn", "lookLeft"),
                  ("lookOut", "lookRight"))


class ArkitMode(RigMode):
    name = "arkit"
    profile_keys = frozenset({"skeleton", "channels", "saturation_deg", "signs", "limits_deg"})

    def check_profile(self, data: dict[str, Any], where: str) -> None:
        check_channels(data, where, self.name, REQUIRED_ROLES)

    def prepare(self, stage, root, target, names, what: str) -> SkelState:
        return prepare_skel(stage, root, target, None, what)  # no eye joints

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        if ctx.root is None:
            return []
        return read_skel(ctx)


MODE = ArkitMode()
