"""The paper's first-order Markov model of eye movement, as plain data and numpy.

A model has two layers of chains (Iwao et al., sec. 3; docs/method.md sec. 1-2):

* the *state chain* over sequences: initial probabilities and a transition matrix over the
  states ``saccade`` (gaze averted from the reference), ``fixation`` (fixational
  micro-movement near the reference) and ``blink``; runs of one state are merged into one
  sequence, so the diagonal is zero;
* per state, one *element chain* per element (saccade: magnitude, direction, duration;
  fixation: magnitude, duration; blink: duration, interval): class edges, initial class
  probabilities and the class transition matrix between successive occurrences of that
  state.

The model knows no file format; :func:`model_to_dict` / :func:`model_from_dict` turn it into
the JSON-ready dictionary that ``schemas/model.schema.json`` describes, and
:func:`canonical_json` is the byte form whose sha256 identifies a model in gaze layers.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from usdgaze.errors import ModelError

FORMAT_NAME = "usdgaze-model"
#: version 2 adds the fixation level (``fixation_level``, decision 017); a model without it
#: is written as version 1, byte for byte as before, so its sha256 and its layers stay
#: version 3 adds the runs' end chances (``fixation_level.<group>.run_end``, decision 045);
#: a version-2 model is written as version 2, byte for byte as before
FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)

STATES: tuple[str, ...] = ("saccade", "fixation", "blink")
SACCADE, FIXATION, BLINK = range(3)

#: Elements per state, in the paper's order. Units are part of the names.
ELEMENTS: dict[str, tuple[str, ...]] = {
    "saccade": ("magnitude_deg", "direction_deg", "duration_s"),
    "fixation": ("magnitude_deg", "duration_s"),
    "blink": ("duration_s", "interval_s"),
}

#: How a value is drawn inside a class: uniform, log-uniform, or uniform on a circle.
SCALES = ("linear", "log", "circular")

ROW_TOLERANCE = 1e-6
# Physically possible element values: no sequence is shorter than 10 ms or longer than an
# hour, no eye turns more than 180 degrees.
_EDGE_RANGES = {"duration_s": (0.01, 3600.0), "interval_s": (0.01, 3600.0),
                "magnitude_deg": (0.0, 180.0)}


def edge_limits(element: str) -> tuple[float, float]:
    """The range a model file's class edges of ``element`` must lie in."""
    return _EDGE_RANGES.get(element, (-math.inf, math.inf))
_TOP_KEYS = {"format", "version", "name", "emotion", "description", "node_s", "threshold_deg",
             "states", "initial", "transitions", "elements", "provenance", "fixation_level"}
_ELEMENT_KEYS = {"scale", "edges", "initial", "transitions"}
_DIGITS = 12  # probabilities and edges are stored rounded to 12 significant digits


def _round(x: float) -> float:
    """Fixed float formatting for the canonical form: 12 significant digits."""
    if x == 0.0:
        return 0.0
    return float(f"{x:.{_DIGITS}g}")


@dataclass(frozen=True, eq=False)
class ElementChain:
    """Classes of one element and the first-order chain over them.

    Attributes
    ----------
    edges:
        ``n + 1`` increasing class edges; class ``k`` is ``[edges[k], edges[k+1])``. The last
        edge caps the open last class (the largest value seen in the data).
    scale:
        ``linear`` (uniform inside a class), ``log`` (log-uniform) or ``circular`` (degrees,
        uniform, wrapped to ``[0, 360)``).
    initial:
        ``n`` initial class probabilities.
    transitions:
        ``n x n`` matrix, ``transitions[l, m] = P(class m at occurrence t+1 | class l at t)``.
    """

    edges: np.ndarray
    scale: str
    initial: np.ndarray
    transitions: np.ndarray

    @property
    def n_classes(self) -> int:
        return len(self.initial)

    def value_in_class(self, k: int, u: float) -> float:
        """The value at uniform ``u`` in ``[0, 1)`` inside class ``k``."""
        lo, hi = float(self.edges[k]), float(self.edges[k + 1])
        if self.scale == "log":
            return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        value = lo + u * (hi - lo)
        if self.scale == "circular":
            value %= 360.0
        return value

    def class_of(self, value: float) -> int:
        """The class a value falls in (clamped to the first / last class)."""
        if self.scale == "circular":
            lo = float(self.edges[0])
            value = lo + (value - lo) % 360.0
        k = int(np.searchsorted(self.edges, value, side="right")) - 1
        return min(max(k, 0), self.n_classes - 1)

    def classes_of(self, values) -> np.ndarray:
        """:meth:`class_of` of every value at once."""
        values = np.asarray(values, dtype=float)
        if self.scale == "circular":
            lo = float(self.edges[0])
            values = lo + np.remainder(values - lo, 360.0)
        k = np.searchsorted(self.edges, values, side="right") - 1
        return np.clip(k, 0, self.n_classes - 1)


@dataclass(frozen=True, eq=False)
class MarkovModel:
    """A fitted (or literature-built) model for one emotion; rows are checked on creation."""

    name: str
    emotion: str
    initial: np.ndarray
    transitions: np.ndarray
    elements: dict[str, dict[str, ElementChain]]
    node_s: float = 0.1
    threshold_deg: float = 2.0
    description: str = ""
    provenance: dict[str, Any] = field(default_factory=dict)
    #: fixations inside sequences (:mod:`usdgaze.model.fixation_level`); None: version 1
    fixation_level: Any = None

    def __post_init__(self) -> None:
        _check_model(self)

    def element(self, state: str, name: str) -> ElementChain:
        return self.elements[state][name]

    @property
    def sha256(self) -> str:
        """sha256 (hex) of :func:`canonical_json` of this model."""
        return hashlib.sha256(canonical_json(self)).hexdigest()


# --- validation ---------------------------------------------------------------------------


def _check_probabilities(values: np.ndarray, where: str) -> None:
    if not np.all(np.isfinite(values)):
        raise ModelError(f"field '{where}' holds a value that is not a finite number")
    if np.any(values < 0):
        raise ModelError(f"field '{where}' holds a negative probability")
    total = float(values.sum())
    if abs(total - 1.0) > ROW_TOLERANCE:
        raise ModelError(f"field '{where}' sums to {total:.6g}, expected 1")


def _check_matrix(matrix: np.ndarray, n: int, where: str) -> None:
    if matrix.shape != (n, n):
        raise ModelError(f"field '{where}' must be a {n} x {n} matrix, got shape {matrix.shape}")
    for i, row in enumerate(matrix):
        _check_probabilities(row, f"{where}[{i}]")


def _check_chain(chain: ElementChain, where: str) -> None:
    n = chain.n_classes
    if n < 1:
        raise ModelError(f"field '{where}.initial' needs at least one class")
    if chain.scale not in SCALES:
        raise ModelError(f"field '{where}.scale' is '{chain.scale}', expected one of {SCALES}")
    edges = chain.edges
    if edges.shape != (n + 1,):
        raise ModelError(f"field '{where}.edges' needs {n + 1} edges for {n} classes")
    if not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
        raise ModelError(f"field '{where}.edges' must be finite and strictly increasing")
    if chain.scale == "log" and edges[0] <= 0:
        raise ModelError(f"field '{where}.edges' must be positive on a log scale")
    if chain.scale == "circular" and edges[-1] - edges[0] > 360.0 + 1e-9:
        raise ModelError(f"field '{where}.edges' span more than 360 degrees")
    low, high = _EDGE_RANGES.get(where.rsplit(".", 1)[-1], (-math.inf, math.inf))
    if chain.scale != "circular" and (edges[0] < low or edges[-1] > high):
        raise ModelError(f"field '{where}.edges' must lie within {low:g} ... {high:g}")
    _check_probabilities(chain.initial, f"{where}.initial")
    _check_matrix(chain.transitions, n, f"{where}.transitions")


def _check_model(model: MarkovModel) -> None:
    if not model.name or not isinstance(model.name, str):
        raise ModelError("field 'name' must be a non-empty string")
    if not model.emotion or not isinstance(model.emotion, str):
        raise ModelError("field 'emotion' must be a non-empty string")
    if not (math.isfinite(model.node_s) and model.node_s > 0):
        raise ModelError("field 'node_s' must be a positive number")
    if model.node_s > 10.0:
        raise ModelError(f"field 'node_s' is {model.node_s:.6g} s; a node lasts at most 10 s")
    if not (math.isfinite(model.threshold_deg) and model.threshold_deg > 0):
        raise ModelError("field 'threshold_deg' must be a positive number")
    if model.threshold_deg > 90.0:
        raise ModelError(f"field 'threshold_deg' is {model.threshold_deg:.6g} degrees; a saccade "
                         "threshold lies within 0 ... 90")
    if model.initial.shape != (len(STATES),):
        raise ModelError(f"field 'initial' must have {len(STATES)} entries ({', '.join(STATES)})")
    _check_probabilities(model.initial, "initial")
    _check_matrix(model.transitions, len(STATES), "transitions")
    # Runs of one state are merged into one sequence, so a state never follows itself.
    for i, state in enumerate(STATES):
        if model.transitions[i, i] != 0.0:
            raise ModelError(
                f"field 'transitions[{i}][{i}]' ({state} -> {state}) must be 0: runs of one "
                "state are merged into one sequence"
            )
    if model.transitions[SACCADE, FIXATION] + model.transitions[FIXATION, SACCADE] <= 0:
        raise ModelError("field 'transitions' never moves between saccade and fixation")
    for state, names in ELEMENTS.items():
        if state not in model.elements:
            raise ModelError(f"field 'elements.{state}' is missing")
        for name in names:
            if name not in model.elements[state]:
                raise ModelError(f"field 'elements.{state}.{name}' is missing")
            _check_chain(model.elements[state][name], f"elements.{state}.{name}")
    if model.element("saccade", "direction_deg").scale != "circular":
        raise ModelError("field 'elements.saccade.direction_deg.scale' must be 'circular'")
    if model.fixation_level is not None:
        from usdgaze.model.fixation_level import CHAINS

        for group, names in CHAINS.items():
            for name in names:
                _check_chain(model.fixation_level.chain(group, name),
                             f"fixation_level.{group}.{name}")


# --- dictionary form ----------------------------------------------------------------------


def _floats(values: np.ndarray) -> list:
    return [_round(float(v)) for v in np.asarray(values, dtype=float).ravel()]


def _matrix(values: np.ndarray) -> list:
    return [_floats(row) for row in np.asarray(values, dtype=float)]


def model_to_dict(model: MarkovModel) -> dict[str, Any]:
    """The JSON-ready dictionary of ``schemas/model.schema.json`` (floats rounded).

    A model without fixation-level tables is version 1 (as it always was); with them,
    version 2 and the key ``fixation_level``; with the runs' end chances too, version 3."""
    level = model.fixation_level
    out = {
        "format": FORMAT_NAME,
        "version": 1 if level is None else 2 if level.run_end is None else FORMAT_VERSION,
        "name": model.name,
        "emotion": model.emotion,
        "description": model.description,
        "node_s": _round(model.node_s),
        "threshold_deg": _round(model.threshold_deg),
        "states": list(STATES),
        "initial": _floats(model.initial),
        "transitions": _matrix(model.transitions),
        "elements": {
            state: {
                name: {
                    "scale": chain.scale,
                    "edges": _floats(chain.edges),
                    "initial": _floats(chain.initial),
                    "transitions": _matrix(chain.transitions),
                }
                for name, chain in model.elements[state].items()
            }
            for state in ELEMENTS
        },
        "provenance": model.provenance,
    }
    if model.fixation_level is not None:
        from usdgaze.model.fixation_level import to_dict

        out["fixation_level"] = to_dict(model.fixation_level, _floats, _matrix)
    return out


def _get(d: Mapping[str, Any], key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(d, Mapping):
        raise ModelError(f"field '{where or '(top level)'}' must be an object")
    if key not in d:
        raise ModelError(f"field '{where + '.' if where else ''}{key}' is missing")
    value = d[key]
    # bool is an int in Python; a JSON true/false is never a number here.
    if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
        raise ModelError(f"field '{where + '.' if where else ''}{key}' has the wrong type")
    if not isinstance(value, kind):
        raise ModelError(f"field '{where + '.' if where else ''}{key}' has the wrong type")
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _array(value: Any, where: str, ndim: int) -> np.ndarray:
    shape = "a list" if ndim == 1 else "a matrix"
    rows = [value] if ndim == 1 else value
    if not isinstance(value, list) or not all(isinstance(r, list) for r in rows) or not rows:
        raise ModelError(f"field '{where}' must be {shape} of numbers")
    if not all(_is_number(v) for r in rows for v in r):
        raise ModelError(f"field '{where}' must hold numbers only")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"field '{where}' must be {shape} of finite numbers") from None
    if arr.ndim != ndim or (ndim == 2 and arr.shape[0] == 0):
        raise ModelError(f"field '{where}' must be {shape} of numbers")
    return arr


def _number(value: Any, where: str) -> float:
    try:
        return float(value)
    except OverflowError:
        raise ModelError(f"field '{where}' is too large") from None


def _known_keys(data: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ModelError(f"field '{where}{unknown[0]}' is not part of the model format")


def model_from_dict(data: Any) -> MarkovModel:
    """Build and check a model from its dictionary form.

    Raises
    ------
    ModelError
        naming the first field that is missing, mistyped or breaks an invariant (a row that
        does not sum to 1, edges that do not increase, an unknown version).
    """
    if not isinstance(data, Mapping):
        raise ModelError("a model file must hold a JSON object")
    _known_keys(data, _TOP_KEYS, "")
    fmt = _get(data, "format", "", str)
    if fmt != FORMAT_NAME:
        raise ModelError(f"field 'format' is '{fmt}', expected '{FORMAT_NAME}'")
    version = _get(data, "version", "", int)
    if version not in READABLE_VERSIONS:
        raise ModelError(
            f"field 'version' is {version}; this usdgaze reads model versions "
            f"{', '.join(map(str, READABLE_VERSIONS))}"
        )
    states = _get(data, "states", "", list)
    if tuple(states) != STATES:
        raise ModelError(f"field 'states' must be {list(STATES)}")
    elements_in = _get(data, "elements", "", dict)
    elements: dict[str, dict[str, ElementChain]] = {}
    _known_keys(elements_in, set(ELEMENTS), "elements.")
    for state, names in ELEMENTS.items():
        state_in = _get(elements_in, state, "elements", dict)
        _known_keys(state_in, set(names), f"elements.{state}.")
        elements[state] = {}
        for name in names:
            where = f"elements.{state}.{name}"
            elements[state][name] = _read_chain(_get(state_in, name, f"elements.{state}", dict),
                                                where)
    fixation_level = None
    if version >= 2:
        if "fixation_level" not in data:
            raise ModelError("field 'fixation_level' is missing (a model of version 2 or later has one)")
        from usdgaze.model.fixation_level import from_dict

        fixation_level = from_dict(data["fixation_level"], _read_chain, version)
    elif "fixation_level" in data:
        raise ModelError("field 'fixation_level' needs model version 2 (this file says 1)")
    return MarkovModel(
        name=_get(data, "name", "", str),
        emotion=_get(data, "emotion", "", str),
        description=_get(data, "description", "", str) if "description" in data else "",
        node_s=_number(_get(data, "node_s", "", (int, float)), "node_s"),
        threshold_deg=_number(_get(data, "threshold_deg", "", (int, float)), "threshold_deg"),
        initial=_array(_get(data, "initial", "", list), "initial", 1),
        transitions=_array(_get(data, "transitions", "", list), "transitions", 2),
        elements=elements,
        provenance=_provenance(data),
        fixation_level=fixation_level,
    )


def _read_chain(raw: Any, where: str) -> ElementChain:
    if not isinstance(raw, Mapping):
        raise ModelError(f"field '{where}' must be an object")
    _known_keys(raw, _ELEMENT_KEYS, where + ".")
    return ElementChain(
        edges=_array(_get(raw, "edges", where, list), f"{where}.edges", 1),
        scale=_get(raw, "scale", where, str),
        initial=_array(_get(raw, "initial", where, list), f"{where}.initial", 1),
        transitions=_array(_get(raw, "transitions", where, list), f"{where}.transitions", 2),
    )


def _provenance(data: Mapping[str, Any]) -> dict[str, Any]:
    if "provenance" not in data:
        return {}
    prov = dict(_get(data, "provenance", "", dict))
    try:
        json.dumps(prov, allow_nan=False)
    except (ValueError, TypeError):
        raise ModelError("field 'provenance' holds a value JSON cannot store (NaN, infinity)") from None
    return prov


def canonical_json(model: MarkovModel) -> bytes:
    """The canonical byte form: sorted keys, no white space, floats at 12 significant digits.

    Its sha256 is what a gaze layer records, so the same model gives the same digest however
    its file was indented.
    """
    text = json.dumps(
        model_to_dict(model), sort_keys=True, separators=(",", ":"), ensure_ascii=True,
        allow_nan=False,
    )
    return text.encode("ascii")


def normalized_rows(matrix: np.ndarray) -> np.ndarray:
    """Rows divided by their sums (removes the rounding left by the 12-digit form)."""
    sums = matrix.sum(axis=-1, keepdims=True)
    return matrix / np.where(sums > 0, sums, 1.0)
