"""Scoring detection and models against real recordings (the evaluation the paper did not do).

Event F1 against human labels, under two rules. *Any overlap*: a detected event matches a
human one of the same kind when their intervals overlap; each is matched at most once
(greedy in time order, largest overlap first). *IoU >= 0.5*: a match needs the
intersection over union of the two intervals to be at least one half (Hooge et al. 2018;
the rule that tells whether the edges are where the coder put them); pairs are taken by
decreasing IoU, each event once. F1 = 2 TP / (2 TP + FP + FN), per file and pooled.
Matched events also give the onset and offset errors (detected minus human).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdgaze.io.recording import Recording
from usdgaze.analysis.events import PSO  # a detection-only event kind
from usdgaze.model.markov import BLINK, SACCADE

# IRF human labels (Zemblys et al. 2018)
IRF_FIXATION, IRF_SACCADE, IRF_PSO, IRF_PURSUIT, IRF_BLINK = 1, 2, 3, 4, 5
IOU_MIN = 0.5
RULES = ("overlap", "iou")


@dataclass(frozen=True)
class Interval:
    kind: int
    t_start: float
    t_end: float
    amplitude_deg: float = math.nan

    @property
    def duration_s(self) -> float:
        return self.t_end - self.t_start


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
    """Human-labelled saccades (of at least ``min_saccade_deg``), the PSOs right after them,
    and blinks of an IRF file."""
    from usdgaze.analysis.pipeline import theta_deg, to_yaw_pitch

    labels = rec.events
    if labels is None:
        raise ValueError(f"{rec.source}: no human labels")
    yaw, pitch = to_yaw_pitch(rec.x, rec.y)
    cuts = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = np.concatenate([[0], cuts, [labels.size]])
    dt = 1.0 / rec.rate_hz
    out = []
    kept_saccade_ends = set()  # the sample after each kept saccade
    for a, b in zip(bounds[:-1], bounds[1:]):
        kind = int(labels[a])
        if kind == IRF_BLINK:
            out.append(Interval(BLINK, float(rec.t[a]), float(rec.t[b - 1] + dt)))
        elif kind == IRF_PSO:
            if a in kept_saccade_ends:
                out.append(Interval(PSO, float(rec.t[a]), float(rec.t[b - 1] + dt)))
        elif kind == IRF_SACCADE:
            i0, i1 = max(a - 1, 0), min(b, labels.size - 1)
            amp = float(theta_deg(yaw[i0], pitch[i0], yaw[i1], pitch[i1]))
            if not math.isfinite(amp) or amp >= min_saccade_deg:
                out.append(Interval(SACCADE, float(rec.t[a]), float(rec.t[b - 1] + dt), amp))
                kept_saccade_ends.add(int(b))
    return out


def _overlap(a: Interval, b: Interval) -> float:
    return min(a.t_end, b.t_end) - max(a.t_start, b.t_start)


def iou(a: Interval, b: Interval) -> float:
    """Intersection over union of two intervals (0 when they do not overlap)."""
    inter = _overlap(a, b)
    if inter <= 0:
        return 0.0
    return inter / (max(a.t_end, b.t_end) - min(a.t_start, b.t_start))


def matched_pairs(detected: list[Interval], human: list[Interval], kind: int,
                  rule: str = "overlap") -> list[tuple[Interval, Interval]]:
    """One-to-one (detected, human) pairs of one kind under ``rule`` (module docstring)."""
    if rule not in RULES:
        raise ValueError(f"rule '{rule}' is not one of {RULES}")
    d = sorted((e for e in detected if e.kind == kind), key=lambda e: e.t_start)
    h = sorted((e for e in human if e.kind == kind), key=lambda e: e.t_start)
    # candidate pairs: every overlapping (detected, human), found by a sweep in time order
    candidates = []
    j0 = 0
    for i, e in enumerate(d):
        while j0 < len(h) and h[j0].t_end <= e.t_start:
            j0 += 1
        j = j0
        while j < len(h) and h[j].t_start < e.t_end:
            ov = _overlap(e, h[j])
            if ov > 0:
                candidates.append((i, j, ov, iou(e, h[j])))
            j += 1
    used_h = [False] * len(h)
    pairs = []
    if rule == "overlap":
        # each detected event in time order takes its largest free overlap
        best: dict[int, list] = {}
        for i, j, ov, _ in candidates:
            best.setdefault(i, []).append((j, ov))
        for i in range(len(d)):
            options = [(ov, -j, j) for j, ov in best.get(i, []) if not used_h[j]]
            if options:
                j = max(options)[2]
                used_h[j] = True
                pairs.append((d[i], h[j]))
    else:
        used_d = [False] * len(d)
        for i, j, _, q in sorted(candidates, key=lambda c: (-c[3], c[0], c[1])):
            if q >= IOU_MIN and not used_d[i] and not used_h[j]:
                used_d[i] = used_h[j] = True
                pairs.append((d[i], h[j]))
        pairs.sort(key=lambda p: p[1].t_start)
    return pairs


def score_of(pairs, detected, human, kind) -> Score:
    n_d = sum(e.kind == kind for e in detected)
    n_h = sum(e.kind == kind for e in human)
    return Score(len(pairs), n_d - len(pairs), n_h - len(pairs))


def match(detected: list[Interval], human: list[Interval], kind: int,
          rule: str = "overlap") -> Score:
    return score_of(matched_pairs(detected, human, kind, rule), detected, human, kind)


def _median_ms(values) -> float:
    return float(np.median(values)) * 1000.0 if len(values) else math.nan


def kind_report(files: list[tuple[list[Interval], list[Interval]]], kind: int) -> dict:
    """Over (detected, human) event lists of one or more files: both F1 rules with TP / FP /
    FN, and the timing of the events matched by any overlap: median |onset| and |offset|
    errors (ms), median durations and their ratio (detected / human)."""
    out = {}
    for rule in RULES:
        s = Score()
        for det, hum in files:
            s += match(det, hum, kind, rule)
        out[rule] = vars(s) | {"f1": s.f1}
    pairs = [p for det, hum in files for p in matched_pairs(det, hum, kind, "overlap")]
    det_d = [p[0].duration_s for p in pairs]
    hum_d = [p[1].duration_s for p in pairs]
    out.update(
        matched=len(pairs),
        median_abs_onset_error_ms=_median_ms([abs(a.t_start - b.t_start) for a, b in pairs]),
        median_abs_offset_error_ms=_median_ms([abs(a.t_end - b.t_end) for a, b in pairs]),
        median_onset_error_ms=_median_ms([a.t_start - b.t_start for a, b in pairs]),
        median_offset_error_ms=_median_ms([a.t_end - b.t_end for a, b in pairs]),
        median_detected_duration_ms=_median_ms(det_d),
        median_human_duration_ms=_median_ms(hum_d),
        duration_ratio=(float(np.median(det_d) / np.median(hum_d)) if pairs else math.nan))
    return out


KINDS_SCORED = {"saccade": SACCADE, "pso": PSO, "blink": BLINK}


def detected_events(analysis) -> list[Interval]:
    """Saccades and blinks of the analysed sequences, plus the detector's PSOs."""
    out = [Interval(s.state, s.t_start, s.t_end, s.magnitude_deg)
           for s in analysis.sequences if s.state in (SACCADE, BLINK)]
    out += [Interval(PSO, t0, t1) for t0, t1 in analysis.extra.get("pso", ())]
    return out


# --- detection against human labels ----------------------------------------------------------

IRF_FILES = [f"irf_lookAtPoint_EL/lookAtPoint_EL_S{k}.npy" for k in range(1, 7)]


def evaluate_detection(data_dir, refine: bool = True) -> dict:
    """Detection (free viewing, previous-node reference) against the IRF human labels:
    per file and pooled, per kind (saccades >= 2 deg, PSOs, blinks), F1 under both rules
    and the timing of matched events (pooled: the counts and matched events of all files)."""
    from pathlib import Path

    from usdgaze.analysis.pipeline import AnalysisOptions, analyze
    from usdgaze.io.trackers import read_irf_npy

    per_file, files = [], []
    for rel in IRF_FILES:
        rec = read_irf_npy(Path(data_dir) / rel)
        a = analyze(rec, AnalysisOptions(reference="node", refine=refine))
        files.append((detected_events(a), human_events(rec)))
        per_file.append({"file": Path(rel).name} | {
            name: kind_report(files[-1:], kind) for name, kind in KINDS_SCORED.items()})
    pooled = {name: kind_report(files, kind) for name, kind in KINDS_SCORED.items()}
    return {"refined": refine, "rules": {"overlap": "any overlap", "iou": f"IoU >= {IOU_MIN}"},
            "saccade_f1": pooled["saccade"]["overlap"]["f1"],
            "blink_f1": pooled["blink"]["overlap"]["f1"],
            "saccade_iou_f1": pooled["saccade"]["iou"]["f1"],
            "blink_iou_f1": pooled["blink"]["iou"]["f1"],
            "pooled": pooled, "files": per_file}


# --- free viewing: what a model fitted on it generates ---------------------------------------

FREE_VIEWING_FILES = IRF_FILES + ["gazebase_vd1/S_1001_S1_VD1.csv"]
FREE_VIEWING_TARGETS = {"share_within_2deg": 0.1, "saccades_per_min": 0.25,
                        "blinks_per_min": 0.2}  # absolute, relative, relative (issue 16)


def _viewing_statistics(recordings, references) -> dict:
    """Share of valid samples within 2 deg of each recording's reference, saccades >= 2 deg
    and blinks per minute by the sample-level detector."""
    from usdgaze.analysis.events import sample_events
    from usdgaze.analysis.pipeline import AnalysisOptions, theta_deg, to_yaw_pitch

    near = total = saccades = blinks = 0
    minutes = 0.0
    for rec, ref in zip(recordings, references):
        yaw, pitch = to_yaw_pitch(rec.x[rec.valid], rec.y[rec.valid])
        if ref is None:
            ref = (float(np.median(yaw)), float(np.median(pitch)))
        near += int((theta_deg(yaw, pitch, ref[0], ref[1]) < 2.0).sum())
        total += yaw.size
        events = sample_events(rec, AnalysisOptions(reference="node"))
        saccades += sum(e.state == SACCADE for e in events)
        blinks += sum(e.state == BLINK for e in events)
        minutes += rec.duration_s / 60.0
    return {"share_within_2deg": near / total, "saccades_per_min": saccades / minutes,
            "blinks_per_min": blinks / minutes}


def evaluate_free_viewing(data_dir, minutes: float = 30.0, seed: int = 2) -> dict:
    """Models fitted on the free-viewing recordings (IRF and GazeBase) with each reference,
    against the recordings: time within 2 deg of the reference (the recording's median gaze;
    for the generated subject, the reference itself), saccade and blink rates, all measured
    by the same detector on ``minutes`` of generated motion at 1000 Hz."""
    from pathlib import Path

    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.io.trackers import read_recordings

    recs = [r for rel in FREE_VIEWING_FILES for r in read_recordings(Path(data_dir) / rel)]
    real = _viewing_statistics(recs, [None] * len(recs))
    out = {"recordings": [Path(f).name for f in FREE_VIEWING_FILES], "real": real,
           "generated_minutes": minutes, "targets": FREE_VIEWING_TARGETS, "references": {}}
    for reference in ("node", "median"):
        model = fit_recordings(recs, f"free-{reference}", "free-viewing",
                               AnalysisOptions(reference=reference))
        motion = motion_recording(model, minutes / 60.0, seed, rate_hz=1000.0)
        gen = _viewing_statistics([motion], [(0.0, 0.0)])
        meets = {"share_within_2deg": abs(gen["share_within_2deg"] - real["share_within_2deg"])
                 <= FREE_VIEWING_TARGETS["share_within_2deg"]}
        for key in ("saccades_per_min", "blinks_per_min"):
            meets[key] = abs(gen[key] / real[key] - 1.0) <= FREE_VIEWING_TARGETS[key]
        out["references"][reference] = gen | {"meets": meets}
    return out


# --- likelihood: first-order against order-0 ----------------------------------------------------


def _floor(p: float) -> float:
    return max(p, 1e-9)


def event_log_likelihoods(model, segments) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per recording: the log-probability of each event under the first-order chains and
    under an order-0 model with the same classes (each class at its marginal rate)."""
    from usdgaze.model.literature import stationary
    from usdgaze.model.markov import ELEMENTS, STATES, normalized_rows

    state_rows = normalized_rows(model.transitions)
    state_marginal = stationary(state_rows)
    chains = {(s, e): model.element(s, e) for s, names in ELEMENTS.items() for e in names}
    marginals = {k: stationary(normalized_rows(c.transitions)) for k, c in chains.items()}
    first_all, zero_all = [], []
    for seg in segments:
        first, zero = [], []
        states = [s for s, v in seg if v.get("chain", 1.0)]
        prev = None
        for s in states:
            p1 = model.initial[s] if prev is None else state_rows[prev, s]
            first.append(math.log(_floor(p1)))
            zero.append(math.log(_floor(state_marginal[s])))
            prev = s
        for (state, el), chain in chains.items():
            si = STATES.index(state)
            values = [v[el] for s, v in seg if s == si and el in v and math.isfinite(v[el])]
            classes = [chain.class_of(x) for x in values]
            rows = normalized_rows(chain.transitions)
            for k, c in enumerate(classes):
                p1 = chain.initial[c] if k == 0 else rows[classes[k - 1], c]
                first.append(math.log(_floor(p1)))
                zero.append(math.log(_floor(marginals[(state, el)][c])))
        first_all.append(np.asarray(first))
        zero_all.append(np.asarray(zero))
    return first_all, zero_all


def bootstrap_mean_difference(first: list[np.ndarray], zero: list[np.ndarray],
                              reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Mean per-event log-likelihood gain and its 95 % interval, recordings resampled."""
    from usdgaze.synth.rng import Stream, stream_key

    sums = np.array([float((f - z).sum()) for f, z in zip(first, zero)])
    counts = np.array([f.size for f in first], dtype=float)
    keep = counts > 0
    sums, counts = sums[keep], counts[keep]
    estimate = sums.sum() / counts.sum()
    stream = Stream(stream_key(seed, "bootstrap", "evaluate", "coherency"))
    n = sums.size
    stats = np.empty(reps)
    for r in range(reps):
        idx = np.minimum((stream.uniforms(n) * n).astype(int), n - 1)
        stats[r] = sums[idx].sum() / counts[idx].sum()
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return float(estimate), float(lo), float(hi)


CONVERSATION = "conversation_dembinsky2024/fixations_all.csv"
TRAIN_PARTICIPANTS = (0, 12)
TEST_PARTICIPANTS = (13, 18)


def _conversation(data_dir, label, participants):
    from pathlib import Path

    from usdgaze.analysis.builtin_models import CONVERSATION_GEOMETRY
    from usdgaze.io.trackers import read_recordings

    return read_recordings(Path(data_dir) / CONVERSATION, "fixations", CONVERSATION_GEOMETRY,
                           label=label, participants=participants)


def evaluate_coherency(data_dir) -> dict:
    """Held-out log-likelihood per event: first-order chains against order-0, per label."""
    from usdgaze.analysis.fitting import fit_recordings, segments_of
    from usdgaze.analysis.pipeline import analyze_all
    from usdgaze.model.builtin import load_builtin

    out = {"train_participants": list(TRAIN_PARTICIPANTS),
           "test_participants": list(TEST_PARTICIPANTS), "labels": {}}
    for label in ("SPEAK", "LISTEN"):
        train = _conversation(data_dir, label, TRAIN_PARTICIPANTS)
        test = _conversation(data_dir, label, TEST_PARTICIPANTS)
        model = fit_recordings(train, label.lower(), label.lower(),
                               blinks_from=load_builtin("talking"))
        first, zero = event_log_likelihoods(model, segments_of(analyze_all(test)))
        gain, lo, hi = bootstrap_mean_difference(first, zero)
        out["labels"][label] = {
            "events": int(sum(f.size for f in first)),
            "first_order_per_event": float(np.concatenate(first).mean()),
            "order0_per_event": float(np.concatenate(zero).mean()),
            "gain_per_event": gain, "gain_95ci": [lo, hi]}
    return out


# --- parameter recovery ---------------------------------------------------------------------------


def total_variation(p: np.ndarray, q: np.ndarray) -> float:
    return 0.5 * float(np.abs(np.asarray(p) - np.asarray(q)).sum())


def motion_recording(model, hours: float, seed: int = 1, rate_hz: float = 200.0):
    """Synthesized motion as a recording: the gaze offset from the reference, invalid while
    the lid covers the pupil (closure >= 0.5), as a tracker loses the eye."""
    from usdgaze.io.recording import Recording
    from usdgaze.synth.curves import synthesize
    from usdgaze.synth.rng import Streams

    duration = hours * 3600.0
    motion = synthesize(model, duration, Streams(seed, "recovery", "subject"))
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    offset = motion.offset(t)
    valid = motion.blink(t) < 0.5
    return Recording(source=f"synthetic:{model.name}", format="synthetic", t=t,
                     x=np.where(valid, -offset[0], np.nan), y=np.where(valid, offset[1], np.nan),
                     valid=valid)


def model_classes(model):
    from usdgaze.model.fit import ClassSpec
    from usdgaze.model.markov import ELEMENTS

    return {(s, e): ClassSpec(tuple(model.element(s, e).edges), model.element(s, e).scale)
            for s, names in ELEMENTS.items() for e in names}


def evaluate_recovery(model, hours: float = 10.0, seed: int = 1) -> dict:
    """Fit -> generate ``hours`` at 60 Hz -> analyse -> refit; distances row by row."""
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.model.markov import ELEMENTS, normalized_rows
    from usdgaze.synth.timeline import gaze_transition_rows

    rec = motion_recording(model, hours, seed)
    opts = AnalysisOptions(reference="fixed", reference_point=(0.0, 0.0),
                           threshold_deg=model.threshold_deg, refine=True)
    refit = fit_recordings([rec], model.name, model.emotion, opts, classes=model_classes(model))
    orig_rows, new_rows = gaze_transition_rows(model), gaze_transition_rows(refit)
    state_tv = {f"{name}": total_variation(orig_rows[i], new_rows[i])
                for i, name in enumerate(("saccade", "fixation"))}
    elements = {}
    weighted, weight = 0.0, 0.0
    for state, names in ELEMENTS.items():
        for el in names:
            a = normalized_rows(model.element(state, el).transitions)
            b = normalized_rows(refit.element(state, el).transitions)
            pa = _stationary_weights(model.element(state, el))
            tvs = [total_variation(a[k], b[k]) for k in range(a.shape[0])]
            elements[f"{state}.{el}"] = {"rows": tvs,
                                         "mean": float(np.dot(pa, tvs))}
            weighted += float(np.dot(pa, tvs))
            weight += 1.0
    return {"model": model.name, "hours": hours,
            "state_rows_tv": state_tv, "max_state_row_tv": max(state_tv.values()),
            "elements": elements, "element_rows_weighted_mean_tv": weighted / weight}


def _stationary_weights(chain) -> np.ndarray:
    from usdgaze.model.literature import stationary
    from usdgaze.model.markov import normalized_rows

    return stationary(normalized_rows(chain.transitions))


# --- synthetic against real ------------------------------------------------------------------------


def ks_distance(a, b) -> float:
    """Two-sample Kolmogorov-Smirnov statistic: the largest gap between the two ECDFs."""
    a, b = np.sort(np.asarray(a, float)), np.sort(np.asarray(b, float))
    if a.size == 0 or b.size == 0:
        return 1.0
    grid = np.concatenate([a, b])
    fa = np.searchsorted(a, grid, side="right") / a.size
    fb = np.searchsorted(b, grid, side="right") / b.size
    return float(np.max(np.abs(fa - fb)))


def sequence_statistics(analyses) -> dict[str, np.ndarray]:
    """Complete sequences only (the first and last of a recording are cut by its ends).

    Durations are rounded to the microsecond: they are whole numbers of nodes, and float
    noise in ``t_end - t_start`` would otherwise decide how ties fall in a KS distance.
    """
    fix, avert, mag = [], [], []
    near, total = 0.0, 0.0
    for a in analyses:
        seqs = a.sequences
        for k, s in enumerate(seqs):
            if s.state == BLINK:
                continue
            total += s.duration_s
            if s.state != SACCADE:
                near += s.duration_s
            if 0 < k < len(seqs) - 1:
                if s.state == SACCADE:
                    avert.append(s.duration_s)
                    mag.append(s.magnitude_deg)
                else:
                    fix.append(s.duration_s)
    return {"fixation_duration_s": np.round(fix, 6), "aversion_duration_s": np.round(avert, 6),
            "aversion_magnitude_deg": np.asarray(mag),
            "share_near_reference": near / total if total else math.nan}


# Halves by alternate participant ids: people differ, and a contiguous block of ids would
# measure one group of people against another rather than the model against people.
REALISM_FOLDS = "two folds: even and odd participant ids, each fitted on the other"


def _halves(recordings):
    even = [r for r in recordings if int(r.participant) % 2 == 0]
    odd = [r for r in recordings if int(r.participant) % 2 == 1]
    return even, odd


def observation_windows(recordings) -> np.ndarray:
    """How long each real recording watched the subject, in seconds."""
    return np.asarray([float(r.t[-1] - r.t[0]) for r in recordings if r.t.size > 1])


def synthetic_turns(model, windows: np.ndarray, hours: float, seed: int, label: str) -> list:
    """Synthetic shots as long as the real turns (cycled until ``hours`` are used), each
    generated from its start exactly as ``generate`` makes a shot, sampled at 60 Hz."""
    from usdgaze.io.recording import Recording
    from usdgaze.synth.curves import SynthOptions, synthesize
    from usdgaze.synth.rng import Streams

    # Fixation lists give each fixation's centre: micro-movement is averaged out of the
    # real data, so the synthetic subject is compared without it too.
    options = SynthOptions(drift_rms_deg=0.0, microsaccade_rate_hz=0.0)
    turns, used, k = [], 0.0, 0
    while windows.size and used < hours * 3600.0:
        length = float(windows[k % windows.size])
        t = np.arange(0.0, length, 1 / 60.0)
        if t.size >= 2:
            off = synthesize(model, length, Streams(seed, f"realism-{k}", label),
                             options).offset(t)
            turns.append(Recording(source=f"synthetic:{label}[{k}]", format="synthetic", t=t,
                                   x=-off[0], y=off[1], valid=np.ones(t.size, bool),
                                   sample_rate_hz=60.0))
        used, k = used + length, k + 1
    return turns


def evaluate_realism(data_dir, hours: float = 2.0, seed: int = 3) -> dict:
    """Synthetic against real participants the model was not fitted on, per label.

    Two-fold cross-validation over people: a model fitted on the even participant ids
    makes the synthetic counterpart of the odd ones and the other way round; both folds
    are pooled, so every real participant is compared with synthetic motion from a model
    that never saw them. The yardstick is how far the two real halves are from each other
    (between-people variation). A single split would compare the model with one half's
    people, and the halves differ: speakers' time near the partner is 0.338 in one and
    0.391 in the other.

    Synthetic motion (without blinks: the fixation lists show none) is made as shots as
    long as the held-out participants' real turns (``generate`` from each turn's start;
    turns cycled until ``hours`` per fold are used) and analysed exactly as the real
    recordings are: 60 Hz, 100 ms nodes, the reference the gaze's median (for the
    synthetic subject, the reference itself). The real turns are short (a median of about
    7 s), so long fixations are seldom seen whole; synthetic turns of the same lengths are
    censored alike.
    """
    from usdgaze.analysis.fitting import fit_recordings
    from usdgaze.analysis.pipeline import AnalysisOptions, analyze, analyze_all
    from usdgaze.model.builtin import load_builtin

    out = {"folds": REALISM_FOLDS, "synthetic_hours_per_fold": hours,
           "synthetic_turns": "the held-out participants' turn lengths, cycled",
           "labels": {}}
    options = AnalysisOptions(reference="fixed")
    keys = ("fixation_duration_s", "aversion_duration_s", "aversion_magnitude_deg")
    for label in ("SPEAK", "LISTEN"):
        halves = _halves(_conversation(data_dir, label, None))
        real = [analyze_all(half) for half in halves]
        synthetic = []
        for fold, (train, test) in enumerate(((halves[0], halves[1]), (halves[1], halves[0]))):
            model = fit_recordings(train, label.lower(), label.lower(),
                                   blinks_from=load_builtin("talking"))
            turns = synthetic_turns(model, observation_windows(test), hours, seed,
                                    f"{label}-{fold}")
            synthetic += [analyze(turn, options) for turn in turns]
        synth = sequence_statistics(synthetic)
        pooled = sequence_statistics(real[0] + real[1])
        even, odd = (sequence_statistics(r) for r in real)
        row = {key: {"ks_synthetic_vs_real": ks_distance(synth[key], pooled[key]),
                     "ks_between_halves": ks_distance(even[key], odd[key])} for key in keys}
        row["share_near_reference"] = {"synthetic": synth["share_near_reference"],
                                       "real": pooled["share_near_reference"],
                                       "real_halves": [even["share_near_reference"],
                                                       odd["share_near_reference"]]}
        out["labels"][label] = row
    return out
