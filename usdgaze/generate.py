"""One shot end to end: model + seed + frame range -> a reproducible USD gaze layer."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from usdgaze import __version__
from usdgaze.model.markov import STATES
from usdgaze.shot import ShotCurves, ShotSpec, synthesize_shot
from usdgaze.provenance import DEFAULT_RIG, Provenance, RigRecord, TargetRecord, record_options
from usdgaze.usd.contract import channel_samples, samples_sha256


def shot_channels(result: ShotCurves) -> list[dict]:
    """Per-eye channel samples exactly as they will be written."""
    c = result.curves
    blink = c.blink if c.blink_eyes is None else c.blink_eyes  # per eye (left, right)
    return channel_samples(result.time_codes, c.yaw_deg, c.pitch_deg, blink, STATES, c.state,
                           c.upper_lid_deg)


def provenance(spec: ShotSpec, samples_digest: str, usd_version: str,
               rig: RigRecord | None = None,
               target: TargetRecord | None = None) -> dict[str, Any]:
    """``customLayerData["usdgaze"]``: everything needed to regenerate the shot.

    ``rig`` (:meth:`usdgaze.usd.rigs.RigTarget.provenance`: profile name and sha256, asset
    path and sha256, eyes) is recorded under the key ``rig`` for a layer over an asset.
    """
    control = spec.control
    timed = control is not None and not control.is_plain
    models = {spec.model.name: spec.model.sha256}
    timeline = None
    if timed:
        from usdgaze.model.control import format_timeline

        models = {name: m.sha256 for name, m in control.models().items()}
        if len(control.keys) > 1:
            timeline = format_timeline(control.keys)
    return Provenance(
        version=__version__, shot=spec.shot, character=spec.character, seed=spec.seed,
        emotion=spec.emotion, intensity=control.keys[0].intensity if control else 1.0,
        frame_start=spec.frame_start, frame_end=spec.frame_end, fps=spec.fps.text,
        options=record_options(spec.options, rig.profile if rig else DEFAULT_RIG),
        models=models, numpy_version=np.__version__, usd_version=usd_version,
        samples_sha256=samples_digest,
        emotion_control=control.to_metadata() if timed else None,
        emotion_timeline=timeline, rig=rig, target=target).to_dict()


def prepare_rig(asset=None, rig=None, eyes=None):
    """The checked rig target for (asset, rig, eyes), or None for the default character.

    ``rig`` is a built-in profile name, a profile file or a loaded profile; ``eyes`` an
    optional (left, right) pair of prim paths or joint names overriding the profile's.
    """
    if asset is None and eyes is None and (rig is None or str(getattr(rig, "name", rig)) == "default"):
        return None
    from usdgaze.errors import UsageError, ref
    from usdgaze.usd.rigs import prepare_rig as prepare

    if rig is None:
        raise UsageError(f"give the rig profile too ({ref('rig')} xform, usdskel, arkit, "
                         "metahuman or a profile file)", field="asset")
    if asset is None and eyes is not None:
        raise UsageError(f"name eye prims of an asset (give {ref('asset')} and {ref('rig')})",
                         field="eyes")
    return prepare(asset, rig, eyes)


def generate_layer(spec: ShotSpec, asset: str | os.PathLike | None = None, rig=None,
                   eyes: tuple[str, str] | None = None, target: str | None = None,
                   target_stage: str | os.PathLike | None = None):
    """Synthesize a shot and build its (anonymous) layer; returns (layer, curves).

    With no ``asset`` the layer is the self-contained default character; with ``asset`` and
    ``rig`` it composes over the asset (see :mod:`usdgaze.usd.rigs`). The asset and profile
    are checked before anything is synthesized. ``target`` (a prim path, in ``target_stage``
    or else the asset) is a look-at target the reference follows (:mod:`usdgaze.usd.target`).
    """
    from usdgaze.usd import writer

    rig_target = prepare_rig(asset, rig, eyes)
    if rig_target is not None:
        spec = rig_target.constrain(spec)
    look = None
    if target is not None or target_stage is not None:
        from usdgaze.usd.target import prepare_target

        look = prepare_target(target, target_stage, asset, rig_target)
    result = synthesize_shot(spec) if look is None else synthesize_shot(spec, look)
    channels = shot_channels(result)
    meta = provenance(spec, samples_sha256(channels), writer.usd_version(),
                      None if rig_target is None else rig_target.provenance(),
                      None if look is None else look.provenance())
    timing = writer.LayerTiming(spec.frame_start, spec.frame_end, float(spec.fps.value))
    if rig_target is None:
        return writer.build_default_layer(spec.character, channels, meta, timing), result
    return rig_target.build_layer(channels, meta, timing), result


def generate_to_file(spec: ShotSpec, out: str | os.PathLike,
                     asset: str | os.PathLike | None = None, rig=None,
                     eyes: tuple[str, str] | None = None, target: str | None = None,
                     target_stage: str | os.PathLike | None = None,
                     usd_format: str | None = None) -> ShotCurves:
    """Write the shot's gaze layer to ``out`` (.usd, .usda or .usdc) atomically; a .usd file
    holds crate unless ``usd_format`` is ``usda``."""
    from usdgaze.usd import writer

    path = writer.check_output_path(out, usd_format)
    layer, result = generate_layer(spec, asset=asset, rig=rig, eyes=eyes, target=target,
                                   target_stage=target_stage)
    writer.write_layer(layer, path, usd_format)
    return result
