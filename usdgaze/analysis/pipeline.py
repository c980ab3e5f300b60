"""Recording -> nodes -> states -> sequences -> element values (the paper's analysis).

* The recording is resampled to the node rate (default 60 Hz) and cut into nodes of 6
  samples (100 ms); a node's gaze is the mean of its valid samples, and it is a blink node
  when at least half of them are invalid.
* θ, eq. (1) of the paper, is the angle between the reference gaze vector and the node's
  gaze vector; the reference is a fixed point (the partner's eyes), the recording's median
  gaze, or the previous node (free viewing).
* θ ≥ threshold (2°) is a saccade node, below it a fixation node; runs of one state merge
  into a sequence, which carries its element values (docs/method.md sec. 2).
* Where the tracker rate allows (≥ 200 Hz), edges are refined at sample level
  (``usdgaze.analysis.events``), so events are timed better than one node.

Angles: recordings hold ``x`` + toward the subject's right; here gaze becomes yaw (+ toward
the subject's left) and pitch (+ up), the convention of the models and the USD layers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdgaze.errors import InputError, shown
from usdgaze.io.recording import Recording
from usdgaze.model.markov import BLINK, FIXATION, SACCADE, STATES

REFERENCES = ("fixed", "median", "node")
DETECTORS = ("pso", "ek2003")  # as usdgaze.analysis.events.DETECTORS
REFINE_MIN_RATE_HZ = 200.0
MAX_RESAMPLED = 20_000_000  # node-rate samples of one recording (a day at 60 Hz is 5.2 M)
MAX_NODE_RATE_HZ = 10_000.0
MAX_THRESHOLD_DEG = 90.0


@dataclass(frozen=True)
class AnalysisOptions:
    node_rate_hz: float = 60.0
    node_ms: float = 100.0
    reference: str = "median"
    reference_point: tuple[float, float] = (0.0, 0.0)  # (x, y) degrees, recording convention
    threshold_deg: float = 2.0
    blink_invalid_share: float = 0.5
    refine: bool = True
    # Sample-level detector (usdgaze.analysis.events): "pso" places edges where coders do;
    # "ek2003" is the original one, which the built-in models were fitted with.
    detector: str = "pso"

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise InputError(f"'{shown(self.reference)}' is not one of {', '.join(REFERENCES)}",
                             field="reference")
        if self.detector not in DETECTORS:
            raise InputError(f"'{shown(self.detector)}' is not one of {', '.join(DETECTORS)}",
                             field="detector")
        for name, option, most in (("node_rate_hz", "node_rate", MAX_NODE_RATE_HZ),
                                   ("node_ms", "node_ms", 10_000.0),
                                   ("threshold_deg", "threshold_deg", MAX_THRESHOLD_DEG)):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError("must be a positive number", field=option)
            if value > most:
                raise InputError(f"{value:.6g} is more than {most:g}, beyond any recording",
                                 field=option)
        if not 0 < self.blink_invalid_share <= 1:
            raise InputError("must be in (0, 1]", field="blink_share")
        if self.samples_per_node < 1:
            raise InputError("a node must hold at least one resampled sample", field="node_ms")

    @property
    def samples_per_node(self) -> int:
        return int(round(self.node_ms / 1000.0 * self.node_rate_hz))

    @property
    def node_s(self) -> float:
        return self.samples_per_node / self.node_rate_hz


@dataclass(frozen=True)
class Nodes:
    t_start: np.ndarray
    t_end: np.ndarray
    yaw: np.ndarray  # node gaze, degrees (NaN for blink nodes)
    pitch: np.ndarray
    theta_deg: np.ndarray  # displacement from the reference (NaN for blink nodes)
    state: np.ndarray  # int8 indices into STATES


@dataclass(frozen=True)
class Sequence:
    """One merged run of one state with its element values."""

    state: int
    t_start: float
    t_end: float
    magnitude_deg: float = math.nan
    direction_deg: float = math.nan
    interval_s: float = math.nan  # blinks: onset since the previous blink's onset
    # blinks with their lid phases (detector "pso"): the part the tracker lost, the time the
    # lid covers the pupil, which is the model's blink duration (decision 006)
    covered_s: float = math.nan

    @property
    def duration_s(self) -> float:
        return self.t_end - self.t_start

    @property
    def blink_duration_s(self) -> float:
        """A blink's duration as models count it: the time the pupil was covered."""
        return self.covered_s if math.isfinite(self.covered_s) else self.duration_s

    @property
    def state_name(self) -> str:
        return STATES[self.state]


@dataclass(frozen=True)
class Analysis:
    recording: Recording
    options: AnalysisOptions
    nodes: Nodes
    sequences: list[Sequence]
    reference_yaw_pitch: tuple[float, float] | None = None
    refined: bool = False
    extra: dict = field(default_factory=dict)


# --- angles -------------------------------------------------------------------------------------


def to_yaw_pitch(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Recording angles (x + right) -> yaw (+ subject's left), pitch (+ up)."""
    return -np.asarray(x, dtype=float), np.asarray(y, dtype=float)


def unit_vectors(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    y, p = np.radians(yaw), np.radians(pitch)
    return np.stack([np.sin(y) * np.cos(p), np.sin(p), np.cos(y) * np.cos(p)], axis=-1)


def theta_deg(yaw, pitch, ref_yaw, ref_pitch) -> np.ndarray:
    """Eq. (1): the angle between gaze and reference vectors, in degrees.

    Computed from the chord between the two unit vectors (2 asin(|a - b| / 2)), which keeps
    full precision for the small angles that matter here.
    """
    y1, p1 = np.radians(yaw), np.radians(pitch)
    y2, p2 = np.radians(ref_yaw), np.radians(ref_pitch)
    c1, c2 = np.cos(p1), np.cos(p2)
    dx = np.sin(y1) * c1 - np.sin(y2) * c2
    dy = np.sin(p1) - np.sin(p2)
    dz = np.cos(y1) * c1 - np.cos(y2) * c2
    chord = np.sqrt(dx * dx + dy * dy + dz * dz)
    return np.degrees(2.0 * np.arcsin(np.minimum(chord * 0.5, 1.0)))


def _median(values: np.ndarray) -> float:
    """Median of a short array (np.median costs tens of microseconds per call)."""
    v = sorted(values.tolist())
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def direction_deg(d_yaw: float, d_pitch: float) -> float:
    """0 deg = toward the subject's left, 90 deg = up (docs/method.md sec. 2)."""
    return math.degrees(math.atan2(d_pitch, d_yaw)) % 360.0


# --- resampling and nodes -----------------------------------------------------------------------


def resample(rec: Recording, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, yaw, pitch, valid) at ``rate_hz``: bin means of faster trackers, nearest-sample
    interpolation of slower ones."""
    t0 = rec.t[0]
    n = int(math.floor(rec.duration_s * rate_hz + 1e-9)) + 1
    if n > MAX_RESAMPLED:  # bounded before allocating: a gap is never materialised past this
        raise InputError(f"{rec.name}: {rec.duration_s:.6g} s at {rate_hz:g} Hz is {n} resampled "
                         f"samples, more than analysis holds ({MAX_RESAMPLED})")
    centres = t0 + (np.arange(n) + 0.5) / rate_hz
    if rec.rate_hz >= rate_hz * 0.999:
        k = rec.t - t0
        k *= rate_hz
        k += 1e-9
        k = k.astype(np.intp)
        np.minimum(k, n - 1, out=k)
        total = np.bincount(k, minlength=n).astype(float)
        v = rec.valid
        good = np.bincount(k, weights=v, minlength=n)
        # the recording's own x is NaN where invalid: zero it once, then flip to yaw
        sy = -np.bincount(k, weights=np.nan_to_num(rec.x, nan=0.0), minlength=n)
        sp = np.bincount(k, weights=np.nan_to_num(rec.y, nan=0.0), minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            out_y, out_p = sy / good, sp / good
        valid = (total > 0) & (good >= 0.5 * total) & (good > 0)
    else:
        yaw, pitch = to_yaw_pitch(rec.x, rec.y)
        idx = np.clip(np.searchsorted(rec.t, centres), 1, rec.t.size - 1)
        nearest = np.where(centres - rec.t[idx - 1] < rec.t[idx] - centres, idx - 1, idx)
        valid = rec.valid[nearest].copy()
        both = rec.valid[idx - 1] & rec.valid[idx]
        w = np.clip((centres - rec.t[idx - 1]) / (rec.t[idx] - rec.t[idx - 1]), 0, 1)
        out_y = np.where(both, yaw[idx - 1] * (1 - w) + yaw[idx] * w, yaw[nearest])
        out_p = np.where(both, pitch[idx - 1] * (1 - w) + pitch[idx] * w, pitch[nearest])
    return centres - 0.5 / rate_hz, np.where(valid, out_y, np.nan), np.where(valid, out_p, np.nan), valid


def make_nodes(rec: Recording, opts: AnalysisOptions,
               median_reference: tuple[float, float] | None = None
               ) -> tuple[Nodes, tuple[float, float] | None]:
    t, yaw, pitch, valid = resample(rec, opts.node_rate_hz)
    m = opts.samples_per_node
    n = t.size // m
    if n < 1:
        raise InputError(f"{rec.name}: shorter than one node ({opts.node_ms:g} ms)")
    t, yaw, pitch, valid = t[: n * m], yaw[: n * m], pitch[: n * m], valid[: n * m]
    good = valid.reshape(n, m)
    count = good.sum(axis=1)
    with np.errstate(invalid="ignore"):
        ny = np.nansum(yaw.reshape(n, m), axis=1) / np.where(count > 0, count, 1)
        np_ = np.nansum(pitch.reshape(n, m), axis=1) / np.where(count > 0, count, 1)
    blink = count < m * (1.0 - opts.blink_invalid_share) + 1e-9
    blink |= count == 0
    ny[blink], np_[blink] = np.nan, np.nan
    ref = None
    if opts.reference == "node":
        theta = np.full(n, np.nan)
        last = None
        for i in range(n):
            if blink[i]:
                continue
            theta[i] = 0.0 if last is None else float(theta_deg(ny[i], np_[i], ny[last], np_[last]))
            last = i
    else:
        if opts.reference == "fixed":
            ref = to_yaw_pitch(np.array(opts.reference_point[0]), np.array(opts.reference_point[1]))
            ref = (float(ref[0]), float(ref[1]))
        elif median_reference is not None:
            ref = median_reference
        else:
            ref = (float(np.nanmedian(ny)), float(np.nanmedian(np_)))
        theta = theta_deg(ny, np_, ref[0], ref[1])
        theta[blink] = np.nan
    state = np.where(blink, BLINK, np.where(theta >= opts.threshold_deg, SACCADE, FIXATION))
    starts = t[::m][:n]
    return Nodes(starts, starts + opts.node_s, ny, np_, theta, state.astype(np.int8)), ref


def merge_runs(state: np.ndarray) -> list[tuple[int, int, int]]:
    """(state, first node, last node + 1) of each run."""
    if state.size == 0:
        return []
    cuts = np.flatnonzero(state[1:] != state[:-1]) + 1
    bounds = np.concatenate([[0], cuts, [state.size]])
    return [(int(state[a]), int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def node_sequences(nodes: Nodes, ref: tuple[float, float] | None) -> list[Sequence]:
    out = []
    last_blink_onset = math.nan
    prev_gaze = None
    for state, a, b in merge_runs(nodes.state):
        t0, t1 = float(nodes.t_start[a]), float(nodes.t_end[b - 1])
        if state == BLINK:
            out.append(Sequence(state, t0, t1, interval_s=t0 - last_blink_onset))
            last_blink_onset = t0
            continue
        yaw, pitch = nodes.yaw[a:b], nodes.pitch[a:b]
        magnitude = _median(nodes.theta_deg[a:b])
        direction = math.nan
        if state == SACCADE:
            if ref is not None:
                d = (float(np.mean(yaw)) - ref[0], float(np.mean(pitch)) - ref[1])
            elif prev_gaze is not None:
                d = (float(yaw[0]) - prev_gaze[0], float(pitch[0]) - prev_gaze[1])
            else:
                d = (0.0, 0.0)
            direction = direction_deg(*d)
        out.append(Sequence(state, t0, t1, magnitude, direction))
        prev_gaze = (float(yaw[-1]), float(pitch[-1]))
    return out


def analyze(rec: Recording, opts: AnalysisOptions = AnalysisOptions(),
            median_reference: tuple[float, float] | None = None) -> Analysis:
    """The whole pipeline on one recording.

    ``median_reference`` (yaw, pitch) replaces the recording's own median gaze as the
    reference, for segments of one participant sharing theirs.
    """
    nodes, ref = make_nodes(rec, opts, median_reference)
    sequences = node_sequences(nodes, ref)
    refined = False
    extra: dict = {}
    if opts.refine and rec.rate_hz >= REFINE_MIN_RATE_HZ * 0.999:
        from usdgaze.analysis.events import refine_sequences

        sequences = refine_sequences(rec, opts, nodes, sequences, ref, extra)
        refined = True
    return Analysis(rec, opts, nodes, sequences, ref, refined, extra)


def participant_medians(recordings: list[Recording]) -> dict[str, tuple[float, float]]:
    """Each participant's median gaze (yaw, pitch) over all their valid samples."""
    pooled: dict[str, list[np.ndarray]] = {}
    for rec in recordings:
        if rec.participant is None:
            continue
        yaw, pitch = to_yaw_pitch(rec.x[rec.valid], rec.y[rec.valid])
        pooled.setdefault(rec.participant, []).append(np.stack([yaw, pitch]))
    return {p: tuple(float(v) for v in np.median(np.concatenate(parts, axis=1), axis=1))
            for p, parts in pooled.items()}


def analyze_all(recordings: list[Recording], opts: AnalysisOptions = AnalysisOptions()
                ) -> list[Analysis]:
    """Analyse several recordings; with ``--reference median``, segments of one participant
    (fixation lists) share that participant's own median gaze."""
    medians = participant_medians(recordings) if opts.reference == "median" else {}
    return [analyze(rec, opts, medians.get(rec.participant)) for rec in recordings]
