"""Markov models of eye movement: plain data and numpy, no USD and no file formats."""

from usdgaze.model.markov import (
    BLINK,
    ELEMENTS,
    FIXATION,
    SACCADE,
    STATES,
    ElementChain,
    MarkovModel,
    canonical_json,
    model_from_dict,
    model_to_dict,
)

__all__ = [
    "BLINK",
    "ELEMENTS",
    "FIXATION",
    "SACCADE",
    "STATES",
    "ElementChain",
    "MarkovModel",
    "canonical_json",
    "model_from_dict",
    "model_to_dict",
]
