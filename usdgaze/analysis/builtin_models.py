"""Fit the built-in models on the real recordings in ``../shared/data`` (committed script).

    python -m usdgaze.analysis.builtin_models ../shared/data usdgaze/model/builtin

* ``talking`` and ``listening``: the Dembinsky et al. 2024 conversation fixation lists,
  labels SPEAK and LISTEN, all 19 participants, each participant's own median gaze as the
  reference (the partner's face on the screen). The lists hold no blinks.
* Blink chains: the real blinks of the IRF (Zemblys et al. 2018) and GazeBase recordings
  (free viewing, sample-level blink edges), their interval classes scaled so the long-run
  rate is the conversational one of the literature (26 / min speaking, Bentivoglio 1997;
  listening between rest and conversation, an assumption).
* ``happy`` = ``talking``: the paper defines its happy condition as ordinary conversation.
* ``neutral``: SPEAK and LISTEN pooled, the mean blink rate; the base for intensity.
* ``sad`` and ``angry``: documented adjustments of ``happy`` (below), because no
  emotion-labelled recordings are available.

A test refits everything and compares it with the shipped files.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from usdgaze.analysis.fitting import fit_recordings
from usdgaze.analysis.pipeline import AnalysisOptions
from usdgaze.io.recording import ScreenGeometry
from usdgaze.io.trackers import read_recordings
from usdgaze.model.literature import (
    BLINKS_PER_MIN_CONVERSATION,
    BLINKS_PER_MIN_REST,
    DIRECTION_EDGES,
    mean_value,
)
from usdgaze.model.markov import ElementChain, MarkovModel

# Dembinsky et al. 2024 (data README): screen 2250 x 1500 px, 637 x 439 mm, about 675 mm.
CONVERSATION_GEOMETRY = ScreenGeometry(2250, 1500, 637, 439, 675)
CONVERSATION = "conversation_dembinsky2024/fixations_all.csv"
BLINK_RECORDINGS = [f"irf_lookAtPoint_EL/lookAtPoint_EL_S{k}.npy" for k in range(1, 7)] + [
    "gazebase_vd1/S_1001_S1_VD1.csv"]

DATA_CREDITS = [
    "Dembinsky, Watanabe, Dengel & Ishimaru 2024, Eye Movement in a Controlled Dialogue "
    "Setting, ETRA '24, doi 10.1145/3649902.3653337 (Apache-2.0)",
    "Zemblys, Niehorster, Komogortsev & Holmqvist 2018, Using machine learning to detect "
    "events in eye-tracking data, Behavior Research Methods 50(1) (MIT)",
    "Griffith, Lohr, Abdulin & Komogortsev 2021, GazeBase, Scientific Data 8 (CC BY 4.0)",
]

#: the sample-level detector of the blink recordings: the default since usdgaze 0.3.0
#: (decision 029; the blink chains are what "ek2003" gave, only the provenance differs)
DETECTOR = "pso"
TALKING_BLINKS_PER_MIN = BLINKS_PER_MIN_CONVERSATION  # (V) Bentivoglio 1997
LISTENING_BLINKS_PER_MIN = 0.5 * (BLINKS_PER_MIN_REST + BLINKS_PER_MIN_CONVERSATION)  # assumption

# Sad: saccades downward more often (the paper's finding), gaze averted more and longer
# (Adams & Kleck: averted gaze reads as sadness). Weights per 45-degree direction sector
# centred on 0 (the subject's left), 45, 90 (up), ... 270 (down), 315.
SAD_DIRECTION_WEIGHTS = (1.0, 0.5, 0.5, 0.5, 1.0, 1.8, 2.5, 1.8)
DERIVED_SOURCE = "derived from happy by documented adjustments (happy is fitted)"
SAD_AVERSION_DURATION = 1.5  # assumption
SAD_FIXATION_DURATION = 0.75  # assumption
SAD_AVERSION_MAGNITUDE = 1.15  # assumption
# Angry: direct gaze (Adams & Kleck: direct gaze reads as anger).
ANGRY_AVERSION_DURATION = 0.7  # assumption
ANGRY_FIXATION_DURATION = 1.3  # assumption
ANGRY_AVERSION_MAGNITUDE = 0.85  # assumption
ANGRY_FIXATION_MAGNITUDE = 0.8  # assumption: rests closer to the partner's eyes


def _scaled(chain: ElementChain, factor: float, floor: float | None = None) -> ElementChain:
    edges = chain.edges * factor
    if floor is not None:
        edges[0] = max(edges[0], floor)
        for k in range(1, edges.size):
            edges[k] = max(edges[k], edges[k - 1] * (1 + 1e-6) + 1e-9)
    return replace(chain, edges=edges)


def _reweighted(chain: ElementChain, weights) -> ElementChain:
    w = np.asarray(weights, dtype=float)
    initial = chain.initial * w
    rows = chain.transitions * w[None, :]
    return replace(chain, initial=initial / initial.sum(),
                   transitions=rows / rows.sum(axis=1, keepdims=True))


def _with(model: MarkovModel, **changes) -> MarkovModel:
    return MarkovModel(**{**{f: getattr(model, f) for f in (
        "name", "emotion", "initial", "transitions", "elements", "node_s", "threshold_deg",
        "description", "provenance", "fixation_level")}, **changes})


def fixation_level_of(conv: Path, labels: tuple[str, ...], threshold_deg: float,
                      run_end: bool = False):
    """Fixation-level chains (decision 017) fitted on the lists of ``labels`` as the
    detector on a layer sees fixations (merged by its rule, decision 034): every
    fixation's duration and its position from the participant's median gaze (the same
    reference the sequence chains use); with ``run_end``, the runs' end chances too
    (version 3, decision 045)."""
    from usdgaze.analysis.realism import detected_real_fixations
    from usdgaze.model.fixation_level import fit_fixation_level

    stretches = []
    for label in labels:
        pieces = detected_real_fixations(conv, label)
        for pid in sorted({p.group for p in pieces}):
            mine = [p for p in pieces if p.group == pid]
            cx = float(np.median(np.concatenate([p.x_deg for p in mine])))
            cy = float(np.median(np.concatenate([p.y_deg for p in mine])))
            # subject's view (x + right) -> the character's yaw (+ toward its own left)
            stretches += [(p.duration_s, -(p.x_deg - cx), p.y_deg - cy) for p in mine]
    return fit_fixation_level(stretches, threshold_deg,
                              f"Dembinsky et al. 2024 conversation fixation lists "
                              f"({' and '.join(labels)}), every fixation, merged across gaps < 75 ms "
                              f"and < 0.5 deg as the detector merges", run_end=run_end)


def calibrated_on_the_lists(model: MarkovModel, conv: Path, labels: tuple[str, ...]):
    """``model`` with its mutual-gaze durations scaled until its layers spend the lists'
    share of fixation time near the partner (decision 046), then its direction chain
    sharpened until they show the lists' share of successive aversions in the same 45 deg
    sector (decision 044); both measured on the lists of ``labels`` merged as the detector
    merges (pooled over the labels)."""
    from usdgaze.analysis import indirect
    from usdgaze.analysis.realism import (
        fixation_measures,
        lists_floor_s,
        merged_like_the_detector,
        real_fixations,
    )

    same = pairs = 0
    near = total = 0.0
    shortest, steps = [], []
    for label in labels:
        listed = real_fixations(conv, label)  # read once: merged here as the detector merges
        merged = [merged_like_the_detector(f) for f in listed]
        m = fixation_measures(merged)
        same, pairs = same + m["same_sector_pairs"][0], pairs + m["same_sector_pairs"][1]
        time = float(sum(f.duration_s.sum() for f in merged))
        near, total = near + m["share_time_near_partner"] * time, total + time
        shortest.append(min(float(f.duration_s.min()) for f in listed if f.start_s.size))
        steps.append(float(np.median([f.sample_step_s for f in listed])))
    if pairs == 0:
        raise ValueError(f"{conv}: the {' and '.join(labels)} lists hold no two successive "
                         "aversions to calibrate the direction chain on")
    floor = lists_floor_s({"shortest_fixation_s": min(shortest), "sample_step_s": max(steps)})
    model = indirect.time_shared(model, near / total, floor,
                                 f"the {' and '.join(labels)} fixation lists merged as the "
                                 f"detector merges: {near:.0f} of {total:.0f} s of fixation "
                                 "time within 2 deg of the participant's median gaze")
    return indirect.calibrated(model, same / pairs, floor,
                               f"the {' and '.join(labels)} fixation lists merged as the "
                               f"detector merges: {same} of {pairs} successive aversions")


DERIVED_NOTE = "derived from happy: no emotion-labelled recordings are available"

def _blink_chains(blinks_per_min: float, blink_model: MarkovModel):
    """Blink chains of the free-viewing fit, intervals scaled to ``blinks_per_min``."""
    interval = blink_model.element("blink", "interval_s")
    factor = (60.0 / blinks_per_min) / mean_value(interval)
    return {"duration_s": blink_model.element("blink", "duration_s"),
            "interval_s": _scaled(interval, factor)}, factor


def _elements_with(model, state, **chains):
    elements = {s: dict(v) for s, v in model.elements.items()}
    elements[state].update(chains)
    return elements


def build_all(data: Path) -> list[MarkovModel]:
    data = Path(data)
    conv = data / CONVERSATION
    free = AnalysisOptions(reference="node", detector=DETECTOR)
    blink_source = []
    for rel in BLINK_RECORDINGS:
        blink_source += read_recordings(data / rel)
    # Free viewing supplies the blinks only; its gaze chains are not used.
    blink_model = fit_recordings(blink_source, "blinks", "free-viewing", free,
                                 censor_blink_intervals=False)
    speak = read_recordings(conv, "fixations", CONVERSATION_GEOMETRY, label="SPEAK")
    listen = read_recordings(conv, "fixations", CONVERSATION_GEOMETRY, label="LISTEN")

    def conversational(name, emotion, recordings, labels, rate, description, notes,
                       run_layout=False):
        chains, factor = _blink_chains(rate, blink_model)
        level_labels = tuple(labels.split(" and "))
        model = fit_recordings(recordings, name, emotion,
                               AnalysisOptions(reference="median", detector=DETECTOR),
                               description=description, blinks_from=_with(
                                   blink_model, elements=_elements_with(blink_model, "blink",
                                                                        **chains)))
        prov = dict(model.provenance)
        prov.update({
            "fitted_on": f"Dembinsky et al. 2024 conversation fixation lists ({labels})",
            "emotion_labelled_data": False,
            "blinks": {"recordings": [Path(r).name for r in BLINK_RECORDINGS],
                       "blinks_per_min": rate, "interval_scale": round(factor, 6)},
            "data_credits": DATA_CREDITS,
            "notes": notes,
            "built_by": "python -m usdgaze.analysis.builtin_models ../shared/data "
                        "usdgaze/model/builtin",
        })
        model = _with(model, provenance=prov, fixation_level=fixation_level_of(
            conv, level_labels, model.threshold_deg, run_end=run_layout))
        return calibrated_on_the_lists(model, conv, level_labels)

    talking = conversational(
        "talking", "talking", speak, "SPEAK", TALKING_BLINKS_PER_MIN,
        "Speaker in conversation, fitted on real recordings (talking).",
        ["gaze chains fitted on the SPEAK fixation lists of 19 participants",
         "blink chains from real IRF and GazeBase blinks, 26 blinks/min (Bentivoglio 1997)"])
    listening = conversational(
        "listening", "listening", listen, "LISTEN", LISTENING_BLINKS_PER_MIN,
        "Listener in conversation, fitted on real recordings.",
        ["gaze chains fitted on the LISTEN fixation lists of 19 participants",
         "blink chains from real IRF and GazeBase blinks, 21.5 blinks/min (between rest and "
         "conversation, an assumption)",
         "fixations laid out as whole runs (version 3, decision 045)"],
        # decision 045: seeds 1-20, the listening median fixation 245 -> 268 ms (real 266)
        # and time in fixations over 1 s 0.079 -> 0.14 (0.167); talking's runs overshoot
        # (median 205 -> 222 ms against 200, KS over its limit on 2 seeds), so it keeps
        # the version-2 layout
        run_layout=True)
    happy = _with(talking, name="happy", emotion="happy",
                  description="Happy = ordinary conversation while speaking (the paper's own "
                              "definition), fitted on real recordings (talking).",
                  provenance={**talking.provenance, "notes": talking.provenance["notes"] + [
                      "happy is the paper's ordinary-conversation condition: the talking model"]})
    neutral = conversational(
        "neutral", "neutral", speak + listen, "SPEAK and LISTEN",
        0.5 * (TALKING_BLINKS_PER_MIN + LISTENING_BLINKS_PER_MIN),
        "Talking and listening pooled; the base for emotion intensity.",
        ["gaze chains fitted on SPEAK and LISTEN pooled",
         "blink rate the mean of talking and listening"])

    sad, angry = _derived_sad(happy), _derived_angry(happy)
    assert len(DIRECTION_EDGES) == len(SAD_DIRECTION_WEIGHTS) + 1
    return [neutral, happy, angry, sad, talking, listening]


def _derived_sad(happy: MarkovModel) -> MarkovModel:
    """Sad: happy with more downward, longer and larger aversions (no labelled data)."""
    sad_elements = _elements_with(happy, "saccade",
                                  direction_deg=_reweighted(happy.element("saccade", "direction_deg"),
                                                            SAD_DIRECTION_WEIGHTS),
                                  duration_s=_scaled(happy.element("saccade", "duration_s"),
                                                     SAD_AVERSION_DURATION),
                                  magnitude_deg=_scaled(happy.element("saccade", "magnitude_deg"),
                                                        SAD_AVERSION_MAGNITUDE, floor=2.0))
    sad_elements["fixation"]["duration_s"] = _scaled(happy.element("fixation", "duration_s"),
                                                     SAD_FIXATION_DURATION)
    return _with(happy, name="sad", emotion="sad", elements=sad_elements,
                 description="Sad: happy adjusted to more downward, longer and larger aversions.",
                 provenance={**happy.provenance, "source": DERIVED_SOURCE, "notes": [
                     DERIVED_NOTE,
                     "saccade directions reweighted toward down (Iwao et al.: sad saccades go "
                     "downward more often; Adams & Kleck: averted gaze reads as sadness)",
                     f"aversion durations x{SAD_AVERSION_DURATION}, fixation durations "
                     f"x{SAD_FIXATION_DURATION}, aversion magnitudes x{SAD_AVERSION_MAGNITUDE}: "
                     "assumptions"]})


def _derived_angry(happy: MarkovModel) -> MarkovModel:
    """Angry: happy with more direct gaze, shorter and smaller aversions (no labelled data)."""
    angry_elements = _elements_with(happy, "saccade",
                                    duration_s=_scaled(happy.element("saccade", "duration_s"),
                                                       ANGRY_AVERSION_DURATION),
                                    magnitude_deg=_scaled(happy.element("saccade", "magnitude_deg"),
                                                          ANGRY_AVERSION_MAGNITUDE, floor=2.0))
    angry_elements["fixation"]["duration_s"] = _scaled(happy.element("fixation", "duration_s"),
                                                       ANGRY_FIXATION_DURATION)
    angry_elements["fixation"]["magnitude_deg"] = _scaled(
        happy.element("fixation", "magnitude_deg"), ANGRY_FIXATION_MAGNITUDE)
    return _with(happy, name="angry", emotion="angry", elements=angry_elements,
                 description="Angry: happy adjusted to more direct gaze, shorter and smaller "
                             "aversions.",
                 provenance={**happy.provenance, "source": DERIVED_SOURCE, "notes": [
                     DERIVED_NOTE, "direct gaze reads as anger (Adams & Kleck)",
                     f"aversion durations x{ANGRY_AVERSION_DURATION}, fixation durations "
                     f"x{ANGRY_FIXATION_DURATION}, aversion magnitudes "
                     f"x{ANGRY_AVERSION_MAGNITUDE}, fixation magnitudes "
                     f"x{ANGRY_FIXATION_MAGNITUDE}: assumptions"]})


def main(argv=None) -> int:
    from usdgaze.io.model_file import write_model

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m usdgaze.analysis.builtin_models DATA_DIR OUT_DIR", file=sys.stderr)
        return 2
    out = Path(args[1])
    out.mkdir(parents=True, exist_ok=True)
    for model in build_all(Path(args[0])):
        write_model(model, out / f"{model.name}.json")
        print(f"{model.name}: {model.sha256}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
