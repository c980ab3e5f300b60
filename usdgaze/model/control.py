"""Emotion control beyond the paper (docs/method.md sec. 4): intensity, talking / listening
modes, per-character individuality and emotion timelines, as models made from models.

Every control is a log-linear combination of fitted models, row by row:

    log p(row) = sum_i w_i log p_i(row)   (then normalised),

and the same combination of their class edges (of the logarithms on a log scale), so an
emotion whose durations were derived by scaling edges (sad = happy with aversions x1.5)
scales with the intensity as well:

* intensity alpha: weights (1 - alpha, alpha) on (base, emotion); alpha = 1 is the emotion's
  model, 0 the base (default ``neutral``), above 1 exaggerates;
* mode M (``talking`` / ``listening``): weights (1, 1, -1) on (M, emotion, talking): the
  emotion's difference from ordinary conversation while speaking (the paper's happy, which
  the emotions are derived from) applied to the mode;
* individuality sigma: each row and each duration scale multiplied by exp(sigma z), z
  standard normal from a stream keyed by the character's name (not the shot), so a character
  keeps its personality from shot to shot.

An entry that is zero in any model stays zero (a forbidden transition stays forbidden), and
the models must have the same classes. Nothing here is random except through ``Streams``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from usdgaze.errors import ModelError, UsageError
from usdgaze.model.markov import ELEMENTS, ElementChain, MarkovModel

MAX_INTENSITY = 3.0
MAX_INDIVIDUALITY = 1.0
MODES = ("talking", "listening")
#: the model the emotions are derived from (happy = talking: conversation while speaking)
MODE_REFERENCE = "talking"


def _combine_rows(rows: Sequence[np.ndarray], weights: Sequence[float]) -> np.ndarray:
    """Log-linear combination of row-stochastic arrays (1-D or 2-D), rows renormalised."""
    stack = np.stack([np.asarray(r, dtype=float) for r in rows])
    zero = np.any(stack <= 0.0, axis=0)
    with np.errstate(divide="ignore"):
        logs = np.log(np.where(zero, 1.0, stack))
    mixed = np.tensordot(np.asarray(weights, dtype=float), logs, axes=1)
    mixed = np.where(zero, -np.inf, mixed)
    top = np.max(mixed, axis=-1, keepdims=True)
    out = np.where(zero, 0.0, np.exp(mixed - np.where(np.isfinite(top), top, 0.0)))
    total = out.sum(axis=-1, keepdims=True)
    # a row with no entry left (cannot happen with smoothed models): the first model's row
    return np.where(total > 0, out / np.where(total > 0, total, 1.0), stack[0])


def _combine_edges(chains: Sequence[ElementChain], weights: Sequence[float],
                   where: str, low: float | None = None, high: float | None = None) -> np.ndarray:
    edges = np.stack([c.edges for c in chains])
    w = np.asarray(weights, dtype=float)
    if chains[0].scale == "log":
        out = np.exp(np.tensordot(w, np.log(edges), axes=1))
    else:
        out = np.tensordot(w, edges, axes=1)
    if low is not None:
        out = np.maximum(out, low)
    if high is not None:
        out = np.minimum(out, high)
    for k in range(1, out.size):  # extrapolation may bunch edges: keep them increasing
        out[k] = max(out[k], out[k - 1] * (1 + 1e-9) + 1e-9)
    if high is not None and out[-1] > high:
        raise ModelError(f"{where}: the classes collapse at this intensity; use a smaller one")
    return out


def check_combinable(models: Sequence[MarkovModel]) -> None:
    """ModelError unless the models share classes, threshold and node length."""
    first = models[0]
    for m in models[1:]:
        for state, names in ELEMENTS.items():
            for el in names:
                a, b = first.element(state, el), m.element(state, el)
                if a.n_classes != b.n_classes or a.scale != b.scale:
                    raise ModelError(f"models '{first.name}' and '{m.name}' have different "
                                     f"classes for {state}.{el}; they cannot be combined")
        if m.threshold_deg != first.threshold_deg or m.node_s != first.node_s:
            raise ModelError(f"models '{first.name}' and '{m.name}' were analysed with "
                             "different thresholds or nodes; they cannot be combined")


def combine(models: Sequence[MarkovModel], weights: Sequence[float], name: str,
            emotion: str) -> MarkovModel:
    """The log-linear combination of ``models`` (same classes) with ``weights``."""
    check_combinable(models)
    first = models[0]
    threshold = first.threshold_deg
    elements: dict[str, dict[str, ElementChain]] = {}
    for state, names in ELEMENTS.items():
        elements[state] = {}
        for el in names:
            chains = [m.element(state, el) for m in models]
            low = high = None
            if state == "saccade" and el == "magnitude_deg":
                low = threshold  # an aversion lies beyond the threshold
            elif state == "fixation" and el == "magnitude_deg":
                low, high = 0.0, threshold
            elif el in ("duration_s", "interval_s"):
                low = 0.01
            elements[state][el] = ElementChain(
                edges=chains[0].edges.copy() if chains[0].scale == "circular"
                else _combine_edges(chains, weights, f"{state}.{el}", low, high),
                scale=chains[0].scale,
                initial=_combine_rows([c.initial for c in chains], weights),
                transitions=_combine_rows([c.transitions for c in chains], weights))
    return MarkovModel(name=name, emotion=emotion,
                       initial=_combine_rows([m.initial for m in models], weights),
                       transitions=_combine_rows([m.transitions for m in models], weights),
                       elements=elements, node_s=first.node_s, threshold_deg=threshold,
                       description=f"combined from {', '.join(m.name for m in models)}",
                       provenance={"combined_from": {m.name: m.sha256 for m in models},
                                   "weights": [float(w) for w in weights]},
                       fixation_level=_combine_levels(models, weights))


def _combine_levels(models: Sequence[MarkovModel], weights: Sequence[float]):
    """The fixation-level chains combined like the others when every model has them with
    the same classes; otherwise the first model's (None for a version-1 model)."""
    from usdgaze.model.fixation_level import CHAINS, FixationLevel

    levels = [m.fixation_level for m in models]
    if levels[0] is None or any(lv is None for lv in levels):
        return levels[0]
    if any(not np.array_equal(lv.chain(g, n).edges, levels[0].chain(g, n).edges)
           for lv in levels for g, names in CHAINS.items() for n in names):
        return levels[0]
    chains = {g: {n: ElementChain(
        edges=levels[0].chain(g, n).edges.copy(), scale=levels[0].chain(g, n).scale,
        initial=_combine_rows([lv.chain(g, n).initial for lv in levels], weights),
        transitions=_combine_rows([lv.chain(g, n).transitions for lv in levels], weights))
        for n in names} for g, names in CHAINS.items()}
    return FixationLevel(chains, levels[0].source)


def individualize(model: MarkovModel, sigma: float, stream) -> MarkovModel:
    """Each probability row, and each duration chain's time scale, perturbed by exp(sigma z)."""
    if sigma == 0:
        return model

    def rows(values: np.ndarray) -> np.ndarray:
        z = stream.normals(values.size).reshape(values.shape)
        return _combine_rows([values * np.exp(sigma * z)], [1.0])

    elements = {}
    for state, names in ELEMENTS.items():
        elements[state] = {}
        for el in names:
            c = model.element(state, el)
            edges = c.edges
            if el in ("duration_s", "interval_s"):
                edges = np.maximum(edges * math.exp(0.5 * sigma * float(stream.normals(1)[0])),
                                   0.01)
            elements[state][el] = replace(c, edges=edges, initial=rows(c.initial),
                                          transitions=rows(c.transitions))
    transitions = rows(model.transitions)
    np.fill_diagonal(transitions, 0.0)  # runs of one state stay merged
    transitions /= transitions.sum(axis=1, keepdims=True)
    return MarkovModel(name=f"{model.name}~", emotion=model.emotion, initial=rows(model.initial),
                       transitions=transitions, elements=elements, node_s=model.node_s,
                       threshold_deg=model.threshold_deg, description=model.description,
                       provenance=model.provenance, fixation_level=model.fixation_level)


def check_intensity(value: float, where: str = "intensity") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not 0.0 <= value <= MAX_INTENSITY:
        raise UsageError(f"'{value}' must be a number from 0 to {MAX_INTENSITY:g} "
                         "(1 is the model as fitted)", field=where)
    return float(value)


@dataclass(frozen=True)
class EmotionKey:
    """From ``frame`` on, ``emotion`` (a model) at ``intensity``."""

    frame: int
    emotion: str
    model: MarkovModel
    intensity: float = 1.0


@dataclass(frozen=True)
class EmotionControl:
    """What turns the shot's emotion into the model(s) its motion is sampled from."""

    keys: tuple[EmotionKey, ...]  # one key: a constant emotion; more: a timeline
    base: MarkovModel | None = None  # for intensities other than 1
    mode: MarkovModel | None = None
    reference: MarkovModel | None = None  # the talking model a mode is measured against
    blend_s: float = 0.5
    individuality: float = 0.0
    individuality_seed: int = 0
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def is_plain(self) -> bool:
        """One emotion at intensity 1, no mode, no individuality: the model itself."""
        return (len(self.keys) == 1 and self.keys[0].intensity == 1.0 and self.mode is None
                and self.individuality == 0.0)

    def models(self) -> dict[str, MarkovModel]:
        """Every model the shot uses, by name (what the layer records by sha256)."""
        out = {k.model.name: k.model for k in self.keys}
        for m in (self.base, self.mode, self.reference):
            if m is not None:
                out.setdefault(m.name, m)
        return out

    def model_for(self, key: EmotionKey, character: str) -> MarkovModel:
        """One key's effective model (cached): mode, then intensity, then individuality."""
        cache_key = (key.model.name, key.intensity, character)
        if cache_key in self._cache:
            return self._cache[cache_key]
        model = key.model
        if self.mode is not None and self.mode.name != MODE_REFERENCE:
            if model.name in MODES:
                model = self.mode
            else:
                model = combine([self.mode, model, self.reference], [1.0, 1.0, -1.0],
                                f"{model.name}+{self.mode.name}", key.emotion)
        if key.intensity != 1.0:
            if self.base is None:
                raise UsageError("needs a base model (built-in 'neutral')", field="intensity")
            model = combine([self.base, model], [1.0 - key.intensity, key.intensity],
                            f"{model.name}@{key.intensity:g}", key.emotion)
        if self.individuality:
            from usdgaze.synth.rng import Streams

            stream = Streams(self.individuality_seed, "individuality", character)["rows"]
            model = individualize(model, self.individuality, stream)
        self._cache[cache_key] = model
        return model

    def to_metadata(self) -> dict[str, Any]:
        """``emotionControl`` in the layer's provenance: every model by its role (the models
        themselves are recorded by sha256 under ``models``)."""
        out: dict[str, Any] = {"model": self.keys[0].model.name}
        if len(self.keys) > 1:
            out["timeline"] = format_timeline(self.keys)
            out["blendSeconds"] = float(self.blend_s)
        for role in ("base", "mode", "reference"):
            model = getattr(self, role)
            if model is not None:
                out[role] = model.name
        if self.individuality:
            out["individuality"] = float(self.individuality)
            out["individualitySeed"] = int(self.individuality_seed)
        return out


def format_timeline(keys: Sequence[EmotionKey]) -> str:
    """``FRAME:MODEL[@INTENSITY],...``, the ``--emotion-timeline`` syntax."""
    return ",".join(f"{k.frame}:{k.model.name}" + (f"@{k.intensity:g}" if k.intensity != 1.0
                                                   else "") for k in keys)


def parse_timeline(text: str, load, where: str = "emotion_timeline") -> tuple[EmotionKey, ...]:
    """``1001:sad,1049:happy@1.5`` -> keys; ``load(name)`` gives a model by name."""
    keys = []
    for part in str(text).split(","):
        part = part.strip()
        frame, sep, rest = part.partition(":")
        name, _, intensity = rest.partition("@")
        try:
            if not sep or not name.strip():
                raise ValueError
            frame_n = int(frame.strip())
            alpha = float(intensity) if intensity.strip() else 1.0
        except ValueError:
            raise UsageError(f"'{part}' is not FRAME:EMOTION[@INTENSITY] "
                             "(e.g. 1001:sad,1049:happy@1.5)", field=where) from None
        alpha = check_intensity(alpha, where)
        if keys and frame_n <= keys[-1].frame:
            raise UsageError(f"frame {frame_n} does not come after {keys[-1].frame}",
                             field=where)
        model = load(name.strip())
        keys.append(EmotionKey(frame_n, model.emotion, model, alpha))
    if not keys:
        raise UsageError("no keys", field=where)
    return tuple(keys)


def control_from_metadata(meta: dict, emotion: str, intensity: float, frame_start: int,
                          models: dict[str, MarkovModel]) -> EmotionControl:
    """The control a layer's provenance describes (``models``: the recorded models by name)."""
    def model(name):
        if name not in models:
            raise ModelError(f"the emotion control names model '{name}', which the layer's "
                             "models do not record")
        return models[name]

    if "timeline" in meta:
        keys = parse_timeline(meta["timeline"], model, "emotionControl.timeline")
    else:
        keys = (EmotionKey(frame_start, emotion, model(meta["model"]), float(intensity)),)
    return EmotionControl(
        keys=keys,
        base=model(meta["base"]) if "base" in meta else None,
        mode=model(meta["mode"]) if "mode" in meta else None,
        reference=model(meta["reference"]) if "reference" in meta else None,
        blend_s=float(meta.get("blendSeconds", 0.5)),
        individuality=float(meta.get("individuality", 0.0)),
        individuality_seed=int(meta.get("individualitySeed", 0)))


BLEND_STEPS = 8  # a blend between two emotions moves in eighths (each a cached model)


class ModelSchedule:
    """The effective model at each time of a shot (seconds from its first frame)."""

    def __init__(self, models: Sequence[MarkovModel], times_s: Sequence[float] = (0.0,),
                 blend_s: float = 0.0) -> None:
        self.models = list(models)
        self.times = [float(t) for t in times_s]
        self.blend_s = float(blend_s)
        self.threshold_deg = self.models[0].threshold_deg
        self._blends: dict[tuple[int, int], MarkovModel] = {}
        if len(self.models) > 1:
            check_combinable(self.models)

    @classmethod
    def constant(cls, model: MarkovModel) -> "ModelSchedule":
        return cls([model])

    @classmethod
    def for_shot(cls, control: EmotionControl, character: str, fps: float,
                 frame_start: int) -> "ModelSchedule":
        models = [control.model_for(k, character) for k in control.keys]
        times = [(k.frame - frame_start) / fps for k in control.keys]
        return cls(models, times, control.blend_s if len(models) > 1 else 0.0)

    def at(self, t: float) -> MarkovModel:
        if len(self.models) == 1:
            return self.models[0]
        half = 0.5 * self.blend_s
        k = 0
        while k + 1 < len(self.times) and t >= self.times[k + 1] - half:
            k += 1
        # inside the blend window around key k's time: part key k-1, part key k
        if k > 0 and half > 0 and t < self.times[k] + half:
            w = (t - (self.times[k] - half)) / self.blend_s
            step = min(BLEND_STEPS - 1, max(1, int(round(w * BLEND_STEPS))))
            cached = self._blends.get((k, step))
            if cached is None:
                a, b = self.models[k - 1], self.models[k]
                cached = combine([a, b], [1 - step / BLEND_STEPS, step / BLEND_STEPS],
                                 f"{a.name}>{b.name}@{step}/{BLEND_STEPS}", b.emotion)
                self._blends[(k, step)] = cached
            return cached
        return self.models[k]
