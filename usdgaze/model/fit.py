"""Counting sequences into a model: initial and transition probabilities with smoothing.

Input is plain data: per recording segment, the list of its sequences as
``(state, {element: value})``. Counts become probabilities with additive (Dirichlet)
smoothing toward the element's marginal distribution (docs/method.md sec. 2):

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

from usdgaze.errors import InputError, ref
from usdgaze.model.markov import ELEMENTS, STATES, ElementChain, MarkovModel, edge_limits

DEFAULT_ALPHA = 0.5


@dataclass(frozen=True)
class ClassSpec:
    """Class edges of one element; the first and last edges stretch to the data's range."""

    edges: tuple[float, ...]
    scale: str


def log_edges(start: float, n: int, factor: float = 2.0) -> tuple[float, ...]:
    return tuple(start * factor**k for k in range(n + 1))


#: docs/method.md sec. 2 defaults; all configurable and stored in the model file.
DEFAULT_CLASSES: dict[tuple[str, str], ClassSpec] = {
    ("saccade", "magnitude_deg"): ClassSpec((2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 9.0, 11.0, 16.0, 24.0, 35.0), "linear"),
    ("saccade", "direction_deg"): ClassSpec(tuple(-22.5 + 45.0 * k for k in range(9)), "circular"),
    ("saccade", "duration_s"): ClassSpec(log_edges(0.1, 7), "log"),
    ("fixation", "magnitude_deg"): ClassSpec((0.0, 0.5, 1.0, 1.5, 2.0), "linear"),
    ("fixation", "duration_s"): ClassSpec(log_edges(0.1, 7), "log"),
    # pupil covered (what a tracker loses): about half of a 100-400 ms lid movement
    ("blink", "duration_s"): ClassSpec(log_edges(0.05, 4, math.sqrt(2.0)), "log"),
    ("blink", "interval_s"): ClassSpec(log_edges(0.3, 7), "log"),
}

Segment = Sequence[tuple[int, Mapping[str, float]]]


def fitted_edges(spec: ClassSpec, values: np.ndarray,
                 limits: tuple[float, float] = (-math.inf, math.inf)) -> np.ndarray:
    """The spec's edges with the open ends stretched to the smallest / largest value seen,
    never past ``limits`` (what a model file may hold: a 3-sample saccade at 300 Hz lasts
    0.00999 s, under the 10 ms floor, and falls in the first class instead)."""
    edges = np.asarray(spec.edges, dtype=float).copy()
    if spec.scale == "circular" or values.size == 0:
        return edges
    lo, hi = float(values.min()), float(values.max())
    floor, ceiling = limits
    if hi > edges[-1]:
        edges[-1] = min(hi * (1 + 1e-9), ceiling)
        if spec.scale == "log":
            edges[-1] = _log_uniform_top(edges[-2], values[values >= edges[-2]], edges[-1])
    if lo < edges[0]:
        # log scales are durations and intervals: never below the 10 ms a model allows
        # (a refined sequence can be one sample long at a high tracker rate)
        edges[0] = max(lo, 0.01) if spec.scale == "log" else lo
        edges[0] = max(edges[0], floor)
    return edges


def _log_uniform_top(lo: float, inside: np.ndarray, hi: float) -> float:
    """The open top class's upper edge: where a log-uniform draw from ``[lo, edge)`` has the
    mean of the values seen in it (at most ``hi``, the largest value).

    Synthesis draws log-uniformly inside a class; stretched to the single longest duration
    seen, the open class would make every draw in it far longer than the ones it holds (a
    52 s maximum over a 6.4 s edge gives a 22 s mean), and the time shares with it.
    """
    if inside.size == 0 or not lo > 0:
        return hi
    target = float(np.mean(inside))

    def mean(top: float) -> float:
        return (top - lo) / math.log(top / lo)

    if mean(hi) <= target:
        return hi
    a, b = lo * (1 + 1e-9), hi
    for _ in range(60):  # bisection: the log-uniform mean grows with the upper edge
        mid = math.sqrt(a * b)
        if mean(mid) < target:
            a = mid
        else:
            b = mid
    return max(b, float(np.nextafter(lo, np.inf)) * (1 + 1e-6))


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
           where: str, censored: Sequence | None = None) -> ElementChain:
    """A class chain from runs of (value, weight) occurrences, by maximum likelihood.

    ``censored`` (durations only) are the lower bounds of sequences cut by a segment's end,
    each ``(bound, run)``: ``run`` is the index in ``runs`` of the run whose last value came
    just before it, or None when nothing of its kind came before it in its segment (a bare
    number is ``(bound, None)``). A cut sequence's class is unknown beyond "at least as long
    as the bound": expectation-maximisation gives it, from its predecessor's row, the share
    of each class it can still be in (decision 042). A cut marked ``(bound, None, "left")``
    is a segment's first sequence, seen only from the segment's start: it counts only when
    nothing else was seen (then the class of the longest bound takes the mass).

    The initial probabilities are the first kept occurrence of each run's (for durations,
    a segment's second sequence: starting a shot in the chain's long run instead moved
    listening's turn-length aversion KS past the real halves', 0.0556 against 0.0547).
    """
    values = np.asarray([v for run in runs for v, _ in run], dtype=float)
    raw = [(c, None) if not isinstance(c, tuple) else c
           for c in (censored if censored is not None else [])]
    raw = [c for c in raw if math.isfinite(float(c[0])) and float(c[0]) > 0]
    cuts = [(float(c[0]), c[1]) for c in raw if len(c) < 3]
    left = np.asarray([float(c[0]) for c in raw if len(c) >= 3], dtype=float)
    cut = np.asarray([b for b, _ in cuts], dtype=float)
    limits = edge_limits(where.rsplit(".", 1)[-1])
    if values.size == 0:
        if cut.size or left.size:
            return _censored_only_chain(spec, np.concatenate([cut, left]), limits)
        raise InputError(f"no {where.replace('.', ' ')} values in the recordings; cannot fit "
                         "its chain")
    edges = fitted_edges(spec, values, limits)
    chain = ElementChain(edges=edges, scale=spec.scale, initial=np.full(len(edges) - 1, 1.0),
                         transitions=np.eye(len(edges) - 1))
    n = chain.n_classes
    marginal = np.zeros(n)
    first = np.zeros(n)
    counts = np.zeros((n, n))
    last_class = []
    all_classes = chain.classes_of(values).tolist()  # ``values`` is every run's, in order
    at = 0
    for run in runs:
        ks, at = all_classes[at : at + len(run)], at + len(run)
        classes = [(k, w) for k, (_, w) in zip(ks, run)]
        last_class.append(classes[-1][0] if classes else None)
        if not classes:
            continue
        first[classes[0][0]] += classes[0][1]
        for k, w in classes:
            marginal[k] += w
        for (prev, _), (m, w) in zip(classes, classes[1:]):
            counts[prev, m] += w
    seen = marginal.copy()
    marginal /= marginal.sum()
    initial = (first + alpha * marginal) / (first.sum() + alpha)
    transitions = smoothed_rows(counts, marginal, alpha)
    if cut.size:
        prev = np.asarray([-1 if r is None or last_class[r] is None else last_class[r]
                           for _, r in cuts], dtype=int)
        initial, transitions = _expected_cut_classes(
            within_class_survival(edges, spec.scale, cut), prev, counts, first, seen, alpha)
    return ElementChain(edges=edges, scale=spec.scale, initial=initial,
                        transitions=transitions)


#: EM for the cut sequences' classes stops when no probability moves by more than this
EM_TOLERANCE = 1e-12
EM_MAX_ITERATIONS = 2000


def _expected_cut_classes(survival: np.ndarray, prev: np.ndarray, counts: np.ndarray,
                          first: np.ndarray, seen: np.ndarray, alpha: float,
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(initial, transitions) maximising the likelihood of complete and cut occurrences.

    ``survival[i, m]`` is the chance a value of class ``m`` outlasts cut ``i``'s bound;
    ``prev[i]`` its predecessor's class, or -1 when none was seen in its segment (then the
    marginal stands for its row, and it counts as a first occurrence). E-step: each cut is
    spread over the classes as row(prev) x survival; M-step: the smoothed rows of the
    complete and expected counts. It starts from the cuts spread by their survival alone,
    so a class that only cuts reach does not start, and stay, at zero.

    (Giving a cut without a predecessor one drawn from the chain's long run, so it informs
    the rows too, was tried: the unknown predecessor of a long cut is most likely long, the
    long class feeds itself, and a known chain's long class of 0.17 came back as 0.26.)
    """
    stuck = survival.sum(axis=1) == 0  # beyond every class's top: the top class
    survival = survival.copy()
    survival[stuck, -1] = 1.0
    has_prev = prev >= 0
    spread = survival / survival.sum(axis=1, keepdims=True)
    marginal = (seen + spread.sum(axis=0)) / (seen.sum() + len(spread))
    rows = smoothed_rows(counts, marginal, alpha)
    for _ in range(EM_MAX_ITERATIONS):
        prior = np.where(has_prev[:, None], rows[np.maximum(prev, 0)], marginal[None, :])
        p = prior * survival
        p /= np.maximum(p.sum(axis=1, keepdims=True), 1e-300)
        expected = counts.copy()
        np.add.at(expected, prev[has_prev], p[has_prev])
        new_marginal = (seen + p.sum(axis=0)) / (seen.sum() + len(p))
        new_rows = smoothed_rows(expected, new_marginal, alpha)
        moved = max(np.abs(new_rows - rows).max(), np.abs(new_marginal - marginal).max())
        rows, marginal = new_rows, new_marginal
        if moved < EM_TOLERANCE:
            break
    firsts = first + p[~has_prev].sum(axis=0)
    initial = (firsts + alpha * marginal) / (firsts.sum() + alpha)
    return initial, rows


def within_class_survival(edges: np.ndarray, scale: str, bounds: np.ndarray) -> np.ndarray:
    """P(value >= bound | class) for each bound and class, values uniform within a class on
    its scale (log-uniform on a log scale, as ``ElementChain`` draws them)."""
    lo, hi = np.asarray(edges[:-1], float), np.asarray(edges[1:], float)
    b = np.asarray(bounds, float)[:, None]
    if scale == "log":
        lo, hi, b = np.log(lo), np.log(hi), np.log(np.maximum(b, 1e-300))
    return np.clip((hi - b) / (hi - lo), 0.0, 1.0)


def _censored_only_chain(spec: ClassSpec, cut: np.ndarray,
                         limits: tuple[float, float]) -> ElementChain:
    """A chain from lower bounds alone (every occurrence was cut by a recording's end):
    all that is known is "at least as long as the longest", so the class of the longest
    bound takes the mass, and the rows are that marginal."""
    edges = fitted_edges(spec, cut, limits)
    n = len(edges) - 1
    chain = ElementChain(edges=edges, scale=spec.scale, initial=np.full(n, 1.0 / n),
                         transitions=np.full((n, n), 1.0 / n))
    marginal = np.zeros(n)
    marginal[chain.class_of(float(cut.max()))] = 1.0
    return ElementChain(edges=edges, scale=spec.scale, initial=marginal,
                        transitions=np.tile(marginal, (n, 1)))


def with_mean(chain: ElementChain, mean: float, element: str) -> ElementChain:
    """The chain with its edges scaled so the long-run mean of its draws is ``mean``.

    Blink intervals: the fitted classes place the gaps the recordings' ends cut only as far
    as the longest gap seen whole, and pooled subjects differ (one blinks every
    3 s, another not once in 80 s). The observed time per blink, cut gaps included, is
    the rate's own estimate (exposure over events), so the shape comes from the classes
    and the scale from the rate.
    """
    from dataclasses import replace

    from usdgaze.model.literature import mean_value

    now = mean_value(chain)
    if not (math.isfinite(mean) and mean > 0 and now > 0):
        return chain
    lo, hi = edge_limits(element)
    edges = np.clip(chain.edges * (mean / now), lo, hi)
    if np.any(np.diff(edges) <= 0):
        return chain
    return replace(chain, edges=edges)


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
              blink_interval_censored: Sequence[float] = (),
              ) -> tuple[MarkovModel, Counts]:
    """Fit a model from sequences of several recordings (pooled per label).

    ``blink_chains`` (duration and interval) replace fitting the blink elements, for
    recordings whose blinks are missing or unreliable. ``blink_interval_censored`` are the
    gaps between blinks cut by a recording's ends (lower bounds of an interval), each
    ``(seconds, segment index, kind)`` as ``fitting.blink_interval_cuts`` gives them, or a
    bare number (``end`` with no predecessor). ``end`` (after a segment's last blink) enters
    the interval chain's likelihood after that blink's interval, as durations do (decision
    042); ``start`` and ``whole`` began before the segment and count only in the rate.
    """
    if not (math.isfinite(alpha) and alpha > 0):
        raise InputError("smoothing must be a positive number", field="alpha")
    segments = [list(s) for s in segments]
    first, marginal, counts, runs, censored, run_of = _tally(segments)
    parsed = [c if isinstance(c, tuple) else (c, None, "end") for c in blink_interval_censored]
    parsed = [(float(v), i, kind) for v, i, kind in parsed if math.isfinite(v) and v > 0]
    cut_intervals = [v for v, _, _ in parsed]
    key = ("blink", "interval_s")
    if cut_intervals and runs[("blink", "duration_s")]:
        for v, i, kind in parsed:
            if kind == "end":  # after a segment's last blink: it follows that blink's interval
                censored[key].append((v, run_of[key].get(i)))
            else:  # before the first blink, or a segment without one: began before it
                censored[key].append((v, None, "left"))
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
        if state == "blink" and not element_runs and not censored[(state, el)]:
            raise InputError("the recordings hold no blinks; take the blink chains from another "
                             f"model with {ref('blinks_from')} MODEL (a file or a built-in name)")
        elements[state][el] = _chain(classes[(state, el)], element_runs, alpha,
                                     f"{state}.{el}", censored[(state, el)] or None)
    if cut_intervals and "interval_s" in elements["blink"] and blink_chains is None:
        n_blinks = sum(s == STATES.index("blink") for seg in segments for s, _ in seg)
        seen = sum(v for r in runs[("blink", "interval_s")] for v, _ in r) + sum(cut_intervals)
        elements["blink"]["interval_s"] = with_mean(elements["blink"]["interval_s"],
                                                    seen / max(n_blinks, 1), "interval_s")
    n_seq = {state: int(marginal[i]) for i, state in enumerate(STATES)}
    provenance = dict(provenance or {})
    provenance["sequences"] = n_seq
    model = MarkovModel(name=name, emotion=emotion, initial=initial, transitions=transitions,
                        elements=elements, node_s=node_s, threshold_deg=threshold_deg,
                        description=description, provenance=provenance)
    return model, Counts(len(segments), n_seq, counts)


def _tally(segments: list[list]) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict, dict,
                                         dict]:
    """What the segments hold: first states, sequences per state, transitions, and per
    (state, element) the runs of values, the censored (cut) durations and which run each
    segment gave (segment index -> run index)."""
    n_states = len(STATES)
    first = np.zeros(n_states)
    marginal = np.zeros(n_states)
    counts = np.zeros((n_states, n_states))
    runs: dict[tuple[str, str], list[list[tuple[float, float]]]] = {
        (state, el): [] for state, names in ELEMENTS.items() for el in names}
    censored: dict[tuple[str, str], list[float]] = {key: [] for key in runs}
    run_of: dict[tuple[str, str], dict[int, int]] = {key: {} for key in runs}
    for seg_no, seg in enumerate(segments):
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
        before = {key: len(r) for key, r in runs.items()}
        _element_runs(seg, runs, censored)
        for key, element_runs in runs.items():
            if len(element_runs) > before[key]:  # this segment's run of the element
                run_of[key][seg_no] = len(element_runs) - 1
    return first, marginal, counts, runs, censored, run_of


def _element_runs(seg: list, runs: dict, censored: dict) -> None:
    """One segment's element values into ``runs``; the last sequence's duration into
    ``censored``, with the index of the run that came before it.

    A segment's first gaze sequence began before the segment did (at a tracker loss, or
    before the recording), so its duration is not known: it is left out of the duration
    chains (decision 042) and kept only as a last resort (``(bound, None, "left")``). A
    blink bridged inside it does not count as first (it sits before its merged sequence).
    The last one is cut by the segment's end: its duration is a lower bound
    (right-censored).
    """
    last = len(seg) - 1
    first = next((k for k, (s, v) in enumerate(seg)
                  if STATES[s] != "blink" or v.get("chain", 1.0)), None)
    for state_i, state in enumerate(STATES):
        occurrences = [(k, v) for k, (s, v) in enumerate(seg) if s == state_i]
        for el in ELEMENTS[state]:
            vals, cut, truncated = [], None, None
            gaze_duration = el == "duration_s" and state != "blink"
            for k, o in occurrences:
                if el not in o or not math.isfinite(o[el]):
                    continue
                if gaze_duration and k == first:
                    truncated = o[el]  # (a one-sequence segment: both ends unknown)
                elif el == "duration_s" and k == last:
                    cut = o[el]
                else:
                    vals.append((o[el], 1.0))
            if vals:
                runs[(state, el)].append(vals)
            if cut is not None:
                censored[(state, el)].append((cut, len(runs[(state, el)]) - 1 if vals else None))
            if truncated is not None:
                censored[(state, el)].append((truncated, None, "left"))
