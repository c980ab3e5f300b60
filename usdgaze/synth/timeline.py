"""Walk a model's chains into a timeline of gaze sequences and blinks, in seconds.

Gaze sequences alternate by the state chain watched at its gaze states (saccade = gaze held
away from the reference, fixation = resting near it; a transition through a blink counts as
the gaze state that follows it). Blinks come from the blink interval chain (onset to onset)
and the blink duration chain, and interrupt whichever sequence runs (METHOD.md sec. 2).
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

GAZE_STATES = (SACCADE, FIXATION)
MIN_BLINK_GAP_S = 0.05  # lids open at least this long between two blinks


@dataclass(frozen=True)
class GazeSequence:
    """One sequence: the gaze held at ``offset_deg`` (yaw, pitch) from the reference."""

    state: int  # SACCADE or FIXATION
    t_start: float
    t_end: float
    magnitude_deg: float
    direction_deg: float
    classes: dict[str, int] = field(default_factory=dict)

    @property
    def offset_deg(self) -> tuple[float, float]:
        a = math.radians(self.direction_deg)
        return (self.magnitude_deg * math.cos(a), self.magnitude_deg * math.sin(a))


#: Share of a blink during which the lid covers the pupil (closure >= 0.5 in the
#: waveform of ``usdgaze.synth.curves``): the part a tracker loses, and what the model's
#: blink duration measures, since models are fitted on tracker recordings.
OCCLUDED_FRACTION = 0.5
CLOSING_FRACTION = 0.25  # the lids close in a quarter of the blink, open in the rest


@dataclass(frozen=True)
class Blink:
    """One blink; ``duration_s`` is the model's (pupil covered), the lids move longer."""

    t_onset: float
    duration_s: float
    classes: dict[str, int] = field(default_factory=dict)

    @property
    def lid_duration_s(self) -> float:
        return self.duration_s / OCCLUDED_FRACTION


@dataclass(frozen=True)
class Timeline:
    duration_s: float
    sequences: list[GazeSequence]
    blinks: list[Blink]
    state_path: list[int]  # states walked: a leading blink (if any), then each sequence's and the next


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

    def next(self, model: MarkovModel) -> tuple[int, float]:
        cached = self._rows.get(id(model))
        if cached is None:
            chain = model.element(self.state, self.name)
            cached = (model, chain, chain.initial / chain.initial.sum(),
                      normalized_rows(chain.transitions))
            self._rows[id(model)] = cached
        _, chain, initial, rows = cached
        row = initial if self.current is None else rows[self.current]
        self.current = self._classes.choice(row)
        return self.current, chain.value_in_class(self.current, self._values.uniform())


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
        sequences.append(GazeSequence(current, t, t + dur, mag, direction, classes))
        t += dur
        current = GAZE_STATES[states_stream.choice(gaze_rows(now)[current])]
        state_path.append(current)
    return Timeline(duration_s, sequences, blinks, state_path)


def _sample_blinks(walkers, schedule, duration_s: float, streams: Streams,
                   starts_closed: bool) -> list[Blink]:
    durations = walkers[("blink", "duration_s")]
    intervals = walkers[("blink", "interval_s")]
    phase = streams["blink.phase"]
    blinks: list[Blink] = []
    k_int, interval = intervals.next(schedule.at(0.0))
    # A shot starts mid-conversation: the first onset falls at a uniform point of the first
    # interval, unless the shot is fixed to start in a blink: then the lids are fully
    # closed at the first frame.
    t = None if starts_closed else phase.uniform() * interval
    while t is None or t < duration_s:
        now = schedule.at(max(t or 0.0, 0.0))
        k_dur, dur = durations.next(now)
        if t is None:
            t = -Blink(0.0, dur).lid_duration_s * CLOSING_FRACTION
        blink = Blink(t, dur, {"duration_s": k_dur, "interval_s": k_int})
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
