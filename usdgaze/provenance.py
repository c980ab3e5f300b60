"""What a gaze layer records about how it was made, as one typed value (docs/decisions/027).

``customLayerData["usdgaze"]`` (and each eye prim's ``customData["usdgaze"]``) is the
dictionary :meth:`Provenance.to_dict` makes; :meth:`Provenance.from_dict` reads one back
and refuses a key it does not know or a value of the wrong type, naming the key. This
module is the only code that spells the keys (``tests/test_provenance.py`` checks it):
the writer (``usdgaze/generate.py``), ``audit``, ``batch``'s "up to date" check, the
validation rules, the rigs and the renderer all go through it. Readers that must cope with
any dictionary (validation reports what is wrong, a render of an edited layer still
renders) use :func:`recorded`, :func:`recorded_option` and :func:`lid_settings`, which read
one value by its field name and never raise.

The options (``options``) are the :class:`usdgaze.synth.curves.SynthOptions` fields in
camelCase (``gazeBlinkDeg``), plus ``rig``, the rig profile's name; an option of
:data:`usdgaze.options.OPTIONS` (and the fields it carries) is recorded only when it is
switched on, so layers made before it existed keep their bytes. The rig and the look-at
target are recorded as :class:`RigRecord` and :class:`TargetRecord`; the emotion control
(``emotionControl``) is its own format, written and read by :mod:`usdgaze.model.control`.

No pxr and no numpy here (the SynthOptions fields are looked up when options are read).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping

from usdgaze.errors import InputError
from usdgaze.options import recorded_when_set

#: Version of this contract (docs/design.md); readers refuse others.
FORMAT_VERSION = 1


class ProvenanceError(InputError):
    """A recorded provenance this usdgaze cannot read: a key unknown, missing or ill-typed."""


@dataclass(frozen=True)
class _Key:
    attr: str  # the Provenance field
    key: str  # the dictionary key
    kind: type | tuple[type, ...]
    required: bool = True
    #: an input the output is a function of (what batch compares to skip a shot)
    input: bool = True


_NUMBER = (int, float)
#: Every key, in the order the dictionary is written.
KEYS: tuple[_Key, ...] = (
    _Key("format_version", "formatVersion", int),
    _Key("version", "version", str),
    _Key("shot", "shot", str),
    _Key("character", "character", str),
    _Key("seed", "seed", int),
    _Key("emotion", "emotion", str),
    _Key("intensity", "intensity", _NUMBER),
    _Key("frame_start", "frameStart", int),
    _Key("frame_end", "frameEnd", int),
    _Key("fps", "fps", str),
    _Key("options", "options", dict),
    _Key("models", "models", dict),
    _Key("numpy_version", "numpyVersion", str, input=False),
    _Key("usd_version", "usdVersion", str, input=False),
    _Key("samples_sha256", "samplesSha256", str, input=False),
    _Key("emotion_control", "emotionControl", dict, required=False),
    _Key("emotion_timeline", "emotionTimeline", str, required=False, input=False),
    _Key("rig", "rig", dict, required=False),
    _Key("target", "target", dict, required=False),
    _Key("provenance_sha256", "provenanceSha256", str, required=False, input=False),
)
_BY_ATTR = {k.attr: k for k in KEYS}
_BY_KEY = {k.key: k for k in KEYS}

#: The fixed keys of ``customLayerData["usdgaze"]`` and their Python types (docs/design.md).
PROVENANCE_KEYS: dict[str, type | tuple[type, ...]] = {
    k.key: (float if k.kind == _NUMBER else k.kind) for k in KEYS if k.required}
#: The key under ``options`` naming the rig profile ("default": the default character).
RIG_OPTION = "rig"
DEFAULT_RIG = "default"


def key_of(attr: str) -> str:
    """The dictionary key of a :class:`Provenance` field (``frame_start`` -> ``frameStart``)."""
    return _BY_ATTR[attr].key


def option_key(field_name: str) -> str:
    """``gaze_blink_deg`` -> ``gazeBlinkDeg``, the SynthOptions field as ``options`` spells it."""
    head, *rest = field_name.split("_")
    return head + "".join(part.capitalize() for part in rest)


def _option_field(key: str) -> str:
    return "".join("_" + c.lower() if c.isupper() else c for c in key)


def _is(value: Any, kind) -> bool:
    if isinstance(value, bool):
        return kind is bool
    if kind == _NUMBER or kind is float:
        return isinstance(value, _NUMBER) and math.isfinite(value)
    return isinstance(value, kind)


@dataclass(frozen=True)
class Provenance:
    """Everything needed to regenerate a shot (docs/design.md, "The USD contract")."""

    version: str
    shot: str
    character: str
    seed: int
    emotion: str
    intensity: float
    frame_start: int
    frame_end: int
    fps: str
    options: Mapping[str, Any]  # camelCase SynthOptions fields and ``rig``
    models: Mapping[str, str]  # model name -> sha256 of its canonical JSON
    numpy_version: str
    usd_version: str
    samples_sha256: str
    format_version: int = FORMAT_VERSION
    emotion_control: Mapping[str, Any] | None = None  # usdgaze.model.control's format
    emotion_timeline: str | None = None
    rig: "RigRecord | None" = None
    target: "TargetRecord | None" = None
    provenance_sha256: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The dictionary the layer records, ``provenanceSha256`` computed over the rest."""
        out: dict[str, Any] = {}
        for k in KEYS:
            value = getattr(self, k.attr)
            if k.attr == "provenance_sha256" or (value is None and not k.required):
                continue
            if isinstance(value, (RigRecord, TargetRecord)):
                value = value.to_dict()
            elif isinstance(value, Mapping):
                value = dict(value)
            out[k.key] = value
        out[key_of("provenance_sha256")] = provenance_sha256(out)
        return out

    @classmethod
    def from_dict(cls, data: Any) -> "Provenance":
        """The recorded provenance; ProvenanceError naming the key that is unknown, missing
        or of the wrong type (and an unknown format version or option)."""
        if not isinstance(data, Mapping):
            raise ProvenanceError("the provenance is not a dictionary")
        for key in data:
            if key not in _BY_KEY:
                raise ProvenanceError(f"provenance key '{key}' is not known to this usdgaze")
        values: dict[str, Any] = {}
        for k in KEYS:
            value = data.get(k.key)
            if value is None and not k.required:
                continue
            if not _is(value, k.kind):
                kind = "number" if k.kind == _NUMBER else k.kind.__name__
                raise ProvenanceError(f"provenance key '{k.key}' is missing or not a {kind}")
            values[k.attr] = value
        if values["format_version"] != FORMAT_VERSION:
            raise ProvenanceError(f"provenance formatVersion {values['format_version']}; this "
                                  f"usdgaze reads {FORMAT_VERSION}")
        check_options(values["options"])
        if "rig" in values:
            values["rig"] = RigRecord.from_dict(values["rig"], values["options"].get(
                RIG_OPTION, DEFAULT_RIG))
        if "target" in values:
            values["target"] = TargetRecord.from_dict(values["target"])
        return cls(**values)

    # -- what it says -------------------------------------------------------------------
    @property
    def rig_profile(self) -> str:
        """The rig profile's name (``default``: the default character)."""
        return str(self.options.get(RIG_OPTION, DEFAULT_RIG))

    def synth_options(self) -> dict[str, Any]:
        """The recorded options as SynthOptions keyword arguments (an absent one keeps its
        default, which is what made the layer)."""
        out = {}
        for key, value in self.options.items():
            if key == RIG_OPTION:  # the rig itself is recorded under the key "rig"
                continue
            name = _option_field(key)
            out[name] = (None if value == "" else value) if name == "initial_state" else value
        return out


def input_values(data: Mapping[str, Any]) -> dict[str, Any]:
    """What an output is a function of (samples and library versions aside), as a recorded
    dictionary says it, None where absent: batch compares these to skip a shot already made."""
    return {k.key: data.get(k.key) for k in KEYS if k.input}


def check_options(options: Mapping[str, Any]) -> None:
    """Every recorded option is a SynthOptions field (or ``rig``) of that field's type."""
    from usdgaze.synth.curves import SynthOptions

    defaults = {f.name: f.default for f in fields(SynthOptions)}
    for key, value in options.items():
        if key == RIG_OPTION:
            if not isinstance(value, str):
                raise ProvenanceError(f"option '{key}' is {value!r:.40}, not a name")
            continue
        name = _option_field(key)
        if name not in defaults or option_key(name) != key:
            from usdgaze import __version__

            raise ProvenanceError(f"option '{key}' is not known to usdgaze {__version__}")
        default = defaults[name]
        kind = str if default is None else type(default)
        if kind is float:
            ok = isinstance(value, _NUMBER) and not isinstance(value, bool)
        else:
            ok = isinstance(value, kind) and not isinstance(value, bool)
        if not ok:
            wanted = {float: "a number", int: "a whole number", str: "text"}.get(
                kind, kind.__name__)
            raise ProvenanceError(f"option '{key}' is {value!r:.40}, not {wanted}")


def record_options(options, rig_profile: str | None = None) -> dict[str, Any]:
    """The ``options`` dictionary for a SynthOptions (None becomes an empty string), plus
    ``rig`` when given. An option added after the first layers were delivered (and the
    fields it carries) is recorded only while switched on (:mod:`usdgaze.options`)."""
    from usdgaze.options import BY_FIELD

    later = recorded_when_set()
    values = asdict(options)
    out: dict[str, Any] = {}
    for name, value in values.items():
        switch = later.get(name)
        if switch is not None and values[switch] == BY_FIELD[switch].default:
            continue
        out[option_key(name)] = "" if value is None else value
    if rig_profile is not None:
        out[RIG_OPTION] = rig_profile
    return out


def provenance_sha256(provenance: Mapping[str, Any]) -> str:
    """sha256 of the provenance dictionary itself (sorted-key JSON, without this key), so an
    audit can tell that metadata was edited even where it does not change the samples."""
    body = {k: v for k, v in provenance.items() if k != key_of("provenance_sha256")}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


# -- tolerant reading: one value by its field name, never raising ----------------------------
def recorded(data: Any, attr: str, kind: type | tuple[type, ...] | None = None,
             default: Any = None) -> Any:
    """The recorded value of one :class:`Provenance` field (``"frame_start"``) in any
    dictionary, or ``default`` where absent (or, with ``kind``, not of that type: ints and
    floats are numbers, a bool is neither)."""
    if not isinstance(data, Mapping):
        return default
    value = data.get(key_of(attr), default)
    if kind is not None and value is not default and (
            isinstance(value, bool) or not isinstance(value, kind)):
        return default
    return value


def recorded_option(data: Any, field_name: str, default: Any = None) -> Any:
    """One recorded option by its SynthOptions field name (``"lid_closed_deg"``)."""
    options = recorded(data, "options", dict, {})
    return options.get(option_key(field_name), default)


def recorded_rig(data: Any) -> Mapping[str, Any] | None:
    """The recorded rig dictionary, or None."""
    return recorded(data, "rig", dict)


def rig_value(rig: Any, attr: str, default: Any = None) -> Any:
    """One :class:`RigRecord` field (``"asset"``) of a recorded rig dictionary, as recorded."""
    if not isinstance(rig, Mapping):
        return default
    return rig.get(RigRecord._KEYS[attr], default)


def profile_of(rig: Any) -> tuple[str, str, str]:
    """(name, sha256, path) of a recorded rig's profile, as text (``usdgaze.rigs.find_profile``)."""
    return (str(rig_value(rig, "profile")), str(rig_value(rig, "profile_sha256")),
            str(rig_value(rig, "profile_path", "")))


def lid_settings(data: Any, gain_default: float, closed_default: float) -> tuple[float, float]:
    """(lid pitch gain, lid travel to closed in degrees) as the layer records them; the
    defaults where absent or not a usable number (a travel must be positive)."""
    def number(name, default):
        v = recorded_option(data, name, default)
        ok = isinstance(v, _NUMBER) and not isinstance(v, bool) and math.isfinite(v)
        return float(v) if ok else default

    closed = number("lid_closed_deg", closed_default)
    return number("lid_pitch_gain", gain_default), closed if closed > 0 else closed_default


@dataclass(frozen=True)
class RigRecord:
    """A rigged layer's profile and asset, as recorded under ``rig`` (decision 008)."""

    profile: str
    profile_sha256: str
    profile_path: str
    mode: str
    asset: str
    asset_sha256: str
    eyes: Mapping[str, str] | None = None  # side -> prim path or joint, as given

    _KEYS = {"profile": "profile", "profile_sha256": "profileSha256",
             "profile_path": "profilePath", "mode": "mode", "asset": "asset",
             "asset_sha256": "assetSha256", "eyes": "eyes"}

    def to_dict(self) -> dict[str, Any]:
        out = {key: getattr(self, attr) for attr, key in self._KEYS.items() if attr != "eyes"}
        if self.eyes:
            out[self._KEYS["eyes"]] = dict(self.eyes)
        return out

    @classmethod
    def from_dict(cls, data: Any, name: str = "") -> "RigRecord":
        """ProvenanceError unless the profile and the asset (names, paths, sha256) are
        recorded as text; ``name`` is the profile's, for the message."""
        need = [a for a in cls._KEYS if a != "eyes"]
        if not isinstance(data, Mapping) or any(not isinstance(data.get(cls._KEYS[a]), str)
                                                for a in need if a != "mode"):
            raise ProvenanceError(f"rig '{name}' is recorded without its profile and asset")
        eyes = data.get(cls._KEYS["eyes"])
        eyes = {str(s): str(p) for s, p in eyes.items()} if isinstance(eyes, Mapping) else None
        return cls(**{a: str(data.get(cls._KEYS[a], "")) for a in need}, eyes=eyes)

    def eye_pair(self) -> tuple[str, str] | None:
        """(left, right) as given, or None."""
        if self.eyes is None:
            return None
        return str(self.eyes.get("left")), str(self.eyes.get("right"))


@dataclass(frozen=True)
class TargetRecord:
    """A look-at target, as recorded under ``target`` (decision 010)."""

    prim: str
    stage: str
    stage_sha256: str
    source: str  # "target-stage" or "asset"
    head: Any = None

    _KEYS = {"prim": "prim", "stage": "stage", "stage_sha256": "stageSha256",
             "source": "source", "head": "head"}
    IN_ASSET = "asset"

    def to_dict(self) -> dict[str, Any]:
        return {key: getattr(self, attr) for attr, key in self._KEYS.items()}

    @classmethod
    def from_dict(cls, data: Any) -> "TargetRecord":
        need = ("prim", "stage", "stage_sha256", "source")
        if not isinstance(data, Mapping) or any(not isinstance(data.get(cls._KEYS[a]), str)
                                                for a in need):
            raise ProvenanceError("the look-at target is recorded without its prim and stage")
        return cls(**{a: data[cls._KEYS[a]] for a in need}, head=data.get(cls._KEYS["head"]))


__all__ = ["FORMAT_VERSION", "KEYS", "PROVENANCE_KEYS", "Provenance", "ProvenanceError",
           "RigRecord", "TargetRecord", "check_options", "input_values", "key_of",
           "lid_settings", "option_key", "provenance_sha256", "record_options", "recorded",
           "recorded_option", "recorded_rig", "rig_value", "profile_of"]
