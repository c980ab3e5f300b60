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
    """The class chain of one element: initial class, then one transition per occurrence."""

    def __init__(self, model: MarkovModel, state: str, name: str, streams: Streams) -> None:
        self.chain = model.element(state, name)
        self._initial = self.chain.initial / self.chain.initial.sum()
        self._rows = normalized_rows(self.chain.transitions)
        self._classes = streams[f"{state}.{name}.class"]
        self._values = streams[f"{state}.{name}.value"]
        self.current: int | None = None

    def next(self) -> tuple[int, float]:
        row = self._initial if self.current is None else self._rows[self.current]
        self.current = self._classes.choice(row)
        return self.current, self.chain.value_in_class(self.current, self._values.uniform())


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
    model: MarkovModel,
    duration_s: float,
    streams: Streams,
    initial_state: str | None = None,
) -> Timeline:
    """Sample sequences and blinks covering ``[0, duration_s]``.

    Parameters
    ----------
    initial_state:
        ``saccade``, ``fixation`` or ``blink`` fixes the first state (the paper's animator
        option); ``None`` draws it from the model's initial probabilities.
    """
    states_stream = streams["states"]
    if initial_state is None:
        first = states_stream.choice(model.initial / model.initial.sum())
    else:
        first = STATES.index(initial_state)
    gaze_rows = gaze_transition_rows(model)
    walkers = {
        (state, name): _ElementWalker(model, state, name, streams)
        for state, names in ELEMENTS.items()
        for name in names
    }

    blinks = _sample_blinks(walkers, duration_s, streams, starts_closed=first == BLINK)

    state_path = [first]
    if first == BLINK:
        current = GAZE_STATES[states_stream.choice(gaze_rows[BLINK])]
        state_path.append(current)
    else:
        current = first
    sequences: list[GazeSequence] = []
    rest_direction = streams["fixation.direction"]
    t = 0.0
    limit = 1000 + int(duration_s * 200)  # no real model has more than ~10 sequences a second
    while t < duration_s:
        if len(sequences) > limit:
            raise ModelError(f"model '{model.name}': its sequences are too short to fill the "
                             "shot (more than 200 a second)")
        name = STATES[current]
        k_dur, dur = walkers[(name, "duration_s")].next()
        k_mag, mag = walkers[(name, "magnitude_deg")].next()
        classes = {"duration_s": k_dur, "magnitude_deg": k_mag}
        if current == SACCADE:
            k_dir, direction = walkers[("saccade", "direction_deg")].next()
            classes["direction_deg"] = k_dir
        else:
            # A fixation rests near the reference in a direction of no preference.
            direction = 360.0 * rest_direction.uniform()
        sequences.append(GazeSequence(current, t, t + dur, mag, direction, classes))
        t += dur
        current = GAZE_STATES[states_stream.choice(gaze_rows[current])]
        state_path.append(current)
    return Timeline(duration_s, sequences, blinks, state_path)


def _sample_blinks(walkers, duration_s: float, streams: Streams, starts_closed: bool) -> list[Blink]:
    durations = walkers[("blink", "duration_s")]
    intervals = walkers[("blink", "interval_s")]
    phase = streams["blink.phase"]
    blinks: list[Blink] = []
    k_int, interval = intervals.next()
    # A shot starts mid-conversation: the first onset falls at a uniform point of the first
    # interval, unless the shot is fixed to start in a blink: then the lids are fully
    # closed at the first frame.
    t = None if starts_closed else phase.uniform() * interval
    while t is None or t < duration_s:
        k_dur, dur = durations.next()
        if t is None:
            t = -Blink(0.0, dur).lid_duration_s * CLOSING_FRACTION
        blink = Blink(t, dur, {"duration_s": k_dur, "interval_s": k_int})
        blinks.append(blink)
        k_int, interval = intervals.next()
        t = t + max(interval, blink.lid_duration_s + MIN_BLINK_GAP_S)
    return blinks
