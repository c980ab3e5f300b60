"""Turn a timeline into continuous per-eye curves (docs/method.md sec. 3).

* Moves between resting points (each sequence's, or each fixation's inside it) are
  saccades on the main sequence (20 ms + 3.2 ms/deg to the end of a long deceleration
  tail) with a skewed velocity profile (peak near 1/4.5 of the duration), each with its own scatter of duration, skew and a slight bow
  (decision 018), and peak velocity kept below 700 deg/s.
* Fixational micro-movement: a 1/f-like random drift (a sum of bounded random walks,
  Ornstein-Uhlenbeck processes with log-spaced time constants, generated on a 100 Hz grid
  and interpolated, so it can be evaluated at any time) plus microsaccades (< 1 deg,
  about 1.5 Hz) around each resting point.
* Blinks: the waveform of :mod:`usdgaze.synth.blink` (one module for it and its constants):
  lid closure 0 (open) ... 1 (closed), some blinks incomplete; the lid covers the pupil
  (closure >= 0.5) for the model's blink duration, the time a tracker loses the eye; the eye
  turns a little nasal-down while the lid is closed.
* Both eyes: the same gaze offset from the reference, plus vergence on the point the
  cyclopean gaze hits at the reference distance; final angles saturate smoothly inside the
  oculomotor range, both eyes together so they keep converging (never on a limit), zero
  torsion.

All of it is a pure function of the timeline and the named random streams, evaluated at any
times: the same seed gives the same motion at 24, 25 or 24000/1001 fps.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from usdgaze.model.markov import BLINK, FIXATION, SACCADE, STATES
from usdgaze.synth.rng import Streams
from usdgaze.synth.blink import (
    CLOSING_FRACTION,
    MOVEMENT_GAZE_SCALE,
    MOVEMENT_PITCH_DEG,
    SIDE_OFFSET_MAX_S,
    blink_waveform,
    movement_gaze_scale,
    occluded_span,
    right_peak,
)
from usdgaze.synth.timeline import (
    MIN_MUTUAL_RADIUS_DEG,
    Timeline,
    sample_timeline,
)

# Main sequence and velocity profile, fitted to real 1 kHz recordings on the realism
# detector's own measure (decision 031; ``usdgaze evaluate realism`` shows both): velocity
# u (1 - u)^b on normalised time, a quick rise and a long deceleration tail (peak at
# 1 / (b + 1) of the duration), over D = 20 ms + 3.2 ms/deg to the tail's end. An I-VT at
# 30 deg/s cuts the slow tail, so it measures about 2.5 ms/deg + 15 ms, as on the
# recordings; the literature's 2.2-2.7 ms/deg + 20-25 ms uses thresholds relative to the
# peak. 0.3.0's 12 u (1 - u)^2 over 25 ms + 2.4 ms/deg played 3-10 deg saccades 25-35 %
# slower than the recordings.
PROFILE_DECELERATION = 3.5
MAIN_SEQUENCE_INTERCEPT_S = 0.020
MAIN_SEQUENCE_SLOPE_S_PER_DEG = 0.0032
#: a gaze shift of at least this size is also sampled inside, at these fractions of its time
INNER_SAMPLES_MIN_DEG = 2.0
INNER_SAMPLE_FRACTIONS = (0.1, 0.35)
PEAK_VELOCITY_LIMIT = 650.0  # deg/s, margin below the ~700 deg/s ceiling (S Itti et al. 2003)
#: a gaze shift during a blink keeps at least this share of the limit (only options far
#: beyond the defaults' blink turn need it)
BLINKED_PEAK_FLOOR = 0.25
#: peak over mean velocity of the profile: (b + 2) (b / (b + 1))^b
PROFILE_PEAK_RATIO = (PROFILE_DECELERATION + 2.0) * (
    PROFILE_DECELERATION / (PROFILE_DECELERATION + 1.0)) ** PROFILE_DECELERATION
# closing about 1/3 of the opening time (V Trutoiu et al. 2011)
BLINK_CLOSING_FRACTION = CLOSING_FRACTION

MICROSACCADE_REFRACTORY_S = 0.08  # microsaccades rarely follow each other within ~100 ms
MICROSACCADE_END_MARGIN_S = 0.05  # ... nor come right before the next saccade
#: ... nor while a blink covers the pupil or within this of it: the lids' closing and
#: reopening turn the eye (the blink-associated movement), and a lab's microsaccade rate,
#: per second of fixation, leaves that time out (about 150 ms either side of a lost pupil).
#: The rate's clock runs on the rest of the fixations' time (decision 047).
MICROSACCADE_BLINK_QUIET_S = 0.15
#: the wait between microsaccades is not memoryless: it has a refractory dip and a mode
#: of a few hundred ms (S Engbert 2006, a review); an Erlang wait of this many exponential
#: stages on the fixations' time, CV 1 / sqrt(stages) = 0.71 (assumption; decision 047)
MICROSACCADE_INTERVAL_STAGES = 2
#: microsaccades have their own main sequence, faster for their size than 25 ms + 2.4 ms/deg
#: (Zuber, Stark & Cook 1965; Martinez-Conde et al. 2004: 6-30 ms): 12 ms + 10 ms/deg
MICROSACCADE_INTERCEPT_S = 0.012
MICROSACCADE_SLOPE_S_PER_DEG = 0.010
#: and are nearly symmetric, as small saccades are (the real recordings' 1-3 deg saccades
#: peak at 0.43 of their time, 16-25 deg ones at 0.31; Van Opstal & Van Gisbergen 1987): a
#: long tail would keep a small one under a velocity detector's threshold (decision 031)
MICROSACCADE_DECELERATION = 2.0
#: and are at least this large (about 10 arcmin; the literature reports them from 3-5
#: arcmin, but a velocity detector misses the smallest: on this drift, lambda = 6 missed a
#: third of those of 0.12-0.16 deg, decision 047); a smaller draw is drawn again (up to
#: MICROSACCADE_REDRAWS times)
MICROSACCADE_MIN_DEG = 0.16
MICROSACCADE_REDRAWS = 8
#: drift: a sum of Ornstein-Uhlenbeck processes (bounded random walks) of equal variance
#: with log-spaced time constants: a 1/f-like spectrum from ~0.05 to ~3 Hz without lines
DRIFT_TIME_CONSTANTS_S = (0.05, 0.2, 0.8, 3.2)
DRIFT_GRID_HZ = 100.0  # drift is generated on this grid and interpolated linearly
_DRIFT_BLOCK = 1000  # grid steps generated at once (bounded memory for long shots)
#: after a landing, the hold inside (or outside) the threshold fades in over this long, so
#: no sample steps instantly
LANDING_BLEND_S = 0.02
#: once landed, mutual gaze is held inside this share of the threshold, an aversion outside
FIXATION_HOLD, AVERSION_HOLD = 0.99, 1.01
#: and no sample is nearer the threshold than this share of it
SIDE_MARGIN = 1e-4
_CHUNK = 1 << 16


@dataclass(frozen=True)
class SynthOptions:
    """Every option that changes the motion; all are recorded in the gaze layer."""

    initial_state: str | None = None
    interocular_mm: float = 63.0
    reference_distance_m: float = 1.5
    yaw_limit_deg: float = 35.0
    pitch_up_limit_deg: float = 20.0
    pitch_down_limit_deg: float = 25.0
    drift_rms_deg: float = 0.1
    microsaccade_rate_hz: float = 1.5
    microsaccade_radius_deg: float = 0.25
    blink_nasal_deg: float = 0.75
    blink_down_deg: float = 1.5
    # stylisation: each layer of the motion scaled on its own (1 = as the model says)
    saccade_scale: float = 1.0  # the gaze shifts: every resting point's offset
    micro_scale: float = 1.0  # drift and microsaccades
    blink_scale: float = 1.0  # lid closure
    min_blinks: int = 0  # at least this many blinks start inside the shot
    # lids (docs/decisions/011): off keeps every earlier layer as it was
    lids: str = "off"  # "follow": write usdgaze:upperLid following pitch
    lid_pitch_gain: float = 1.0
    lid_closed_deg: float = 50.0
    gaze_blink_deg: float = 0.0  # > 0: gaze shifts larger than this trigger a blink
    # > 0: a post-saccadic glissade of up to this many degrees after each gaze shift
    # (docs/decisions/024; off by default)
    glissade_deg: float = 0.0

    def to_metadata(self) -> dict:
        """camelCase dictionary for the layer's ``options`` (:func:`usdgaze.provenance.
        record_options`: options added later are recorded only when switched on)."""
        from usdgaze.provenance import record_options

        return record_options(self)


# Post-saccadic glissade (Bahill, Clark & Stark 1975; Kapoula, Robinson & Hain 1986): the
# eye overshoots and settles in a damped wobble of a few tenths of a degree, 10-40 ms.
#: the wobble's frequency, its decay time and its whole length (tapered to zero at the end)
GLISSADE_HZ = 25.0
GLISSADE_DECAY_S = 0.012
GLISSADE_S = 0.06
GLISSADE_ONSET_S = 0.008
#: saccades of this size and larger get the whole glissade; smaller ones a share of it
GLISSADE_FULL_DEG = 10.0


def _glissade_raw(since_s: np.ndarray) -> np.ndarray:
    x = np.clip(np.asarray(since_s, dtype=float) / GLISSADE_S, 0.0, 1.0)
    t = x * GLISSADE_S
    # (1 - e^(-t / 8 ms)): it leaves the saccade's end at rest, so the velocity never steps
    return (np.sin(2.0 * np.pi * GLISSADE_HZ * t) * np.exp(-t / GLISSADE_DECAY_S)
            * (1.0 - x) ** 2 * -np.expm1(-t / GLISSADE_ONSET_S))


_GLISSADE_PEAK = float(_glissade_raw(np.linspace(0.0, GLISSADE_S, 6001)).max())


def glissade(since_s: np.ndarray) -> np.ndarray:
    """The glissade's shape after a saccade's end: an overshoot of 1 (its size) first, then
    a damped wobble back, 0 outside ``[0, GLISSADE_S)``; continuous with zero slope at its
    end, so nothing steps."""
    return _glissade_raw(since_s) / _GLISSADE_PEAK


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """Sorted distinct values (np.unique would pull in numpy.ma at start-up)."""
    values = np.sort(np.asarray(values, dtype=float))
    if values.size < 2:
        return values
    return values[np.concatenate([[True], values[1:] != values[:-1]])]


def saccade_duration_s(amplitude_deg: np.ndarray | float) -> np.ndarray:
    """Main-sequence duration, lengthened where needed to keep the peak velocity in range."""
    a = np.asarray(amplitude_deg, dtype=float)
    main = MAIN_SEQUENCE_INTERCEPT_S + MAIN_SEQUENCE_SLOPE_S_PER_DEG * a
    return np.maximum(main, PROFILE_PEAK_RATIO * a / PEAK_VELOCITY_LIMIT)


def saccade_profile(u: np.ndarray, b=PROFILE_DECELERATION) -> np.ndarray:
    """Fraction of the move done at normalised time u in [0, 1]: the integral of
    (b + 1) (b + 2) u (1 - u)^b (``b``: a number or one per ``u``; a gaze shift's
    :data:`PROFILE_DECELERATION`, a microsaccade's :data:`MICROSACCADE_DECELERATION`)."""
    r = 1.0 - np.clip(u, 0.0, 1.0)
    return 1.0 - (b + 2.0) * r ** (b + 1.0) + (b + 1.0) * r ** (b + 2.0)


def profile_velocity(u: np.ndarray) -> np.ndarray:
    """d :func:`saccade_profile` / du: the velocity over the mean velocity."""
    b = PROFILE_DECELERATION
    u = np.clip(u, 0.0, 1.0)
    return (b + 1.0) * (b + 2.0) * u * (1.0 - u) ** b


# Per-saccade variation (issue 15): real saccades scatter around the main sequence, their
# velocity profiles vary in skew, and their paths bend a little.
#: durations scatter by a factor exp(+-DURATION_SCATTER) around the main sequence
SACCADE_DURATION_SCATTER = 0.15
#: the profile runs on warped time u**skew: below 1 the peak comes earlier, above later
SACCADE_SKEW_RANGE = (0.7, 1.4)
#: paths bow sideways by up to this share of the amplitude (a sine bump; real ~0.06)
SACCADE_CURVATURE_MAX = 0.1
SHAPE_STREAM = "saccade.shape"
_SKEWS = np.linspace(SACCADE_SKEW_RANGE[0], SACCADE_SKEW_RANGE[1], 141)


@functools.lru_cache(maxsize=1)
def _peak_ratios() -> np.ndarray:
    """Peak over mean velocity of the profile on warped time, per skew of :data:`_SKEWS`
    (made on first use: start-up time matters to a per-shot command)."""
    u = np.linspace(1e-7, 1.0, 4001)[None, :]
    g = _SKEWS[:, None]
    w = u**g
    ratio = (profile_velocity(w) * g * u ** (g - 1.0)).max(axis=1)
    return ratio * 1.01  # a little above: the grid's maximum can miss the true peak


def shaped_move(position, target, available_s: float, u, micro: bool = False,
                peak_limit: float = PEAK_VELOCITY_LIMIT) -> tuple:
    """A saccade from ``position`` toward ``target`` with its own shape from three uniforms
    ``u``: (target, duration s, skew, bow). The target is pulled in when the move would
    not fit in ``available_s``; the peak velocity stays below ``peak_limit``, bow included.
    ``micro``: a microsaccade, on the microsaccades' own main sequence."""
    if micro:
        dx, dy = target[0] - position[0], target[1] - position[1]
        factor = math.exp(SACCADE_DURATION_SCATTER * (2.0 * float(u[1]) - 1.0))
        lo, hi = SACCADE_SKEW_RANGE
        duration = (MICROSACCADE_INTERCEPT_S + MICROSACCADE_SLOPE_S_PER_DEG * math.hypot(dx, dy))
        return target, duration * factor, lo * (hi / lo) ** float(u[0]), 0.0
    lo, hi = SACCADE_SKEW_RANGE
    skew = lo * (hi / lo) ** float(u[0])
    factor = math.exp(SACCADE_DURATION_SCATTER * (2.0 * float(u[1]) - 1.0))
    bow = SACCADE_CURVATURE_MAX * (2.0 * float(u[2]) - 1.0)
    ratio = float(np.interp(skew, _SKEWS, _peak_ratios())) * math.sqrt(1.0 + (math.pi * bow) ** 2)
    dx, dy = target[0] - position[0], target[1] - position[1]
    amplitude = math.hypot(dx, dy)
    by_main = (available_s / factor - MAIN_SEQUENCE_INTERCEPT_S) / MAIN_SEQUENCE_SLOPE_S_PER_DEG
    limit = max(0.0, min(by_main, available_s * peak_limit / ratio))
    if amplitude > limit > 0:
        k = limit / amplitude
        target = (position[0] + dx * k, position[1] + dy * k)
        amplitude = limit
    main = MAIN_SEQUENCE_INTERCEPT_S + MAIN_SEQUENCE_SLOPE_S_PER_DEG * amplitude
    return target, max(main * factor, ratio * amplitude / peak_limit), skew, bow


@dataclass(frozen=True)
class EyeCurves:
    """Curves sampled at ``time_s``; index 0 of the eye axis is the left eye."""

    time_s: np.ndarray
    yaw_deg: np.ndarray  # (2, N)
    pitch_deg: np.ndarray  # (2, N)
    blink: np.ndarray  # (N,)
    state: np.ndarray  # (N,) indices into STATES
    offset_deg: np.ndarray  # (2, N) cyclopean gaze offset (yaw, pitch) from the reference
    upper_lid_deg: np.ndarray | None = None  # (2, N) with options.lids == "follow"
    blink_eyes: np.ndarray | None = None  # (2, N) each lid's closure; ``blink`` is the left


class Motion:
    """A sampled timeline with its moves, ready to evaluate at any times."""

    def __init__(self, timeline: Timeline, streams: Streams, options: SynthOptions,
                 threshold_deg: float, relative: bool = False) -> None:
        self.timeline = timeline
        self.options = options
        #: a free-viewing model (fitted with ``--reference node``): each saccade moves the gaze
        #: from where it landed last, fixations hold there (decision 029)
        self.relative = relative
        self._build_drift(streams)  # the landings are placed clear of the threshold with it
        self._build_moves(streams, threshold_deg)
        self._blink_onsets = np.array([b.t_onset for b in timeline.blinks], dtype=float)
        self._blink_durations = np.array([b.lid_duration_s for b in timeline.blinks], dtype=float)
        self._blink_peaks = np.array([b.peak for b in timeline.blinks], dtype=float)
        self._blink_right = np.array([b.right for b in timeline.blinks], dtype=float).reshape(-1, 2)
        self._blink_moves = np.array([b.movement for b in timeline.blinks], dtype=float)
        self._seq_starts = np.array([s.t_start for s in timeline.sequences], dtype=float)
        self._seq_states = np.array([s.state for s in timeline.sequences], dtype=np.int8)

    # -- construction ---------------------------------------------------------------------

    def _resting_point(self, seq, threshold_deg: float, direction_deg: float | None = None,
                       *radius_deg: float) -> tuple[float, float]:
        x, y = self._model_resting_point(seq, threshold_deg, direction_deg, *radius_deg)
        s = self.options.saccade_scale
        return (x * s, y * s)

    def _model_resting_point(self, seq, threshold_deg: float, direction_deg: float | None = None,
                             *radius_deg: float) -> tuple[float, float]:
        if direction_deg is None:
            direction_deg = seq.direction_deg
        if seq.state == SACCADE:
            # an aversion's fixation rests at the sequence's distance, or its own (one
            # hopping outward, :func:`usdgaze.synth.timeline.inner_fixations`)
            r = radius_deg[0] if radius_deg else seq.magnitude_deg
            a = math.radians(direction_deg)
            return (r * math.cos(a), r * math.sin(a))
        # A fixation's sampled magnitude is its RMS distance from the reference: the resting
        # point sits where drift and microsaccades on top make up that RMS, and far enough
        # inside the threshold that the micro-movement never crosses it.
        o = self.options
        drift, radius = o.drift_rms_deg * o.micro_scale, o.microsaccade_radius_deg * o.micro_scale
        spread2 = drift**2 + 0.5 * radius**2
        r = math.sqrt(max(seq.magnitude_deg**2 - spread2, 0.0))
        if seq.fixations:  # fixations inside the sequence hop on the partner's face
            r = max(r, MIN_MUTUAL_RADIUS_DEG)
        r = min(r, max(threshold_deg - radius - 2 * drift, 0.0))
        a = math.radians(direction_deg)
        return (r * math.cos(a), r * math.sin(a))

    def _clear_of_the_threshold(self, state: int, rest, t: float, threshold_deg: float):
        """The landing point moved along its radius just enough that, with the drift at the
        landing time ``t`` on top, the gaze lands on the sequence's side of the hold
        radius: outside it for an aversion (one of 2.03 deg would otherwise land inside 2
        with drift), inside for mutual gaze. Then the hold needs no step at the landing. A
        target already on the other side (a move pulled in to fit a short window) stays."""
        x, y = rest
        a = x * x + y * y
        if self.relative or a == 0.0:
            return rest
        dx, dy = self._drift_at(t)
        s = self.options.saccade_scale
        want = (AVERSION_HOLD * (1 + SIDE_MARGIN) if state == SACCADE
                else FIXATION_HOLD * (1 - SIDE_MARGIN)) * threshold_deg * s
        r = math.hypot(x + dx, y + dy)
        if (r >= want) if state == SACCADE else (r <= want):
            return rest
        if (a < want * want) if state == SACCADE else (a > want * want):
            return rest  # pulled in by a window too short for the move: not the drift's doing
        # |k rest + drift| = want: the larger root (outward for an aversion; for mutual
        # gaze the largest k that is inside)
        b, c = 2.0 * (x * dx + y * dy), dx * dx + dy * dy - want * want
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return (0.0, 0.0) if state == FIXATION else rest
        k = max((-b + math.sqrt(disc)) / (2.0 * a), 0.0)
        return (x * k, y * k)

    def _build_moves(self, streams: Streams, threshold_deg: float) -> None:
        o = self.options
        self._quiet = _QuietSpans(self.timeline.blinks, o.blink_scale)
        self._blink_starts = [b.t_onset - SIDE_OFFSET_MAX_S for b in self.timeline.blinks]
        self._blink_limits = [self._blinked_limit(b) for b in self.timeline.blinks]
        micro_times = streams["microsaccade.time"]
        micro_points = streams["microsaccade.point"]
        onsets, durations, sources, targets, is_gaze = [], [], [], [], []
        shape = streams[SHAPE_STREAM]
        shapes: list[tuple[float, float]] = []  # (skew, bow) per move
        landed = []  # per sequence: when the saccade into it ends
        position = None
        micro_wait = None  # the microsaccade clock: (wait left, events waiting for free time)
        seqs = self.timeline.sequences
        for q, seq in enumerate(seqs):
            if self.relative and position is not None:
                position = self._free_viewing_move(q, position, micro_times, micro_points,
                                                   onsets, durations, sources, targets,
                                                   is_gaze, shape, shapes, landed)
                continue
            # one resting point per sequence (version-1 models), or its fixations
            windows = ([(seq.t_start, self._resting_point(seq, threshold_deg))]
                       if not seq.fixations else
                       [(t0, self._resting_point(seq, threshold_deg, a, *r))
                        for t0, a, *r in seq.fixations])
            for w, (start, rest) in enumerate(windows):
                end = windows[w + 1][0] if w + 1 < len(windows) else seq.t_end
                if position is None:
                    position = rest  # the shot opens with the gaze already there
                    move_end = start
                else:
                    rest, d, skew, bow = self._gaze_shift(position, rest, start, end - start,
                                                          shape.uniforms(3))
                    if w == 0:
                        rest = self._clear_of_the_threshold(seq.state, rest, start + d,
                                                            threshold_deg)
                    shapes.append((skew, bow))
                    onsets.append(start)
                    durations.append(d)
                    sources.append(position)
                    targets.append(rest)
                    is_gaze.append(True)
                    position = rest
                    move_end = start + d
                if w == 0:
                    landed.append(move_end)
                # microsaccades at the option's rate per second of fixation time (the
                # window after the move), placed in its free part (decision 030)
                if not seq.fixations:  # one resting point: the 0.1.0 margins, per sequence
                    position, _ = self._microsaccades(
                        position, rest, move_end + 0.15, end - 0.1, None, micro_times,
                        micro_points, onsets, durations, sources, targets, is_gaze, shape,
                        shapes, (move_end, end))
                else:  # fixations inside: one Poisson clock over all their free time
                    position, micro_wait = self._microsaccades(
                        position, rest, move_end + MICROSACCADE_REFRACTORY_S,
                        end - MICROSACCADE_END_MARGIN_S, micro_wait, micro_times,
                        micro_points, onsets, durations, sources, targets, is_gaze, shape,
                        shapes, (move_end, end))
        first = self._resting_point(self.timeline.sequences[0], threshold_deg,
                                    *self._first_direction())
        self._finish_moves(first, onsets, durations, sources, targets, is_gaze, landed,
                           threshold_deg)
        self._move_shapes = np.asarray(shapes, dtype=float).reshape(-1, 2)

    def _gaze_shift(self, position, target, start: float, available_s: float, u) -> tuple:
        """:func:`shaped_move` for a gaze shift at ``start``, under the peak limit of the
        blinks whose lids move while it runs (:meth:`_peak_limit`): a lower limit makes
        it longer, so it is found again for the longer shift until it holds."""
        limit = PEAK_VELOCITY_LIMIT
        for _ in range(8):
            move = shaped_move(position, target, available_s, u, peak_limit=limit)
            lower = self._peak_limit(start, start + move[1])
            if lower >= limit:
                return move
            limit = lower
        return shaped_move(position, target, available_s, u,
                           peak_limit=BLINKED_PEAK_FLOOR * PEAK_VELOCITY_LIMIT)

    def _peak_limit(self, start: float, end: float) -> float:
        """The cyclopean peak velocity a gaze shift over ``[start, end]`` may reach: below
        :data:`PEAK_VELOCITY_LIMIT`, and lower where a blink's lids move meanwhile
        (:meth:`_blinked_limit`, decision 047)."""
        blinks = self.timeline.blinks
        k = bisect.bisect_left(self._blink_starts, end)  # the blinks starting before ``end``
        limit = PEAK_VELOCITY_LIMIT
        while k > 0:
            k -= 1
            b = blinks[k]
            if b.t_onset + b.lid_duration_s + SIDE_OFFSET_MAX_S < start:
                if b.t_onset + 1.0 < start:  # no blink's lids move a second or more
                    break
                continue
            limit = min(limit, self._blink_limits[k])
        return limit

    def _blinked_limit(self, b) -> float:
        """The peak limit of a gaze shift while blink ``b``'s lids move: each eye adds the
        blink's nasal-down turn to the shift. Saccades with blinks are slower in people too
        (S Rottach et al. 1998)."""
        o = self.options
        if b.lid_duration_s <= 0.0 or o.blink_scale * b.movement == 0.0:
            return PEAK_VELOCITY_LIMIT  # lids that do not move turn no eye
        # the turn's fastest: the lids' closing (a raised cosine over CLOSING_FRACTION)
        closing = o.blink_scale * b.movement * math.pi / (
            2.0 * CLOSING_FRACTION * b.lid_duration_s)
        # (the down turn at its largest: the eye's pitch is the reference's plus the offset)
        turn = closing * math.hypot(o.blink_nasal_deg, o.blink_down_deg * MOVEMENT_GAZE_SCALE[1])
        # the down turn changes with the pitch (x (1 + pitch / MOVEMENT_PITCH_DEG)) as the
        # gaze moves: the eye's pitch speed is the shift's times 1 - down closure / 20,
        # inside [1 - down scale / 20, 1], no faster for a down turn of the defaults' sign
        gain = max(1.0, abs(1.0 - o.blink_down_deg * o.blink_scale * b.movement
                            / MOVEMENT_PITCH_DEG))
        return max((PEAK_VELOCITY_LIMIT - turn) / gain, BLINKED_PEAK_FLOOR * PEAK_VELOCITY_LIMIT)

    def _free_viewing_move(self, q: int, position, micro_times, micro_points, onsets,
                           durations, sources, targets, is_gaze, shape, shapes, landed):
        """Sequence ``q`` of a relative (free-viewing) timeline: a saccade sequence moves the
        gaze by its magnitude in its direction from where it is, kept inside
        :data:`FREE_VIEWING_RANGE_DEG` (a step that would leave it is mirrored back); a
        fixation sequence holds where the gaze is. Microsaccades as in a fixation."""
        seqs = self.timeline.sequences
        seq = seqs[q]
        nxt = next((s.t_start for s in seqs[q + 1:] if s.state == SACCADE),
                   max(seqs[-1].t_end, self.timeline.duration_s))
        move_end = seq.t_start
        if seq.state == SACCADE:
            a = math.radians(seq.direction_deg)
            m = seq.magnitude_deg * self.options.saccade_scale
            target = [position[0] + m * math.cos(a), position[1] + m * math.sin(a)]
            for k, bound in enumerate(FREE_VIEWING_RANGE_DEG):
                if abs(target[k]) > bound:  # mirrored at the edge of the viewed range
                    target[k] = math.copysign(2.0 * bound - abs(target[k]), target[k])
                    target[k] = max(-bound, min(bound, target[k]))
            target, d, skew, bow = self._gaze_shift(position, tuple(target), seq.t_start,
                                                    nxt - seq.t_start, shape.uniforms(3))
            shapes.append((skew, bow))
            onsets.append(seq.t_start)
            durations.append(d)
            sources.append(position)
            targets.append(target)
            is_gaze.append(True)
            position, move_end = target, seq.t_start + d
        landed.append(move_end)
        if seq.state == FIXATION or q + 1 == len(seqs) or seqs[q + 1].state != FIXATION:
            end = seq.t_end if seq.state == FIXATION else nxt
            # not before the last move (a saccade may run on into this sequence) has ended
            move_end = max(move_end, onsets[-1] + durations[-1] if onsets else move_end)
            position, _ = self._microsaccades(
                position, position, move_end + MICROSACCADE_REFRACTORY_S,
                end - MICROSACCADE_END_MARGIN_S, None, micro_times, micro_points, onsets,
                durations, sources, targets, is_gaze, shape, shapes, (move_end, end))
        return position

    def _first_direction(self) -> tuple:
        seq = self.timeline.sequences[0]
        return (seq.fixations[0][1],) if seq.fixations else ()

    def _microsaccades(self, position, rest, start: float, end: float, clock, micro_times,
                       micro_points, onsets, durations, sources, targets, is_gaze, shape,
                       shapes, window: tuple[float, float]):
        """Microsaccades around ``rest`` in the free part ``[start, end]`` of the fixation
        ``window``, at the option's rate per second of fixation time (decision 030): a
        Poisson process on the fixations' time (``clock``: the wait left, in seconds of
        fixation time, and how many events wait for free time; None: draw afresh), each
        event placed at the same share of the free part; one that finds no free time (a
        short fixation, or the refractory period of the one before) waits for the next
        free time. Fixation time and free time leave out the blinks' quiet spans
        (:data:`MICROSACCADE_BLINK_QUIET_S`, decision 047). Returns (position, clock)."""
        o = self.options
        if o.microsaccade_rate_hz <= 0:
            return position, clock
        quiet = self._quiet
        fixation_s = quiet.open_s(*window)
        wait, pending = (None, 0) if clock is None else clock
        if wait is None:  # the clock starts in its steady state (decision 047)
            wait = _micro_wait(micro_times, o.microsaccade_rate_hz, first=True)
        shares = []
        used = 0.0
        while used + wait < fixation_s:
            used += wait
            shares.append(used / fixation_s)
            wait = _micro_wait(micro_times, o.microsaccade_rate_hz)
        wait -= max(0.0, fixation_s - used)
        free = quiet.open_s(start, end) if end > start else 0.0
        times = [start] * pending + [quiet.at_share(start, end, u) for u in shares]
        pending = 0
        t_free = start
        for t in times:
            t = quiet.open_from(max(t, t_free))
            if free <= 0 or t > end:
                pending += 1
                continue
            point = self._micro_point(position, rest, micro_points)
            point, duration, skew, bow = shaped_move(position, point, math.inf,
                                                     shape.uniforms(3), micro=True)
            shapes.append((skew, bow))
            onsets.append(t)
            durations.append(duration)
            sources.append(position)
            targets.append(point)
            # refractory period: the next microsaccade starts after this one ends
            t_free = t + duration + MICROSACCADE_REFRACTORY_S
            is_gaze.append(False)
            position = point
        return position, (wait, pending)

    def _micro_point(self, position, rest, micro_points) -> tuple[float, float]:
        """A new point inside a disc around the resting point (sqrt: uniform area), at
        least MICROSACCADE_MIN_DEG from where the eye is (redrawn a few times)."""
        o = self.options
        for _ in range(MICROSACCADE_REDRAWS):
            radius = (o.microsaccade_radius_deg * o.micro_scale
                      * math.sqrt(micro_points.uniform()))
            angle = 2.0 * math.pi * micro_points.uniform()
            point = (rest[0] + radius * math.cos(angle), rest[1] + radius * math.sin(angle))
            if math.hypot(point[0] - position[0], point[1] - position[1]) >= \
                    MICROSACCADE_MIN_DEG * o.micro_scale:
                break
        return point

    def _finish_moves(self, first, onsets, durations, sources, targets, is_gaze, landed,
                      threshold_deg: float) -> None:
        o = self.options
        self._start = np.asarray(first, dtype=float)
        self._move_onsets = np.asarray(onsets, dtype=float)
        self._move_durations = np.asarray(durations, dtype=float)
        self._move_sources = np.asarray(sources, dtype=float).reshape(-1, 2)
        self._move_targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        self._move_is_gaze = np.asarray(is_gaze, dtype=bool)
        self._landed = np.asarray(landed, dtype=float)
        # Drift peaks can reach a few times its RMS: once landed, a fixation is held strictly
        # inside the threshold that defines it, and an aversion strictly outside it (an
        # aversion of 2.1 deg with drift on top would otherwise dip back across 2 deg and
        # read as a fixation: the state the model chose must be the state one measures).
        # (the threshold scales with the gaze shifts when they are stylised)
        self._fixation_radius = FIXATION_HOLD * threshold_deg * o.saccade_scale
        self._aversion_radius = AVERSION_HOLD * threshold_deg * o.saccade_scale
        threshold = threshold_deg * o.saccade_scale
        self._side = (threshold * (1 - SIDE_MARGIN), threshold * (1 + SIDE_MARGIN))
        if self.relative:  # free viewing: no partner to hold near or away from
            self._fixation_radius, self._aversion_radius = math.inf, 0.0

    def _build_drift(self, streams: Streams) -> None:
        """Drift on a grid over the timeline: per axis, a sum of OU processes (exact AR(1)
        steps) started in their stationary state; ``drift_rms_deg`` is the 2-D RMS."""
        s = streams["drift"]
        rms = self.options.drift_rms_deg * self.options.micro_scale
        end = max(self.timeline.duration_s, max((q.t_end for q in self.timeline.sequences),
                                                default=0.0))
        n = int(math.ceil(end * DRIFT_GRID_HZ)) + 2
        self._drift_grid = np.zeros((2, n), dtype=np.float32)
        if rms == 0.0:
            return
        dt = 1.0 / DRIFT_GRID_HZ
        tau = np.repeat(np.asarray(DRIFT_TIME_CONSTANTS_S), 2)  # (yaw, pitch) per constant
        a = np.exp(-dt / tau)[:, None]
        sigma = rms / math.sqrt(2.0 * len(DRIFT_TIME_CONSTANTS_S))  # per axis, per process
        state = s.normals(tau.size) * sigma
        steps = np.arange(1, _DRIFT_BLOCK + 1)
        for b in range(0, n, _DRIFT_BLOCK):
            m = min(_DRIFT_BLOCK, n - b)
            w = s.normals(tau.size * m).reshape(tau.size, m) * (sigma * np.sqrt(1.0 - a * a))
            # x_i = a^i (x_0 + sum_{j<=i} a^-j w_j), exact and O(m); a^-m stays finite
            pw = a ** steps[None, :m]
            x = pw * (state[:, None] + np.cumsum(w / pw, axis=1))
            state = x[:, -1]
            self._drift_grid[0, b:b + m] = x[0::2].sum(axis=0)
            self._drift_grid[1, b:b + m] = x[1::2].sum(axis=0)

    def _drift_at(self, t: float) -> tuple[float, float]:
        """Drift at one time, as :meth:`drift` gives it (without converting the grid)."""
        i = t * DRIFT_GRID_HZ
        k = min(max(int(math.floor(i)), 0), self._drift_grid.shape[1] - 2)
        f = min(max(i - k, 0.0), 1.0)
        g = self._drift_grid
        return (float(g[0, k]) * (1.0 - f) + float(g[0, k + 1]) * f,
                float(g[1, k]) * (1.0 - f) + float(g[1, k + 1]) * f)

    def drift(self, t: np.ndarray) -> np.ndarray:
        """Drift (yaw, pitch) at times ``t``, shape (2, N)."""
        t = np.asarray(t, dtype=float)
        i = t * DRIFT_GRID_HZ
        k = np.clip(np.floor(i).astype(np.int64), 0, self._drift_grid.shape[1] - 2)
        f = np.clip(i - k, 0.0, 1.0)
        g = self._drift_grid.astype(float)
        return g[:, k] * (1.0 - f) + g[:, k + 1] * f

    # -- queries ---------------------------------------------------------------------------

    def saccades(self) -> list[tuple[float, float, float]]:
        """(onset s, duration s, amplitude deg) of each gaze-shifting saccade."""
        sel = self._move_is_gaze
        amp = np.hypot(*(self._move_targets[sel] - self._move_sources[sel]).T)
        return list(zip(self._move_onsets[sel].tolist(), self._move_durations[sel].tolist(),
                        amp.tolist()))

    def event_times(self) -> np.ndarray:
        """Times a sampler must not miss: saccade and microsaccade onsets and ends, blink
        onset, full closure and end."""
        # every move: gaze saccades and microsaccades (a 0.5 deg jump inside one frame
        # would otherwise be smoothed over the frame)
        on = self._move_onsets
        parts = [on, on + self._move_durations]
        # inside a gaze shift, samples on its rise, peak and fall: a DCC plays straight lines
        # between samples, and the two or three a saccade would otherwise hold play a 4 deg
        # saccade near its mean speed (162-173 deg/s as played against the curve's ~200)
        amp = np.hypot(*(self._move_targets - self._move_sources).T) if on.size else on
        shift = amp >= INNER_SAMPLES_MIN_DEG
        parts += [on[shift] + f * self._move_durations[shift] for f in INNER_SAMPLE_FRACTIONS]
        for onsets in (self._blink_onsets, self._blink_onsets + self._blink_right[:, 0]):
            parts += [onsets, onsets + BLINK_CLOSING_FRACTION * self._blink_durations,
                      onsets + self._blink_durations]
        return sorted_unique(np.concatenate(parts))

    def offset(self, t: np.ndarray) -> np.ndarray:
        """Cyclopean gaze offset (yaw, pitch) from the reference, shape (2, N)."""
        t = np.asarray(t, dtype=float)
        out = np.empty((2, t.size))
        for a in range(0, t.size, _CHUNK):
            out[:, a : a + _CHUNK] = self._offset_chunk(t[a : a + _CHUNK])
        return out

    def _offset_chunk(self, t: np.ndarray) -> np.ndarray:
        pos = self._free_offset(t)
        k = np.clip(np.searchsorted(self._seq_starts, t, side="right") - 1, 0, None)
        factor = self._hold_factor(t, pos, k)
        # A hold ends with its sequence: where it held the gaze in at the end (a drift peak
        # and a microsaccade outward), let go over LANDING_BLEND_S from the next one's
        # start, not at once (a 0.075 deg step at 10 kHz did)
        since_start = t - self._seq_starts[k]
        # (a sequence whose gaze shift ran to its end never held)
        release = ((k > 0) & (since_start < LANDING_BLEND_S)
                   & (self._landed[np.maximum(k - 1, 0)] < self._seq_starts[k]))
        if release.any():
            prev, t0 = k[release] - 1, self._seq_starts[k[release]]
            held = self._hold_factor(t0, self._free_offset(t0), prev)
            factor[release] *= 1.0 + (held - 1.0) * (1.0 - since_start[release] / LANDING_BLEND_S)
        return pos * factor

    def _free_offset(self, t: np.ndarray) -> np.ndarray:
        """The moves' paths plus drift at ``t``, before any hold."""
        pos = np.repeat(self._start[:, None], t.size, axis=1)
        if self._move_onsets.size:
            idx = np.searchsorted(self._move_onsets, t, side="right") - 1
            moving = idx >= 0
            i = idx[moving]
            dur = self._move_durations[i]
            u = np.where(dur > 0, (t[moving] - self._move_onsets[i]) / np.where(dur > 0, dur, 1), 1)
            skew, bow = self._move_shapes[i, 0], self._move_shapes[i, 1]
            b = np.where(self._move_is_gaze[i], PROFILE_DECELERATION, MICROSACCADE_DECELERATION)
            frac = saccade_profile(np.clip(u, 0.0, 1.0) ** skew, b)
            src, dst = self._move_sources[i], self._move_targets[i]
            d = dst - src
            side = np.stack([-d[:, 1], d[:, 0]], axis=1)  # the path bows sideways
            path = src + d * frac[:, None] + side * (bow * np.sin(np.pi * frac))[:, None]
            if self.options.glissade_deg > 0.0:
                # after a gaze shift ends: a wobble along its direction
                since = t[moving] - self._move_onsets[i] - dur
                amp = np.hypot(d[:, 0], d[:, 1])
                size = (self.options.glissade_deg * np.minimum(1.0, amp / GLISSADE_FULL_DEG)
                        * self._move_is_gaze[i] * glissade(since))
                path = path + d / np.maximum(amp, 1e-12)[:, None] * size[:, None]
            pos[:, moving] = path.T
        return pos + self.drift(t)

    def _hold_factor(self, t: np.ndarray, pos: np.ndarray, k: np.ndarray) -> np.ndarray:
        """The radial factor that holds ``pos`` (at ``t``, in sequence ``k``) on its
        sequence's side once landed: the holds fade in after a landing (no instant step)."""
        factor = np.ones(t.size)
        since = t - self._landed[k]
        landed = since >= 0.0
        fade = np.clip(since / LANDING_BLEND_S, 0.0, 1.0)  # no instant step at a landing
        r = np.hypot(pos[0], pos[1])
        hold = (self._seq_states[k] == FIXATION) & landed
        if hold.any():
            scale = np.minimum(1.0, self._fixation_radius / np.maximum(r[hold], 1e-12))
            factor[hold] = 1.0 + (scale - 1.0) * fade[hold]
        away = (self._seq_states[k] == SACCADE) & landed
        if away.any():
            scale = np.maximum(1.0, self._aversion_radius / np.maximum(r[away], 1e-12))
            factor[away] = 1.0 + (scale - 1.0) * fade[away]
        if not self.relative and landed.any():
            # strictly on the sequence's side once landed (continuous: every first landing
            # is already there, :meth:`_clear_of_the_threshold`)
            r = r * factor
            out = (self._seq_states[k] == SACCADE) & landed & (r < self._side[1])
            factor[out] *= self._side[1] / np.maximum(r[out], 1e-12)
            inside = (self._seq_states[k] == FIXATION) & landed & (r > self._side[0])
            factor[inside] *= self._side[0] / r[inside]
        return factor

    def blink_eyes(self, t: np.ndarray) -> np.ndarray:
        """Both lids' closure (left, right), shape (2, N): the right lid a few ms off the
        left, shutting with it in a complete blink and closing a little less or more in an
        incomplete one (:mod:`usdgaze.synth.blink`)."""
        t = np.asarray(t, dtype=float)
        left = self.blink(t)
        if not self._blink_onsets.size:
            return np.stack([left, left])
        shift, factor = self._blink_right[:, 0], self._blink_right[:, 1]
        onsets = self._blink_onsets + shift
        idx = np.searchsorted(onsets, t, side="right") - 1
        valid = idx >= 0
        i = np.where(valid, idx, 0)
        u = (t - onsets[i]) / self._blink_durations[i]
        right = np.where(valid, blink_waveform(u, right_peak(self._blink_peaks[i], factor[i])), 0.0)
        if self.options.blink_scale != 1.0:
            right = right * self.options.blink_scale
        return np.stack([left, right])

    def blink_movement(self, t: np.ndarray) -> np.ndarray:
        """The eye-movement factor of the blink running at each time (1 between blinks)."""
        t = np.asarray(t, dtype=float)
        if not self._blink_onsets.size:
            return np.ones(t.size)
        idx = np.searchsorted(self._blink_onsets, t, side="right") - 1
        return np.where(idx >= 0, self._blink_moves[np.clip(idx, 0, None)], 1.0)

    def blink(self, t: np.ndarray) -> np.ndarray:
        """The left lid's closure (the reference lid: state, tracker loss), shape (N,)."""
        t = np.asarray(t, dtype=float)
        if not self._blink_onsets.size:
            return np.zeros(t.size)
        idx = np.searchsorted(self._blink_onsets, t, side="right") - 1
        valid = idx >= 0
        i = np.where(valid, idx, 0)
        u = (t - self._blink_onsets[i]) / self._blink_durations[i]
        closure = np.where(valid, blink_waveform(u, self._blink_peaks[i]), 0.0)
        return closure * self.options.blink_scale if self.options.blink_scale != 1.0 else closure

    def state(self, t: np.ndarray, blink: np.ndarray) -> np.ndarray:
        idx = np.clip(np.searchsorted(self._seq_starts, t, side="right") - 1, 0, None)
        return np.where(blink > 0.0, BLINK, self._seq_states[idx]).astype(np.int8)

    def set_blinks(self, blinks) -> None:
        """Replace the timeline's blinks (gaze-evoked blinks, :mod:`usdgaze.synth.lids`)."""
        self.timeline = replace(self.timeline, blinks=list(blinks))
        self._blink_onsets = np.array([b.t_onset for b in blinks], dtype=float)
        self._blink_durations = np.array([b.lid_duration_s for b in blinks], dtype=float)
        self._blink_peaks = np.array([b.peak for b in blinks], dtype=float)
        self._blink_right = np.array([b.right for b in blinks], dtype=float).reshape(-1, 2)
        self._blink_moves = np.array([b.movement for b in blinks], dtype=float)

    def evaluate(self, t: np.ndarray, reference=None) -> EyeCurves:
        """Both eyes' final head-space angles, the lids and the state at times ``t`` (s).

        ``reference`` (a :class:`usdgaze.synth.reference.ReferenceTrack` sampled at ``t``)
        replaces the fixed reference straight ahead at ``reference_distance_m``."""
        from usdgaze.synth import lids

        t = np.asarray(t, dtype=float)
        o = self.options
        offset = self.offset(t)
        lids_closure = self.blink_eyes(t)
        blink = lids_closure[0]
        if reference is None:
            yaw, pitch = vergence_angles(offset[0], offset[1], o.interocular_mm * 1e-3,
                                         o.reference_distance_m)
        else:
            yaw, pitch = reference.eye_angles(offset)
        # Nasal-down turn while the lid closes: the nose is toward -yaw for the left eye
        # (which sits at +X, the character's left) and toward +yaw for the right eye. Its
        # size varies per blink and, the down turn, with where the eye looks (blink.py).
        move = lids_closure * self.blink_movement(t)
        yaw = yaw + np.array([[-o.blink_nasal_deg], [o.blink_nasal_deg]]) * move
        pitch = pitch - o.blink_down_deg * move * movement_gaze_scale(pitch)
        yaw = both_eyes_limited(yaw, -o.yaw_limit_deg, o.yaw_limit_deg)
        pitch = both_eyes_limited(pitch, -o.pitch_down_limit_deg, o.pitch_up_limit_deg)
        upper = lids.upper_lid(pitch, lids_closure, o) if o.lids == "follow" else None
        return EyeCurves(t, yaw, pitch, blink, self.state(t, lids_closure.max(axis=0)), offset,
                         upper, lids_closure)


#: the oculomotor range saturates smoothly over this last stretch before each limit
SOFT_LIMIT_KNEE_DEG = 5.0
#: the saturation approaches the limit to this share of the knee, never reaching it
_SOFT_LIMIT_REACH = 0.98


def soft_limit(angle: np.ndarray, low, high) -> np.ndarray:
    """Angles inside ``(low, high)`` (numbers, or arrays broadcasting with ``angle``):
    unchanged up to :data:`SOFT_LIMIT_KNEE_DEG` before a limit, then an exponential
    saturation, continuous with continuous slope, that stays ``0.02 x knee`` inside it (an
    eye does not stop dead at its range, and no sample sits exactly on a limit)."""
    knee = np.minimum(SOFT_LIMIT_KNEE_DEG, 0.25 * (np.asarray(high) - np.asarray(low)))
    a = np.asarray(angle, dtype=float)
    hi_k, lo_k = high - knee, low + knee
    with np.errstate(over="ignore"):
        up = hi_k + _SOFT_LIMIT_REACH * knee * -np.expm1(-(a - hi_k) / (_SOFT_LIMIT_REACH * knee))
        down = lo_k - _SOFT_LIMIT_REACH * knee * -np.expm1((a - lo_k) / (_SOFT_LIMIT_REACH * knee))
    return np.where(a > hi_k, up, np.where(a < lo_k, down, a))


def both_eyes_limited(angles: np.ndarray, low: float, high: float) -> np.ndarray:
    """Both eyes' angles (shape (2, N)) inside ``(low, high)`` by one saturation of their
    mean, each eye keeping its difference from it: the eyes keep converging on the partner's
    distance near the range's ends (limited one by one, they turned parallel there; the
    range for the mean narrows by the larger difference, so neither eye reaches a limit).
    The mean is circular (two eyes either side of 180 deg average near 180, not 0); a
    difference wider than a quarter of the range (no real vergence) narrows it by only that
    much, and an eye still outside is limited on its own."""
    angles = np.asarray(angles, dtype=float)
    rad = np.radians(angles)
    mean = np.degrees(np.arctan2(np.sin(rad).sum(axis=0), np.cos(rad).sum(axis=0)))
    diff = (angles - mean + 180.0) % 360.0 - 180.0
    margin = np.minimum(np.abs(diff).max(axis=0), 0.25 * (high - low))
    limited = soft_limit(mean, low + margin, high - margin)
    out = limited + diff
    inside = (out > low) & (out < high)
    out = np.where(inside, out, soft_limit(out, low, high))
    # untouched where the mean is well inside and so is each eye
    return np.where((limited == mean) & (angles > low) & (angles < high), angles, out)


def vergence_angles(offset_yaw_deg: np.ndarray, offset_pitch_deg: np.ndarray,
                    interocular_m: float, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Each eye's yaw and pitch (degrees, shape (2, N)) looking at the point the cyclopean
    gaze, turned by the offset, meets at ``distance_m``; the left eye sits at +X."""
    y = np.radians(offset_yaw_deg)
    p = np.radians(offset_pitch_deg)
    target = distance_m * np.stack([np.sin(y) * np.cos(p), np.sin(p), np.cos(y) * np.cos(p)])
    eyes_x = np.array([0.5 * interocular_m, -0.5 * interocular_m])
    vx = target[0][None, :] - eyes_x[:, None]
    vy = np.broadcast_to(target[1], vx.shape)
    vz = np.broadcast_to(target[2], vx.shape)
    yaw = np.degrees(np.arctan2(vx, vz))
    pitch = np.degrees(np.arctan2(vy, np.hypot(vx, vz)))
    return yaw, pitch


#: the range a free-viewing gaze wanders in (yaw, pitch: half widths, deg): a scene on a
#: screen or in front of the viewer (an assumption inside the oculomotor range)
FREE_VIEWING_RANGE_DEG = (20.0, 14.0)


def is_free_viewing(model) -> bool:
    """A model fitted with ``--reference node`` (each sequence measured from the one before,
    not from a partner) and without fixation-level tables: it generates a gaze that moves
    from where it landed (decision 029)."""
    first = model.at(0.0) if hasattr(model, "at") else model
    models = getattr(model, "models", [first])
    return all(m.fixation_level is None
               and (m.provenance or {}).get("analysis", {}).get("reference") == "node"
               for m in models)


def _micro_wait(stream, rate_hz: float, first: bool = False) -> float:
    """Fixation time to the next microsaccade: an Erlang wait of
    :data:`MICROSACCADE_INTERVAL_STAGES` exponential stages, ``rate_hz`` on average;
    ``first``: the wait from a random moment (a uniform number of the stages left, the
    renewal process's steady state)."""
    k = MICROSACCADE_INTERVAL_STAGES
    stages = min(int(stream.uniform() * k), k - 1) + 1 if first else k
    return -sum(math.log1p(-u) for u in stream.uniforms(stages)) / (k * rate_hz)


class _QuietSpans:
    """The blinks' quiet spans, merged: each blink's lost pupil (:func:`occluded_span`,
    either lid's) widened by :data:`MICROSACCADE_BLINK_QUIET_S`; no microsaccade starts
    inside one, and the microsaccades' clock does not run there (decision 047)."""

    def __init__(self, blinks, scale: float = 1.0) -> None:
        spans = []
        for b in blinks:
            shift, factor = b.right
            for onset, peak in ((b.t_onset, b.peak),  # either lid (:meth:`Motion.blink_eyes`)
                                (b.t_onset + shift, float(right_peak(b.peak, factor)))):
                # the lids as written: ``blink_scale`` on the closure (0: no blink at all)
                if peak * scale <= 0.0 or b.lid_duration_s <= 0.0:
                    continue
                lost = occluded_span(b.lid_duration_s, peak * scale)
                if lost is not None:
                    spans.append((onset + lost[0] - MICROSACCADE_BLINK_QUIET_S,
                                  onset + lost[1] + MICROSACCADE_BLINK_QUIET_S))
        merged: list[list[float]] = []
        for a, b in sorted(spans):
            if merged and a <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        self.starts = [a for a, _ in merged]
        self.ends = [b for _, b in merged]
        #: quiet time before each span's start
        self._before = [0.0]
        for a, b in merged:
            self._before.append(self._before[-1] + (b - a))

    def _quiet_until(self, t: float) -> float:
        """Quiet time in (-inf, t]."""
        k = bisect.bisect_right(self.starts, t)  # spans starting at or before t
        if k == 0:
            return 0.0
        return self._before[k - 1] + min(t, self.ends[k - 1]) - self.starts[k - 1]

    def open_s(self, a: float, b: float) -> float:
        """Seconds of [a, b] outside every quiet span."""
        return (b - a) - (self._quiet_until(b) - self._quiet_until(a))

    def open_from(self, t: float) -> float:
        """``t``, or the end of the quiet span it falls in."""
        k = bisect.bisect_right(self.starts, t)
        return self.ends[k - 1] if k and t < self.ends[k - 1] else t

    def at_share(self, a: float, b: float, share: float) -> float:
        """The time in [a, b] with ``share`` of the interval's open time before it."""
        want = share * self.open_s(a, b)
        t = self.open_from(a)
        k = bisect.bisect_right(self.starts, t)  # the spans after t
        while k < len(self.starts) and self.starts[k] < b:
            if want <= self.starts[k] - t:
                break
            want -= self.starts[k] - t
            t, k = self.ends[k], k + 1
        return min(t + want, b)


def synthesize(model, duration_s: float, streams: Streams,
               options: SynthOptions = SynthOptions(), shot_s: float | None = None) -> Motion:
    """Sample a timeline from ``model`` (or a model schedule) and prepare its motion;
    ``shot_s`` is the part that will be shown (where ``min_blinks`` counts)."""
    timeline = sample_timeline(model, duration_s, streams, options.initial_state,
                               options.min_blinks, shot_s)
    relative = is_free_viewing(model)
    motion = Motion(timeline, streams, options, model.threshold_deg, relative)
    if options.gaze_blink_deg > 0:
        from usdgaze.synth.lids import add_gaze_evoked_blinks

        start = model.at(0.0) if hasattr(model, "at") else model
        if add_gaze_evoked_blinks(motion, start, streams):
            # the moves again around the blinks kept: microsaccades keep clear of the evoked
            # ones and the shifts they come with get the blinked peak limit (decision 047).
            # The moves' streams (drift, saccade.shape, microsaccade.*) are their own, so
            # fresh ones draw the same numbers; the shifts' onsets are the timeline's.
            fresh = Streams(streams.seed, streams.shot, streams.character)
            motion = Motion(motion.timeline, fresh, options, model.threshold_deg, relative)
    return motion


__all__ = ["EyeCurves", "Motion", "SynthOptions", "STATES", "FIXATION", "synthesize",
           "saccade_duration_s", "vergence_angles", "both_eyes_limited"]

