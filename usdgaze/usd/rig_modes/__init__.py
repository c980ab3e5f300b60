"""The rig modes, by name: the one place a mode is chosen (docs/decisions/028).

Each mode is a module of this package with a ``MODE`` (a :class:`~.base.RigMode`): it
checks its profile keys, prepares an asset, writes a shot's rig data (through the
:class:`~.base.RigState` it prepares) and reads it back for validation. The names are the
rig profile schema's ``mode`` enum (``schemas/rig_profile.schema.json``); a test keeps the
two equal. Adding a mode: docs/extending.md, "A new rig mode".
"""

from __future__ import annotations

from typing import Any

from usdgaze.errors import InputError
from usdgaze.usd.rig_modes import arkit, default, metahuman, usdskel, xform
from usdgaze.usd.rig_modes.base import RigMode, RigState

MODES: dict[str, RigMode] = {m.MODE.name: m.MODE
                             for m in (default, xform, usdskel, arkit, metahuman)}

#: the profile keys some modes read and others refuse, in the order they are checked
MODE_SPECIFIC_KEYS = ("eyes", "skeleton", "channels", "saturation_deg", "curves_prim",
                      "neutral", "signs", "limits_deg")


def rig_mode(name: str) -> RigMode | None:
    """The mode of that name; None for a name no mode has (a layer's hand-edited record)."""
    return MODES.get(name)


def modes_reading(key: str) -> tuple[str, ...]:
    """The names of the modes whose profiles may have ``key``, in registry order."""
    return tuple(name for name, mode in MODES.items() if key in mode.profile_keys)


def check_profile_fields(data: dict[str, Any], where: str) -> None:
    """A schema-valid profile's mode-specific checks: the mode's own, then every key only
    other modes read refused (not silently dropped). Raises InputError."""
    mode = MODES[data["mode"]]
    mode.check_profile(data, where)
    for key in MODE_SPECIFIC_KEYS:
        if key in data and key not in mode.profile_keys:
            raise InputError(f"{where}: {key}: not used by {mode.name} profiles (only by "
                             f"{' / '.join(modes_reading(key))})")


__all__ = ["MODES", "MODE_SPECIFIC_KEYS", "RigMode", "RigState", "check_profile_fields",
           "modes_reading", "rig_mode"]
