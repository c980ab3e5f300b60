"""Build the built-in models from published numbers (docs/method.md sec. 5).

These models stand in until models fitted on real recordings replace them. Every number
below carries its source; ``(V)`` read in the primary source, ``(S)`` second-hand (code or a
summary citing it), ``assumption`` where no source gives a value and usdgaze chose one.

Regenerate the shipped files (a test checks they equal this script's output)::

    python -m usdgaze.model.literature usdgaze/model/builtin
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from usdgaze.model.markov import ElementChain, MarkovModel

# --- sources --------------------------------------------------------------------------------

REFERENCES = {
    "iwao": "Iwao, Kubo, Maejima, Morishima: Analysis and Synthesis of Eye Movement for CG "
    "Character by Considering Emotion and Temporal Coherency (the paper usdgaze implements)",
    "eyes_alive": "Lee, Badler & Badler 2002, Eyes Alive, SIGGRAPH (S)",
    "argyle_cook": "Argyle & Cook 1976, Gaze and Mutual Gaze, via Eyes Alive (S)",
    "bentivoglio": "Bentivoglio et al. 1997, Analysis of blink rate patterns in normal "
    "subjects, Movement Disorders 12(6) (V)",
    "doughty": "Doughty 2001, Consideration of three types of spontaneous eyeblink activity "
    "in normal humans, Optometry and Vision Science 78(10) (V)",
    "trutoiu": "Trutoiu et al. 2011, Modeling and animating eye blinks, ACM TAP 8(3) (V)",
    "adams_kleck": "Adams & Kleck 2003/2005, effects of direct and averted gaze on the "
    "perception of facially communicated emotion (V)",
}

# Eyes Alive saccade magnitude: frequency proportional to 15.7 * exp(-A / 6.9) (S eyes_alive).
MAGNITUDE_DECAY_DEG = 6.9
# Eyes Alive saccade directions, 8 sectors centred on 0, 45, ... 315 deg; 0 deg horizontal,
# 90 up, 270 down; per cent (S eyes_alive). Their sum is 99.99.
DIRECTION_PERCENT = (15.54, 6.46, 17.69, 7.44, 16.80, 7.89, 20.38, 7.79)
# Time spent in mutual gaze: speaker about 41 %, listener about 75 % (S argyle_cook).
MUTUAL_GAZE_SPEAKING = 0.41
MUTUAL_GAZE_LISTENING = 0.75
# Blinks per minute: conversation 26, rest 17 (V bentivoglio); conversation 95 % range
# 10.5-32.5 (V doughty).
BLINKS_PER_MIN_CONVERSATION = 26.0
BLINKS_PER_MIN_REST = 17.0
# Blink durations 100-400 ms in all (V/S kinematics studies; V trutoiu).
# The model's blink duration is the time the lid covers the pupil, half the lid movement.
BLINK_DURATION_MEDIAN_S = 0.1  # assumption: half of 200 ms, the middle of 100-400 ms
BLINK_DURATION_SIGMA = 0.35  # assumption: keeps ~95 % of blinks inside 100-400 ms

# Class edges, docs/method.md sec. 2 defaults (the last edge caps the open last class).
SACCADE_MAGNITUDE_EDGES = (2.0, 4.0, 7.0, 11.0, 16.0, 24.0, 35.0)  # 35 = practical yaw range
DIRECTION_EDGES = tuple(-22.5 + 45.0 * k for k in range(9))
FIXATION_MAGNITUDE_EDGES = (0.0, 0.5, 1.0, 1.5, 2.0)  # below the 2 deg threshold by definition
DURATION_EDGES = tuple(0.1 * 2.0**k for k in range(8))  # log scale from 0.1 s (100 ms nodes)
BLINK_DURATION_EDGES = tuple(0.05 * 2.0 ** (k / 2) for k in range(5))  # 0.05 ... 0.2 s
BLINK_INTERVAL_EDGES = tuple(0.3 * 2.0**k for k in range(8))  # log scale from 0.3 s

# How strongly an element repeats its class on the next occurrence (temporal coherency).
# The paper finds successive saccades keep their direction; it gives no strengths, so these
# are assumptions, chosen moderate.
DIRECTION_PERSISTENCE = 0.4
MAGNITUDE_PERSISTENCE = 0.2
DURATION_PERSISTENCE = 0.15
BLINK_INTERVAL_PERSISTENCE = 0.25

AVERSION_SIGMA = 0.8  # assumption: log-normal spread of aversion durations
FIXATION_SIGMA = 0.8  # assumption: log-normal spread of mutual-gaze durations
INTERVAL_SIGMA = 0.6  # assumption: blink intervals are log-normal (V bentivoglio: rates are)


@dataclass(frozen=True)
class Recipe:
    """What distinguishes one built-in model from another."""

    name: str
    emotion: str
    description: str
    mutual_gaze_share: float
    aversion_median_s: float
    magnitude_decay_deg: float
    blinks_per_min: float
    direction_weights: tuple[float, ...] = (1.0,) * 8
    fixation_magnitude_p: tuple[float, ...] = (0.25, 0.35, 0.25, 0.15)
    notes: tuple[str, ...] = ()


TALKING = Recipe(
    name="talking",
    emotion="talking",
    description="Speaker in ordinary conversation, built from published statistics.",
    mutual_gaze_share=MUTUAL_GAZE_SPEAKING,
    aversion_median_s=1.0,  # assumption: aversions of about a second while speaking
    magnitude_decay_deg=MAGNITUDE_DECAY_DEG,
    blinks_per_min=BLINKS_PER_MIN_CONVERSATION,
    notes=(
        "mutual gaze 41 % while speaking (Argyle & Cook via Eyes Alive)",
        "saccade magnitude and direction distributions of Eyes Alive",
        "26 blinks/min in conversation (Bentivoglio 1997)",
    ),
)

LISTENING = Recipe(
    name="listening",
    emotion="listening",
    description="Listener in ordinary conversation, built from published statistics.",
    mutual_gaze_share=MUTUAL_GAZE_LISTENING,
    aversion_median_s=0.6,  # assumption: listeners look away more briefly
    magnitude_decay_deg=MAGNITUDE_DECAY_DEG,
    # assumption: between rest (17) and conversation (26); listeners do not speak
    blinks_per_min=0.5 * (BLINKS_PER_MIN_REST + BLINKS_PER_MIN_CONVERSATION),
    notes=(
        "mutual gaze 75 % while listening (Argyle & Cook via Eyes Alive)",
        "blink rate between rest and conversation (Bentivoglio 1997), an assumption",
    ),
)

# The paper's "happy" condition is ordinary everyday conversation of a speaker.
HAPPY = replace(
    TALKING,
    name="happy",
    emotion="happy",
    description="Happy = ordinary conversation while speaking, the paper's own definition.",
    notes=TALKING.notes + ("happy is the paper's ordinary-conversation condition (Iwao et al.)",),
)

NEUTRAL = Recipe(
    name="neutral",
    emotion="neutral",
    description="Talking and listening pooled; the base for emotion intensity.",
    mutual_gaze_share=0.5 * (MUTUAL_GAZE_SPEAKING + MUTUAL_GAZE_LISTENING),
    aversion_median_s=0.8,
    magnitude_decay_deg=MAGNITUDE_DECAY_DEG,
    blinks_per_min=0.5 * (TALKING.blinks_per_min + LISTENING.blinks_per_min),
    notes=("the mean of the talking and listening recipes",),
)

# Sad: gaze averted more, longer and downward (the paper's finding; V adams_kleck).
SAD = replace(
    HAPPY,
    name="sad",
    emotion="sad",
    description="Sad: more, longer and more downward aversions than happy.",
    mutual_gaze_share=0.30,  # assumption: clearly below the speaker's 41 %
    aversion_median_s=1.6,  # assumption: longer aversions
    magnitude_decay_deg=MAGNITUDE_DECAY_DEG * 1.2,  # assumption: somewhat larger aversions
    # sectors 0, 45, ... 315 deg: upward ones halved, downward ones raised (the paper: sad
    # saccades go downward more often)
    direction_weights=(1.0, 0.5, 0.5, 0.5, 1.0, 1.8, 2.5, 1.8),
    notes=(
        "derived from happy: no emotion-labelled recordings are available",
        "more downward saccades when sad (Iwao et al.); averted gaze reads as sadness "
        "(Adams & Kleck)",
        "mutual gaze 30 %, aversion median 1.6 s, magnitudes x1.2: assumptions",
    ),
)

# Angry: direct gaze (V adams_kleck: direct gaze reads as anger / joy).
ANGRY = replace(
    HAPPY,
    name="angry",
    emotion="angry",
    description="Angry: more direct gaze than happy, shorter and smaller aversions.",
    mutual_gaze_share=0.60,  # assumption: well above the speaker's 41 %
    aversion_median_s=0.7,  # assumption: shorter aversions
    magnitude_decay_deg=MAGNITUDE_DECAY_DEG * 0.8,  # assumption: smaller aversions
    fixation_magnitude_p=(0.4, 0.35, 0.17, 0.08),  # assumption: rests on the partner's eyes
    notes=(
        "derived from happy: no emotion-labelled recordings are available",
        "direct gaze reads as anger (Adams & Kleck)",
        "mutual gaze 60 %, aversion median 0.7 s, magnitudes x0.8: assumptions",
    ),
)

RECIPES = (NEUTRAL, HAPPY, ANGRY, SAD, TALKING, LISTENING)


# --- building blocks --------------------------------------------------------------------------


def _normal_cdf(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def lognormal_masses(edges: tuple[float, ...], median: float, sigma: float) -> np.ndarray:
    """Probability of each class under a log-normal; the tails fold into the end classes."""
    cdf = [_normal_cdf((math.log(e) - math.log(median)) / sigma) for e in edges]
    masses = np.diff(cdf)
    masses[0] += cdf[0]
    masses[-1] += 1.0 - cdf[-1]
    return masses / masses.sum()


def exponential_masses(edges: tuple[float, ...], decay: float) -> np.ndarray:
    """Class masses of a density proportional to exp(-x / decay) above edges[0]."""
    survival = [math.exp(-(e - edges[0]) / decay) for e in edges]
    masses = -np.diff(survival)
    masses[-1] += survival[-1]
    return masses / masses.sum()


def persistent_matrix(p: np.ndarray, persistence: float, neighbour: float = 0.0,
                      circular: bool = False) -> np.ndarray:
    """Transition matrix that repeats the class with extra weight, else follows ``p``.

    ``T[l] = (1 - persistence - neighbour) * p + persistence * e_l + neighbour * (adjacent
    classes of l)``: the stationary distribution stays close to ``p`` while successive
    occurrences keep their class more often than chance (the paper's temporal coherency).
    """
    n = len(p)
    base = (1.0 - persistence - neighbour) * np.tile(p, (n, 1)) + persistence * np.eye(n)
    if neighbour:
        for row in range(n):
            near = [row - 1, row + 1]
            near = [k % n for k in near] if circular else [k for k in near if 0 <= k < n]
            for k in near:
                base[row, k] += neighbour / len(near)
    return base / base.sum(axis=1, keepdims=True)


def class_means(chain: ElementChain) -> np.ndarray:
    """Mean of the value drawn inside each class (uniform or log-uniform)."""
    lo, hi = chain.edges[:-1], chain.edges[1:]
    if chain.scale == "log":
        return (hi - lo) / np.log(hi / lo)
    return 0.5 * (lo + hi)


def stationary(matrix: np.ndarray) -> np.ndarray:
    """Stationary distribution of a row-stochastic matrix."""
    values, vectors = np.linalg.eig(matrix.T)
    v = np.real(vectors[:, np.argmin(np.abs(values - 1.0))])
    return v / v.sum()


def mean_value(chain: ElementChain) -> float:
    """Long-run mean of the values a chain draws."""
    return float(stationary(chain.transitions) @ class_means(chain))


def _chain(edges, scale, p, persistence, **kw) -> ElementChain:
    p = np.asarray(p, dtype=float)
    return ElementChain(
        edges=np.asarray(edges, dtype=float), scale=scale, initial=p,
        transitions=persistent_matrix(p, persistence, **kw),
    )


def _duration_chain(median_s: float, sigma: float) -> ElementChain:
    return _chain(DURATION_EDGES, "log", lognormal_masses(DURATION_EDGES, median_s, sigma),
                  DURATION_PERSISTENCE)


def _solve(f, target: float, lo: float, hi: float) -> float:
    """Bisection on a log scale for an increasing function f."""
    for _ in range(80):
        mid = math.sqrt(lo * hi)
        if f(mid) < target:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def gaze_chain(transitions: np.ndarray) -> np.ndarray:
    """Probabilities of the next *gaze* state (saccade / fixation), blinks passed through."""
    t = transitions
    through_blink = t[:2, 2:3] @ t[2:3, :2] / (1.0 - t[2, 2])
    return t[:2, :2] + through_blink


def build(recipe: Recipe) -> MarkovModel:
    """One built-in model from its recipe."""
    median_interval = _solve(
        lambda m: mean_value(_chain(BLINK_INTERVAL_EDGES, "log",
                                    lognormal_masses(BLINK_INTERVAL_EDGES, m, INTERVAL_SIGMA),
                                    BLINK_INTERVAL_PERSISTENCE)),
        60.0 / recipe.blinks_per_min, 0.05, 60.0,
    )
    interval = _chain(
        BLINK_INTERVAL_EDGES, "log",
        lognormal_masses(BLINK_INTERVAL_EDGES, median_interval, INTERVAL_SIGMA),
        BLINK_INTERVAL_PERSISTENCE,
    )
    blink_rate_hz = 1.0 / mean_value(interval)
    aversion = _duration_chain(recipe.aversion_median_s, AVERSION_SIGMA)
    mean_aversion = mean_value(aversion)

    # State chain as analysis of such motion would count it: a gaze sequence ends in a blink
    # when a blink falls inside it; a blink lands in an aversion in proportion to time.
    share = recipe.mutual_gaze_share
    p_sb = blink_rate_hz * mean_aversion / (1.0 + blink_rate_hz * mean_aversion)

    def fixation_share(median_f: float) -> float:
        fixation = _duration_chain(median_f, FIXATION_SIGMA)
        mean_f = mean_value(fixation)
        p_fb = blink_rate_hz * mean_f / (1.0 + blink_rate_hz * mean_f)
        t = _state_matrix(p_sb, p_fb, 1.0 - share)
        pi = stationary(gaze_chain(t))
        return pi[1] * mean_f / (pi[0] * mean_aversion + pi[1] * mean_f)

    median_f = _solve(fixation_share, share, 0.02, 60.0)
    fixation_duration = _duration_chain(median_f, FIXATION_SIGMA)
    mean_f = mean_value(fixation_duration)
    p_fb = blink_rate_hz * mean_f / (1.0 + blink_rate_hz * mean_f)
    transitions = _state_matrix(p_sb, p_fb, 1.0 - share)

    elements = _elements(recipe, aversion, fixation_duration, interval)
    # Recordings start in a state in proportion to the time spent in it; blinks are brief.
    blink_share = min(0.05, blink_rate_hz * BLINK_DURATION_MEDIAN_S)
    initial = np.array([(1 - share) * (1 - blink_share), share * (1 - blink_share), blink_share])
    return MarkovModel(
        name=recipe.name,
        emotion=recipe.emotion,
        description=recipe.description,
        initial=initial,
        transitions=transitions,
        elements=elements,
        provenance=_provenance(recipe, share),
    )


def _elements(recipe: Recipe, aversion: ElementChain, fixation_duration: ElementChain,
              interval: ElementChain) -> dict[str, dict[str, ElementChain]]:
    """The element chains of a recipe's model, with the durations and intervals solved."""
    directions = np.asarray(DIRECTION_PERCENT) * np.asarray(recipe.direction_weights)
    directions /= directions.sum()
    blink_duration = lognormal_masses(BLINK_DURATION_EDGES, BLINK_DURATION_MEDIAN_S,
                                      BLINK_DURATION_SIGMA)
    return {
        "saccade": {
            "magnitude_deg": _chain(
                SACCADE_MAGNITUDE_EDGES, "linear",
                exponential_masses(SACCADE_MAGNITUDE_EDGES, recipe.magnitude_decay_deg),
                MAGNITUDE_PERSISTENCE),
            "direction_deg": _chain(DIRECTION_EDGES, "circular", directions,
                                    DIRECTION_PERSISTENCE, neighbour=0.1, circular=True),
            "duration_s": aversion,
        },
        "fixation": {
            "magnitude_deg": _chain(FIXATION_MAGNITUDE_EDGES, "linear",
                                    recipe.fixation_magnitude_p, MAGNITUDE_PERSISTENCE),
            "duration_s": fixation_duration,
        },
        "blink": {
            "duration_s": _chain(BLINK_DURATION_EDGES, "log", blink_duration, 0.1),
            "interval_s": interval,
        },
    }


def _provenance(recipe: Recipe, share: float) -> dict:
    """What a literature model records of how it was made."""
    return {
        "source": "literature",
        "built_by": "python -m usdgaze.model.literature",
        "fitted_on": "none: published statistics (docs/method.md sec. 5)",
        "emotion_labelled_data": False,
        "notes": list(recipe.notes),
        "references": sorted(REFERENCES.values()),
        "targets": {
            "mutual_gaze_share": round(share, 4),
            "blinks_per_min": round(recipe.blinks_per_min, 4),
            "aversion_median_s": recipe.aversion_median_s,
        },
    }


def _state_matrix(p_sb: float, p_fb: float, p_bs: float) -> np.ndarray:
    """saccade / fixation / blink transitions over sequences (zero diagonal)."""
    return np.array([
        [0.0, 1.0 - p_sb, p_sb],
        [1.0 - p_fb, 0.0, p_fb],
        [p_bs, 1.0 - p_bs, 0.0],
    ])


def build_all() -> list[MarkovModel]:
    return [build(recipe) for recipe in RECIPES]


def main(argv: list[str] | None = None) -> int:
    from usdgaze.io.model_file import write_model

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m usdgaze.model.literature OUT_DIR", file=sys.stderr)
        return 2
    out = Path(args[0])
    out.mkdir(parents=True, exist_ok=True)
    for model in build_all():
        write_model(model, out / f"{model.name}.json")
        print(f"{model.name}: {model.sha256}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
