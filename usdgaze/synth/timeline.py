"""Walk a model's chains into a timeline of gaze sequences and blinks, in seconds.

Gaze sequences alternate by the state chain watched at its gaze states (saccade = gaze held
away from the reference, fixation = resting near it; a transition through a blink counts as
the gaze state that follows it). Blinks come from the blink interval chain (onset to onset)
and the blink duration chain, and interrupt whichever sequence runs (docs/method.md sec. 2).
Every element walks its own class chain over successive occurrences of its state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdgaze.errors import ModelError
from usdgaze.model.markov import (
    BLINK,
    ELEMENTS,
    FIXATION,
    SACCADE,
    STATES,
    MarkovModel,
    normalized_rows,
)
from usdgaze.synth.rng import Streams

from usdgaze.synth.blink import (  # noqa: F401  (re-exported: the blink's constants)
    CLOSING_FRACTION,
    MIN_BLINK_GAP_S,
    OCCLUDED_FRACTION,
    draw_peak,
    draw_movement,
    draw_sides,
    lid_duration_s,
)

GAZE_STATES = (SACCADE, FIXATION)


@dataclass(frozen=True)
class GazeSequence:
    """One sequence: the gaze held at ``offset_deg`` (yaw, pitch) from the reference."""

    state: int  # SACCADE or FIXATION
    t_start: float
    t_end: float
    magnitude_deg: float
    direction_deg: float
    classes: dict[str, int] = field(default_factory=dict)
    #: fixations inside the sequence (a version-2 model): (start s, direction deg) of each,
    #: the first at ``t_start``; empty: one resting point (a version-1 model); a third
    #: element is that fixation's own distance from the partner (an aversion hopping out)
    fixations: tuple[tuple[float, ...], ...] = ()

    @property
    def offset_deg(self) -> tuple[float, float]:
        a = math.radians(self.direction_deg)
        return (self.magnitude_deg * math.cos(a), self.magnitude_deg * math.sin(a))



@dataclass(frozen=True)
class Blink:
    """One blink; ``duration_s`` is the model's (pupil covered), the lids move longer."""

    t_onset: float
    duration_s: float
    classes: dict[str, int] = field(default_factory=dict)
    peak: float = 1.0  # below 1: an incomplete blink (:mod:`usdgaze.synth.blink`)
    #: the right lid: onset offset (s) and peak factor against the left
    right: tuple[float, float] = (0.0, 1.0)
    #: this blink's eye movement (the nasal-down turn) against the option's size
    movement: float = 1.0

    @property
    def lid_duration_s(self) -> float:
        return lid_duration_s(self.duration_s, self.peak)


@dataclass(frozen=True)
class Timeline:
    duration_s: float
    sequences: list[GazeSequence]
    blinks: list[Blink]
    state_path: list[int]  # states walked: a leading blink (if any), then each sequence's and the next


#: time a hop between two fixations of one sequence takes out of the fixation it leads to
#: where its size is not known (a small saccade), so the drawn durations are the fixations' own
HOP_S = 0.03
#: the least time a hop takes from a window
MIN_HOP_S = 0.01
#: a sequence's last fixation is at least this long, or the one before it runs on instead
MIN_LAST_FIXATION_S = 0.06
#: the smallest hop between fixations: a fixation filter merges fixations < 0.5 deg apart,
#: and a frame-based I-VT at 60 fps misses hops under about 0.9 deg (decision 029)
MIN_HOP_DEG = 1.0
HOP_REDRAWS = 4
#: the straight hop between two fixations of an aversion keeps its midpoint this far out
#: (times the threshold): the hold radius an aversion keeps once landed (curves)
CHORD_CLEARANCE = 1.01
#: an aversion wanders at most this far either side of where it began (reflected back), so
#: the direction the sequence chain chose is still the direction one measures
MAX_WANDER_DEG = 25.0
#: mutual gaze rests at least this far from the partner's eyes once it hops (the partner's
#: eyes are about 1.2 deg either side of their midpoint at 1.5 m)
MIN_MUTUAL_RADIUS_DEG = 0.5
#: a sequence holds at least this much fixation after the gaze shift into it: the real
#: lists keep no fixation under 111 ms (10 samples at 90 Hz), nor would an outside detector
MIN_SEEN_FIXATION_S = 0.12


class _ElementWalker:
    """The class chain of one element: initial class, then one transition per occurrence.

    The chain's probabilities come from the model in force at each draw (an emotion
    timeline changes them mid-shot); the class reached carries over."""

    def __init__(self, state: str, name: str, streams: Streams) -> None:
        self.state, self.name = state, name
        self._classes = streams[f"{state}.{name}.class"]
        self._values = streams[f"{state}.{name}.value"]
        self._rows: dict[int, tuple] = {}
        self.current: int | None = None

    def _chain(self, model: MarkovModel):
        return model.element(self.state, self.name)

    def next(self, model: MarkovModel) -> tuple[int, float]:
        cached = self._rows.get(id(model))
        if cached is None:
            chain = self._chain(model)
            cached = (model, chain, chain.initial / chain.initial.sum(),
                      normalized_rows(chain.transitions))
            self._rows[id(model)] = cached
        _, chain, initial, rows = cached
        row = initial if self.current is None else rows[self.current]
        self.current = self._classes.choice(row)
        return self.current, chain.value_in_class(self.current, self._values.uniform())


class _LevelWalker(_ElementWalker):
    """A fixation-level chain (``model.fixation_level``); restarts in every sequence, as the
    chains were fitted one run of fixations at a time."""

    def __init__(self, group: str, name: str, streams: Streams) -> None:
        super().__init__(f"fixation_level.{group}", name, streams)
        self.group = group

    def _chain(self, model: MarkovModel):
        return model.fixation_level.chain(self.group, self.name)


def fixation_level_walkers(streams: Streams) -> dict:
    """What :func:`inner_fixations` draws from: a walker per fixation-level chain, and per
    group the stream of a version-3 model's runs (where each ends, which is kept)."""
    from usdgaze.model.fixation_level import CHAINS

    walkers: dict = {(group, name): _LevelWalker(group, name, streams)
                     for group, names in CHAINS.items() for name in names}
    walkers.update({(group, "run"): streams[f"fixation_level.{group}.run"]
                    for group in CHAINS})
    return walkers


def _reflected(angle: float, bound: float) -> float:
    """``angle`` reflected back into [-bound, bound] (a walk that keeps its sector)."""
    if angle > bound:
        angle = 2.0 * bound - angle
    elif angle < -bound:
        angle = -2.0 * bound - angle
    return max(-bound, min(bound, angle))


def inner_fixations(state: int, t_start: float, t_end: float, magnitude_deg: float,
                    direction_deg: float, model: MarkovModel, walkers: dict,
                    previous: tuple[float, float] | None = None,
                    ) -> tuple[tuple[float, ...], ...]:
    """The fixations of one sequence: (start, direction) each, durations and directions from
    the model's fixation-level chains; every fixation keeps the sequence's distance from
    the partner (its magnitude), so the paper's sequence statistics hold.

    Mutual gaze: each fixation's direction from the partner's eyes comes from the
    direction chain (where on the face it rests). An aversion: the gaze moves along the
    circle around the partner by the arc chain, and the walk is centred (duration-weighted)
    on the sequence's own direction, so the sequence keeps the direction its chain chose.
    A hop a fixation filter would not resolve (below :data:`MIN_HOP_DEG`) is drawn again
    (up to :data:`HOP_REDRAWS` times), then turned to the smallest resolvable hop. An
    aversion too close to the threshold for any resolvable hop along its circle hops
    outward and back instead (:data:`MIN_HOP_DEG` further out, a third element: that
    fixation's own distance), so no aversion is one frozen point. Each hop takes its
    main-sequence duration from the window of the fixation it lands in (``previous``:
    where the gaze was before the sequence, offset from the partner; the saccade into it)."""
    walk = _FixationWalk(state == FIXATION, magnitude_deg, model, walkers)
    window = t_end - t_start
    hops = [HOP_S]  # the saccade into the sequence takes the first window's start
    if previous is not None:
        a = math.radians(direction_deg if not walk.mutual else walk.angle)
        hops[0] = walk.hop_s(math.hypot(walk.radius * math.cos(a) - previous[0],
                                        walk.radius * math.sin(a) - previous[1]))
    limit = 1 + int(window / MIN_LAST_FIXATION_S)
    run_end = model.fixation_level.run_end
    owns, points = [], [(walk.angle, walk.radius)]
    if run_end is None:  # version 2: drawn until they fill the sequence
        owns.append(walk.duration())
        rest = _filling(walk, hops, owns, window, limit)
    else:  # version 3: one whole run, chosen by its fit to the sequence (decision 045)
        run = _run_fitted_to(walk, run_end[walk.group], walkers[(walk.group, "run")],
                             window - hops[0], limit)
        owns.append(run[0])
        rest = iter(run[1:])
    for own in rest:  # (the durations and the points come from streams of their own)
        point = walk.next_point()
        if point is None:  # nothing resolvable: the fixation runs on
            owns[-1] += HOP_S + own
            continue
        hops.append(walk.hop_s(walk.chord(points[-1], point)))
        owns.append(own)
        points.append(point)
    starts = _fitted_starts(t_start, window, hops, owns)
    angles = [a for a, _ in points[:len(starts)]]
    if not walk.mutual:
        w = np.asarray(starts[1:] + [t_end]) - np.asarray(starts)
        centre = float(np.dot(w, angles) / w.sum()) if w.sum() > 0 else 0.0
        angles = [direction_deg + a - centre for a in angles]
    return tuple((float(t0), float(a % 360.0)) + ((float(r),) if r != walk.radius else ())
                 for t0, a, (_, r) in zip(starts, angles, points))


def _filling(walk: "_FixationWalk", hops: list[float], owns: list[float], window: float,
             limit: int):
    """A version-2 sequence's further fixation durations: drawn while the hops and
    fixations laid so far (``hops`` and ``owns``, as the caller grows them) leave room."""
    while sum(hops) + sum(owns) < window and len(owns) < limit:
        yield walk.duration()


class _FixationWalk:
    """Where the fixations of one sequence rest: the fixation-level chains' draws, kept
    resolvable (see :func:`inner_fixations`)."""

    def __init__(self, mutual: bool, magnitude_deg: float, model: MarkovModel,
                 walkers: dict) -> None:
        self.mutual, self.model = mutual, model
        self.group = group = "mutual" if mutual else "aversion"
        self._durations = walkers[(group, "duration_s")]
        self._values = walkers[(group, "direction_deg" if mutual else "arc_deg")]
        self._durations.current = self._values.current = None
        threshold = model.threshold_deg
        if mutual:
            self.radius = max(magnitude_deg, MIN_MUTUAL_RADIUS_DEG)
            self.angle = self._values.next(model)[1]
            self.max_turn = 360.0
        else:
            self.radius, self.angle = magnitude_deg, 0.0
            # the straight hop between two points of the circle keeps clear of the threshold
            self.max_turn = 2.0 * math.degrees(math.acos(min(
                1.0, CHORD_CLEARANCE * threshold / self.radius)))
        # the smallest turn along the circle that makes a resolvable hop
        self.min_turn = 2.0 * math.degrees(math.asin(min(1.0, MIN_HOP_DEG / (2.0 * self.radius))))
        self._out = False  # an aversion hopping outward and back: now further out

    def duration(self) -> float:
        return self._durations.next(self.model)[1]

    def drawn_duration(self, after: int | None) -> tuple[int, float]:
        """(class, duration) of a fixation following one of class ``after`` (None: the
        first of a run)."""
        self._durations.current = after
        return self._durations.next(self.model)

    @staticmethod
    def hop_s(amplitude_deg: float) -> float:
        """The time a hop takes from its fixation's window: its main-sequence duration
        (a detector on the layer's samples sees all of it as saccade: the samples at its
        onset and end are joined by a line faster than the I-VT threshold)."""
        from usdgaze.synth.curves import saccade_duration_s

        return max(MIN_HOP_S, float(saccade_duration_s(amplitude_deg)))

    @staticmethod
    def chord(a: tuple[float, float], b: tuple[float, float]) -> float:
        """The straight distance between two (angle deg, radius deg) points."""
        (a1, r1), (a2, r2) = a, b
        cos = math.cos(math.radians(a2 - a1))
        return math.sqrt(max(r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * cos, 0.0))

    def _turned(self, step: float) -> float:
        if self.mutual:
            return step
        turn = max(-self.max_turn, min(self.max_turn, math.degrees(step / self.radius)))
        return _reflected(self.angle + turn, MAX_WANDER_DEG)

    def next_point(self) -> tuple[float, float] | None:
        """The next fixation's (angle, radius), or None when no resolvable hop exists."""
        here = (self.angle, self.radius + (MIN_HOP_DEG if self._out else 0.0))
        if not self.mutual and self.min_turn > self.max_turn:
            # too close to the threshold to hop along the circle: outward and back
            new = self._turned(self._values.next(self.model)[1])
            self._out = not self._out
            self.angle = new
            return (new, self.radius + (MIN_HOP_DEG if self._out else 0.0))
        for _ in range(HOP_REDRAWS):
            new = self._turned(self._values.next(self.model)[1])
            if self.chord(here, (new, self.radius)) >= MIN_HOP_DEG:
                break
        else:
            # no draw resolvable: the last one pushed out to the smallest resolvable turn
            # (the same side), where the circle allows it; else the fixation runs on
            turn = (new - self.angle + 180.0) % 360.0 - 180.0
            turn = math.copysign(self.min_turn, turn if turn else 1.0)
            new = self.angle + turn
            if not self.mutual and abs(new) > MAX_WANDER_DEG:
                new = self.angle - turn
            if self.chord(here, (new, self.radius)) < MIN_HOP_DEG - 1e-9:
                return None
        self.angle = new
        return (new, self.radius)


#: whole runs of fixations drawn for one sequence of a version-3 model (decision 045)
RUN_CANDIDATES = 16
#: how closely a run's length is held to its sequence's: a run is kept with a weight of
#: exp(-(ln(length / free time) / this)^2 / 2)
RUN_FIT_SIGMA = 0.15
#: a run's length counts this for each hop between its fixations (their median time in the
#: layers: 1-5 deg at the main sequence)
RUN_HOP_S = 0.035


def _run_fitted_to(walk: "_FixationWalk", ends: np.ndarray, stream, free_s: float,
                   limit: int) -> list[float]:
    """The fixation durations of one sequence of a version-3 model (decision 045).

    :data:`RUN_CANDIDATES` whole runs are drawn from the duration chain, each ending after
    a fixation of class k with ``ends[k]`` (how real runs end), and one is kept with a
    chance that falls with the misfit of its length to ``free_s`` (the sequence's time
    after its first gaze shift). That samples runs as they come in sequences of that
    length: a 1.5 s look at the partner is often one long fixation, where fixations drawn
    until they fill it would be five short ones. When none fits, the nearest is kept; a run
    still shorter than the sequence goes on along the chain, then all of it is scaled to
    fit (:func:`_fitted_starts`)."""
    free_s = max(free_s, MIN_LAST_FIXATION_S)
    runs = []
    for _ in range(RUN_CANDIDATES):
        owns, k = [], None
        while True:
            k, own = walk.drawn_duration(k)
            owns.append(own)
            if stream.uniform() < ends[k] or len(owns) >= limit:
                break
        runs.append((owns, k))
    misfit = np.log(np.asarray([sum(o) + (len(o) - 1) * RUN_HOP_S for o, _ in runs]) / free_s)
    weight = np.exp(-0.5 * (misfit / RUN_FIT_SIGMA) ** 2)
    u = stream.uniform()
    if weight.sum() > 1e-12:
        chosen = min(int(np.searchsorted(np.cumsum(weight) / weight.sum(), u)), len(runs) - 1)
    else:
        chosen = int(np.argmin(np.abs(misfit)))
    owns, k = runs[chosen]
    owns = list(owns)
    short = free_s * math.exp(-RUN_FIT_SIGMA)
    while sum(owns) + (len(owns) - 1) * RUN_HOP_S < short and len(owns) < limit:
        k, own = walk.drawn_duration(k)
        owns.append(own)
    return owns


def _fitted_starts(t_start: float, window: float, hops: list[float],
                   owns: list[float]) -> list[float]:
    """Fixation starts with the drawn durations fitted to the sequence: scaled to fill it
    exactly, with or without the last drawn (whichever needs the smaller change), so no
    fixation is cut short by the sequence's end (a cut one would be a residual time,
    shorter than any real one); fewer of them when none would last
    :data:`MIN_SEEN_FIXATION_S` (decision 043)."""

    def scale(n: int) -> float:
        free = window - sum(hops[:n])
        return free / sum(owns[:n]) if free > 0 else 0.0

    def change(n: int) -> float:
        k = scale(n)
        return abs(math.log(k)) if k > 0.0 else math.inf

    n = len(owns)
    if n > 1 and change(n - 1) < change(n):
        n -= 1
    k = scale(n)
    # a sequence holds at least one fixation a tracker keeps, where fewer would (043)
    while n > 1 and k * max(owns[:n]) < MIN_SEEN_FIXATION_S:
        n -= 1
        k = scale(n)
    starts, t = [t_start], t_start
    for j in range(n - 1):
        t += hops[j] + k * owns[j]
        starts.append(t)
    return starts


def _first_hop_bound_s(state: int, magnitude_deg: float, direction_deg: float,
                       sequences: list) -> float:
    """At most how long the gaze shift into a sequence takes: its main-sequence time with
    the largest scatter, or the time the peak-velocity limit needs with the most peaked
    profile and the largest bow (large shifts), from the last sequence's last fixation to
    the sequence's first point (mutual gaze: anywhere on its circle, so the far side)."""
    from usdgaze.synth.curves import (
        PEAK_VELOCITY_LIMIT,
        SACCADE_CURVATURE_MAX,
        SACCADE_DURATION_SCATTER,
        _peak_ratios,
        saccade_duration_s,
    )

    if not sequences:
        return 0.0
    px, py = _last_point(sequences[-1])
    if state == FIXATION:
        amplitude = math.hypot(px, py) + max(magnitude_deg, MIN_MUTUAL_RADIUS_DEG)
    else:
        a = math.radians(direction_deg)
        amplitude = math.hypot(magnitude_deg * math.cos(a) - px, magnitude_deg * math.sin(a) - py)
    peaked = float(np.max(_peak_ratios())) * math.sqrt(1.0 + (math.pi * SACCADE_CURVATURE_MAX) ** 2)
    return max(float(saccade_duration_s(amplitude)) * math.exp(SACCADE_DURATION_SCATTER),
               peaked * amplitude / PEAK_VELOCITY_LIMIT)


def _long_enough_to_be_seen(chain, k: int, value: float, hop_s: float) -> float:
    """A sequence's duration inside its class, the class's values moved (monotonely, the
    same uniform draw) above the time its gaze shift takes plus the shortest fixation a
    tracker keeps (:data:`MIN_SEEN_FIXATION_S`): a sequence shorter than that would hold no
    fixation an outside detector sees, and the aversion it is, or the look back between
    two aversions, would vanish from the layer's fixations (decision 043)."""
    lo, hi = float(chain.edges[k]), float(chain.edges[k + 1])
    floor = hop_s + MIN_SEEN_FIXATION_S
    if floor <= lo:  # seen already
        return value
    if floor >= hi:  # a class too short for its gaze shift: the shortest seen duration
        return floor
    if chain.scale == "log":
        u = math.log(value / lo) / math.log(hi / lo)
        return math.exp(math.log(floor) + u * (math.log(hi) - math.log(floor)))
    u = (value - lo) / (hi - lo)
    return floor + u * (hi - floor)


def _last_point(seq: GazeSequence) -> tuple[float, float]:
    """Where a sequence leaves the gaze (offset from the partner, deg): its last fixation."""
    if not seq.fixations:
        return seq.offset_deg
    radius = max(seq.magnitude_deg, MIN_MUTUAL_RADIUS_DEG) if seq.state == FIXATION else seq.magnitude_deg
    radius = seq.fixations[-1][2] if len(seq.fixations[-1]) > 2 else radius
    a = math.radians(seq.fixations[-1][1])
    return (radius * math.cos(a), radius * math.sin(a))


def gaze_transition_rows(model: MarkovModel) -> np.ndarray:
    """P(next gaze state | current state) for all three states, blinks passed through.

    A row over (saccade, fixation): the chain watched only when it is in a gaze state (the
    censored chain), so saccade -> blink -> saccade counts as saccade -> saccade.
    """
    t = normalized_rows(model.transitions)
    rows = np.zeros((3, 2))
    for i in range(3):
        via_blink = t[i, BLINK] / (1.0 - t[BLINK, BLINK])
        rows[i] = t[i, :2] + via_blink * t[BLINK, :2]
    return normalized_rows(rows)


def sample_timeline(
    model,
    duration_s: float,
    streams: Streams,
    initial_state: str | None = None,
    min_blinks: int = 0,
    blink_window_s: float | None = None,
) -> Timeline:
    """Sample sequences and blinks covering ``[0, duration_s]``.

    Parameters
    ----------
    model:
        a :class:`MarkovModel`, or a :class:`usdgaze.model.control.ModelSchedule` giving the
        model in force at each time (each sequence and blink draws from the model at its
        start).
    initial_state:
        ``saccade``, ``fixation`` or ``blink`` fixes the first state (the paper's animator
        option); ``None`` draws it from the model's initial probabilities.
    min_blinks:
        at least this many blinks start inside ``[0, blink_window_s]`` (default the whole
        duration): a short shot may otherwise hold none; missing ones go into the longest
        open stretches, drawn from their own stream. Always met when within
        :func:`blink_capacity` (a shot checks that before synthesis); beyond it, as many as
        fit. Sampling never refuses a request.
    """
    from usdgaze.model.control import ModelSchedule

    schedule = model if isinstance(model, ModelSchedule) else ModelSchedule.constant(model)
    states_stream = streams["states"]
    start = schedule.at(0.0)
    if initial_state is None:
        first = states_stream.choice(start.initial / start.initial.sum())
    else:
        first = STATES.index(initial_state)
    rows_cache: dict[int, tuple] = {}

    def gaze_rows(m: MarkovModel) -> np.ndarray:
        cached = rows_cache.get(id(m))
        if cached is None:
            cached = rows_cache[id(m)] = (m, gaze_transition_rows(m))
        return cached[1]

    walkers = {
        (state, name): _ElementWalker(state, name, streams)
        for state, names in ELEMENTS.items()
        for name in names
    }
    level_walkers = fixation_level_walkers(streams)

    blinks = _sample_blinks(walkers, schedule, duration_s, streams, starts_closed=first == BLINK)
    if min_blinks:
        window = duration_s if blink_window_s is None else min(blink_window_s, duration_s)
        blinks = _guarantee_blinks(blinks, min_blinks, window, schedule, streams)

    state_path = [first]
    if first == BLINK:
        current = GAZE_STATES[states_stream.choice(gaze_rows(start)[BLINK])]
        state_path.append(current)
    else:
        current = first
    sequences = _walk_sequences(schedule, duration_s, current, walkers, level_walkers,
                                streams, gaze_rows, state_path)
    if any(len(s.fixations) > 1 for s in sequences):
        sequences = gaze_shifts_at_blinks(sequences, blinks)
    return Timeline(duration_s, sequences, blinks, state_path)


def _walk_sequences(schedule, duration_s: float, current: int, walkers: dict,
                    level_walkers: dict, streams: Streams, gaze_rows,
                    state_path: list[int]) -> list[GazeSequence]:
    """The gaze sequences from ``current`` on until they cover ``duration_s`` (each from the
    model in force at its start, its fixations inside from the fixation level); appends the
    states walked to ``state_path``."""
    states_stream = streams["states"]
    sequences: list[GazeSequence] = []
    rest_direction = streams["fixation.direction"]
    t = 0.0
    limit = 1000 + int(duration_s * 200)  # no real model has more than ~10 sequences a second
    while t < duration_s:
        now = schedule.at(t)
        if len(sequences) > limit:
            raise ModelError(f"model '{now.name}': its sequences are too short to fill the "
                             "shot (more than 200 a second)")
        name = STATES[current]
        k_dur, dur = walkers[(name, "duration_s")].next(now)
        k_mag, mag = walkers[(name, "magnitude_deg")].next(now)
        classes = {"duration_s": k_dur, "magnitude_deg": k_mag}
        if current == SACCADE:
            k_dir, direction = walkers[("saccade", "direction_deg")].next(now)
            classes["direction_deg"] = k_dir
        else:
            # A fixation rests near the reference in a direction of no preference.
            direction = 360.0 * rest_direction.uniform()
        if now.fixation_level is not None:
            dur = _long_enough_to_be_seen(now.element(name, "duration_s"), k_dur, dur,
                                          _first_hop_bound_s(current, mag, direction,
                                                             sequences))
        inner = () if now.fixation_level is None else inner_fixations(
            current, t, t + dur, mag, direction, now, level_walkers,
            _last_point(sequences[-1]) if sequences else None)
        sequences.append(GazeSequence(current, t, t + dur, mag, direction, classes, inner))
        t += dur
        current = GAZE_STATES[states_stream.choice(gaze_rows(now)[current])]
        state_path.append(current)
    return sequences


#: a hop between two fixations of a sequence moves (by at most this) to just after a
#: blink's lid covers the pupil, so the shift happens behind the lid: spontaneous blinks in
#: conversation come with gaze shifts more often than chance (Evinger et al. 1994)
BLINK_SNAP_S = 0.2
#: the gaze shift starts this share of the lids' movement after the blink's onset (just
#: after the lid covers the pupil, at 0.125 of a full blink)
BLINK_SHIFT_AT = 0.15


#: a fixation next to a moved hop keeps at least this (the real lists' shortest is 111 ms)
BLINK_SHIFT_MIN_FIXATION_S = 0.12


def _hop_into(seq: GazeSequence, fixations: list, j: int) -> float:
    """The time the hop into fixation ``j`` of ``seq`` takes (the first: :data:`HOP_S`,
    at least; the saccade into the sequence is not known here, so the longest hop)."""
    if j == 0:
        return 0.07  # a 20 deg saccade's main-sequence time, the most a first window gives
    radius = max(seq.magnitude_deg, MIN_MUTUAL_RADIUS_DEG) if seq.state == FIXATION \
        else seq.magnitude_deg

    def point(f):
        return (f[1], f[2] if len(f) > 2 else radius)

    return _FixationWalk.hop_s(_FixationWalk.chord(point(fixations[j - 1]), point(fixations[j])))


def gaze_shifts_at_blinks(sequences: list[GazeSequence],
                          blinks: list[Blink]) -> list[GazeSequence]:
    """Sequences whose inner hops nearest to a blink (within :data:`BLINK_SNAP_S`) start
    just after its lid covers the pupil; the fixations either side keep at least
    :data:`MIN_LAST_FIXATION_S`. Blinks, sequence edges and every chain's draws stay as
    they are: only where a sequence's time is split between two of its fixations moves.

    Why (decision 029): the fitted fixation durations are the real lists', where a blink
    already ended or began fixations; a blink in the middle of a synthetic fixation cut it in
    two once more (listening's durations 5-10 % short, its KS over target)."""
    from dataclasses import replace

    starts = np.asarray([s.t_start for s in sequences], dtype=float)
    fixes = {}
    for b in blinks:
        at = b.t_onset + BLINK_SHIFT_AT * b.lid_duration_s
        k = int(np.searchsorted(starts, at, side="right")) - 1
        if k < 0:
            continue
        seq = sequences[k]
        f = list(fixes.get(k, seq.fixations))
        if len(f) < 2:
            continue
        times = np.asarray([x[0] for x in f[1:]])
        j = int(np.argmin(np.abs(times - at))) + 1
        # each of the two windows keeps its hop and a fixation as long as the lists' shortest
        lo = f[j - 1][0] + _hop_into(seq, f, j - 1) + BLINK_SHIFT_MIN_FIXATION_S
        hi = ((f[j + 1][0] - _hop_into(seq, f, j + 1)) if j + 1 < len(f) else seq.t_end) \
            - _hop_into(seq, f, j) - BLINK_SHIFT_MIN_FIXATION_S
        if abs(f[j][0] - at) <= BLINK_SNAP_S and lo <= at <= hi:
            f[j] = (float(at),) + tuple(f[j][1:])
            fixes[k] = tuple(f)
    return [replace(s, fixations=fixes[k]) if k in fixes else s
            for k, s in enumerate(sequences)]


def _sample_blinks(walkers, schedule, duration_s: float, streams: Streams,
                   starts_closed: bool) -> list[Blink]:
    durations = walkers[("blink", "duration_s")]
    intervals = walkers[("blink", "interval_s")]
    phase = streams["blink.phase"]
    peaks = streams["blink.peak"]
    sides = streams["blink.sides"]
    movements = streams["blink.movement"]
    blinks: list[Blink] = []
    k_int, interval = intervals.next(schedule.at(0.0))
    # A shot starts mid-conversation: the first onset falls at a uniform point of the first
    # interval, unless the shot is fixed to start in a blink: then the lids are fully
    # closed at the first frame.
    t = None if starts_closed else phase.uniform() * interval
    while t is None or t < duration_s:
        now = schedule.at(max(t or 0.0, 0.0))
        k_dur, dur = durations.next(now)
        if t is None:  # fixed to start closed: a full blink at its full closure
            t = -Blink(0.0, dur).lid_duration_s * CLOSING_FRACTION
            peak = 1.0
        else:
            peak = draw_peak(peaks)
        blink = Blink(t, dur, {"duration_s": k_dur, "interval_s": k_int}, peak,
                      draw_sides(sides), draw_movement(movements))
        blinks.append(blink)
        k_int, interval = intervals.next(now)
        t = t + max(interval, blink.lid_duration_s + MIN_BLINK_GAP_S)
    return blinks


def _as_schedule(model):
    from usdgaze.model.control import ModelSchedule

    return model if isinstance(model, ModelSchedule) else ModelSchedule.constant(model)


def longest_lid_s(model) -> float:
    """The longest lid movement a blink of ``model`` (or a schedule's models) can have, in
    seconds: the top of the blink duration classes over the share the pupil is covered."""
    return max(float(m.element("blink", "duration_s").edges[-1])
               for m in _as_schedule(model).models) / OCCLUDED_FRACTION


def _may_start_closed(schedule, initial_state: str | None) -> bool:
    if initial_state is not None:
        return initial_state == "blink"
    return bool(schedule.at(0.0).initial[BLINK] > 0)


def blink_capacity(model, window_s: float, initial_state: str | None = None) -> int:
    """How many blinks ``min_blinks`` may ask for in a window of ``window_s`` seconds.

    The count is one the timeline always holds, whatever the random draws: blinks of the
    longest duration the model can draw, set one after another with the lids open
    ``MIN_BLINK_GAP_S`` between them, after a blink the shot may start in. A request within
    it is always met (:func:`sample_timeline`); check a request against it before
    synthesis."""
    schedule = _as_schedule(model)
    lid = longest_lid_s(schedule)
    first = (1.0 - CLOSING_FRACTION) * lid + MIN_BLINK_GAP_S \
        if _may_start_closed(schedule, initial_state) else 0.0
    if window_s < first:
        return 0
    return int(math.floor((window_s - first) / (lid + MIN_BLINK_GAP_S))) + 1


def _guarantee_blinks(blinks: list[Blink], wanted: int, window_s: float, schedule,
                      streams: Streams) -> list[Blink]:
    """Add blinks until ``wanted`` start inside ``[0, window_s]``; never fails.

    Missing blinks go into the middle of the longest stretches without one. If no stretch
    has room left before ``wanted`` is reached, every blink from the shot's start on is
    replaced by ``wanted`` blinks set one after another from the start (after a blink the
    shot starts in), which the window holds whenever ``wanted`` is within
    :func:`blink_capacity` -- requests beyond it are refused before synthesis (the shot's
    checks); here they get as many as fit. Durations come from the ``blink.extra`` stream."""
    extra = streams["blink.extra"]
    chain = schedule.at(0.0).element("blink", "duration_s")

    def draw() -> Blink:
        k = extra.choice(chain.initial / chain.initial.sum())
        return Blink(0.0, chain.value_in_class(k, extra.uniform()),
                     {"duration_s": k, "interval_s": -1})

    blinks = sorted(blinks, key=lambda b: b.t_onset)
    while sum(0.0 <= b.t_onset <= window_s for b in blinks) < wanted:
        new = draw()
        lid = new.lid_duration_s
        # open stretches: from each blink's end (or the shot's start) to the next onset
        ends = [0.0] + [b.t_onset + b.lid_duration_s + MIN_BLINK_GAP_S for b in blinks]
        onsets = [b.t_onset - MIN_BLINK_GAP_S for b in blinks] + [window_s + lid]
        onset = _onset_in_a_stretch(ends, onsets, lid, window_s)
        if onset is None:
            return _blinks_in_a_row(blinks, wanted, window_s, schedule, draw)
        blinks.append(Blink(onset, new.duration_s, new.classes))
        blinks.sort(key=lambda b: b.t_onset)
    return blinks


def _onset_in_a_stretch(ends: list[float], onsets: list[float], lid: float,
                        window_s: float) -> float | None:
    """The middle of the longest open stretch a blink of ``lid`` seconds fits in with its
    onset inside the window (a stretch past the window's end holds none); None: no room."""
    for room, start in sorted(((b - a, a) for a, b in zip(ends, onsets)), reverse=True):
        if room < lid:
            return None
        onset = min(start + 0.5 * (room - lid), window_s)
        if onset >= start and onset + lid <= start + room:
            return onset
    return None


def _blinks_in_a_row(blinks: list[Blink], wanted: int, window_s: float, schedule,
                     draw) -> list[Blink]:
    """The blinks before the shot's start, then ``wanted`` blinks one after another."""
    kept = [b for b in blinks if b.t_onset < 0.0]
    step = longest_lid_s(schedule) + MIN_BLINK_GAP_S
    first = max([0.0] + [b.t_onset + b.lid_duration_s + MIN_BLINK_GAP_S for b in kept])
    for i in range(wanted):
        onset = first + i * step
        if onset > window_s + 1e-9:  # beyond blink_capacity: refused before synthesis
            break
        new = draw()
        kept.append(Blink(min(onset, window_s), new.duration_s, new.classes))
    return kept
