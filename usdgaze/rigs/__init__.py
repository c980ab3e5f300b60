"""Rig profiles: how the usdgaze:* channels land on a rig (docs/design.md, "Rig profiles").

No pxr here. A profile is a JSON file checked against ``schemas/rig_profile.schema.json``
and then for what the schema cannot say (axes that make a frame; each mode's own keys, by
its module in :mod:`usdgaze.usd.rig_modes`). The built-ins are package data
(``usdgaze/rigs/builtin/*.json``); any other name is a path.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from usdgaze.errors import InputError, ReadError, UsageError
from usdgaze.resources import schemas_dir

BUILTIN_RIGS = ("default", "xform", "usdskel", "arkit", "metahuman")
BUILTIN_DIR = Path(__file__).resolve().parent / "builtin"
MAX_BYTES = 1 << 20
ROLES = ("blink", "lookUp", "lookDown", "lookIn", "lookOut", "lookLeft", "lookRight", "squint",
         "wide", "upperLidUp", "upperLidDown")
DEFAULT_NEUTRAL = {"up": (0.0, 1.0, 0.0), "facing": (0.0, 0.0, 1.0),
                   "eye_forward": (0.0, 0.0, 1.0)}
DEFAULT_SATURATION = {"up": 30.0, "down": 30.0, "sideways": 35.0}


@dataclass(frozen=True)
class RigProfile:
    """A checked rig profile; ``data`` is the parsed JSON, ``sha256`` its canonical digest."""

    name: str
    mode: str
    data: dict[str, Any]
    sha256: str
    source: str  # "" for a built-in, else the path as given

    @property
    def builtin(self) -> bool:
        return not self.source

    @property
    def label(self) -> str:
        """How messages name the profile: its file when it has one, else its name."""
        return self.source or self.name

    @property
    def eyes(self) -> tuple[str, str] | None:
        eyes = self.data.get("eyes")
        return (eyes["left"], eyes["right"]) if eyes else None

    @property
    def skeleton(self) -> str | None:
        return self.data.get("skeleton")

    def channels(self, side: str) -> dict[str, str]:
        return dict((self.data.get("channels") or {}).get(side) or {})

    def sign(self, which: str) -> float:
        return float((self.data.get("signs") or {}).get(which, 1))

    def neutral(self, key: str) -> tuple[float, float, float]:
        value = (self.data.get("neutral") or {}).get(key, DEFAULT_NEUTRAL[key])
        n = math.sqrt(sum(float(v) ** 2 for v in value))
        return tuple(float(v) / n for v in value)

    def saturation(self, key: str) -> float:
        return float((self.data.get("saturation_deg") or {}).get(key, DEFAULT_SATURATION[key]))

    def limit(self, key: str) -> float | None:
        value = (self.data.get("limits_deg") or {}).get(key)
        return None if value is None else float(value)

    @property
    def curves_prim(self) -> str:
        return self.data.get("curves_prim", "usdgaze_Curves")


def canonical_sha256(data: dict) -> str:
    """sha256 of the profile's canonical JSON (sorted keys, no spaces, ASCII)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


@lru_cache(maxsize=1)
def _validator():
    import jsonschema

    schema = json.loads((schemas_dir() / "rig_profile.schema.json").read_text(encoding="utf-8"))
    return jsonschema.Draft202012Validator(schema)


def profile_from_dict(data: Any, where: str, source: str = "") -> RigProfile:
    """Check a parsed profile; every problem is one InputError naming ``where`` and the key."""
    errors = sorted(_validator().iter_errors(data),
                    key=lambda e: (list(map(str, e.absolute_path)), e.message))
    if errors:
        err = errors[0]
        key = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise InputError(f"{where}: {key}: {err.message[:200]}")
    mode = data["mode"]
    for key in ("up", "facing", "eye_forward"):
        vec = (data.get("neutral") or {}).get(key)
        if vec is not None and math.sqrt(sum(v * v for v in vec)) < 1e-9:
            raise InputError(f"{where}: neutral/{key}: the axis is zero")
    up = _unit((data.get("neutral") or {}).get("up", DEFAULT_NEUTRAL["up"]))
    facing = _unit((data.get("neutral") or {}).get("facing", DEFAULT_NEUTRAL["facing"]))
    if abs(sum(a * b for a, b in zip(up, facing))) > 1e-6:
        raise InputError(f"{where}: neutral: 'up' and 'facing' must be perpendicular")
    # each mode's module checks its keys; imported here, when a profile is read, because
    # the modes (usdgaze.usd, pxr) build on this package
    from usdgaze.usd.rig_modes import check_profile_fields

    check_profile_fields(data, where)
    return RigProfile(data["name"], mode, data, canonical_sha256(data), source)


def _unit(vec) -> tuple[float, ...]:
    n = math.sqrt(sum(float(v) ** 2 for v in vec)) or 1.0
    return tuple(float(v) / n for v in vec)


def read_profile_file(path: str | Path, source: str | None = None) -> RigProfile:
    """A profile file: unreadable -> exit 4, malformed -> exit 2 (naming the file and key)."""
    path = Path(path)
    try:
        if not path.is_file():
            raise ReadError(f"{path}: rig profile not found" if not path.exists()
                            else f"{path}: not a regular file")
        if path.stat().st_size > MAX_BYTES:
            raise InputError(f"{path}: larger than a rig profile may be ({MAX_BYTES} bytes)")
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    from usdgaze.io import strict_json

    try:
        data = strict_json.loads(text)
    except strict_json.StrictJSONError as exc:
        raise InputError(f"{path}: {exc}") from None
    return profile_from_dict(data, str(path), str(path) if source is None else source)


@lru_cache(maxsize=None)
def load_builtin_rig(name: str) -> RigProfile:
    if name not in BUILTIN_RIGS:
        raise UsageError(f"'{name}' is not a built-in rig profile "
                         f"({', '.join(BUILTIN_RIGS)}) or a profile file", field="rig")
    return read_profile_file(BUILTIN_DIR / f"{name}.json", source="")


def load_profile(name_or_path: str | Path | RigProfile) -> RigProfile:
    """A built-in by name, or a profile file by path (a name with a ``/`` or ``.json``)."""
    if isinstance(name_or_path, RigProfile):
        return name_or_path
    text = str(name_or_path)
    if text in BUILTIN_RIGS:
        return load_builtin_rig(text)
    if Path(text).exists() or "/" in text or text.endswith(".json"):
        return read_profile_file(text)
    return load_builtin_rig(text)  # raises: unknown name


def find_profile(name: str, sha256: str, path: str = "") -> RigProfile:
    """The profile a layer recorded (for audits): a built-in of that name and digest, else the
    recorded file with that digest. Raises InputError when neither matches."""
    if name in BUILTIN_RIGS and load_builtin_rig(name).sha256 == sha256:
        return load_builtin_rig(name)
    if path:
        try:
            profile = read_profile_file(path)
        except (InputError, ReadError) as exc:
            raise InputError(f"rig profile '{name}' cannot be read back ({exc})") from None
        if profile.sha256 == sha256:
            return profile
        raise InputError(f"rig profile {path} has changed since generation (sha256 "
                         f"{profile.sha256[:12]}... != recorded {sha256[:12]}...)")
    raise InputError(f"rig profile '{name}' (sha256 {sha256[:12]}...) is not a built-in of "
                     "this usdgaze")
