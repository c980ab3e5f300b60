"""One shot end to end: model + seed + frame range -> a reproducible USD gaze layer."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from usdgaze import __version__
from usdgaze.model.markov import STATES
from usdgaze.shot import ShotCurves, ShotSpec, synthesize_shot
from usdgaze.usd.contract import (
    FORMAT_VERSION,
    channel_samples,
    provenance_sha256,
    samples_sha256,
)


def shot_channels(result: ShotCurves) -> list[dict]:
    """Per-eye channel samples exactly as they will be written."""
    c = result.curves
    return channel_samples(result.time_codes, c.yaw_deg, c.pitch_deg, c.blink, STATES, c.state)


def provenance(spec: ShotSpec, samples_digest: str, usd_version: str) -> dict[str, Any]:
    """``customLayerData["usdgaze"]``: everything needed to regenerate the shot."""
    options = spec.options.to_metadata()
    options["rig"] = "default"
    meta = {
        "formatVersion": FORMAT_VERSION,
        "version": __version__,
        "shot": spec.shot,
        "character": spec.character,
        "seed": spec.seed,
        "emotion": spec.emotion,
        "intensity": 1.0,
        "frameStart": spec.frame_start,
        "frameEnd": spec.frame_end,
        "fps": spec.fps.text,
        "options": options,
        "models": {spec.model.name: spec.model.sha256},
        "numpyVersion": np.__version__,
        "usdVersion": usd_version,
        "samplesSha256": samples_digest,
    }
    meta["provenanceSha256"] = provenance_sha256(meta)
    return meta


def generate_layer(spec: ShotSpec):
    """Synthesize a shot and build its (anonymous) layer; returns (layer, curves)."""
    from usdgaze.usd import writer

    result = synthesize_shot(spec)
    eyes = shot_channels(result)
    meta = provenance(spec, samples_sha256(eyes), writer.usd_version())
    timing = writer.LayerTiming(spec.frame_start, spec.frame_end, float(spec.fps.value))
    return writer.build_default_layer(spec.character, eyes, meta, timing), result


def generate_to_file(spec: ShotSpec, out: str | os.PathLike) -> ShotCurves:
    """Write the shot's gaze layer to ``out`` (.usda or .usdc) atomically."""
    from usdgaze.usd import writer

    path = writer.check_output_path(out)
    layer, result = generate_layer(spec)
    writer.write_layer(layer, path)
    return result
