"""Counting sequences into a model: initial and transition probabilities with smoothing.

Input is plain data: per recording segment, the list of its sequences as
``(state, {element: value})``. Counts become probabilities with additive (Dirichlet)
smoothing toward the element's marginal distribution (METHOD.md sec. 2):

    row_l(m) = (c_lm + α p_m) / (n_l + α),

so a row never observed equals the marginal, and a sparse row stays close to what the data
says. The state chain runs over merged sequences, so its diagonal stays zero: smoothing for
row i uses the marginal without state i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from usdgaze.errors import InputError
from usdgaze.model.markov import ELEMENTS, STATES, ElementChain, MarkovModel

DEFAULT_ALPHA = 0.5


@dataclass(frozen=True)
class ClassSpec:
    """Class edges of one element; the first and last edges stretch to the data's range."""

    edges: tuple[float, ...]
    scale: str


def log_edges(start: float, n: int, factor: float = 2.0) -> tuple[float, ...]:
    return tuple(start * factor**k for k in range(n + 1))


#: METHOD.md sec. 2 defaults; all configurable and stored in the model file.
DEFAULT_CLASSES: dict[tuple[str, str], ClassSpec] = {
    ("saccade", "magnitude_deg"): ClassSpec((2.0, 4.0, 7.0, 11.0, 16.0, 24.0, 35.0), "linear"),
    ("saccade", "direction_deg"): ClassSpec(tuple(-22.5 + 45.0 * k for k in range(9)), "circular"),
    ("saccade", "duration_s"): ClassSpec(log_edges(0.1, 7), "log"),
    ("fixation", "magnitude_deg"): ClassSpec((0.0, 0.5, 1.0, 1.5, 2.0), "linear"),
    ("fixation", "duration_s"): ClassSpec(log_edges(0.1, 7), "log"),
    # pupil covered (what a tracker loses): about half of a 100-400 ms lid movement
    ("blink", "duration_s"): ClassSpec(log_edges(0.05, 4, math.sqrt(2.0)), "log"),
    ("blink", "interval_s"): ClassSpec(log_edges(0.3, 7), "log"),
}

Segment = Sequence[tuple[int, Mapping[str, float]]]


def fitted_edges(spec: ClassSpec, values: np.ndarray) -> np.ndarray:
    """The spec's edges with the open ends stretched to the smallest / largest value seen."""
    edges = np.asarray(spec.edges, dtype=float).copy()
    if spec.scale == "circular" or values.size == 0:
        return edges
    lo, hi = float(values.min()), float(values.max())
    if hi > edges[-1]:
        edges[-1] = hi * (1 + 1e-9)
    if lo < edges[0]:
        edges[0] = max(lo, 1e-3) if spec.scale == "log" else lo
    return edges


def smoothed_rows(counts: np.ndarray, marginal: np.ndarray, alpha: float,
                  exclude_diagonal: bool = False) -> np.ndarray:
    rows = np.empty_like(counts, dtype=float)
    for i, row in enumerate(counts):
        prior = marginal.astype(float).copy()
        if exclude_diagonal:
            prior[i] = 0.0
        if prior.sum() <= 0:
            prior = np.ones_like(prior)
            if exclude_diagonal:
                prior[i] = 0.0
        prior /= prior.sum()
        rows[i] = (row + alpha * prior) / (row.sum() + alpha)
    return rows


def _chain(spec: ClassSpec, runs: list[list[tuple[float, float]]], alpha: float,
           where: str) -> ElementChain:
    """A class chain from runs of (value, weight) occurrences."""
    values = np.asarray([v for run in runs for v, _ in run], dtype=float)
    if values.size == 0:
        raise InputError(f"no {where.replace('.', ' ')} values in the recordings; cannot fit "
                         "its chain")
    edges = fitted_edges(spec, values)
    chain = ElementChain(edges=edges, scale=spec.scale, initial=np.full(len(edges) - 1, 1.0),
                         transitions=np.eye(len(edges) - 1))
    n = chain.n_classes
    marginal = np.zeros(n)
    first = np.zeros(n)
    counts = np.zeros((n, n))
    for run in runs:
        classes = [(chain.class_of(v), w) for v, w in run]
        if not classes:
            continue
        first[classes[0][0]] += classes[0][1]
        for k, w in classes:
            marginal[k] += w
        for (prev, _), (m, w) in zip(classes, classes[1:]):
            counts[prev, m] += w
    marginal /= marginal.sum()
    initial = (first + alpha * marginal) / (first.sum() + alpha)
    return ElementChain(edges=edges, scale=spec.scale, initial=initial,
                        transitions=smoothed_rows(counts, marginal, alpha))


MAX_WINDOW_WEIGHT = 10.0


def window_weight(duration_s: float, window_s: float) -> float:
    """Horvitz-Thompson weight of a sequence seen whole inside a recording of ``window_s``.

    A sequence of duration d lies wholly inside a window of length L with probability about
    (L - d) / L, so long sequences are seen whole less often than they happen; weighting
    each complete one by L / (L - d) undoes that bias (capped for d close to L).
    """
    if not math.isfinite(window_s) or window_s <= 0:
        return 1.0
    if duration_s >= window_s:
        return MAX_WINDOW_WEIGHT
    return min(window_s / (window_s - duration_s), MAX_WINDOW_WEIGHT)


@dataclass(frozen=True)
class Counts:
    """What fitting counted, kept for reports and likelihoods."""

    n_segments: int
    n_sequences: dict[str, int]
    state_transitions: np.ndarray


def fit_model(segments: Iterable[Segment], name: str, emotion: str, *,
              classes: Mapping[tuple[str, str], ClassSpec] = DEFAULT_CLASSES,
              alpha: float = DEFAULT_ALPHA, node_s: float = 0.1, threshold_deg: float = 2.0,
              description: str = "", provenance: dict[str, Any] | None = None,
              blink_chains: Mapping[str, ElementChain] | None = None,
              ) -> tuple[MarkovModel, Counts]:
    """Fit a model from sequences of several recordings (pooled per label).

    ``blink_chains`` (duration and interval) replace fitting the blink elements, for
    recordings whose blinks are missing or unreliable.
    """
    if not (math.isfinite(alpha) and alpha > 0):
        raise InputError("--alpha: smoothing must be a positive number")
    segments = [list(s) for s in segments]
    n_states = len(STATES)
    first = np.zeros(n_states)
    marginal = np.zeros(n_states)
    counts = np.zeros((n_states, n_states))
    runs: dict[tuple[str, str], list[list[float]]] = {
        (state, el): [] for state, names in ELEMENTS.items() for el in names}
    for seg in segments:
        if not seg:
            continue
        # Blinks bridged inside one gaze sequence count for the blink chains only.
        states = [s for s, v in seg if v.get("chain", 1.0)]
        if not states:
            continue
        first[states[0]] += 1
        for s in states:
            marginal[s] += 1
        for a, b in zip(states, states[1:]):
            if a != b:
                counts[a, b] += 1
        last = len(seg) - 1
        for state_i, state in enumerate(STATES):
            occurrences = [(k, v) for k, (s, v) in enumerate(seg) if s == state_i]
            for el in ELEMENTS[state]:
                # The first and last sequence of a segment are cut by its ends: their
                # durations are censored and would bias the duration chains short; the
                # complete ones are weighted for the window they had to fit in.
                vals = [(o[el], window_weight(o[el], o.get("window_s", math.inf))
                         if el == "duration_s" else 1.0)
                        for k, o in occurrences
                        if el in o and math.isfinite(o[el])
                        and not (el == "duration_s" and k in (0, last))]
                if vals:
                    runs[(state, el)].append(vals)
    if marginal.sum() == 0:
        raise InputError("the recordings hold no sequences to fit")
    for state_i, state in enumerate(STATES[:2]):
        if marginal[state_i] == 0:
            raise InputError(f"the recordings hold no {state} sequences; cannot fit a model")
    marginal_p = marginal / marginal.sum()
    initial = (first + alpha * marginal_p) / (first.sum() + alpha)
    transitions = smoothed_rows(counts, marginal_p, alpha, exclude_diagonal=True)
    elements = {state: {} for state in ELEMENTS}
    for (state, el), element_runs in runs.items():
        if state == "blink" and blink_chains is not None:
            elements[state][el] = blink_chains[el]
            continue
        if state == "blink" and not element_runs:
            raise InputError("the recordings hold no blinks; take the blink chains from another "
                             "model with --blinks-from MODEL (a file or a built-in name)")
        elements[state][el] = _chain(classes[(state, el)], element_runs, alpha, f"{state}.{el}")
    n_seq = {state: int(marginal[i]) for i, state in enumerate(STATES)}
    provenance = dict(provenance or {})
    provenance["sequences"] = n_seq
    model = MarkovModel(name=name, emotion=emotion, initial=initial, transitions=transitions,
                        elements=elements, node_s=node_s, threshold_deg=threshold_deg,
                        description=description, provenance=provenance)
    return model, Counts(len(segments), n_seq, counts)
