"""The sample rules of ``schemas/gaze_rules.json`` applied to a gaze layer's data.

The rules file is data: ids, severities and numbers. This module holds one function per
``check`` kind. Each finding names its rule, the prim and attribute, the first offending
time code and value, what was expected, and how many samples broke the rule.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Callable

import numpy as np

from usdgaze.errors import InputError
from usdgaze.provenance import key_of, option_key, recorded
from usdgaze.resources import schemas_dir
from usdgaze.usd.contract import (
    BLINK,
    FLOAT_CHANNELS,
    OPTIONAL_CHANNELS,
    PITCH,
    SIDES,
    STATE,
    UPPER_LID,
    YAW,
    samples_sha256,
)

ERROR, WARNING = "error", "warning"
_SHA = re.compile(r"^[0-9a-f]{64}$")
_ABSENT = object()  # a provenance key not recorded at all
_PY_TYPES = {"int": (int,), "double": (float,), "string": (str,), "dictionary": (dict,)}


@dataclass(frozen=True)
class Finding:
    severity: str
    rule: str
    message: str
    prim: str = ""
    attribute: str = ""
    time: float | None = None
    value: Any = None
    expected: str = ""
    count: int = 1

    def describe(self) -> str:
        """The finding for people, the one way every report words it: where, what, details.

        ``/Character/Head/Eye_R usdgaze:blink: outside its range (time 1020; value 1.5;
        expected 0 ... 1)``; ``validate`` prefixes severity and rule, the UsdValidation
        error and a farm task's line prefix the rule.
        """
        where = " ".join(x for x in (self.prim, self.attribute) if x)
        detail = []
        if self.time is not None:
            detail.append(f"time {self.time:.10g}")
        if self.value is not None:
            detail.append(f"value {self.value}")
        if self.expected:
            detail.append(f"expected {self.expected}")
        if self.count > 1:
            detail.append(f"{self.count} samples")
        return f"{where}: {self.message}" + (f" ({'; '.join(detail)})" if detail else "")

    def as_dict(self) -> dict:
        d = asdict(self)
        if isinstance(d["value"], float) and not math.isfinite(d["value"]):
            d["value"] = str(d["value"])
        return d


@lru_cache(maxsize=None)
def load_rules(path: str | None = None) -> tuple[dict, ...]:
    """The rules list; the shipped file unless another is given."""
    where = schemas_dir() / "gaze_rules.json" if path is None else path
    try:
        data = json.loads(open(where, encoding="utf-8").read())
    except (OSError, ValueError) as exc:
        raise InputError(f"{where}: cannot read the gaze rules ({exc})") from None
    if data.get("format") != "usdgaze-gaze-rules" or data.get("version") != 1:
        raise InputError(f"{where}: not a version 1 usdgaze gaze-rules file")
    for rule in data["rules"]:
        if rule["check"] not in CHECKS:
            raise InputError(f"{where}: rule {rule['id']}: unknown check '{rule['check']}'")
    return tuple(data["rules"])


def _first_bad(times, mask):
    k = int(np.argmax(mask))
    return float(times[k]), k, int(mask.sum())


# --- checks -----------------------------------------------------------------------------------
# Each returns a list of (message, fields) for the findings it makes.


def check_eyes_present(data, rule, ctx):
    out = []
    sev, rid = rule["severity"], rule["id"]
    for e in data.eyes:
        if e.side not in SIDES:
            out.append(Finding(sev, rid, "unknown side", e.path, "usdgaze:side", value=e.side,
                               expected="left | right"))
        if not e.active:
            out.append(Finding(sev, rid, "eye prim is inactive", e.path, expected="active"))
        if e.specifier == "class":
            out.append(Finding(sev, rid, "eye prim is a class", e.path, expected="def or over"))
    pairs = data.pairs()
    if not pairs:
        return out + [Finding(sev, rid, f"no {side} eye prim", attribute="usdgaze:side",
                              expected=f"a prim with usdgaze:side = {side}") for side in SIDES]
    for parent, left, right in pairs:
        for side, eye in (("left", left), ("right", right)):
            if eye is None:
                out.append(Finding(sev, rid, f"no {side} eye prim", prim=parent,
                                   attribute="usdgaze:side",
                                   expected=f"a prim with usdgaze:side = {side} under {parent}"))
        sides = [e for e in data.eyes if e.parent == parent]
        for side in SIDES:
            extra = [e.path for e in sides if e.side == side][1:]
            for path in extra:
                out.append(Finding(sev, rid, f"a second {side} eye", path, "usdgaze:side",
                                   expected=f"one {side} eye per character"))
    return out


def check_api_schema(data, rule, ctx):
    return [Finding(rule["severity"], rule["id"], f"{rule['schema']} is not applied", prim=e.path,
                    expected=f"apiSchemas containing {rule['schema']}")
            for e in data.eyes if rule["schema"] not in e.api_schemas]


def check_attribute_types(data, rule, ctx):
    out = []
    for e in data.eyes:
        for name, want in rule["attributes"].items():
            attr = e.attributes.get(name)
            if attr is None:
                if want.get("required"):
                    out.append(Finding(rule["severity"], rule["id"], "missing attribute",
                                       prim=e.path, attribute=name,
                                       expected=f"{want['variability']} {want['type']}"))
                continue
            if attr.type_name != want["type"] or attr.variability != want["variability"]:
                out.append(Finding(rule["severity"], rule["id"], "wrong type", prim=e.path,
                                   attribute=name, value=f"{attr.variability} {attr.type_name}",
                                   expected=f"{want['variability']} {want['type']}"))
                continue
            allowed = want.get("allowed")
            if allowed:
                values = ([attr.default] if attr.variability == "uniform" else
                          [] if attr.values is None else list(attr.values))  # maybe an array
                bad = [v for v in values if v is not None and str(v) not in allowed]
                if bad:
                    out.append(Finding(rule["severity"], rule["id"], "value not allowed",
                                       prim=e.path, attribute=name, value=str(bad[0]),
                                       expected=" | ".join(allowed), count=len(bad)))
            if want["variability"] == "varying" and want.get("required") and attr.times.size == 0:
                out.append(Finding(rule["severity"], rule["id"], "no time samples", prim=e.path,
                                   attribute=name, expected="time samples on every frame"))
    return out


def _floats(e, name):
    attr = e.attributes.get(name)
    if attr is None or not isinstance(attr.values, np.ndarray) or attr.values.ndim != 1:
        return None
    return attr


def check_finite(data, rule, ctx):
    out = []
    for e in data.eyes:
        for name in rule["attributes"]:
            attr = _floats(e, name)
            if attr is None or attr.times.size == 0:
                continue
            bad = ~np.isfinite(attr.values)
            if bad.any():
                t, k, n = _first_bad(attr.times, bad)
                out.append(Finding(rule["severity"], rule["id"], "not a finite number", e.path,
                                   name, t, float(attr.values[k]), "a finite number", n))
    return out


def _limit(spec, ctx, end):
    """The rig's limit recorded in the layer's options, but never beyond the absolute range
    of the rules (a layer cannot widen its own limits past physiology)."""
    value = spec[end]
    option = spec.get(f"{end}_option")
    opts = ctx.get("options")
    opts = opts if isinstance(opts, dict) else {}  # a wrong type is GZ010's finding
    if option and isinstance(opts.get(option), (int, float)) and not isinstance(opts.get(option), bool):
        value = float(opts[option]) * spec.get(f"{end}_option_sign", 1)
    lo, hi = spec.get("absolute", (-math.inf, math.inf))
    return float(min(max(value, lo), hi))


def check_range(data, rule, ctx):
    out = []
    tol = float(rule.get("tolerance", 0.0))
    for e in data.eyes:
        for name, spec in rule["limits"].items():
            attr = _floats(e, name)
            if attr is None or attr.times.size == 0:
                continue
            lo, hi = _limit(spec, ctx, "min"), _limit(spec, ctx, "max")
            v = attr.values
            with np.errstate(invalid="ignore"):
                bad = np.isfinite(v) & ((v < lo - tol) | (v > hi + tol))
            if bad.any():
                t, k, n = _first_bad(attr.times, bad)
                out.append(Finding(rule["severity"], rule["id"], "outside its range", e.path, name,
                                   t, float(v[k]), f"{lo:g} ... {hi:g}", n))
    return out


def _frame_range(data, ctx):
    """A shot stage places the gaze layer (offsets, rescaling): its own range counts. A gaze
    layer is checked against the range it recorded."""
    meta = getattr(data, "layer_meta", {}) or {}
    if data.mode == "stage" and meta.get("startTimeCode") is not None \
            and meta.get("endTimeCode") is not None:
        return float(meta["startTimeCode"]), float(meta["endTimeCode"])
    prov = ctx.get("provenance")
    start, end = recorded(prov, "frame_start"), recorded(prov, "frame_end")
    if isinstance(start, int) and isinstance(end, int) and not isinstance(start, bool):
        return float(start), float(end)
    return float(data.start), float(data.end)


def time_scale_mismatches(data) -> list[tuple[str, float, float]]:
    """(gaze layer, its timeCodesPerSecond, the stage's) for every gaze layer of a shot stage
    playing at another rate: USD rescales such a layer's samples into the stage's time."""
    stage_tcps = float(data.fps or 0.0)
    layers = getattr(data, "gaze_layers", {}) or {}
    if data.mode != "stage" or not stage_tcps > 0:
        return []
    return [(name, float(tcps), stage_tcps) for name, tcps in layers.items()
            if tcps > 0 and abs(tcps - stage_tcps) > 1e-9 * stage_tcps]


def check_time_scale(data, rule, ctx):
    out = []
    start = recorded(ctx.get("provenance"), "frame_start")
    for name, tcps, stage_tcps in ctx.get("time_scale", ()):
        ratio = stage_tcps / tcps
        moved = (f" (frame {start} plays at time {start * ratio:.6g})"
                 if isinstance(start, int) and not isinstance(start, bool) else "")
        out.append(Finding(rule["severity"], rule["id"],
                           f"the stage plays at {stage_tcps:g} time codes per second but the "
                           f"gaze layer {name} was made at {tcps:g}: USD rescales its samples "
                           f"by {ratio:.6g}{moved}; set the shot's timeCodesPerSecond (and "
                           f"framesPerSecond) to {tcps:g} or generate the layer at "
                           f"{stage_tcps:g} fps", attribute="timeCodesPerSecond",
                           value=tcps, expected=f"{stage_tcps:g}, the stage's rate"))
    return out


def check_rig_outputs(data, rule, ctx):
    """What turns the eyes (xform ops, joint rotations, weights, curves) agrees with the
    channels (:mod:`usdgaze.usd.rig_outputs`)."""
    from usdgaze.usd.rig_outputs import check

    out = []
    for m in check(data, float(rule["tolerance_deg"])):
        out.append(Finding(rule["severity"], rule["id"], m.message, m.prim, m.attribute,
                           m.time if math.isfinite(m.time) else None, m.value, m.expected,
                           m.count))
    return out


def check_xform_op_order(data, rule, ctx):
    """The gaze layer's copy of an eye's xformOpOrder still lists the asset's ops."""
    from usdgaze.usd.rig_outputs import dropped_ops

    return [Finding(rule["severity"], rule["id"], m.message, m.prim, m.attribute, None,
                    m.value, m.expected) for m in dropped_ops(data)]


def check_every_frame(data, rule, ctx):
    out = []
    if ctx.get("time_scale"):
        return out  # the time-scale rule names the cause once
    start, end = _frame_range(data, ctx)
    if not (math.isfinite(start) and math.isfinite(end)) or end < start or end - start > 5e7:
        return [Finding(rule["severity"], rule["id"], "no usable frame range", expected=
                        "frameStart <= frameEnd in the provenance or the layer's time codes")]
    frames = np.arange(start, end + 1.0)
    for e in data.eyes:
        for name in rule["attributes"]:
            attr = e.attributes.get(name)
            if attr is None:
                continue
            missing = ~np.isin(frames, attr.times)
            if missing.any():
                t, _, n = _first_bad(frames, missing)
                out.append(Finding(rule["severity"], rule["id"], "frame not sampled", e.path, name,
                                   t, None, f"a sample on every frame {start:g}...{end:g}", n))
    return out


def check_time_codes(data, rule, ctx):
    out = []
    if ctx.get("time_scale"):
        return out  # the time-scale rule names the cause once
    start, end = _frame_range(data, ctx)
    if not (end >= start):
        return out  # reported once, by the frame-coverage rule
    channels = [(e, name, e.attributes[name].times) for e in data.eyes for name in FLOAT_CHANNELS
                if name in e.attributes and e.attributes[name].times.size]
    for e, name, t in channels:
        bad = ~np.isfinite(t) | (t < start - 1e-9) | (t > end + 1e-9)
        if bad.any():
            tt, _, n = _first_bad(t, bad)
            out.append(Finding(rule["severity"], rule["id"], "time code outside the range",
                               e.path, name, tt, None, f"{start:g} ... {end:g}", n))
    # Per character (a shot holds several, each with its own saccade times): the time codes
    # most of its channels share are the reference; only the odd ones are reported.
    characters: dict[str, list] = {}
    for e, name, t in channels:
        characters.setdefault(e.parent, []).append((e, name, t))
    for members_of_one in characters.values():
        groups: dict[bytes, list] = {}
        for e, name, t in members_of_one:
            groups.setdefault(t.tobytes(), []).append((e, name))
        if len(groups) < 2:
            continue
        majority = max(groups.values(), key=len)
        for members in groups.values():
            if members is majority:
                continue
            for e, name in members:
                out.append(Finding(rule["severity"], rule["id"],
                                   "time codes differ from the other channels", e.path, name,
                                   expected="the same time codes on every channel of both "
                                   "eyes"))
    return out


def check_angular_speed(data, rule, ctx):
    out = []
    fps = float(data.fps) if data.fps and data.fps > 0 else 24.0
    limit = float(rule["max_deg_per_s"])
    for e in data.eyes:
        yaw, pitch = _floats(e, YAW), _floats(e, PITCH)
        if yaw is None or pitch is None or yaw.times.size < 2 or yaw.times.shape != pitch.times.shape:
            continue
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            dt = np.diff(yaw.times) / fps  # a hostile fps overflows: no speed is then judged
            speed = np.hypot(np.diff(yaw.values), np.diff(pitch.values)) / dt
        bad = np.isfinite(speed) & (speed > limit)
        if bad.any():
            t, k, n = _first_bad(yaw.times[1:], bad)
            out.append(Finding(rule["severity"], rule["id"], "the eye turns too fast", e.path,
                               f"{YAW}, {PITCH}", t, round(float(speed[k]), 1),
                               f"<= {limit:g} deg/s", n))
    return out


def check_vergence(data, rule, ctx):
    out = []
    for _, left, right in data.pairs():
        if left is not None and right is not None:
            out += _vergence(left, right, rule)
    return out


def _vergence(left, right, rule):
    out = []
    ly, ry, lp, rp = (_floats(e, n) for e, n in ((left, YAW), (right, YAW), (left, PITCH),
                                                 (right, PITCH)))
    if None in (ly, ry, lp, rp) or not (np.array_equal(ly.times, ry.times)
                                        and np.array_equal(lp.times, rp.times)):
        return out
    vergence = ry.values - ly.values
    with np.errstate(invalid="ignore"):
        bad = np.isfinite(vergence) & ((vergence < rule["min_deg"]) | (vergence > rule["max_deg"]))
    if bad.any():
        t, k, n = _first_bad(ly.times, bad)
        out.append(Finding(rule["severity"], rule["id"],
                           "the eyes diverge" if vergence[k] < rule["min_deg"] else
                           "the eyes cross beyond the limit", f"{left.path}, {right.path}", YAW, t,
                           round(float(vergence[k]), 4),
                           f"right minus left yaw {rule['min_deg']:g} ... {rule['max_deg']:g} deg", n))
    vertical = np.abs(rp.values - lp.values)
    with np.errstate(invalid="ignore"):
        bad = np.isfinite(vertical) & (vertical > rule["max_vertical_deg"])
    if bad.any():
        t, k, n = _first_bad(lp.times, bad)
        out.append(Finding(rule["severity"], rule["id"], "the eyes look at different heights",
                           f"{left.path}, {right.path}", PITCH, t, round(float(vertical[k]), 4),
                           f"|right - left pitch| <= {rule['max_vertical_deg']:g} deg", n))
    return out


def check_provenance(data, rule, ctx):
    prov = ctx.get("provenance")
    if prov is None:
        return [Finding(rule["severity"], rule["id"], "no provenance", attribute="usdgaze",
                        expected="customLayerData['usdgaze'] or the eye prims' customData")]
    out = []
    for key, kind in rule["keys"].items():
        if key not in prov:
            out.append(Finding(rule["severity"], rule["id"], "provenance key missing",
                               attribute=key, expected=kind))
            continue
        value = prov[key]
        if isinstance(value, bool) or not isinstance(value, _PY_TYPES[kind]):
            out.append(Finding(rule["severity"], rule["id"], "provenance key has the wrong type",
                               attribute=key, value=repr(value)[:80], expected=kind))
    version = recorded(prov, "format_version", default=_ABSENT)
    if version is not _ABSENT and version not in rule["format_versions"]:
        out.append(Finding(rule["severity"], rule["id"], "unknown format version",
                           attribute=key_of("format_version"), value=repr(version),
                           expected=" or ".join(map(str, rule["format_versions"]))))
    digest = recorded(prov, "samples_sha256")
    if isinstance(digest, str) and not _SHA.match(digest):
        out.append(Finding(rule["severity"], rule["id"], "not a sha256",
                           attribute=key_of("samples_sha256"),
                           value=digest[:80], expected="64 lower-case hex digits"))
    models = recorded(prov, "models")
    if isinstance(models, dict):
        if not models:
            out.append(Finding(rule["severity"], rule["id"], "no model recorded",
                               attribute=key_of("models"), expected="model name -> sha256"))
        for name, sha in models.items():
            if not (isinstance(sha, str) and _SHA.match(sha)):
                out.append(Finding(rule["severity"], rule["id"], "model sha256 is not a sha256",
                                   attribute=f"{key_of('models')}.{name}", value=repr(sha)[:80],
                                   expected="64 lower-case hex digits"))
    seed = recorded(prov, "seed")
    if isinstance(seed, int) and not isinstance(seed, bool) and seed < 0:
        out.append(Finding(rule["severity"], rule["id"], "negative seed", attribute=key_of("seed"),
                           value=seed, expected="a non-negative integer"))
    fps = recorded(prov, "fps")
    if isinstance(fps, str):
        from usdgaze.errors import UsageError
        from usdgaze.shot import FrameRate

        try:
            FrameRate.parse(fps)
        except UsageError:
            out.append(Finding(rule["severity"], rule["id"], "not a frame rate",
                               attribute=key_of("fps"),
                               value=fps[:40], expected="a rate such as 24 or 24000/1001"))
    return out


def check_layer_metadata(data, rule, ctx):
    """The layer plays at the rate and over the range it recorded."""
    prov = ctx.get("provenance")
    meta = getattr(data, "layer_meta", {}) or {}
    recorded_fps = recorded(prov, "fps")
    if data.mode != "layer" or not isinstance(recorded_fps, str):
        return []
    from usdgaze.errors import UsageError
    from usdgaze.shot import FrameRate

    try:
        fps = float(FrameRate.parse(recorded_fps).value)
    except UsageError:
        return []  # the provenance rule reports it
    out = []
    for key in ("timeCodesPerSecond", "framesPerSecond"):
        value = meta.get(key)
        if value is None or abs(float(value) - fps) > 1e-6 * fps:
            out.append(Finding(rule["severity"], rule["id"], f"{key} differs from the recorded fps",
                               attribute=key, value=value, expected=f"{fps:.10g} (fps {recorded_fps})"))
    for key, name in (("startTimeCode", "frame_start"), ("endTimeCode", "frame_end")):
        value, want, pkey = meta.get(key), recorded(prov, name), key_of(name)
        if isinstance(want, int) and (value is None or float(value) != float(want)):
            out.append(Finding(rule["severity"], rule["id"], f"{key} differs from the recorded "
                               f"{pkey}", attribute=key, value=value, expected=str(want)))
    return out


def check_samples_sha256(data, rule, ctx):
    digest = recorded(ctx.get("provenance"), "samples_sha256")
    if not isinstance(digest, str):
        return []
    source = getattr(data, "provenance_layer", None)
    if data.mode == "stage" and source:
        # the digest speaks of the gaze layer's own samples, not of the shot's placement
        from usdgaze.usd.gaze_data import read_gaze

        data = read_gaze(source)
    left, right = data.eye("left"), data.eye("right")
    if left is None or right is None:
        return []
    eyes = []
    for e in (left, right):
        per = {}
        for name in (*FLOAT_CHANNELS, STATE, *OPTIONAL_CHANNELS):
            attr = e.attributes.get(name)
            if attr is None and name in OPTIONAL_CHANNELS:
                continue
            if attr is None:
                return [Finding(rule["severity"], rule["id"], "cannot verify the samples: a "
                                "channel is missing", e.path, name, expected=
                                "every channel the digest covers")]
            per[name] = (attr.times, attr.values)
        eyes.append(per)
    try:
        actual = samples_sha256(eyes)
    except (TypeError, ValueError):
        return []
    if actual != digest:
        return [Finding(rule["severity"], rule["id"], "the samples differ from those recorded at "
                        "generation (edited after it?)", attribute=key_of("samples_sha256"),
                        value=actual, expected=digest)]
    return []


def _option(opts: dict, key: str, default: float) -> float:
    value = opts.get(key)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return default


def check_upper_lid(data, rule, ctx):
    """The upper lid follows pitch and closes with the blink (docs/decisions/011)."""
    from usdgaze.synth.curves import SynthOptions
    from usdgaze.synth.lids import closes_linearly, lid_closure

    opts = ctx.get("options")
    opts = opts if isinstance(opts, dict) else {}  # not a dictionary: nothing to read from it
    defaults = SynthOptions()
    gain = _option(opts, option_key("lid_pitch_gain"), defaults.lid_pitch_gain)
    closed = _option(opts, option_key("lid_closed_deg"), defaults.lid_closed_deg)
    up = _option(opts, option_key("pitch_up_limit_deg"), defaults.pitch_up_limit_deg)
    tol = float(rule.get("tolerance_deg", 1e-3))
    sev, rid = rule["severity"], rule["id"]
    # the layer's own convention: before 0.4.0 the lid shut at blink 0.5 (decision 032)
    linear = closes_linearly(recorded(ctx.get("provenance"), "version", str, ""))
    out = []
    for e in data.eyes:
        lid = _floats(e, UPPER_LID)
        if lid is None:
            if opts.get(option_key("lids")) == "follow":
                out.append(Finding(sev, rid, "missing attribute", e.path, UPPER_LID,
                                   expected="a time-sampled float (the layer's options.lids is "
                                   "follow)"))
            continue
        pitch, blink = _floats(e, PITCH), _floats(e, BLINK)
        if pitch is None or blink is None or lid.times.size == 0:
            continue
        if not (np.array_equal(lid.times, pitch.times) and np.array_equal(lid.times, blink.times)):
            out.append(Finding(sev, rid, "time codes differ from usdgaze:pitch", e.path, UPPER_LID,
                               expected="the pitch's time codes"))
            continue
        v = lid.values
        lo, hi = -closed - tol, max(gain * up, 0.0) + tol
        with np.errstate(invalid="ignore"):
            bad = np.isfinite(v) & ((v < lo) | (v > hi))
        if bad.any():
            t, k, n = _first_bad(lid.times, bad)
            out.append(Finding(sev, rid, "outside its range", e.path, UPPER_LID, t, float(v[k]),
                               f"{-closed:g} ... {gain * up:g}", n))
        c = lid_closure(blink.values, linear)
        with np.errstate(invalid="ignore"):
            follow = (blink.values == 0.0) & (np.abs(v - gain * pitch.values) > tol)
            shut = (c >= 1.0) & (np.abs(v + closed) > tol)
            # closing or opening: where the blink and the pitch put it (decision 032)
            between = (c > 0.0) & (c < 1.0) & (
                np.abs(v - ((1.0 - c) * gain * pitch.values - c * closed)) > tol)
        if follow.any():
            t, k, n = _first_bad(lid.times, follow)
            out.append(Finding(sev, rid, "the open lid does not follow the pitch", e.path,
                               UPPER_LID, t, float(v[k]),
                               f"{gain:g} x pitch = {gain * pitch.values[k]:.4g}", n))
        if shut.any():
            t, k, n = _first_bad(lid.times, shut)
            out.append(Finding(sev, rid, "the lid is not shut during the blink", e.path,
                               UPPER_LID, t, float(v[k]),
                               f"{-closed:g} (blink {'1' if linear else '>= 0.5'})", n))
        if between.any():
            t, k, n = _first_bad(lid.times, between)
            want = (1.0 - c[k]) * gain * pitch.values[k] - c[k] * closed
            out.append(Finding(sev, rid, "the lid is not where the blink and the pitch put it",
                               e.path, UPPER_LID, t, float(v[k]), f"{want:.4g}", n))
    return out


CHECKS: dict[str, Callable] = {
    "eyes_present": check_eyes_present,
    "api_schema": check_api_schema,
    "attribute_types": check_attribute_types,
    "finite": check_finite,
    "range": check_range,
    "every_frame": check_every_frame,
    "time_codes": check_time_codes,
    "angular_speed": check_angular_speed,
    "vergence": check_vergence,
    "provenance": check_provenance,
    "samples_sha256": check_samples_sha256,
    "layer_metadata": check_layer_metadata,
    "upper_lid": check_upper_lid,
    "time_scale": check_time_scale,
    "rig_outputs": check_rig_outputs,
    "xform_op_order": check_xform_op_order,
}


def apply_rules(data, rules=None) -> list[Finding]:
    """Every rule on the data; the eye-presence rule short-circuits the sample rules."""
    rules = load_rules() if rules is None else rules
    prov = data.provenance
    ctx = {"provenance": prov, "options": recorded(prov, "options"),
           "time_scale": time_scale_mismatches(data)}
    findings: list[Finding] = []
    for rule in rules:
        findings += CHECKS[rule["check"]](data, rule, ctx)
    return findings


__all__ = ["ERROR", "WARNING", "Finding", "apply_rules", "load_rules", "BLINK"]
