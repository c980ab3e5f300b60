"""Write gaze layers through the Sdf API, atomically (docs/design.md, "The USD contract")."""

from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass
from itertools import repeat
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from pxr import Sdf, Tf, Usd, Vt

from usdgaze.errors import UsageError, WriteError
from usdgaze.io.atomic import atomic_path
from usdgaze.usd.contract import BLINK, PITCH, SIDE, SIDES, STATE, UPPER_LID, YAW, tf_message
from usdgaze.usd.schema import GAZE_API

EXTENSIONS = (".usda", ".usdc", ".usd")
#: what a ``.usd`` file may hold: crate (binary, USD's default for .usd) or text
USD_FORMATS = ("usdc", "usda")
ROTATE_OP = "xformOp:rotateXYZ"
TRANSLATE_OP = "xformOp:translate"

# The default character, in centimetres (metersPerUnit 0.01), Y up, facing +Z; its left is
# +X, so the left eye sits at +X. Eyes 63 mm apart (the synthesis default).
HEAD_RADIUS_CM = 9.0
EYE_RADIUS_CM = 1.2
EYE_CENTRES_CM = {"left": (3.15, 2.5, 7.6), "right": (-3.15, 2.5, 7.6)}
EYE_PRIM_NAMES = {"left": "Eye_L", "right": "Eye_R"}
SKIN, SCLERA, IRIS, PUPIL = (0.80, 0.62, 0.52), (0.95, 0.95, 0.92), (0.22, 0.42, 0.58), (0.02, 0.02, 0.02)
# The lids (docs/decisions/025): a shell a little outside each eyeball, turned about the eye
# centre by a time-sampled xformOp:rotateX from the blink and the pitch (usdgaze.character).
LID_RADIUS_CM = 1.28
LID_PRIM_NAMES = {("left", "upper"): "Lid_L_Upper", ("left", "lower"): "Lid_L_Lower",
                  ("right", "upper"): "Lid_R_Upper", ("right", "lower"): "Lid_R_Lower"}
ROTATE_X_OP = "xformOp:rotateX"


def usd_version() -> str:
    return ".".join(str(v) for v in Usd.GetVersion())


def check_usd_format(path: str | os.PathLike, usd_format: str | None) -> None:
    """``usd_format`` (``usdc``, ``usda`` or None) is one USD writes, and only for ``.usd``."""
    if usd_format is None:
        return
    path = Path(path)
    if usd_format not in USD_FORMATS:
        raise UsageError(f"'{usd_format}' is not one of "
                         f"{', '.join(USD_FORMATS)}", field="usd_format")
    if path.suffix.lower() != ".usd":
        raise UsageError(f"applies to .usd outputs only; '{path}' is "
                         f"{path.suffix.lower()[1:]} by its extension", field="usd_format")


def check_output_path(path: str | os.PathLike, usd_format: str | None = None) -> Path:
    """The output must be ``.usd``, ``.usda`` or ``.usdc``; its folder must exist.
    ``usd_format`` (``usdc`` or ``usda``) says what a ``.usd`` file holds."""
    from usdgaze.io.paths import check_output_name

    check_output_name("-o", path)
    path = Path(path)
    if path.suffix.lower() not in EXTENSIONS:
        raise UsageError(
            f"-o: '{path}' has an unknown extension; give a .usd or .usdc (binary) or .usda "
            "(text) file"
        )
    check_usd_format(path, usd_format)
    if path.suffix not in EXTENSIONS:
        raise UsageError(f"-o: '{path}': write the extension in lower case ({path.suffix.lower()})")
    from usdgaze.io.atomic import output_folder

    output_folder(path)
    if path.is_dir():
        raise WriteError(f"{path}: cannot write: it is a folder")
    return path


@dataclass(frozen=True)
class LayerTiming:
    frame_start: int
    frame_end: int
    fps: float


def _attr(prim: Sdf.PrimSpec, name: str, type_name, value=None, uniform: bool = False):
    variability = Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying
    spec = Sdf.AttributeSpec(prim, name, type_name, variability)
    if value is not None:
        spec.default = value
    return spec


def _prim(parent, name: str, type_name: str) -> Sdf.PrimSpec:
    return Sdf.PrimSpec(parent, name, Sdf.SpecifierDef, type_name)


def _translate(prim: Sdf.PrimSpec, xyz) -> None:
    _attr(prim, TRANSLATE_OP, Sdf.ValueTypeNames.Double3, tuple(float(v) for v in xyz))
    _attr(prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, [TRANSLATE_OP], uniform=True)


def _gprim(parent, name: str, type_name: str, color, extent_half) -> Sdf.PrimSpec:
    prim = _prim(parent, name, type_name)
    _attr(prim, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray, [color])
    lo = tuple(-v for v in extent_half)
    _attr(prim, "extent", Sdf.ValueTypeNames.Float3Array, [lo, tuple(extent_half)])
    return prim


def _sphere(parent, name: str, radius: float, color) -> Sdf.PrimSpec:
    prim = _gprim(parent, name, "Sphere", color, (radius,) * 3)
    _attr(prim, "radius", Sdf.ValueTypeNames.Double, float(radius))
    return prim


def _disc(parent, name: str, radius: float, height: float, z: float, color) -> None:
    """A thin cylinder along Z (iris, pupil) sitting on the front of the eyeball."""
    prim = _gprim(parent, name, "Cylinder", color, (radius, radius, height / 2))
    _attr(prim, "radius", Sdf.ValueTypeNames.Double, float(radius))
    _attr(prim, "height", Sdf.ValueTypeNames.Double, float(height))
    _attr(prim, "axis", Sdf.ValueTypeNames.Token, "Z", uniform=True)
    _translate(prim, (0.0, 0.0, z))


def _lid_mesh(parent, name: str, margin_deg: float, far_deg: float) -> Sdf.PrimSpec:
    """A lid: the part of the sphere of LID_RADIUS_CM about the eye centre between two
    half great circles through the eye's corners (the points on its X axis), at angles
    ``margin_deg`` (the margin: its elevation at the front) and ``far_deg`` about X. Turning
    it about X moves the margin and keeps the corners, so the two lids meet along their
    whole margin when they close."""
    lat = np.radians(np.linspace(-85.0, 85.0, 17))  # toward the corners at +-90
    turns = np.radians(np.linspace(margin_deg, far_deg, 9))[:, None]
    points = np.stack([np.broadcast_to(np.sin(lat), (turns.size, lat.size)),
                       np.cos(lat) * np.sin(turns), np.cos(lat) * np.cos(turns)], axis=-1)
    points = (points * LID_RADIUS_CM).reshape(-1, 3)
    rows, cols = turns.size, lat.size
    quads = [(r * cols + c, r * cols + c + 1, (r + 1) * cols + c + 1, (r + 1) * cols + c)
             for r in range(rows - 1) for c in range(cols - 1)]
    if margin_deg > far_deg:  # the lower lid: keep the faces' winding outward
        quads = [q[::-1] for q in quads]
    prim = _prim(parent, name, "Mesh")
    _attr(prim, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray, [SKIN])
    _attr(prim, "points", Sdf.ValueTypeNames.Point3fArray,
          Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    _attr(prim, "faceVertexCounts", Sdf.ValueTypeNames.IntArray, [4] * len(quads))
    _attr(prim, "faceVertexIndices", Sdf.ValueTypeNames.IntArray, [i for q in quads for i in q])
    _attr(prim, "extent", Sdf.ValueTypeNames.Float3Array,
          [tuple(points.min(axis=0).astype(np.float32).tolist()),
           tuple(points.max(axis=0).astype(np.float32).tolist())])
    _attr(prim, "doubleSided", Sdf.ValueTypeNames.Bool, True, uniform=True)
    _attr(prim, "subdivisionScheme", Sdf.ValueTypeNames.Token, "none", uniform=True)
    return prim


def write_lids(layer: Sdf.Layer, head: Sdf.PrimSpec, side: str, samples: dict,
               provenance: dict[str, Any]) -> None:
    """The default character's upper and lower lid of one eye, each turned about the eye
    centre by ``xformOp:rotateX`` = -(margin - open margin) at every channel sample time, so
    any USD client shows the blinks (and the upper lid following the pitch)."""
    from usdgaze.character import LOWER_OPEN_DEG, UPPER_OPEN_DEG, lid_margins, lid_options

    gain, closed = lid_options(provenance)
    lid = samples[UPPER_LID][1] if UPPER_LID in samples else None
    upper, lower = lid_margins(samples[PITCH][1], samples[BLINK][1], lid, gain, closed)
    times = samples[YAW][0].tolist()
    for part, open_deg, far_deg, margin in (("upper", UPPER_OPEN_DEG, 150.0, upper),
                                            ("lower", LOWER_OPEN_DEG, -150.0, lower)):
        prim = _lid_mesh(head, LID_PRIM_NAMES[side, part], open_deg, far_deg)
        _attr(prim, TRANSLATE_OP, Sdf.ValueTypeNames.Double3, EYE_CENTRES_CM[side])
        _attr(prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, [TRANSLATE_OP, ROTATE_X_OP],
              uniform=True)
        spec = _attr(prim, ROTATE_X_OP, Sdf.ValueTypeNames.Float)
        # rotateX turns +Z toward -Y: a margin moving down is a positive rotation
        values = (open_deg - np.asarray(margin, dtype=np.float64)).astype(np.float32).tolist()
        deque(map(layer.SetTimeSample, repeat(spec.path, len(times)), times, values), maxlen=0)


def new_layer() -> Sdf.Layer:
    """An anonymous layer to build a shot in, held in memory as crate data (decision 035):
    its time samples take about a third less memory than in the text format's data, and a
    shot's export peaks lower; exported to .usda or .usdc it gives the same bytes."""
    return Sdf.Layer.CreateAnonymous(".usdc")


def build_default_layer(character: str, eyes: Sequence[dict], provenance: dict[str, Any],
                        timing: LayerTiming) -> Sdf.Layer:
    """An anonymous layer holding a self-contained default character with animated eyes.

    ``eyes`` are the per-eye channel samples of :func:`usdgaze.usd.contract.channel_samples`.
    """
    layer = new_layer()
    with Sdf.ChangeBlock():
        layer.defaultPrim = character
        layer.timeCodesPerSecond = timing.fps
        layer.framesPerSecond = timing.fps
        layer.startTimeCode = timing.frame_start
        layer.endTimeCode = timing.frame_end
        layer.pseudoRoot.SetInfo("upAxis", "Y")
        layer.pseudoRoot.SetInfo("metersPerUnit", 0.01)
        layer.customLayerData = {"usdgaze": provenance}
        root = _prim(layer.pseudoRoot, character, "Xform")
        root.kind = "component"
        head = _prim(root, "Head", "Xform")
        _sphere(head, "Skull", HEAD_RADIUS_CM, SKIN)
        for side, samples in zip(SIDES, eyes):
            eye = _prim(head, EYE_PRIM_NAMES[side], "Xform")
            eye.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[GAZE_API]))
            eye.customData = {"usdgaze": provenance}
            _attr(eye, TRANSLATE_OP, Sdf.ValueTypeNames.Double3, EYE_CENTRES_CM[side])
            _attr(eye, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, [TRANSLATE_OP, ROTATE_OP],
                  uniform=True)
            _sphere(eye, "Eyeball", EYE_RADIUS_CM, SCLERA)
            _disc(eye, "Iris", 0.55, 0.06, EYE_RADIUS_CM - 0.05, IRIS)
            _disc(eye, "Pupil", 0.24, 0.08, EYE_RADIUS_CM - 0.03, PUPIL)
            write_gaze_channels(layer, eye, side, samples)
            write_lids(layer, head, side, samples, provenance)
    return layer


def write_gaze_channels(layer: Sdf.Layer, eye: Sdf.PrimSpec, side: str, samples: dict,
                        rotate: bool = True) -> None:
    """The ``usdgaze:*`` channels of one eye on ``eye``; with ``rotate``, also the default
    character's ``xformOp:rotateXYZ`` (rigged layers map the channels through their profile)."""
    _attr(eye, SIDE, Sdf.ValueTypeNames.Token, side, uniform=True)
    specs = {name: _attr(eye, name, Sdf.ValueTypeNames.Float) for name in (YAW, PITCH, BLINK)
             if name in samples}
    if UPPER_LID in samples:  # options.lids == "follow" (decision 011)
        specs[UPPER_LID] = _attr(eye, UPPER_LID, Sdf.ValueTypeNames.Float)
    rotate_spec = _attr(eye, ROTATE_OP, Sdf.ValueTypeNames.Float3) if rotate else None
    state = _attr(eye, STATE, Sdf.ValueTypeNames.Token)
    times = samples[YAW][0].tolist()
    set_sample = layer.SetTimeSample
    n = len(times)
    # map() drives the C++ setter without a Python loop body per sample
    for name, spec in specs.items():
        deque(map(set_sample, repeat(spec.path, n), times, samples[name][1].tolist()), maxlen=0)
    # The rig applies exactly yaw and pitch with zero torsion: rotate X by -pitch (up), then
    # Y by yaw (toward +X, the character's left); rotateXYZ applies X first.
    if rotate_spec is not None:
        rotations = np.zeros((n, 3))
        rotations[:, 0] = -np.asarray(samples[PITCH][1], dtype=np.float64)
        rotations[:, 1] = samples[YAW][1]
        deque(map(set_sample, repeat(rotate_spec.path, n), times,
                  vec3_values(rotations, Sdf.ValueTypeNames.Float3)), maxlen=0)
    state_times, tokens = samples[STATE]
    deque(map(set_sample, repeat(state.path, len(tokens)), state_times.tolist(), tokens),
          maxlen=0)


def vec3_values(values: np.ndarray, type_name) -> Any:
    """Rows of an (n, 3) array as the Gf vectors ``type_name`` holds, built in one call.

    Sdf converts a Python tuple to a GfVec3f about six times slower than it takes a GfVec3f
    (4.6 against 0.8 us a sample here): a VtArray made from numpy, iterated, hands the setter
    ready vectors. The rounding to float is numpy's, the same as Sdf's from a tuple."""
    if type_name == Sdf.ValueTypeNames.Float3:
        return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32))
    if type_name == Sdf.ValueTypeNames.Double3:
        return Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float64))
    return map(tuple, np.asarray(values).tolist())  # half3: Sdf's own conversion


def write_layer(layer: Sdf.Layer, path: str | os.PathLike, usd_format: str | None = None
                ) -> None:
    """Export atomically: a temporary file in the same folder, then a rename over ``path``.

    The temporary keeps the target's extension, which picks the file format; a ``.usd`` file
    is crate unless ``usd_format`` is ``usda`` (named explicitly, so USD's
    ``USD_DEFAULT_FILE_FORMAT`` setting cannot change the bytes).
    """
    path = Path(path)
    args = {"format": usd_format or "usdc"} if path.suffix == ".usd" else {}
    with atomic_path(path) as tmp:
        try:
            ok = layer.Export(str(tmp), args=args)
        except Tf.ErrorException as exc:
            detail = tf_message(exc).replace(str(tmp), str(path))
            raise WriteError(f"{path}: cannot write (USD: {detail[:160]}; is the disk full "
                             "or the folder read-only?)") from None
        if not ok:
            raise WriteError(f"{path}: cannot write (USD could not export the layer)")
