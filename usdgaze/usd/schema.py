"""Register usdgaze's codeless GazeAPI schema with USD (idempotent, on import)."""

from __future__ import annotations

from pxr import Plug, Usd

from usdgaze.resources import schemas_dir

GAZE_API = "GazeAPI"


def register() -> None:
    folder = schemas_dir() / "usd"
    Plug.Registry().RegisterPlugins(str(folder))


def is_registered() -> bool:
    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(GAZE_API) is not None


register()
