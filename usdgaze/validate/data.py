"""Validation reads layers through the USD adapter (``usdgaze.usd.gaze_data``)."""

from usdgaze.usd.gaze_data import (  # noqa: F401
    Attribute,
    Eye,
    GazeData,
    open_stage,
    read_from_stage,
    read_gaze,
    read_layer,
    read_stage,
)
