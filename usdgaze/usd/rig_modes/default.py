"""The ``default`` mode: the self-contained default character (decisions 003, 025). Its
layer is the whole character (:func:`usdgaze.usd.writer.build_default_layer`), so it takes
no asset; read back, its eyes are xform eyes and its lids turn by the channels."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd

from usdgaze.character import LOWER_OPEN_DEG, UPPER_OPEN_DEG, lid_margins, lid_options
from usdgaze.errors import UsageError, ref
from usdgaze.rigs import DEFAULT_NEUTRAL
from usdgaze.usd.contract import BLINK, PITCH, UPPER_LID, YAW
from usdgaze.usd.rig_modes.base import ReadBack, RigMode
from usdgaze.usd.rig_modes.xform import read_eyes
from usdgaze.usd.rig_outputs import Mismatch, check_xform_eye, samples_at, stage_for_layer
from usdgaze.usd.writer import LID_PRIM_NAMES, ROTATE_X_OP


class DefaultMode(RigMode):
    name = "default"
    profile_keys = frozenset({"neutral"})

    def check_request(self, profile, asset) -> None:
        if asset is None:
            raise UsageError(f"{ref('rig')} {profile.name}: a profile of mode 'default' is the "
                             f"built-in character; use {ref('rig')} default (or omit "
                             f"{ref('rig')})")
        raise UsageError(f"{ref('rig')} default is the self-contained default character; it "
                         f"takes no {ref('asset')} (give {ref('rig')} xform, usdskel, arkit, "
                         "metahuman or a profile file)")

    def read_alone(self, layer: Sdf.Layer, samples: dict[str, dict], paths: dict[str, str],
                   provenance: dict, tolerance_deg: float) -> list[Mismatch]:
        alone = stage_for_layer(layer, None)
        out = []
        for side, s in samples.items():
            found = check_xform_eye(None, s, DEFAULT_NEUTRAL, (1.0, 1.0), tolerance_deg,
                                    layer=layer, path=paths[side])
            if found is not None:
                out.append(found)
            if alone is not None:
                out += lids(alone, paths[side], side, s, provenance, tolerance_deg)
        return out

    def read_back(self, ctx: ReadBack) -> list[Mismatch]:
        return read_eyes(ctx, ctx.paths, lambda stage, path, side, s: lids(
            stage, path, side, s, ctx.provenance, ctx.tolerance_deg))


def lids(stage: Usd.Stage, eye_path: str, side: str, samples: dict, prov: dict,
         tol: float) -> list[Mismatch]:
    """The default character's lids (docs/decisions/025): each lid's rotateX is where
    :func:`usdgaze.character.lid_margins` puts it from the eye's channels. A layer made
    before the default character had lids has none: nothing to check."""
    times = samples[YAW][0]
    lid = samples[UPPER_LID][1] if UPPER_LID in samples else None
    gain, closed = lid_options(prov)
    margins = dict(zip(("upper", "lower"), lid_margins(samples[PITCH][1], samples[BLINK][1],
                                                        lid, gain, closed)))
    head = Sdf.Path(eye_path).GetParentPath()
    out = []
    for part, open_deg in (("upper", UPPER_OPEN_DEG), ("lower", LOWER_OPEN_DEG)):
        prim = stage.GetPrimAtPath(head.AppendChild(LID_PRIM_NAMES[side, part]))
        attr = prim.GetAttribute(ROTATE_X_OP) if prim else None
        if not attr or not attr.HasAuthoredValue():
            continue
        got = samples_at(attr, times).reshape(-1)
        want = open_deg - margins[part]
        bad = ~(np.abs(got - want) <= tol + 1e-4 * np.abs(want))
        if bad.any():
            k = int(np.argmax(bad))
            out.append(Mismatch(str(prim.GetPath()), ROTATE_X_OP, float(times[k]),
                                round(float(got[k]), 4),
                                f"{want[k]:.4g} (from usdgaze:blink {samples[BLINK][1][k]:.4g}"
                                f" and the pitch, within {tol:g} deg)", int(bad.sum()),
                                f"the {part} lid is turned elsewhere than the channels put it"))
    return out


MODE = DefaultMode()
