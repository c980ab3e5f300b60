"""Lid coupling (docs/method.md sec. 4; docs/decisions/011-lids.md).

* The upper lid follows the eye's pitch: ``usdgaze:upperLid`` is the upper-lid margin's
  rotation about the eye centre in degrees from its neutral open position (straight-ahead
  gaze, no blink), positive up. Open, it is ``lid_pitch_gain x pitch`` (lid saccades and
  pursuit match vertical eye movement about 1:1); during a blink it moves to
  ``-lid_closed_deg`` with the blink's own closure, ``c = blink`` (halfway at 0.5, where the
  pupil is covered; the lids meet at 1, and an incomplete blink stops short as its blink
  channel does; decision 032):
  ``upperLid = (1 - c) x gain x pitch - c x lid_closed_deg``. Layers of usdgaze before
  :data:`LINEAR_LIDS_SINCE` used ``c = min(1, 2 x blink)`` (shut from blink 0.5, so every
  blink, incomplete ones too, shut the lid); validation and rigs read such a layer by the
  rule it was written with (:func:`closes_linearly`).
* Gaze-evoked blinks: a gaze shift larger than ``gaze_blink_deg`` (Evinger et al. 1994: lid
  activity with 97 % of gaze shifts above 33 deg) starts a blink at the saccade onset. Its
  duration is drawn from the model's blink-duration classes with the stream
  ``blink.gaze_evoked`` (one class and one value draw per qualifying saccade, in order), so
  no other stream shifts. Blinks are then kept in onset order, each only if the lids have
  been open ``MIN_BLINK_GAP_S`` since the previous kept one: a shift that starts while the
  lids are already blinking needs no second blink, and a spontaneous blink that would start
  inside an evoked one is absorbed by it.

No pxr here.
"""

from __future__ import annotations

import bisect

import numpy as np

from usdgaze.synth.blink import MIN_BLINK_GAP_S
from usdgaze.synth.timeline import Blink

GAZE_EVOKED_STREAM = "blink.gaze_evoked"


#: the first usdgaze version whose upper lid closes with the blink itself (decision 032)
LINEAR_LIDS_SINCE = (0, 4, 0)


def closes_linearly(version) -> bool:
    """Whether a layer recorded as made by usdgaze ``version`` closes its upper lid with the
    blink (from :data:`LINEAR_LIDS_SINCE` on) or by ``min(1, 2 x blink)`` (before). An
    unreadable version is read as this one's."""
    try:
        parts = tuple(int(p) for p in str(version).split(".")[:3])
    except ValueError:
        return True
    return len(parts) < 3 or parts >= LINEAR_LIDS_SINCE


def lid_closure(blink: np.ndarray, linear: bool = True) -> np.ndarray:
    """How far the upper lid has travelled toward closed, 0 ... 1: the blink itself
    (``linear``), or ``min(1, 2 x blink)`` as layers before 0.4.0 have it."""
    b = np.clip(np.asarray(blink, dtype=float), 0.0, 1.0)
    return b if linear else np.minimum(1.0, 2.0 * b)


def upper_lid(pitch_deg: np.ndarray, blink: np.ndarray, options) -> np.ndarray:
    """``usdgaze:upperLid`` (degrees, positive up) per eye from the final pitch (2, N) and
    the blink closure (N,), or each eye's own (2, N)."""
    c = lid_closure(blink)
    return (1.0 - c) * options.lid_pitch_gain * np.asarray(pitch_deg, dtype=float) \
        - c * options.lid_closed_deg


def lid_follow(upper_lid_deg, blink, lid_closed_deg: float, linear: bool = True) -> np.ndarray:
    """The pitch-following part of a written upper lid (what a rig's lid-up / lid-down
    shapes take; the closure is the blink channel's): ``upperLid + c x lid_closed_deg``
    (``linear``: the layer's convention, :func:`closes_linearly`)."""
    return np.asarray(upper_lid_deg, dtype=float) + lid_closure(blink, linear) * lid_closed_deg


def add_gaze_evoked_blinks(motion, model, streams) -> list[Blink]:
    """Add a blink at the onset of every gaze shift above the threshold; returns the
    evoked blinks that were kept."""
    threshold = float(motion.options.gaze_blink_deg)
    stream = streams[GAZE_EVOKED_STREAM]
    chain = model.element("blink", "duration_s")
    initial = chain.initial / chain.initial.sum()
    evoked = []
    for onset, _, amplitude in motion.saccades():
        if amplitude > threshold:
            k = stream.choice(initial)
            evoked.append(Blink(onset, chain.value_in_class(k, stream.uniform()),
                                {"duration_s": int(k), "evoked": 1}))
    if not evoked:
        return []
    # Evoked blinks first: a spontaneous blink whose lids would still be moving at a large
    # shift's onset gives way to the blink the shift evokes (the shift starts with the lids
    # open, and its blink shuts them), then the spontaneous ones fill the free time.
    def apart(a, b):  # a before b, with the gap between them
        return b.t_onset >= a.t_onset + a.lid_duration_s + MIN_BLINK_GAP_S

    shut: list[Blink] = []
    for blink in sorted(evoked, key=lambda b: b.t_onset):
        if not shut or apart(shut[-1], blink):
            shut.append(blink)
    onsets = [b.t_onset for b in shut]
    free: list[Blink] = []
    for blink in sorted(motion.timeline.blinks, key=lambda b: b.t_onset):
        i = bisect.bisect_right(onsets, blink.t_onset)
        if ((i == 0 or apart(shut[i - 1], blink)) and (i == len(shut) or apart(blink, shut[i]))
                and (not free or apart(free[-1], blink))):
            free.append(blink)
    kept = sorted(shut + free, key=lambda b: b.t_onset)
    motion.set_blinks(kept)
    return [b for b in kept if b.classes.get("evoked")]
