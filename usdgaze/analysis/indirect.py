"""The aversion direction chain's persistence by indirect inference (decision 044).

The direction chain is fitted by counting the directions of the real sequences, and those
directions were measured on a moving eye: a real person's drift, blinks and the tracker
already blur which 45° sector an aversion lies in. A layer's eye drifts and blinks too, so
a chain taken as it was counted is blurred twice when a layer is measured the way the real
lists are: the built-in listening chain keeps the sector with 0.36 and its layers show 0.33,
where the lists' own aversions show 0.38.

So the built-ins' direction chains are the ones whose layers, measured as the lists are
measured (:mod:`usdgaze.analysis.realism`), show the lists' persistence: the fitted chain
moved toward its own diagonal by the share ``lam``, ``(1 - lam) P + lam I``, which keeps the
directions' long-run shares (the stationary distribution) and only sharpens how often an
aversion keeps the last one's sector. ``lam`` is read off layers of fixed seeds on a fixed
grid, interpolated, and rounded, so the script gives the same model on every machine.
Indirect inference: Gourieroux, Monfort & Renault 1993, J. Applied Econometrics 8.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from usdgaze.model.markov import ElementChain, MarkovModel

#: the sharpening tried, in order, until the layers' persistence reaches the target
GRID = (0.0, 0.05, 0.10, 0.15)
#: the shots each point of the grid is measured on: seeds, minutes, fps (a shot name of its
#: own, so no evaluation shot shares their random streams); 48 ten-minute shots hold about
#: 6,000-10,000 pairs of aversions, so the measured share is known to about +- 0.005
SEEDS = tuple(range(1, 49))
MINUTES = 10.0
FPS = 60
SHOT = "usdgaze_indirect"
ROUND = 0.005


def sharpened(chain: ElementChain, lam: float) -> ElementChain:
    """``chain`` with each row moved toward its own class by ``lam`` (stationary shares kept)."""
    rows = chain.transitions / chain.transitions.sum(axis=1, keepdims=True)
    return replace(chain, transitions=(1.0 - lam) * rows + lam * np.eye(rows.shape[0]))


def with_direction(model: MarkovModel, chain: ElementChain) -> MarkovModel:
    elements = {s: dict(v) for s, v in model.elements.items()}
    elements["saccade"]["direction_deg"] = chain
    return replace(model, elements=elements)


def layer_pairs(model: MarkovModel, floor_s: float, seeds=SEEDS) -> tuple[int, int]:
    """(successive aversions in the same sector, successive aversions) over shots of
    ``seeds``, each detected as ``evaluate realism`` detects a layer's fixations."""
    same = pairs = 0
    for m in _layer_measures(model, floor_s, seeds):
        same += m["same_sector_pairs"][0]
        pairs += m["same_sector_pairs"][1]
    return same, pairs


def layer_near_share(model: MarkovModel, floor_s: float, seeds=SEEDS) -> float:
    """The mean over shots of ``seeds`` of the share of fixation time within 2 deg of the
    partner, each shot detected and measured as ``evaluate realism`` measures a layer."""
    return float(np.mean([m["share_time_near_partner"]
                          for m in _layer_measures(model, floor_s, seeds)]))


def _layer_measures(model: MarkovModel, floor_s: float, seeds):
    """The realism measures of each calibration shot of ``seeds`` (one at a time)."""
    from usdgaze.analysis import realism as rl
    from usdgaze.shot import FrameRate, ShotSpec, synthesize_shot

    for seed in seeds:
        spec = ShotSpec(shot=SHOT, character="Character", seed=seed, emotion=model.emotion,
                        model=model, frame_start=1, frame_end=int(MINUTES * 60 * FPS),
                        fps=FrameRate.parse(str(FPS)))
        shot = synthesize_shot(spec)
        c = shot.curves
        t = (shot.time_codes - spec.frame_start) / FPS
        yield rl.fixation_measures([rl.layer_fixations(t, c.yaw_deg, c.pitch_deg,
                                                       c.blink_eyes, floor_s)])


#: the mutual-gaze duration classes are tilted in these steps from 0 until the layers' time
#: near the partner crosses the lists' (decision 046), at most this far either way
TILT_STEP = 0.05
TILT_LIMIT = 0.5


def with_mutual_tilted(model: MarkovModel, tilt: float) -> MarkovModel:
    """``model`` with its mutual-gaze sequence durations (``fixation.duration_s``) tilted by
    ``tilt``: the chance of entering duration class k (its initial share and each row's
    column k) weighted by ``exp(tilt * k)`` and each row normalised again. The classes' edges
    stay where the 100 ms nodes the model was fitted on put them (scaling the edges instead
    moved them off the nodes' multiples: talking's parameter recovery rose to 0.056)."""
    chain = model.element("fixation", "duration_s")
    w = np.exp(tilt * np.arange(chain.n_classes))
    initial = chain.initial * w
    rows = chain.transitions * w[None, :]
    elements = {s: dict(v) for s, v in model.elements.items()}
    elements["fixation"]["duration_s"] = replace(
        chain, initial=initial / initial.sum(), transitions=rows / rows.sum(axis=1, keepdims=True))
    return replace(model, elements=elements)


def time_shared(model: MarkovModel, target: float, floor_s: float, source: str) -> MarkovModel:
    """``model`` with its mutual-gaze durations tilted until its layers, measured as the lists
    are, spend ``target`` of their fixation time within 2 deg of the partner (decision 046).

    The fitted chains give the paper's sequences their real time shares, but a layer's
    fixation time is not its sequence time: the gaze shift into an aversion is larger and
    slower than the hops inside mutual gaze, and decision 043 lengthens the shortest
    sequences. Talking layers measured as the lists are spent 0.39 of their fixation time
    near the partner against the lists' 0.348. The tilt is read off 48 shots per step,
    stepping from 0 by :data:`TILT_STEP` toward the target, interpolated between the two
    steps that bracket it and rounded to :data:`ROUND`."""
    tilts, measured = [0.0], [layer_near_share(model, floor_s)]
    down = measured[0] > target
    while abs(tilts[-1]) < TILT_LIMIT - 1e-9 and (measured[-1] > target) == down:
        tilts.append(round(tilts[-1] + (-TILT_STEP if down else TILT_STEP), 6))
        measured.append(layer_near_share(with_mutual_tilted(model, tilts[-1]), floor_s))
    reached = (measured[-1] > target) != down or measured[-1] == target
    tilt = tilts[-1]
    if reached and len(tilts) > 1:
        (f0, m0), (f1, m1) = (tilts[-2], measured[-2]), (tilts[-1], measured[-1])
        tilt = f0 + (f1 - f0) * (target - m0) / (m1 - m0) if m1 != m0 else f1
        tilt = round(round(tilt / ROUND) * ROUND, 6)
    elif reached:
        tilt = 0.0
    prov = dict(model.provenance)
    prov["time_near_partner"] = {
        "method": "indirect inference (decision 046): the mutual-gaze sequence duration "
                  "classes tilted, the chance of entering class k weighted by exp(tilt k), "
                  "until layers measured as the lists are spend the lists' share of "
                  "fixation time within 2 deg of the partner",
        "tilt": tilt,
        "reached": bool(reached),
        "target": round(float(target), 3),
        "target_from": source,
        "measured": {f"{f:.2f}": round(float(v), 3) for f, v in zip(tilts, measured)},
        "shots": f"seeds {SEEDS[0]}-{SEEDS[-1]}, {MINUTES:g} min at {FPS} fps each",
    }
    return replace(with_mutual_tilted(model, tilt), provenance=prov)


def calibrated(model: MarkovModel, target: float, floor_s: float, source: str) -> MarkovModel:
    """``model`` with its direction chain sharpened until its layers show ``target``
    (the share of successive aversions in the same sector); provenance says how, and how
    well the layers pin the sharpening down (``lam_se``: the binomial error of the measured
    share over the slope of the grid)."""
    chain = model.element("saccade", "direction_deg")
    measured, pairs_at = [], []
    for lam in GRID:
        same, pairs = layer_pairs(with_direction(model, sharpened(chain, lam)), floor_s)
        if pairs == 0:
            raise ValueError(f"model '{model.name}': its calibration shots hold no two "
                             "successive aversions")
        measured.append(same / pairs)
        pairs_at.append(pairs)
        if measured[-1] >= target:
            break
    grid = GRID[:len(measured)]
    lam = _crossing(grid, measured, target)
    slope = (measured[-1] - measured[0]) / (grid[-1] - grid[0]) if len(grid) > 1 else math.nan
    error = math.sqrt(target * (1.0 - target) / pairs_at[-1])
    prov = dict(model.provenance)
    prov["direction_persistence"] = {
        "method": "indirect inference (decision 044): the fitted direction chain moved toward "
                  "its diagonal, (1 - lam) P + lam I, until layers measured as the lists are "
                  "show the lists' share of successive aversions in the same 45 deg sector",
        "lam": lam,
        "lam_se": round(error / slope, 3) if slope > 0 else None,
        "reached": bool(measured[-1] >= target),
        "target": round(float(target), 3),
        "target_from": source,
        "measured": {f"{g:.2f}": round(float(v), 3) for g, v in zip(grid, measured)},
        "shots": f"seeds {SEEDS[0]}-{SEEDS[-1]}, {MINUTES:g} min at {FPS} fps each",
    }
    return replace(with_direction(model, sharpened(chain, lam)), provenance=prov)


def _crossing(grid, measured, target) -> float:
    """Where the measured persistence reaches ``target`` along the grid (linear between
    its points), rounded to :data:`ROUND`; 0 when the fitted chain reaches it already, the
    grid's end when none does (the provenance then says ``reached: false``)."""
    if measured[0] >= target:
        return 0.0
    for (g0, m0), (g1, m1) in zip(zip(grid, measured), zip(grid[1:], measured[1:])):
        if m1 >= target:  # m0 < target <= m1
            lam = g0 + (g1 - g0) * (target - m0) / (m1 - m0)
            return round(round(lam / ROUND) * ROUND, 6)
    return float(grid[-1])
