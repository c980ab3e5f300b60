"""Opening USD files: the one place usdgaze asks USD to read a file it was given.

Two shapes, one function each. :func:`open_layer` opens one layer alone through Sdf, no
composition: a gaze layer as validation, renders and audits read it in bulk.
:func:`open_stage` composes a stage (a shot, a character asset, a look-at target's scene)
after :mod:`usdgaze.usd.precheck` has checked every layer it brings in. Both catch USD's
diagnostics, and every failure is one :class:`~usdgaze.errors.ReadError` naming the file
(exit 4). Usd itself (and the GazeAPI registration with it) is imported only to compose: a
layer needs Sdf alone, which keeps renders of a layer lighter.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from pxr import Sdf, Tf

from usdgaze.errors import ReadError
from usdgaze.usd.contract import tf_message
from usdgaze.usd.diagnostics import captured
from usdgaze.usd.precheck import MAX_ASSET_BYTES, MAX_LAYER_BYTES, check_file, compose

__all__ = ["MAX_ASSET_BYTES", "file_sha256", "open_layer", "open_stage", "open_stage_sha256"]


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def open_layer(path: str | os.PathLike) -> Sdf.Layer:
    """One layer for reading, uncomposed; every failure is one ReadError line (exit 4)."""
    path = Path(path)
    check_file(path)  # USD's text parser must never see a file that could crash it
    error = ""
    with captured() as found:  # USD's warnings never reach the console
        try:
            layer = Sdf.Layer.FindOrOpen(str(path))
        except Tf.ErrorException as exc:
            layer, error = None, tf_message(exc)
    error = error or found.first
    if layer is None:
        raise ReadError(f"{path}: not a readable USD layer" + (f" ({error})" if error else ""))
    return layer


def open_stage(path: str | os.PathLike, what: str = "stage",
               max_bytes: int = MAX_LAYER_BYTES):
    """The composed stage, every payload loaded, GazeAPI known; ``what`` says in messages
    what the file was meant to be ("stage", "asset"). A character asset or a set may be
    far larger than a layer: pass ``max_bytes=MAX_ASSET_BYTES``."""
    import usdgaze.usd.schema  # noqa: F401 - registers GazeAPI before USD reads the stage

    path = Path(path)
    try:  # compose checks the file (and every layer it brings in) before USD reads it
        stage = compose(path, load_all=True, what=what, max_bytes=max_bytes)
    except OSError as exc:
        raise ReadError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except Tf.ErrorException as exc:
        detail = tf_message(exc).rsplit(" : '", 1)[-1].strip(" '")  # USD's "Error in ... : '"
        raise ReadError(f"{path}: not a readable USD {what} ({detail})") from None
    if stage is None:
        raise ReadError(f"{path}: not a readable USD {what}")
    return stage


def open_stage_sha256(path: str | os.PathLike, what: str = "asset",
                      max_bytes: int = MAX_ASSET_BYTES):
    """:func:`open_stage` and the sha256 of its root file, which a layer records so that an
    audit can tell the file changed (an asset, a look-at target's stage)."""
    stage = open_stage(path, what, max_bytes)
    try:
        return stage, file_sha256(path)
    except OSError as exc:
        raise ReadError(f"{path}: cannot read the {what} ({exc.strerror})") from None
