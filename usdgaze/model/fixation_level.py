"""Fixations inside sequences (issue 15; docs/decisions/017): the level a viewer sees.

The paper's chains walk *sequences* (gaze held near the partner or away). Real gaze inside
a sequence is a chain of fixations: 2-2.5 a second in conversation, hopping between the
partner's eyes and mouth during mutual gaze and wandering with a persistent direction
during an aversion. A model of format version 2 stores, next to the sequence chains, four
first-order class chains fitted on fixation lists:

* ``mutual.duration_s``: durations of successive fixations within one mutual-gaze run;
* ``mutual.direction_deg``: the direction (from the partner's eyes) of each of them: where
  on the face the gaze rests (8 sectors of 45 deg);
* ``aversion.duration_s``: durations of successive fixations within one aversion;
* ``aversion.arc_deg``: the shift from one fixation of an aversion to the next along the
  circle around the partner (signed, degrees of visual angle: eccentricity x turn of the
  direction): how an aversion wanders, and with its chain, whether it keeps wandering the
  same way.

A model of format version 3 adds, per group, ``run_end``: for each class of the group's
duration chain, the chance that a run of fixations ends after a fixation of that class
(decision 045). With it, synthesis draws a sequence's fixations as whole runs and keeps
one whose length fits the sequence; without it (version 2), the fixations are drawn until
they fill the sequence, as before.

Synthesis keeps each sequence's sampled magnitude (its distance from the partner, so the
paper's sequence statistics hold) and draws the fixations inside it from these chains.
A version-1 model has no such tables and generates as before: one point per sequence.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from usdgaze.errors import ModelError

#: the chains, by group and element, in file order
CHAINS: dict[str, tuple[str, ...]] = {
    "mutual": ("duration_s", "direction_deg"),
    "aversion": ("duration_s", "arc_deg"),
}
#: class edges (the first and last stretch to the data's range where linear / log)
DURATION_EDGES = (0.06, 0.1, 0.12, 0.14, 0.16, 0.18, 0.21, 0.24, 0.28, 0.32, 0.45, 0.65, 1.0, 1.6, 2.5)
DIRECTION_EDGES = tuple(-22.5 + 45.0 * k for k in range(9))
ARC_EDGES = (-40.0, -15.0, -8.0, -4.0, -2.0, -1.0, -0.5, 0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 40.0)
SCALES = {"duration_s": "log", "direction_deg": "circular", "arc_deg": "linear"}


@dataclass(frozen=True, eq=False)
class FixationLevel:
    """The fixation-level chains of a model: ``chains[group][name]`` is an ElementChain."""

    chains: dict[str, dict[str, Any]]
    source: str = ""
    #: per group, P(the run ends after a fixation of duration class k); None: version 2
    run_end: dict[str, np.ndarray] | None = None

    def chain(self, group: str, name: str):
        return self.chains[group][name]


def to_dict(level: FixationLevel, floats, matrix) -> dict[str, Any]:
    out: dict[str, Any] = {"source": level.source}
    for group, names in CHAINS.items():
        out[group] = {name: {"scale": c.scale, "edges": floats(c.edges),
                             "initial": floats(c.initial), "transitions": matrix(c.transitions)}
                      for name in names for c in (level.chain(group, name),)}
        if level.run_end is not None:
            out[group]["run_end"] = floats(level.run_end[group])
    return out


def from_dict(raw: Any, read_chain, version: int = 2) -> FixationLevel:
    """``read_chain(raw, where)`` builds one checked ElementChain (markov's reader);
    ``version`` 3 has the ``run_end`` tables, 2 has none."""
    if not isinstance(raw, Mapping):
        raise ModelError("field 'fixation_level' must be an object")
    unknown = sorted(set(raw) - set(CHAINS) - {"source"})
    if unknown:
        raise ModelError(f"field 'fixation_level.{unknown[0]}' is not part of the model format")
    chains: dict[str, dict[str, Any]] = {}
    run_end: dict[str, np.ndarray] = {}
    for group, names in CHAINS.items():
        g = raw.get(group)
        if not isinstance(g, Mapping):
            raise ModelError(f"field 'fixation_level.{group}' is missing or not an object")
        allowed = set(names) | ({"run_end"} if version >= 3 else set())
        extra = sorted(set(g) - allowed)
        if extra == ["run_end"]:
            raise ModelError(f"field 'fixation_level.{group}.run_end' needs model version 3 "
                             f"(this file says {version})")
        if extra:
            raise ModelError(f"field 'fixation_level.{group}.{extra[0]}' is not part of the "
                             "model format")
        chains[group] = {}
        for name in names:
            where = f"fixation_level.{group}.{name}"
            if name not in g:
                raise ModelError(f"field '{where}' is missing")
            chain = read_chain(g[name], where)
            if chain.scale != SCALES[name]:
                raise ModelError(f"field '{where}.scale' must be '{SCALES[name]}'")
            chains[group][name] = chain
        if version >= 3:
            run_end[group] = _run_end(g.get("run_end"), chains[group]["duration_s"],
                                      f"fixation_level.{group}.run_end")
    source = raw.get("source", "")
    if not isinstance(source, str):
        raise ModelError("field 'fixation_level.source' has the wrong type")
    return FixationLevel(chains, source, run_end if version >= 3 else None)


def _run_end(raw: Any, durations, where: str) -> np.ndarray:
    """One checked ``run_end`` table: a probability per class of ``durations``, each above
    0 (a run that could never end would fill any sequence) and at most 1."""
    if raw is None:
        raise ModelError(f"field '{where}' is missing (a version-3 model has one)")
    if not isinstance(raw, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
        raise ModelError(f"field '{where}' must be a list of numbers")
    values = np.asarray(raw, dtype=float)
    if values.size != durations.n_classes:
        raise ModelError(f"field '{where}' has {values.size} values; its duration chain has "
                         f"{durations.n_classes} classes")
    if not (np.all(np.isfinite(values)) and np.all(values > 0) and np.all(values <= 1)):
        raise ModelError(f"field '{where}' must hold probabilities above 0 and at most 1")
    return values


def _polar(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.hypot(x, y), np.degrees(np.arctan2(y, x)) % 360.0


def fit_fixation_level(stretches: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                       threshold_deg: float, source: str,
                       alpha: float | None = None, run_end: bool = False) -> FixationLevel:
    """Fit the chains from stretches of fixations: (duration s, x deg, y deg) arrays each,
    positions relative to the partner's eyes (the reference), in time order.

    A run of successive fixations within ``threshold_deg`` is one mutual-gaze run, a run
    beyond it one aversion; each run is one sequence of occurrences of its chains.
    ``run_end`` (version 3) also counts, per duration class, how often a fixation is the
    last of its run: every fixation whose successor its stretch shows (the last of a
    stretch is cut by the stretch's end, not ended), smoothed by half a count each way.
    """
    from usdgaze.model.fit import DEFAULT_ALPHA, ClassSpec, _chain

    alpha = DEFAULT_ALPHA if alpha is None else alpha
    runs: dict[tuple[str, str], list[list[tuple[float, float]]]] = {
        (g, n): [] for g, names in CHAINS.items() for n in names}
    ends: dict[str, list[tuple[float, bool]]] = {g: [] for g in CHAINS}
    for duration, x, y in stretches:
        r, a = _polar(np.asarray(x, float), np.asarray(y, float))
        near = r < threshold_deg
        cuts = np.flatnonzero(near[1:] != near[:-1]) + 1
        for k in range(r.size - 1):  # the stretch's last fixation: its run was cut
            ends["mutual" if near[k] else "aversion"].append(
                (float(duration[k]), bool(near[k + 1] != near[k])))
        for idx in np.split(np.arange(r.size), cuts):
            if not idx.size:
                continue
            d = [(float(v), 1.0) for v in duration[idx]]
            if near[idx[0]]:
                runs[("mutual", "duration_s")].append(d)
                runs[("mutual", "direction_deg")].append([(float(v), 1.0) for v in a[idx]])
            else:
                runs[("aversion", "duration_s")].append(d)
                if idx.size > 1:
                    turn = np.radians((np.diff(a[idx]) + 180.0) % 360.0 - 180.0)
                    arc = 0.5 * (r[idx][1:] + r[idx][:-1]) * turn
                    runs[("aversion", "arc_deg")].append([(float(v), 1.0) for v in arc])
    edges = {"duration_s": DURATION_EDGES, "direction_deg": DIRECTION_EDGES,
             "arc_deg": ARC_EDGES}
    chains: dict[str, dict[str, Any]] = {g: {} for g in CHAINS}
    for (group, name), r in runs.items():
        spec = ClassSpec(edges[name], SCALES[name])
        chain = _chain(spec, r, alpha, f"fixation_level.{group}.{name}")
        if name == "duration_s":
            chain = _floor_at_shortest(chain, min(v for run in r for v, _ in run))
        chains[group][name] = chain
    if not run_end:
        return FixationLevel(chains, source)
    return FixationLevel(chains, source, {g: _run_end_table(chains[g]["duration_s"], ends[g])
                                          for g in CHAINS})


def _run_end_table(durations, ends: list[tuple[float, bool]]) -> np.ndarray:
    """P(the run ends after a fixation of class k), half a count of each outcome added."""
    end = np.zeros(durations.n_classes)
    seen = np.zeros(durations.n_classes)
    if ends:
        classes = durations.classes_of(np.asarray([v for v, _ in ends]))
        np.add.at(seen, classes, 1.0)
        np.add.at(end, classes, np.asarray([e for _, e in ends], dtype=float))
    return (end + 0.5) / (seen + 1.0)


def _floor_at_shortest(chain, shortest: float):
    """The lowest occupied duration class starts at the shortest duration seen.

    Synthesis draws log-uniformly inside a class: the lists hold no fixation under 111 ms
    (10 samples), and a class of 100-140 ms would otherwise make a third of its draws
    shorter than any real one. The class below it keeps its mass (none) and grows."""
    from dataclasses import replace

    k = int(np.searchsorted(chain.edges, shortest, side="right")) - 1
    if not 0 < k < chain.n_classes or shortest <= chain.edges[k]:
        return chain
    edges = np.asarray(chain.edges, dtype=float).copy()
    edges[k] = shortest
    return replace(chain, edges=edges)
