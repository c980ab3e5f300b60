"""Recordings -> analysed sequences -> a fitted model, with provenance."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path
from typing import Mapping, Sequence

from usdgaze.analysis.pipeline import Analysis, AnalysisOptions, analyze_all
from usdgaze.errors import InputError
from usdgaze.io.recording import Recording
from usdgaze.model.fit import DEFAULT_ALPHA, DEFAULT_CLASSES, ClassSpec, fit_model
from usdgaze.model.markov import BLINK, ELEMENTS, STATES, MarkovModel


def sequence_values(seq) -> tuple[int, dict[str, float]]:
    """(state, element values) of an analysed sequence, in the model's element names."""
    values = {"duration_s": seq.blink_duration_s if seq.state == BLINK else seq.duration_s}
    if STATES[seq.state] == "saccade":
        values.update(magnitude_deg=seq.magnitude_deg, direction_deg=seq.direction_deg)
    elif STATES[seq.state] == "fixation":
        values.update(magnitude_deg=seq.magnitude_deg)
    else:
        values.update(interval_s=seq.interval_s)
    return seq.state, values


def bridge_blinks(sequences) -> list[tuple[int, dict[str, float]]]:
    """The fitting view of one recording's sequences (decision 006).

    In synthesis a blink interrupts the running gaze sequence, which resumes after it
    (docs/method.md sec. 2). So a blink between two sequences of the same state does not end
    that sequence: the two merge into one spanning the blink, and the blink is kept for the
    blink chains only (``chain: 0``). A blink between different states stays in the state
    chain, and each neighbour extends to the blink's midpoint.
    """
    from usdgaze.analysis.pipeline import Sequence

    seqs = list(sequences)
    entries: list[list] = []  # [sequence, in_state_chain]
    last_gaze = None  # index in entries of the last gaze sequence in the chain
    k = 0
    while k < len(seqs):
        s = seqs[k]
        nxt = seqs[k + 1] if k + 1 < len(seqs) else None
        if (s.state == BLINK and last_gaze is not None and last_gaze == len(entries) - 1
                and nxt is not None and nxt.state == entries[last_gaze][0].state):
            a = entries[last_gaze][0]
            wa, wb = a.duration_s, nxt.duration_s
            mag = (a.magnitude_deg * wa + nxt.magnitude_deg * wb) / (wa + wb)
            entries[last_gaze][0] = Sequence(a.state, a.t_start, nxt.t_end, mag,
                                             a.direction_deg if wa >= wb else nxt.direction_deg)
            entries.append([s, False])
            # the merged sequence stays the chain's last gaze entry
            entries[last_gaze], entries[-1] = entries[-1], entries[last_gaze]
            last_gaze = len(entries) - 1
            k += 2
            continue
        entries.append([s, True])
        if s.state != BLINK:
            last_gaze = len(entries) - 1
        k += 1
    out = []
    for s, in_chain in entries:
        state, values = sequence_values(s)
        if state == BLINK:
            values["chain"] = 1.0 if in_chain else 0.0
        out.append((state, values))
    # Neighbours of a blink that stays in the chain extend to the blink's midpoint.
    for i, (state, values) in enumerate(out):
        if state == BLINK and values["chain"]:
            for j in (i - 1, i + 1):
                if 0 <= j < len(out) and out[j][0] != BLINK:
                    out[j][1]["duration_s"] += entries[i][0].duration_s / 2
    return out


MAX_BLINK_S = 0.5  # longer tracker loss is not a blink (the eye was lost, or the head turned)


def split_at_losses(sequences) -> list[list]:
    """Runs of sequences between tracker losses longer than any blink."""
    runs, current = [], []
    for s in sequences:
        if s.state == BLINK and s.blink_duration_s > MAX_BLINK_S:
            if current:
                runs.append(current)
            current = []
            continue
        current.append(s)
    if current:
        runs.append(current)
    return runs


def segments_of(analyses: Sequence[Analysis]):
    """Fitting segments: each recording split at long losses, blinks bridged."""
    from usdgaze.analysis.events import _fix_intervals

    out = []
    for a in analyses:
        for run in split_at_losses(a.sequences):
            out.append(bridge_blinks(_fix_intervals(run)))
    return out


def blink_interval_cuts(analyses: Sequence[Analysis]) -> list[tuple[float, int, str]]:
    """The gaps between blinks cut by the ends of each fitting segment, as
    ``(seconds, segment index, kind)``: ``start`` from its start to the first blink's onset,
    ``end`` from the last onset to its end, ``whole`` a segment that holds no blink. Each is
    a lower bound on a blink interval; segments are numbered as :func:`segments_of` gives
    them."""
    cuts = []
    k = 0
    for a in analyses:
        for run in split_at_losses(a.sequences):
            start, end = run[0].t_start, run[-1].t_end
            onsets = [s.t_start for s in run if s.state == BLINK]
            if onsets:
                cuts += [(onsets[0] - start, k, "start"), (end - onsets[-1], k, "end")]
            else:
                cuts.append((end - start, k, "whole"))
            k += 1
    return [c for c in cuts if c[0] > 0]


def analysis_provenance(opts: AnalysisOptions) -> dict:
    """The analysis options a model records. The detector is named unless it is the original
    ``ek2003``: models fitted before there was a choice (the built-ins) carry no such key,
    and their files must not change (decision 021)."""
    out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(opts).items()}
    if out.get("detector") == "ek2003":
        del out["detector"]
    return out


def file_digest(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fit_recordings(recordings: Sequence[Recording], name: str, emotion: str,
                   opts: AnalysisOptions = AnalysisOptions(), alpha: float = DEFAULT_ALPHA,
                   classes: Mapping = DEFAULT_CLASSES, description: str = "",
                   blinks_from: MarkovModel | None = None,
                   censor_blink_intervals: bool = True) -> MarkovModel:
    """Analyse every recording and fit one model, pooling them.

    ``blinks_from`` supplies the blink chains (duration, interval) when the recordings hold
    no blinks, or should not define them (fixation lists, for instance). Recordings
    without a single blink take them from the built-in ``neutral`` model, and the model's
    provenance says so. ``censor_blink_intervals`` counts the gaps cut by the recordings'
    ends (``blink_interval_cuts``); the built-ins were fitted without.
    """
    sources = sorted({rec.source for rec in recordings})
    # Hash the source files on the other core while the analysis runs (hashlib releases
    # the GIL on large blocks).
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        digests = pool.map(lambda s: file_digest(s) if Path(s).is_file() else None, sources)
        analyses = analyze_all(recordings, opts)
        digests = list(digests)
    provenance = {
        "source": "fitted",
        "recordings": [{"file": Path(s).name, "sha256": d} if d else {"file": s}
                       for s, d in zip(sources, digests)],
        "filters": sorted({f"label={r.label}" for r in recordings if r.label}),
        "analysis": analysis_provenance(opts),
        "smoothing_alpha": alpha,
        "segments": len(analyses),
        "seconds": round(sum(r.duration_s for r in recordings), 3),
    }
    if blinks_from is None and not any(s.state == BLINK for a in analyses
                                       for s in a.sequences):
        from usdgaze.model.builtin import load_builtin

        blinks_from = load_builtin("neutral")
        provenance["blink_chains_from_why"] = "the recordings hold no blinks"
    if blinks_from is not None:
        provenance["blink_chains_from"] = {"model": blinks_from.name, "sha256": blinks_from.sha256}
    cuts = []
    if censor_blink_intervals and blinks_from is None:
        cuts = blink_interval_cuts(analyses)
        provenance["blink_intervals"] = ("maximum likelihood, gaps cut by the recordings' ends "
                                         "censored")
    model, counts = fit_model(segments_of(analyses), name, emotion, classes=classes,
                              alpha=alpha, node_s=opts.node_s,
                              threshold_deg=opts.threshold_deg, description=description,
                              provenance=provenance,
                              blink_chains=None if blinks_from is None
                              else blinks_from.elements["blink"],
                              blink_interval_censored=cuts)
    level, why = fixation_level_from(analyses, opts)
    if level is None:
        from dataclasses import replace

        return replace(model, provenance={**model.provenance, "fixation_level_why": why})
    from dataclasses import replace

    return replace(model, fixation_level=level)


#: fewer fixations than this in either group (near the reference / away from it) fit no
#: fixation-level chains: the model is written as version 1 and says why
MIN_LEVEL_FIXATIONS = 20


#: sample recordings are read for the fixation level at no more than this rate: the real
#: lists' Tobii sampled at 90 Hz, and a plain sample-to-sample I-VT at 1000 Hz sees the
#: tracker's noise as movement (and costs a fit of an hour 1.2 s more)
LEVEL_MAX_RATE_HZ = 120.0


def _level_stretches(analyses: Sequence[Analysis]) -> list[tuple]:
    """(duration s, yaw, pitch offsets from the reference) of every fixation, a stretch per
    recording: sample recordings through the plain I-VT detector of
    ``usdgaze.analysis.realism``; fixation lists (format ``fixations``) row by row, merged
    by that detector's rule (decision 034)."""
    import numpy as np

    from usdgaze.analysis.pipeline import to_yaw_pitch
    from usdgaze.analysis.realism import detect_fixations, detected_real_fixations

    out = []
    lists: dict[tuple[str, str], dict[str, tuple[float, float]]] = {}
    for a in analyses:
        rec, ref = a.recording, a.reference_yaw_pitch
        if ref is None:
            continue
        if rec.format == "fixations":
            lists.setdefault((rec.source, rec.label or ""), {})[rec.participant] = ref
            continue
        t, x, y = np.asarray(rec.t, dtype=float), np.asarray(rec.x), np.asarray(rec.y)
        lost = ~np.asarray(rec.valid, dtype=bool)
        k = max(1, int(rec.rate_hz // LEVEL_MAX_RATE_HZ)) if rec.rate_hz > 0 else 1
        if k > 1:  # as a tracker of the lists' rate samples: every k-th sample
            n = t.size // k * k
            lost = np.concatenate([lost[:n].reshape(-1, k).any(axis=1),
                                   [lost[n:].any()] if t.size > n else []]).astype(bool)
            t, x, y = t[::k], x[::k], y[::k]
        yaw, pitch = to_yaw_pitch(x, y)
        yaw, pitch = np.where(lost, 0.0, yaw), np.where(lost, 0.0, pitch)
        f = detect_fixations(t, yaw, pitch, lost)
        out.append((f.duration_s, f.x_deg - ref[0], f.y_deg - ref[1]))
    for (source, label), refs in sorted(lists.items()):
        for f in detected_real_fixations(source, label):
            if f.group in refs:
                ry, rp = refs[f.group]
                # list centres are the subject's view (x + right): yaw = -x
                out.append((f.duration_s, -f.x_deg - ry, f.y_deg - rp))
    return out


def fixation_level_from(analyses: Sequence[Analysis], opts: AnalysisOptions):
    """Fixation-level chains (model format 2, decision 017) fitted on the recordings'
    fixations, positions from the reference the sequence chains use; (None, why) when
    there is none to fit (a ``node`` reference: no partner to place fixations around)."""
    from usdgaze.errors import InputError, ModelError
    from usdgaze.model.fixation_level import fit_fixation_level

    if opts.reference == "node":
        return None, "a node reference has no partner to place fixations around"
    stretches = _level_stretches(analyses)
    near = sum(int((abs(x + 1j * y) < opts.threshold_deg).sum()) for _, x, y in stretches)
    total = sum(int(d.size) for d, _, _ in stretches)
    if min(near, total - near) < MIN_LEVEL_FIXATIONS:
        return None, (f"{near} fixations near the reference and {total - near} away from it; "
                      f"the fixation level needs {MIN_LEVEL_FIXATIONS} of each")
    try:
        return fit_fixation_level(stretches, opts.threshold_deg,
                                  "fixations of the fitted recordings (I-VT 30 deg/s; fixation "
                                  "lists row by row, merged by the detector's rule)"), ""
    except (InputError, ModelError) as exc:
        return None, f"the fixation level could not be fitted: {exc}"


def read_classes(path: str) -> dict[tuple[str, str], ClassSpec]:
    """Class edges from JSON: {"saccade.magnitude_deg": {"edges": [...], "scale": "linear"}}."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: classes file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable JSON classes file ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: must hold an object of element -> classes")
    classes = dict(DEFAULT_CLASSES)
    for key, spec in data.items():
        state, _, element = key.partition(".")
        if element not in ELEMENTS.get(state, ()):
            raise InputError(f"{path}: '{key}' is not an element (such as saccade.magnitude_deg)")
        if not isinstance(spec, dict) or not isinstance(spec.get("edges"), list):
            raise InputError(f"{path}: '{key}' needs an 'edges' list")
        try:
            edges = tuple(float(e) for e in spec["edges"])
        except (TypeError, ValueError):
            raise InputError(f"{path}: '{key}.edges' must be numbers") from None
        if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
            raise InputError(f"{path}: '{key}.edges' must be at least two increasing numbers")
        scale = spec.get("scale", DEFAULT_CLASSES[(state, element)].scale)
        if scale not in ("linear", "log", "circular"):
            raise InputError(f"{path}: '{key}.scale' must be linear, log or circular")
        classes[(state, element)] = ClassSpec(edges, scale)
    return classes
