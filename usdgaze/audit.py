"""Prove a delivered gaze layer is what its recorded inputs produce.

The layer's provenance names everything its samples are a function of (models by sha256,
seed, shot, character, frame range, fps, options). The audit finds the models, regenerates
the shot in memory and compares it with the samples on disk, channel by channel:

* ``identical``: every time code and every float32 value bit-equal, every token equal;
* ``equivalent``: the same time codes, values within :data:`TOLERANCE_DEG` (another numpy or
  platform can differ in the last bits of a cosine);
* ``different``: the first differing attribute and time are named;
* ``unverifiable``: the inputs cannot be recovered (a model not found, metadata missing or
  edited into something this usdgaze cannot read).

It also checks the recorded ``samplesSha256`` against the samples in the file.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from usdgaze import __version__
from usdgaze.errors import InputError, ReadError, UsageError, UsdgazeError
from usdgaze.options import BY_FIELD
from usdgaze.provenance import (
    DEFAULT_RIG,
    Provenance,
    TargetRecord,
    option_key,
    provenance_sha256,
    recorded,
)
from usdgaze.usd.contract import (
    FLOAT_CHANNELS,
    HASHED_CHANNELS,
    OPTIONAL_CHANNELS,
    SIDES,
    STATE,
    samples_sha256,
)

TOLERANCE_DEG = 1e-4


@dataclass
class AuditResult:
    verdict: str  # identical | equivalent | different | unverifiable
    reason: str = ""
    first_difference: dict[str, Any] | None = None
    max_abs_difference: float = 0.0
    digest_matches: bool | None = None
    recorded_version: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.verdict in ("identical", "equivalent")

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["tolerance_deg"] = TOLERANCE_DEG
        d["ok"] = self.ok
        return d


def find_models(dirs: list[str | os.PathLike] = ()) -> dict[str, Any]:
    """Every model we can find, by sha256: the built-ins and ``*.json`` in ``dirs``."""
    from usdgaze.io.model_file import read_model
    from usdgaze.model.builtin import builtin_by_sha256

    models = dict(builtin_by_sha256())
    for d in dirs:
        folder = Path(d)
        if not folder.is_dir():
            raise UsageError(f"'{folder}' is not a folder", field="models")
        for path in sorted(folder.glob("*.json")):
            if not path.is_file():  # a FIFO or a folder named .json: never opened
                continue
            try:
                model = read_model(path)
            except InputError:
                continue  # not a model file: skip it
            models.setdefault(model.sha256, model)
    return models


def spec_from_provenance(prov: dict[str, Any] | Provenance, models: dict[str, Any]):
    """The ShotSpec the provenance describes, or an explanation of why it cannot be made."""
    from usdgaze.shot import FrameRate, ShotSpec, check_seed, parse_frames
    from usdgaze.synth.curves import SynthOptions

    if not isinstance(prov, Provenance):
        prov = Provenance.from_dict(prov)
    found = {}
    for name, sha in prov.models.items():
        found[name] = models.get(sha)
        if found[name] is None:
            raise InputError(f"model '{name}' (sha256 {str(sha)[:12]}...) is not among the "
                             "built-ins or the --models folders (a fitted model: pass the "
                             "folder holding its JSON with --models DIR)")  # audit's advice
    control = None
    if prov.emotion_control is not None:
        from usdgaze.errors import ModelError
        from usdgaze.model.control import control_from_metadata

        from usdgaze.model.control import MAX_INDIVIDUALITY

        recorded = prov.emotion_control
        for key, most in (("individuality", MAX_INDIVIDUALITY), ("blendSeconds", 60.0)):
            if key in recorded:
                _in_range(f"option emotionControl.{key}", recorded[key], most)
        try:
            control = control_from_metadata(dict(recorded), prov.emotion, prov.intensity,
                                            prov.frame_start, found)
        except (ModelError, UsageError, KeyError, TypeError, ValueError, ArithmeticError) as exc:
            raise InputError(f"the recorded emotion control is not valid: "
                             f"{_option_name(exc)}") from None
        model = control.keys[0].model
    elif len(found) != 1:
        raise InputError(f"provenance names {len(found)} models without an emotion control")
    else:
        (model,) = found.values()
    kwargs = prov.synth_options()
    for name, value in kwargs.items():
        option = BY_FIELD.get(name)
        _in_range(f"option {option_key(name)}", value, option.maximum if option else None)
    try:
        # the same checks generate makes: a consistent digest does not make inputs valid
        parse_frames(f"{prov.frame_start}-{prov.frame_end}")
        check_seed(prov.seed)
        options = SynthOptions(**kwargs)
        spec = ShotSpec(shot=prov.shot, character=prov.character, seed=prov.seed,
                        emotion=prov.emotion, model=model, frame_start=prov.frame_start,
                        frame_end=prov.frame_end, fps=FrameRate.parse(prov.fps),
                        options=options, control=control)
    except (UsageError, TypeError, ValueError) as exc:
        raise InputError(f"the recorded inputs are not valid: {exc}") from None
    return spec


def _in_range(label: str, value: Any, most: float | None) -> None:
    if isinstance(value, float) and not np.isfinite(value):
        raise InputError(f"{label} is {value!r}, not a finite number")
    if most is not None and isinstance(value, (int, float)) and not isinstance(value, bool) \
            and not 0 <= value <= most:
        raise InputError(f"{label} is {value!r:.20}, outside 0 ... {most:g}")


def compare(file_eyes: list[dict], regenerated: list[dict]) -> AuditResult:
    identical = True
    worst = 0.0
    for side, got, want in zip(SIDES, file_eyes, regenerated):
        optional = [n for n in OPTIONAL_CHANNELS if n in got or n in want]
        for name in (*HASHED_CHANNELS, *optional):
            if name not in got or name not in want:
                return AuditResult("different", f"{name} is {'missing from' if name in want else 'extra in'} "
                                   "the file", {"eye": side, "attribute": name, "time": float("nan")})
            t_got, v_got = got[name]
            t_want, v_want = want[name]
            where = {"eye": side, "attribute": name}
            if len(t_got) != len(t_want) or not np.allclose(t_got, t_want, rtol=0, atol=1e-9):
                return _time_difference(where, t_got, v_got, t_want, v_want)
            if name == STATE:
                if list(map(str, v_got)) != list(map(str, v_want)):
                    k = next(i for i, (a, b) in enumerate(zip(v_got, v_want)) if str(a) != str(b))
                    return AuditResult("different", "a state token differs",
                                       {**where, "time": float(t_got[k]), "file": str(v_got[k]),
                                        "regenerated": str(v_want[k])})
                continue
            a = np.asarray(v_got, dtype=np.float32)
            b = np.asarray(v_want, dtype=np.float32)
            if not np.array_equal(a, b):
                identical = False
                diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
                diff[~np.isfinite(diff)] = np.inf
                beyond = np.flatnonzero(diff > TOLERANCE_DEG)
                k = int(beyond[0]) if beyond.size else int(np.argmax(diff))  # the first one
                worst = max(worst, float(diff.max()))
                if diff[k] > TOLERANCE_DEG:
                    # float32 steps: 0.01 written reads back as 0.00999999; say 0.01
                    return AuditResult("different", f"{name} differs by {diff[k]:.4g}",
                                       {**where, "time": float(t_got[k]), "file": float(a[k]),
                                        "regenerated": float(b[k])}, max_abs_difference=float(diff[k]))
    if identical:
        return AuditResult("identical")
    return AuditResult("equivalent", f"largest difference {worst:.3g} <= {TOLERANCE_DEG:g}",
                       max_abs_difference=worst)


def _time_difference(where: dict, t_got, v_got, t_want, v_want) -> AuditResult:
    """The first time code only one side has, named with the value the other side holds
    there (an erased sample is named by its regenerated time, not its neighbour's)."""
    t_got, t_want = np.asarray(t_got, dtype=np.float64), np.asarray(t_want, dtype=np.float64)
    lost = t_want[~np.isin(np.round(t_want, 6), np.round(t_got, 6))]
    extra = t_got[~np.isin(np.round(t_got, 6), np.round(t_want, 6))]
    counts = {"file_samples": len(t_got), "regenerated_samples": len(t_want)}
    if lost.size and (not extra.size or lost[0] <= extra[0]):
        k = int(np.searchsorted(t_want, lost[0]))
        return AuditResult("different", f"the file has no sample at time {lost[0]:.10g}",
                           {**where, "time": float(lost[0]), "file": "(no sample)",
                            "regenerated": _shown(v_want, k), **counts})
    if extra.size:
        k = int(np.searchsorted(t_got, extra[0]))
        return AuditResult("different", f"the file has a sample at time {extra[0]:.10g} that "
                           "the regeneration has not",
                           {**where, "time": float(extra[0]), "file": _shown(v_got, k),
                            "regenerated": "(no sample)", **counts})
    return AuditResult("different", "the time codes differ",
                       {**where, "time": float(t_got[0]) if len(t_got) else float("nan"),
                        **counts})


def _shown(values, k: int):
    value = values[k] if 0 <= k < len(values) else ""
    return str(value) if isinstance(value, str) else float(value)


#: The value type the writer gives each channel: a retyped channel is not the layer generated.
WRITTEN_TYPES = {STATE: "token", **{name: "float" for name in (*FLOAT_CHANNELS, *OPTIONAL_CHANNELS)}}


def _retyped(data) -> AuditResult | None:
    for side in SIDES:
        eye = data.eye(side)
        for name, want in WRITTEN_TYPES.items():
            attr = eye.attributes.get(name) if eye is not None else None
            if attr is not None and attr.type_name != want:
                return AuditResult("different", f"{name} is {attr.type_name}, generated as {want}",
                                   {"eye": side, "attribute": name, "time": float("nan"),
                                    "file": attr.type_name, "regenerated": want})
    return None


def _option_name(exc: Exception) -> str:
    """A request field's error in the provenance's spelling: ``option minBlinks: ...``."""
    def spell(field: str) -> str:
        head, *parts = field.split("_")
        return f"option {head}{''.join(p.capitalize() for p in parts)}"

    return exc.spelled(spell) if isinstance(exc, UsdgazeError) else str(exc)


def rig_from_provenance(prov: Provenance, layer_path: str) -> dict[str, Any] | None:
    """(asset, rig, eyes) to regenerate a rigged layer, None for the default character.

    The asset is found by its recorded path (as given, else beside the layer) and must still
    have the recorded sha256; the profile must be a built-in or the recorded file with the
    recorded sha256."""
    from usdgaze.rigs import find_profile

    name = prov.rig_profile
    if name == DEFAULT_RIG and prov.rig is None:
        return None
    if prov.rig is None:
        raise InputError(f"rig '{name}' is recorded without its profile and asset")
    from usdgaze.usd.opening import file_sha256
    from usdgaze.usd.rigs import find_asset

    rig = prov.rig
    profile = find_profile(rig.profile, rig.profile_sha256, rig.profile_path)
    asset = find_asset(rig.asset, layer_path)
    if asset is None:
        raise InputError(f"the asset {rig.asset} is not found (as recorded, or beside the "
                         "layer)")
    if file_sha256(asset) != rig.asset_sha256:
        raise InputError(f"the asset {asset} has changed since generation (its sha256 does not "
                         "match the recorded one)")
    return {"asset": str(asset), "rig": profile, "eyes": rig.eye_pair()}


def target_from_provenance(prov: Provenance, layer_path: str) -> dict[str, Any]:
    """``target`` / ``target_stage`` keyword arguments to regenerate a layer with a look-at
    target ({} without one). A target stage is found like an asset (as recorded, else
    beside the layer) and must still have the recorded sha256 (decision 010)."""
    target = prov.target
    if target is None:
        return {}
    if target.source == TargetRecord.IN_ASSET:  # the rig's asset, checked with the rig
        return {"target": target.prim}
    from usdgaze.usd.opening import file_sha256
    from usdgaze.usd.rigs import find_asset

    stage = find_asset(target.stage, layer_path)
    if stage is None:
        raise InputError(f"the target stage {target.stage} is not found (as recorded, or "
                         "beside the layer)")
    if file_sha256(stage) != target.stage_sha256:
        raise InputError(f"the target stage {stage} has changed since generation (its sha256 "
                         "does not match the recorded one)")
    return {"target": target.prim, "target_stage": str(stage)}


def _compare_rigged(layer_path: str, file_eyes: list[dict], spec, rig: dict) -> AuditResult:
    """Regenerate the rigged layer and compare the channels, then what the rig reads."""
    from usdgaze.generate import generate_layer, shot_channels
    from usdgaze.usd.opening import open_layer
    from usdgaze.usd.rigs import compare_rig_data

    layer, curves = generate_layer(spec, **rig)
    result = compare(file_eyes, shot_channels(curves))
    if not result.ok:
        return result
    difference, worst = compare_rig_data(open_layer(layer_path), layer, TOLERANCE_DEG)
    if difference is not None:
        return AuditResult("different", f"the rig data differ ({difference.pop('reason')})",
                           difference)
    if worst > 0 and result.verdict == "identical":
        return AuditResult("equivalent", f"largest rig difference {worst:.3g} <= "
                           f"{TOLERANCE_DEG:g}", max_abs_difference=worst)
    return result


def _compare_default_rotations(data, regenerated: list[dict], result: AuditResult
                               ) -> AuditResult:
    """The default character's ``xformOp:rotateXYZ`` = (-pitch, yaw, 0) of the regenerated
    channels on every time code, as the writer makes it (float32), read in bulk."""
    from usdgaze.usd.contract import PITCH, YAW
    from usdgaze.usd.specs import vector_samples
    from usdgaze.usd.writer import ROTATE_OP

    worst = 0.0
    for side, want in zip(SIDES, regenerated):
        eye = data.eye(side)
        path = f"{eye.path}.{ROTATE_OP}"
        where = {"eye": side, "attribute": path}
        times, got = vector_samples(data.source, path)
        t_want = np.asarray(want[YAW][0], np.float64)
        if not len(times) or not np.array_equal(times, t_want):
            return AuditResult("different", f"the eye rotations differ ({ROTATE_OP} "
                               f"{'is missing' if not len(times) else 'has other time codes'})",
                               {**where, "time": None, "file_samples": len(times),
                                "regenerated_samples": int(t_want.size)})
        if got is None:
            return AuditResult("different", f"the eye rotations differ ({ROTATE_OP} holds no "
                               "float3 values)", {**where, "time": None})
        expected = np.zeros((t_want.size, 3), np.float32)
        expected[:, 0] = -np.asarray(want[PITCH][1], np.float64)
        expected[:, 1] = want[YAW][1]
        diff = np.max(np.abs(got - expected.astype(np.float64)), axis=1)
        diff[~np.isfinite(diff)] = np.inf
        beyond = np.flatnonzero(diff > TOLERANCE_DEG)
        if beyond.size:
            k = int(beyond[0])
            return AuditResult("different", f"the eye rotations differ ({ROTATE_OP} by "
                               f"{diff[k]:.4g} deg)",
                               {**where, "time": float(t_want[k]), "file": got[k].tolist(),
                                "regenerated": expected[k].astype(np.float64).tolist()},
                               max_abs_difference=float(diff[k]))
        worst = max(worst, float(diff.max()) if diff.size else 0.0)
    if worst > 0 and result.verdict == "identical":
        return AuditResult("equivalent", f"largest rotation difference {worst:.3g} <= "
                           f"{TOLERANCE_DEG:g}", max_abs_difference=worst)
    return result


def _compare_default_lids(data, regenerated: list[dict], result: AuditResult) -> AuditResult:
    """The default character's lids (docs/decisions/025): each lid's ``xformOp:rotateX`` on
    every time code, as the writer makes it from the regenerated channels."""
    from usdgaze.character import LOWER_OPEN_DEG, UPPER_OPEN_DEG, lid_margins, lid_options
    from usdgaze.usd.contract import BLINK, PITCH, UPPER_LID, YAW
    from usdgaze.usd.opening import open_layer
    from usdgaze.usd.specs import time_samples
    from usdgaze.usd.writer import LID_PRIM_NAMES, ROTATE_X_OP

    layer = open_layer(data.source)
    gain, closed = lid_options(data.provenance)
    for side, want in zip(SIDES, regenerated):
        head = data.eye(side).path.rsplit("/", 1)[0]
        lid = want[UPPER_LID][1] if UPPER_LID in want else None
        margins = lid_margins(want[PITCH][1], want[BLINK][1], lid, gain, closed)
        t_want = np.asarray(want[YAW][0], np.float64)
        for part, open_deg, margin in zip(("upper", "lower"), (UPPER_OPEN_DEG, LOWER_OPEN_DEG),
                                          margins):
            path = f"{head}/{LID_PRIM_NAMES[side, part]}.{ROTATE_X_OP}"
            where = {"eye": side, "attribute": path}
            times, values = time_samples(layer.GetAttributeAtPath(path))
            if not values or not np.array_equal(times, t_want):
                return AuditResult("different", f"the lids differ ({path} "
                                   f"{'is missing' if not values else 'has other time codes'})",
                                   {**where, "time": None})
            try:
                got = np.asarray(values, np.float64)
            except (TypeError, ValueError):
                return AuditResult("different", f"the lids differ ({path} holds no float "
                                   "values)", {**where, "time": None})
            expected = (open_deg - np.asarray(margin, np.float64)).astype(np.float32)
            diff = np.abs(got - expected.astype(np.float64))
            diff[~np.isfinite(diff)] = np.inf
            beyond = np.flatnonzero(diff > TOLERANCE_DEG)
            if beyond.size:
                k = int(beyond[0])
                return AuditResult("different", f"the lids differ ({path} by {diff[k]:.4g} deg)",
                                   {**where, "time": float(t_want[k]), "file": float(got[k]),
                                    "regenerated": float(expected[k])},
                                   max_abs_difference=float(diff[k]))
    return result


def audit_layer(path: str | os.PathLike, model_dirs: list = ()) -> AuditResult:
    """Regenerate a layer from its recorded inputs and compare.

    A shot stage is audited through the gaze layers its eyes' samples come from (found
    through sublayers, references, payloads, variants and instances): each delivered layer
    against its own inputs, then whether the shot still plays what the layer delivers (no
    stronger opinion over anything it authors), with the shot's paths named."""
    from usdgaze.usd.gaze_data import read_gaze

    data = read_gaze(path)
    if data.mode != "stage" or not data.gaze_layers:
        return _audit_data(data, model_dirs)
    from usdgaze.usd.composed import first_override_of, shot_path

    result = AuditResult("identical")
    for layer_path in data.gaze_layers:
        one = _audit_data(read_gaze(layer_path), model_dirs)
        where = (one.first_difference or {}).get("attribute")
        in_shot = (shot_path(data.eyes, layer_path, where)
                   if isinstance(where, str) and where.startswith("/") else None)
        if in_shot is not None:
            # named where the shot has it; the gaze layer's own path beside it
            one.first_difference["layer_attribute"] = where
            one.first_difference["attribute"] = in_shot
            one.notes.append(f"the difference is in {layer_path}")
        if one.ok:
            override = first_override_of(data.stage, data.eyes, layer_path)
            if override is not None:
                one = AuditResult("different", f"the shot does not play what {layer_path} "
                                  f"delivers ({override.pop('reason')})",
                                  {**override, "time": None}, digest_matches=one.digest_matches,
                                  recorded_version=one.recorded_version, notes=one.notes)
        if len(data.gaze_layers) > 1:
            one.notes.insert(0, f"{len(data.gaze_layers)} gaze layers; this verdict is of "
                             f"{layer_path}" if not one.ok else "")
            one.notes = [n for n in one.notes if n]
        if not one.ok:
            return one
        if one.verdict == "equivalent" or result.verdict == "identical":
            result = one
    return result


def _regenerate_and_compare(data, file_eyes, spec, rig: dict | None) -> AuditResult:
    """The shot regenerated from its spec, compared with what the layer holds: channels,
    then the default character's rotate ops and lids, or what the rig reads."""
    if rig is not None and "asset" in rig:  # the channels, then what the rig reads
        return _compare_rigged(data.source, file_eyes, spec, rig)
    from usdgaze.generate import generate_layer, shot_channels
    from usdgaze.shot import synthesize_shot

    curves = synthesize_shot(spec) if rig is None else generate_layer(spec, **rig)[1]
    regenerated = shot_channels(curves)
    result = compare(file_eyes, regenerated)
    if result.ok and data.mode == "layer":  # then the rotate ops that turn its eyes
        result = _compare_default_rotations(data, regenerated, result)
    if result.ok and data.mode == "layer":  # and the lids over them
        result = _compare_default_lids(data, regenerated, result)
    return result


def _audit_data(data, model_dirs: list = ()) -> AuditResult:
    """The audit of one gaze layer's data (or of a stage carrying its provenance)."""
    from usdgaze.usd.gaze_data import hashed_channels

    prov = data.provenance
    if not isinstance(prov, dict):
        return AuditResult("unverifiable", "the layer records no provenance (customLayerData or "
                           "the eye prims' customData)")
    try:
        file_eyes = hashed_channels(data)
    except InputError as exc:  # an eye or channel its provenance promises is missing
        return AuditResult("different", str(exc))
    retyped = _retyped(data)
    if retyped is not None:
        return retyped
    made_by = str(recorded(prov, "version", default=""))
    digest = recorded(prov, "provenance_sha256")
    if not isinstance(digest, str):
        return AuditResult("unverifiable", "the provenance has no provenanceSha256, so edits to "
                           "it cannot be ruled out", recorded_version=made_by)
    if provenance_sha256(prov) != digest:
        return AuditResult("unverifiable", "the provenance was edited after generation (its "
                           "provenanceSha256 does not match)",
                           recorded_version=made_by)
    samples_digest = recorded(prov, "samples_sha256")
    digest_ok = isinstance(samples_digest, str) and samples_sha256(file_eyes) == samples_digest
    if made_by != __version__:  # another version samples differently (decision 016)
        return AuditResult("unverifiable", f"made by usdgaze {made_by or '(unknown)'} (this is "
                           f"{__version__}); install {made_by or 'that version'} to reproduce it",
                           digest_matches=digest_ok, recorded_version=made_by)
    try:
        prov = Provenance.from_dict(prov)
        spec = spec_from_provenance(prov, find_models(model_dirs))
    except InputError as exc:
        return AuditResult("unverifiable", str(exc), digest_matches=digest_ok,
                           recorded_version=made_by)
    try:
        rig = rig_from_provenance(prov, data.source)
        target = target_from_provenance(prov, data.source)
    except InputError as exc:
        return AuditResult("unverifiable", str(exc), digest_matches=digest_ok,
                           recorded_version=made_by)
    if target:
        if rig is None and target.get("target_stage") is None:
            return AuditResult("unverifiable", "the look-at target is recorded in an asset "
                               "but the layer records no rig", digest_matches=digest_ok,
                               recorded_version=made_by)
        rig = {**(rig or {}), **target}
    try:
        result = _regenerate_and_compare(data, file_eyes, spec, rig)
    except ReadError:
        raise  # an asset or stage that cannot be read: exit 4, as for the layer itself
    except UsdgazeError as exc:  # a recorded option generate would refuse (--min-blinks ...)
        return AuditResult("unverifiable", "the recorded inputs cannot be regenerated: "
                           f"{_option_name(exc)}", digest_matches=digest_ok,
                           recorded_version=made_by)
    except (TypeError, ValueError, IndexError, KeyError, ArithmeticError) as exc:
        # a recorded option of the wrong type or value (the digest only proves consistency)
        return AuditResult("unverifiable", f"the recorded inputs cannot be regenerated "
                           f"({type(exc).__name__}: {str(exc)[:80]})", digest_matches=digest_ok,
                           recorded_version=made_by)
    result.digest_matches = digest_ok
    result.recorded_version = made_by
    if result.recorded_version != __version__:
        result.notes.append(f"generated by usdgaze {result.recorded_version}, audited with "
                            f"{__version__}")
    if result.ok and not digest_ok:
        result.verdict, result.reason = "unverifiable", (
            "the samples are within tolerance of a regeneration but do not match their "
            "recorded samplesSha256: the samples or the digest were edited")
    return result
