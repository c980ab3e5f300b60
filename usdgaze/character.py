"""The default character's lids: where each lid margin sits, for the USD geometry the writer
makes and for the check renderer alike (docs/decisions/025). No pxr here.

A lid margin's place is its elevation about the eye centre in degrees (positive up, the
pitch's sign), in head space. ``usdgaze:blink`` is the lid closure, mapped **linearly**: the
upper margin travels from :data:`UPPER_OPEN_DEG` (straight gaze, no blink) by
``lid_closed_deg x blink`` down to where it meets the lower lid at blink 1, and the lower
margin rises from :data:`LOWER_OPEN_DEG` to the same place. At blink 0.5 the upper margin
crosses the straight-ahead pupil's centre, which is when a tracker loses the pupil
(usdgaze.synth.blink.OCCLUDING_CLOSURE). While open, the upper lid follows the eye's pitch
(gain ``lid_pitch_gain``, 1 by default: Becker & Fuchs 1988; Evinger, Manning &
Sibony 1991), fading
out as the lid closes: ``upper = UPPER_OPEN + (1 - blink) x gain x pitch - blink x
lid_closed_deg``. A layer with ``usdgaze:upperLid`` (``--lids follow``, decision 011) gives
the upper margin itself: ``upper = UPPER_OPEN + upperLid``.
"""

from __future__ import annotations

import numpy as np

from usdgaze.provenance import lid_settings

#: the upper margin's elevation, open and looking straight ahead: it covers the iris's top
UPPER_OPEN_DEG = 25.0
#: the lower margin's elevation, open
LOWER_OPEN_DEG = -30.0
#: the upper lid's travel to closed (SynthOptions.lid_closed_deg's default)
LID_CLOSED_DEG = 50.0
#: the upper lid follows the eye's pitch by this gain (SynthOptions.lid_pitch_gain's default)
LID_PITCH_GAIN = 1.0


def lid_margins(pitch_deg, blink, upper_lid_deg=None, gain: float = LID_PITCH_GAIN,
                closed_deg: float = LID_CLOSED_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(upper, lower) margin elevations in degrees for samples of one eye's pitch and blink
    (and ``usdgaze:upperLid`` where the layer has it)."""
    b = np.clip(np.asarray(blink, dtype=np.float64), 0.0, 1.0)
    meet = UPPER_OPEN_DEG - closed_deg
    lower = LOWER_OPEN_DEG + (meet - LOWER_OPEN_DEG) * b
    if upper_lid_deg is not None:
        upper = UPPER_OPEN_DEG + np.asarray(upper_lid_deg, dtype=np.float64)
    else:
        upper = UPPER_OPEN_DEG + (1.0 - b) * gain * np.asarray(pitch_deg, dtype=np.float64) \
            - b * closed_deg
    return np.maximum(upper, lower), lower


def lid_options(provenance: dict | None) -> tuple[float, float]:
    """(gain, closed_deg) from a layer's recorded options (the defaults where absent)."""
    return lid_settings(provenance, LID_PITCH_GAIN, LID_CLOSED_DEG)
