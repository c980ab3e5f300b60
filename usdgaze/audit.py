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
from usdgaze.errors import InputError, UsageError
from usdgaze.usd.contract import (
    HASHED_CHANNELS,
    OPTIONAL_CHANNELS,
    SIDES,
    STATE,
    provenance_sha256,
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
            raise UsageError(f"--models: '{folder}' is not a folder")
        for path in sorted(folder.glob("*.json")):
            if not path.is_file():  # a FIFO or a folder named .json: never opened
                continue
            try:
                model = read_model(path)
            except InputError:
                continue  # not a model file: skip it
            models.setdefault(model.sha256, model)
    return models


def spec_from_provenance(prov: dict[str, Any], models: dict[str, Any]):
    """The ShotSpec the provenance describes, or an explanation of why it cannot be made."""
    from usdgaze.shot import FrameRate, ShotSpec, check_seed, parse_frames
    from usdgaze.synth.curves import SynthOptions

    need = {"shot": str, "character": str, "seed": int, "emotion": str, "frameStart": int,
            "frameEnd": int, "fps": str, "options": dict, "models": dict}
    for key, kind in need.items():
        if not isinstance(prov.get(key), kind) or isinstance(prov.get(key), bool):
            raise InputError(f"provenance key '{key}' is missing or not a {kind.__name__}")
    found = {}
    for name, sha in prov["models"].items():
        found[name] = models.get(sha)
        if found[name] is None:
            raise InputError(f"model '{name}' (sha256 {str(sha)[:12]}...) is not among the "
                             "built-ins or the --models folders")
    control = None
    if "emotionControl" in prov:
        from usdgaze.errors import ModelError
        from usdgaze.model.control import control_from_metadata

        try:
            control = control_from_metadata(dict(prov["emotionControl"]), prov["emotion"],
                                            prov.get("intensity", 1.0), prov["frameStart"], found)
        except (ModelError, UsageError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"the recorded emotion control is not valid: {exc}") from None
        model = control.keys[0].model
    elif len(found) != 1:
        raise InputError(f"provenance names {len(found)} models without an emotion control")
    else:
        (model,) = found.values()
    fields = {f.name: f for f in dataclasses.fields(SynthOptions)}
    kwargs = {}
    for key, value in prov["options"].items():
        if key == "rig":  # the rig itself is recorded under the provenance key "rig"
            continue
        snake = "".join("_" + c.lower() if c.isupper() else c for c in key)
        if snake not in fields:
            raise InputError(f"option '{key}' is not known to usdgaze {__version__}")
        kwargs[snake] = (None if value == "" else value) if snake == "initial_state" else value
    try:
        # the same checks generate makes: a consistent digest does not make inputs valid
        parse_frames(f"{prov['frameStart']}-{prov['frameEnd']}")
        check_seed(prov["seed"])
        options = SynthOptions(**kwargs)
        spec = ShotSpec(shot=prov["shot"], character=prov["character"], seed=prov["seed"],
                        emotion=prov["emotion"], model=model, frame_start=prov["frameStart"],
                        frame_end=prov["frameEnd"], fps=FrameRate.parse(prov["fps"]),
                        options=options, control=control)
    except (UsageError, TypeError, ValueError) as exc:
        raise InputError(f"the recorded inputs are not valid: {exc}") from None
    return spec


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
                n = min(len(t_got), len(t_want))
                bad = np.flatnonzero(np.abs(np.asarray(t_got[:n]) - np.asarray(t_want[:n])) > 1e-9)
                k = int(bad[0]) if bad.size else n
                time = float(t_got[k]) if k < len(t_got) else float(t_want[min(k, len(t_want) - 1)])
                return AuditResult("different", "the time codes differ",
                                   {**where, "time": time,
                                    "file_samples": len(t_got), "regenerated_samples": len(t_want)})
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
                    return AuditResult("different", f"{name} differs by {diff[k]:.6g}",
                                       {**where, "time": float(t_got[k]), "file": float(a[k]),
                                        "regenerated": float(b[k])}, max_abs_difference=float(diff[k]))
    if identical:
        return AuditResult("identical")
    return AuditResult("equivalent", f"largest difference {worst:.3g} <= {TOLERANCE_DEG:g}",
                       max_abs_difference=worst)


def rig_from_provenance(prov: dict[str, Any], layer_path: str) -> dict[str, Any] | None:
    """(asset, rig, eyes) to regenerate a rigged layer, None for the default character.

    The asset is found by its recorded path (as given, else beside the layer) and must still
    have the recorded sha256; the profile must be a built-in or the recorded file with the
    recorded sha256."""
    from usdgaze.rigs import find_profile

    name = prov["options"].get("rig", "default")
    rig = prov.get("rig")
    if name == "default" and rig is None:
        return None
    need = ("profile", "profileSha256", "profilePath", "asset", "assetSha256")
    if not isinstance(rig, dict) or any(not isinstance(rig.get(k), str) for k in need):
        raise InputError(f"rig '{name}' is recorded without its profile and asset")
    from usdgaze.usd.rigs import file_sha256, find_asset

    profile = find_profile(rig["profile"], rig["profileSha256"], rig["profilePath"])
    asset = find_asset(rig["asset"], layer_path)
    if asset is None:
        raise InputError(f"the asset {rig['asset']} is not found (as recorded, or beside the "
                         "layer)")
    if file_sha256(asset) != rig["assetSha256"]:
        raise InputError(f"the asset {asset} has changed since generation (its sha256 does not "
                         "match the recorded one)")
    eyes = rig.get("eyes")
    eyes = (str(eyes.get("left")), str(eyes.get("right"))) if isinstance(eyes, dict) else None
    return {"asset": str(asset), "rig": profile, "eyes": eyes}


def target_from_provenance(prov: dict[str, Any], layer_path: str) -> dict[str, Any]:
    """``target`` / ``target_stage`` keyword arguments to regenerate a layer with a look-at
    target ({} without one). A target stage is found like an asset (as recorded, else
    beside the layer) and must still have the recorded sha256 (decision 010)."""
    target = prov.get("target")
    if target is None:
        return {}
    need = ("prim", "stage", "stageSha256", "source")
    if not isinstance(target, dict) or any(not isinstance(target.get(k), str) for k in need):
        raise InputError("the look-at target is recorded without its prim and stage")
    if target["source"] == "asset":  # the rig's asset, checked with the rig
        return {"target": target["prim"]}
    from usdgaze.usd.rigs import file_sha256, find_asset

    stage = find_asset(target["stage"], layer_path)
    if stage is None:
        raise InputError(f"the target stage {target['stage']} is not found (as recorded, or "
                         "beside the layer)")
    if file_sha256(stage) != target["stageSha256"]:
        raise InputError(f"the target stage {stage} has changed since generation (its sha256 "
                         "does not match the recorded one)")
    return {"target": target["prim"], "target_stage": str(stage)}


def _compare_rigged(layer_path: str, file_eyes: list[dict], spec, rig: dict) -> AuditResult:
    """Regenerate the rigged layer and compare the channels, then what the rig reads."""
    from usdgaze.generate import generate_layer, shot_channels
    from usdgaze.usd.reader import open_layer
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


def audit_layer(path: str | os.PathLike, model_dirs: list = ()) -> AuditResult:
    """Regenerate a layer from its recorded inputs and compare."""
    from usdgaze.generate import shot_channels
    from usdgaze.shot import synthesize_shot
    from usdgaze.usd.gaze_data import hashed_channels, read_gaze

    data = read_gaze(path)
    if data.mode == "stage" and data.provenance_layer:
        data = read_gaze(data.provenance_layer)  # the delivered gaze layer, not its placement
    prov = data.provenance
    if not isinstance(prov, dict):
        return AuditResult("unverifiable", "the layer records no provenance (customLayerData or "
                           "the eye prims' customData)")
    try:
        file_eyes = hashed_channels(data)
    except InputError as exc:  # an eye or channel its provenance promises is missing
        return AuditResult("different", str(exc))
    if not isinstance(prov.get("provenanceSha256"), str):
        return AuditResult("unverifiable", "the provenance has no provenanceSha256, so edits to "
                           "it cannot be ruled out", recorded_version=str(prov.get("version", "")))
    if provenance_sha256(prov) != prov["provenanceSha256"]:
        return AuditResult("unverifiable", "the provenance was edited after generation (its "
                           "provenanceSha256 does not match)",
                           recorded_version=str(prov.get("version", "")))
    recorded = prov.get("samplesSha256")
    digest_ok = isinstance(recorded, str) and samples_sha256(file_eyes) == recorded
    made_by = str(prov.get("version", ""))
    if made_by != __version__:  # another version samples differently (decision 016)
        return AuditResult("unverifiable", f"made by usdgaze {made_by or '(unknown)'} (this is "
                           f"{__version__}); install {made_by or 'that version'} to reproduce it",
                           digest_matches=digest_ok, recorded_version=made_by)
    try:
        spec = spec_from_provenance(prov, find_models(model_dirs))
    except InputError as exc:
        return AuditResult("unverifiable", str(exc), digest_matches=digest_ok,
                           recorded_version=str(prov.get("version", "")))
    try:
        rig = rig_from_provenance(prov, data.source)
        target = target_from_provenance(prov, data.source)
    except InputError as exc:
        return AuditResult("unverifiable", str(exc), digest_matches=digest_ok,
                           recorded_version=str(prov.get("version", "")))
    if target:
        if rig is None and target.get("target_stage") is None:
            return AuditResult("unverifiable", "the look-at target is recorded in an asset "
                               "but the layer records no rig", digest_matches=digest_ok,
                               recorded_version=str(prov.get("version", "")))
        rig = {**(rig or {}), **target}
    try:
        if rig is None:
            result = compare(file_eyes, shot_channels(synthesize_shot(spec)))
        elif "asset" not in rig:  # the default character looking at a target
            from usdgaze.generate import generate_layer

            result = compare(file_eyes, shot_channels(generate_layer(spec, **rig)[1]))
        else:
            result = _compare_rigged(data.source, file_eyes, spec, rig)
    except (TypeError, ValueError, IndexError, KeyError) as exc:
        # a recorded option of the wrong type or value (the digest only proves consistency)
        return AuditResult("unverifiable", f"the recorded inputs cannot be regenerated "
                           f"({type(exc).__name__}: {str(exc)[:80]})", digest_matches=digest_ok,
                           recorded_version=str(prov.get("version", "")))
    result.digest_matches = digest_ok
    result.recorded_version = str(prov.get("version", ""))
    if result.recorded_version != __version__:
        result.notes.append(f"generated by usdgaze {result.recorded_version}, audited with "
                            f"{__version__}")
    if result.ok and not digest_ok:
        result.verdict, result.reason = "unverifiable", (
            "the samples are within tolerance of a regeneration but do not match their "
            "recorded samplesSha256: the samples or the digest were edited")
    return result
