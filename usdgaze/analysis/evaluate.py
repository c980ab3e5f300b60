"""Scoring detection and models against real recordings (the evaluation the paper did not do).

Event F1: a detected event matches a human one of the same kind when their intervals
overlap; each is matched at most once (greedy in time order, largest overlap first); F1 is
pooled over files: 2 TP / (2 TP + FP + FN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdgaze.io.recording import Recording
from usdgaze.model.markov import BLINK, SACCADE

# IRF human labels (Zemblys et al. 2018)
IRF_FIXATION, IRF_SACCADE, IRF_PSO, IRF_PURSUIT, IRF_BLINK = 1, 2, 3, 4, 5


@dataclass(frozen=True)
class Interval:
    kind: int
    t_start: float
    t_end: float
    amplitude_deg: float = math.nan


@dataclass
class Score:
    tp: int = 0
    fp: int = 0
    fn: int = 0

    @property
    def f1(self) -> float:
        d = 2 * self.tp + self.fp + self.fn
        return 2 * self.tp / d if d else 1.0

    def __iadd__(self, other: "Score") -> "Score":
        self.tp += other.tp
        self.fp += other.fp
        self.fn += other.fn
        return self


def human_events(rec: Recording, min_saccade_deg: float = 2.0) -> list[Interval]:
    """Human-labelled saccades (of at least ``min_saccade_deg``) and blinks of an IRF file."""
    from usdgaze.analysis.pipeline import theta_deg, to_yaw_pitch

    labels = rec.events
    if labels is None:
        raise ValueError(f"{rec.source}: no human labels")
    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    cuts = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = np.concatenate([[0], cuts, [labels.size]])
    dt = float(np.median(np.diff(rec.t)))
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        kind = int(labels[a])
        if kind == IRF_BLINK:
            out.append(Interval(BLINK, float(rec.t[a]), float(rec.t[b - 1] + dt)))
        elif kind == IRF_SACCADE:
            i0, i1 = max(a - 1, 0), min(b, labels.size - 1)
            amp = float(theta_deg(yaw[i0], pitch[i0], yaw[i1], pitch[i1]))
            if not math.isfinite(amp) or amp >= min_saccade_deg:
                out.append(Interval(SACCADE, float(rec.t[a]), float(rec.t[b - 1] + dt), amp))
    return out


def match(detected: list[Interval], human: list[Interval], kind: int) -> Score:
    d = sorted((e for e in detected if e.kind == kind), key=lambda e: e.t_start)
    h = sorted((e for e in human if e.kind == kind), key=lambda e: e.t_start)
    used = [False] * len(h)
    tp = 0
    j0 = 0
    for e in d:
        while j0 < len(h) and h[j0].t_end <= e.t_start:
            j0 += 1
        best, best_overlap = None, 0.0
        j = j0
        while j < len(h) and h[j].t_start < e.t_end:
            overlap = min(e.t_end, h[j].t_end) - max(e.t_start, h[j].t_start)
            if not used[j] and overlap > best_overlap:
                best, best_overlap = j, overlap
            j += 1
        if best is not None:
            used[best] = True
            tp += 1
    return Score(tp, len(d) - tp, len(h) - tp)


def detected_events(analysis) -> list[Interval]:
    return [Interval(s.state, s.t_start, s.t_end, s.magnitude_deg)
            for s in analysis.sequences if s.state in (SACCADE, BLINK)]
