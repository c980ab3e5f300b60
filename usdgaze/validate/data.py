"""Validation reads layers through the USD adapter (``usdgaze.usd.gaze_data``)."""

from usdgaze.usd.gaze_data import (  # noqa: F401
    Attribute,
    Eye,
    GazeData,
    read_from_stage,
    read_gaze,
    read_layer,
    read_stage,
)
from usdgaze.usd.opening import open_stage  # noqa: F401
