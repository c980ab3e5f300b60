"""What every rig mode is (docs/decisions/028): a :class:`RigMode` checks a profile's
mode-specific keys, prepares an asset (finds the prims, joints or blend shapes it drives and
returns a :class:`RigState` of its own) and reads back what it wrote for validation; the
state writes a shot's rig data into the layer and gives the head a look-at target aims from.

Also the small pieces several modes share: the rig weights of one eye, Sdf writes of
samples, a profile's prim path made absolute.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import repeat
from typing import TYPE_CHECKING, Any

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdgaze.errors import InputError, UsageError
from usdgaze.rigs import RigProfile, mapping
from usdgaze.usd.contract import BLINK, PITCH, SIDES, UPPER_LID, YAW

if TYPE_CHECKING:  # for annotations only: these modules import the modes
    from usdgaze.usd.rig_outputs import Mismatch
    from usdgaze.usd.rigs import RigTarget
    from usdgaze.usd.target import HeadFrame

ANIM_NAME = "usdgaze_EyeAnim"
GAZE_OP = "xformOp:rotateXYZ:gaze"
ROTATE3 = {
    UsdGeom.XformOp.TypeRotateXYZ: "XYZ", UsdGeom.XformOp.TypeRotateXZY: "XZY",
    UsdGeom.XformOp.TypeRotateYXZ: "YXZ", UsdGeom.XformOp.TypeRotateYZX: "YZX",
    UsdGeom.XformOp.TypeRotateZXY: "ZXY", UsdGeom.XformOp.TypeRotateZYX: "ZYX",
}


class RigState:
    """What a mode found on one asset, and how it writes a shot there. Each mode's state is
    its own class; this one drives nothing but the channels (a mode with no rig data)."""

    #: the usdgaze channels go on the eye prims (over) rather than usdgaze_L / usdgaze_R
    channels_on_eyes = False

    def __init__(self, profile: RigProfile, eyes: dict[str, str] | None = None) -> None:
        self.profile = profile
        self.eyes = dict(eyes or {})  # side -> the eye prim or joint path it drives

    def write(self, layer: Sdf.Layer, root: Sdf.PrimSpec, eyes: Sequence[dict],
              lid_closed_deg: float) -> None:
        """Author the rig data of a shot (``eyes``: per side ``{channel: (times, values)}``)
        inside the caller's ``Sdf.ChangeBlock``."""

    def head(self, target: RigTarget, target_stage: Usd.Stage, source: str) -> HeadFrame:
        """Where a look-at target is aimed from (:mod:`usdgaze.usd.target`)."""
        raise UsageError(f"the {self.profile.mode} rig has no eye prims or joints to "
                         "aim from; look-at targets work with the default character and the "
                         "xform and usdskel rigs", field="target")


@dataclass
class ReadBack:
    """One gaze layer as validation reads it back (:mod:`usdgaze.usd.rig_outputs`): the
    composed stage, the layer's default prim mapped into it, the eyes' channels."""

    stage: Usd.Stage
    root: Sdf.Path | None
    profile: RigProfile | None  # None for the default character
    samples: dict[str, dict]  # side -> {channel: (times, values)}
    paths: dict[str, str]  # side -> the prim holding the channels
    recorded_eyes: dict[str, str]  # the eyes the layer's provenance names
    provenance: dict
    tolerance_deg: float
    map_path: Callable[[Sdf.Path], Sdf.Path] = field(default=lambda p: p)


class RigMode:
    """A rig mode: subclasses set :attr:`name` and :attr:`profile_keys` and override what
    they do. Instances hold no state of a shot or an asset (that is the :class:`RigState`)."""

    name = ""
    #: the profile keys beyond the common ones this mode reads (any other is refused)
    profile_keys: frozenset[str] = frozenset()
    #: drives eye prims or joints named by the profile's ``eyes`` or ``--eyes``
    takes_eyes = False
    #: appends its op to the asset's xformOpOrder (validated against the asset's order)
    orders_ops = False

    def check_profile(self, data: dict[str, Any], where: str) -> None:
        """What the schema cannot say about this mode's keys; raises InputError."""

    def check_request(self, profile: RigProfile, asset) -> None:
        """Refuse an (asset, profile) request this mode cannot serve; raises UsageError."""

    def prepare(self, stage: Usd.Stage, root: Usd.Prim, target: RigTarget,
                names: tuple[str, str] | None, what: str) -> RigState:
        """Check the asset for what this mode drives (all before synthesis); ``names`` are
        the eyes to drive (``what`` names where they came from in messages)."""
        return RigState(target.profile)

    def read_alone(self, layer: Sdf.Layer, samples: dict[str, dict], paths: dict[str, str],
                   provenance: dict, tolerance_deg: float) -> list[Mismatch] | None:
        """A layer that is its whole character, read without a stage; None: this mode's
        layers need their asset to be read back."""
        return None

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        """Every rig output of the layer that disagrees with its channels."""
        return []


def check_channels(data: dict[str, Any], where: str, mode: str,
                   required: Sequence[tuple[str, ...]]) -> None:
    """A blend-shape or curve mode's ``channels``: per side one role of each of
    ``required``, no role given both ways, no name used twice."""
    channels = data.get("channels")
    if channels is None:
        raise InputError(f"{where}: channels: a {mode} profile names its channels per side")
    for side in SIDES:
        have = channels[side]
        for options in required:
            if not any(role in have for role in options):
                raise InputError(f"{where}: channels/{side}: '{options[0]}' is missing")
        for a, b in (("lookIn", "lookLeft"), ("lookOut", "lookRight"), ("lookIn", "lookRight"),
                     ("lookOut", "lookLeft")):
            if a in have and b in have:
                raise InputError(f"{where}: channels/{side}: give '{a}' or '{b}', not both")
    names = [n for side in SIDES for n in channels[side].values()]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise InputError(f"{where}: channels: '{dup}' is used twice")


def eye_weights(profile: RigProfile, side: str, samples: dict,
                lid_closed_deg: float = 50.0, linear_lids: bool = True) -> dict[str, np.ndarray]:
    """Look (and lid) weights of one eye from its channels ``{name: (times, values)}``: the
    lid roles from the upper-lid channel's pitch-following part, when the layer has one
    (decision 011; ``linear_lids``: how the layer's lid closes, decision 032). What the rig
    writes, and what validation expects the rig to hold."""
    from usdgaze.synth.lids import lid_follow

    yaw = profile.sign("yaw") * np.asarray(samples[YAW][1], np.float64)
    pitch = profile.sign("pitch") * np.asarray(samples[PITCH][1], np.float64)
    follow = None
    if UPPER_LID in samples:
        follow = profile.sign("pitch") * lid_follow(samples[UPPER_LID][1], samples[BLINK][1],
                                                    lid_closed_deg, linear_lids)
    saturation = {k: profile.saturation(k) for k in ("up", "down", "sideways")}
    return mapping.look_weights(side, yaw, pitch, samples[BLINK][1], saturation, follow)


def signed_angles(profile: RigProfile, samples: dict) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """(times, yaw, pitch) of one eye with the profile's signs."""
    times = samples[YAW][0]
    yaw = profile.sign("yaw") * np.asarray(samples[YAW][1], np.float64)
    pitch = profile.sign("pitch") * np.asarray(samples[PITCH][1], np.float64)
    return times, yaw, pitch


def set_samples(layer: Sdf.Layer, path: Sdf.Path, times: np.ndarray, values) -> None:
    times = np.asarray(times).tolist()
    deque(map(layer.SetTimeSample, repeat(path, len(times)), times, values), maxlen=0)


def uniform(prim, name, type_name, value) -> None:
    spec = Sdf.AttributeSpec(prim, name, type_name, Sdf.VariabilityUniform)
    spec.default = value


def varying(prim, name, type_name, value) -> None:
    spec = Sdf.AttributeSpec(prim, name, type_name)
    spec.default = value


def abs_path(root: Usd.Prim, text: str, what: str) -> Sdf.Path:
    """A profile's prim path, absolute or relative to the asset's default prim."""
    if not Sdf.Path.IsValidPathString(text):
        raise UsageError(f"{what}: '{text}' is not a prim path")
    path = Sdf.Path(text)
    if not path.IsAbsolutePath():
        path = path.MakeAbsolutePath(root.GetPath())
    if not path.IsPrimPath():
        raise UsageError(f"{what}: '{text}' is not a prim path")
    return path
