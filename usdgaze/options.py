"""The settings of a shot's motion, declared once (docs/decisions/027).

Each :class:`Option` is given the same way on ``usdgaze generate``'s command line (its
:attr:`~Option.flag`) and in a shot manifest (its :attr:`~Option.name`, also the
:class:`usdgaze.request.ShotRequest` field): this list drives the generate flags
(``usdgaze/cli/generate.py``), the manifest's keys and their types
(``usdgaze/io/manifest_file.py``, ``usdgaze/batch.py``), the limits
:func:`usdgaze.request.build_spec` checks and, through :mod:`usdgaze.provenance`, what the
layer records. ``schemas/shots.schema.json`` spells the same names, types and limits for
manifests; ``tests/test_options.py`` fails when the two disagree.

An option that sets a :class:`usdgaze.synth.curves.SynthOptions` field names it
(:attr:`~Option.field`) and is recorded in the layer's ``options`` only when it differs
from its default, so layers made before it existed keep their bytes; the emotion control's
settings (``field`` None) are recorded by the emotion control. No numpy, pxr or argparse
here: the command line is built from this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from usdgaze.errors import UsageError

#: Where an option sits in ``usdgaze generate --help``.
GROUPS = ("lids", "emotion", "style")


@dataclass(frozen=True)
class Option:
    """One setting: its name (request field, manifest key; the flag is ``--`` + the name
    with dashes), type, default, limits, help and what it sets.

    ``refusal`` is what follows the field's name (``--flag: `` on the command line) when a
    value is refused; ``{value}`` is the value
    as given, ``{g}`` a number in ``:g`` form, ``{minimum}`` / ``{maximum}`` the limits."""

    name: str
    type: type  # float, int or str
    default: Any
    help: str
    group: str
    metavar: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    #: the SynthOptions field the value sets; None: the emotion control records it
    field: str | None = None
    #: SynthOptions fields recorded with this option (only when it is switched on)
    carries: tuple[str, ...] = ()
    refusal: str = "'{g}' must be from {minimum:g} to {maximum:g}"
    #: keep the number as given (an int stays an int): the emotion control records it so
    as_given: bool = False
    #: None is the same as the default (a request that leaves the option out)
    none_is_default: bool = False

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def recorded_fields(self) -> tuple[str, ...]:
        """The SynthOptions fields recorded only while this option is switched on."""
        return ((self.field,) if self.field else ()) + self.carries

    def check(self, value: Any) -> Any:
        """The value, checked against the option's type and limits (UsageError otherwise)."""
        if value is None and (self.none_is_default or self.default is None):
            value = self.default
        if value is None:
            return None
        if self.choices is not None:
            ok = value in self.choices
        elif self.type is str:
            ok = isinstance(value, str)
        elif self.type is int:
            ok = isinstance(value, int) and not isinstance(value, bool) and \
                self.minimum <= value <= self.maximum
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
                math.isfinite(value) and self.minimum <= value <= self.maximum
        if not ok:
            g = f"{value:g}" if isinstance(value, (int, float)) else str(value)[:40]
            raise UsageError(self.refusal.format(value=value, g=g, minimum=self.minimum,
                                                 maximum=self.maximum), field=self.name)
        if self.type is float and not self.as_given:
            return float(value)
        return value


OPTIONS: tuple[Option, ...] = (
    # emotion control (beyond the paper); recorded by the emotion control
    Option("intensity", float, 1.0, "0 = the base model, 1 = the emotion as fitted (default), "
           "up to 3 exaggerates (geometric interpolation of every probability row)",
           "emotion", "ALPHA", 0.0, 3.0,
           refusal="'{value}' must be a number from 0 to {maximum:g} (1 is the model as "
           "fitted)"),
    Option("mode", str, None, "the character speaks or listens: the emotion's difference "
           "from ordinary conversation applied to that mode", "emotion",
           choices=("talking", "listening"), refusal="'{value}' must be talking or listening"),
    Option("emotion_timeline", str, None, "emotion changes inside the shot, e.g. "
           "1001:happy,1049:sad@1.5 (replaces --emotion and --intensity)", "emotion",
           "FRAME:EMOTION[@ALPHA],...", refusal="'{value}' is not text"),
    Option("blend", float, None, "how long a timeline change takes (default 0.5 s)",
           "emotion", "SECONDS", 0.0, 60.0, as_given=True,
           refusal="'{g}' must be from {minimum:g} to {maximum:g} seconds"),
    Option("individuality", float, 0.0, "perturb the model per character (0 = none, 0.1 = "
           "subtle, max 1); the same character name and --individuality-seed give the same "
           "person", "emotion", "SIGMA", 0.0, 1.0, as_given=True),
    # stylisation: each layer of the motion scaled on its own (1 = as the model says)
    Option("saccade_scale", float, 1.0, "scale the gaze shifts (0-3; 1 = as the model says)",
           "style", "S", 0.0, 3.0, field="saccade_scale"),
    Option("micro_scale", float, 1.0, "scale drift and microsaccades (0-3)", "style", "S",
           0.0, 3.0, field="micro_scale"),
    Option("blink_scale", float, 1.0, "scale lid closure (0-1; 0 = no visible blinks)",
           "style", "S", 0.0, 1.0, field="blink_scale"),
    Option("min_blinks", int, 0, "at least N blinks start inside the shot (for short shots)",
           "style", "N", 0, 1000, field="min_blinks",
           refusal="'{value}' must be a whole number from {minimum} to {maximum}"),
    # lids (docs/decisions/011): off keeps every earlier layer as it was
    Option("lids", str, "off", "follow: write usdgaze:upperLid, the upper lid following "
           "pitch (default off, which keeps earlier outputs unchanged)", "lids",
           choices=("follow", "off"), field="lids", carries=("lid_pitch_gain", "lid_closed_deg"),
           refusal="'{value}' must be follow or off", none_is_default=True),
    Option("gaze_blink", float, 0.0, "gaze shifts larger than DEG trigger a blink at their "
           "onset (33 after Evinger et al. 1994; default 0 = off)", "lids", "DEG", 0.0, 180.0,
           field="gaze_blink_deg", none_is_default=True,
           refusal="{g} must be 0 (off) or an angle up to {maximum:g} deg"),
    # a post-saccadic glissade (docs/decisions/024; off by default)
    Option("glissade", float, 0.0, "a post-saccadic glissade of up to DEG after each gaze "
           "shift (0-1; default 0 = none: on a character most of what trackers show is the "
           "pupil wobbling, not the eye)", "style", "DEG", 0.0, 1.0, field="glissade_deg",
           refusal="'{g}' must be from 0 (none) to {maximum:g} degree"),
)

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}
BY_FIELD: dict[str, Option] = {o.field: o for o in OPTIONS if o.field}


def numeric_names(kind: type) -> tuple[str, ...]:
    """The names of the options of this type (float or int), in their order."""
    return tuple(o.name for o in OPTIONS if o.type is kind)


def recorded_when_set() -> dict[str, str]:
    """SynthOptions field -> the option whose being switched on records it."""
    return {f: o.field for o in OPTIONS if o.field for f in o.recorded_fields}


__all__ = ["OPTIONS", "BY_NAME", "BY_FIELD", "Option", "numeric_names", "recorded_when_set"]
