"""A request for one shot, and the one place that checks it (below the command line).

The command line (``usdgaze generate``) and a manifest row (``batch``, ``farm``, ``validate``
of a manifest) both fill in a :class:`ShotRequest`; :func:`build_spec` holds every check of a
request and turns it into a :class:`usdgaze.shot.ShotSpec`, so both refuse exactly the same
requests (docs/decisions/023). Messages name the setting by its command-line flag, which is
also how ``usdgaze generate --help`` and the manifest schema spell it (``--min-blinks`` is the
manifest's ``min_blinks``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, make_dataclass, replace
from pathlib import Path
from typing import Any

from usdgaze.errors import UsageError, ref
from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin
from usdgaze.model.control import MODE_REFERENCE, EmotionControl, EmotionKey, parse_timeline
from usdgaze.options import OPTIONS
from usdgaze.shot import FrameRate, ShotSpec, SynthOptions, check_prim_name, check_seed, parse_frames

DEFAULT_BLEND_S = 0.5  # how long a timeline change takes unless --blend says


@dataclass(frozen=True)
class _Basics:
    """The request's fields beyond :data:`usdgaze.options.OPTIONS`."""

    seed: Any
    frames: str
    fps: str
    output: str | None = None
    shot: str | None = None  # None: the output file's stem
    character: str = "Character"
    emotion: str | None = None
    model: str | None = None  # a model file
    initial_state: str | None = None
    # emotion control beyond its options (command line only)
    base: str | None = None
    individuality_seed: int | None = None
    # the character's asset and where it looks
    asset: str | None = None
    rig: str | None = None
    eyes: tuple[str, str] | None = None
    target: str | None = None
    target_stage: str | None = None

    @classmethod
    def from_values(cls, values: Any) -> "ShotRequest":
        """From anything with the fields as attributes (parsed arguments); absent ones keep
        their defaults."""
        return cls(**{f.name: getattr(values, f.name) for f in fields(cls)
                      if hasattr(values, f.name)})


#: One field per option of :data:`usdgaze.options.OPTIONS` (its name and default) after the
#: basics: a new option needs no field here.
ShotRequest = make_dataclass(
    "ShotRequest", [(o.name, Any, field(default=o.default)) for o in OPTIONS],
    bases=(_Basics,), frozen=True, namespace={"__module__": __name__})
ShotRequest.__doc__ = """What was asked for one shot, as given (unchecked); every field has a flag
of the same name (``emotion_timeline`` is ``--emotion-timeline``)."""


def check_request(request: ShotRequest) -> None:
    """The checks that need no model: options given without what they modify, an output
    that would replace an input (``usdgaze/io/paths.py``)."""
    from usdgaze.io.paths import check_writes

    if request.output is not None:
        rig_file = request.rig if request.rig and os.path.isfile(request.rig) else None
        check_writes([("-o", request.output)],
                     [(f"the {ref('asset')} file", request.asset),
                      (f"the {ref('target_stage')} file", request.target_stage),
                      (f"the {ref('model')} file", request.model),
                      (f"the {ref('rig')} profile", rig_file)])
    if request.base is not None and request.base not in BUILTIN_NAMES:
        raise UsageError(f"unknown model '{request.base}'; built-in models are: "
                         f"{', '.join(BUILTIN_NAMES)}", field="base")
    if request.eyes is not None and request.asset is None:
        raise UsageError(f"name eye prims of an asset (give {ref('asset')} and {ref('rig')})",
                         field="eyes")
    unused = [(request.blend is not None and not request.emotion_timeline, "blend",
               "emotion_timeline"),
              (request.base is not None and request.intensity == 1.0
               and not request.emotion_timeline, "base", "intensity"),
              (request.individuality_seed is not None and not request.individuality,
               "individuality_seed", "individuality")]
    for given, name, needs in unused:
        if given:
            raise UsageError(f"has no effect without {ref(needs)}", field=name)


def build_spec(request: ShotRequest) -> ShotSpec:
    """Every check of a request, then the :class:`ShotSpec` it asks for (before any work)."""
    check_request(request)
    seed = check_seed(request.seed)
    start, end = parse_frames(request.frames)
    fps = FrameRate.parse(request.fps)
    character = check_prim_name(request.character, "character")
    shot = request.shot if request.shot is not None else Path(request.output or "").stem
    if not shot:
        raise UsageError("the shot name is empty", field="shot")
    emotion, model = _model(request)
    checked = {o.name: o.check(getattr(request, o.name)) for o in OPTIONS}
    options = replace(SynthOptions(), initial_state=request.initial_state,
                      **{o.field: checked[o.name] for o in OPTIONS if o.field})
    control = build_control(request, emotion, model, start, checked)
    if control is not None and len(control.keys) > 1:
        emotion = control.keys[0].emotion
        model = control.keys[0].model
    return ShotSpec(shot=shot, character=character, seed=seed, emotion=emotion, model=model,
                    frame_start=start, frame_end=end, fps=fps, options=options, control=control)


def _model(request: ShotRequest):
    """(emotion, model) the request names: a model file, a built-in, or a timeline's first."""
    if request.emotion_timeline and (request.model or request.emotion):
        raise UsageError("names the shot's emotions itself; leave out "
                         f"{ref('model' if request.model else 'emotion')}",
                         field="emotion_timeline")
    if request.model:
        from usdgaze.io.model_file import read_model

        model = read_model(request.model)
        return request.emotion or model.emotion, model
    emotion = request.emotion
    if not emotion and request.emotion_timeline:
        emotion = parse_timeline(request.emotion_timeline, load_builtin)[0].model.name
    if not emotion:
        raise UsageError(f"give an emotion (or a model file with {ref('model')})",
                         field="emotion")
    return emotion.strip(), load_builtin(emotion.strip())


def build_control(request: ShotRequest, emotion: str, model, start: int,
                  checked: dict[str, Any]):
    """The shot's EmotionControl from the request (None: the model as it is); ``checked``:
    the request's options as :meth:`usdgaze.options.Option.check` returned them."""
    intensity = checked["intensity"]
    timeline, mode, sigma = checked["emotion_timeline"], checked["mode"], checked["individuality"]
    blend = DEFAULT_BLEND_S if checked["blend"] is None else checked["blend"]
    base_name = request.base or "neutral"
    if timeline:
        if request.intensity != 1.0:
            raise UsageError(f"give intensities inside {ref('emotion_timeline')} "
                             "(FRAME:EMOTION@ALPHA)", field="intensity")
        keys = parse_timeline(timeline, load_builtin)
        if keys[0].frame > start:
            keys = (EmotionKey(start, keys[0].emotion, keys[0].model, keys[0].intensity),
                    *keys)
    else:
        keys = (EmotionKey(start, emotion, model, intensity),)
    needs_base = any(k.intensity != 1.0 for k in keys)
    if not (timeline or needs_base or mode or sigma):
        return None
    return EmotionControl(
        keys=keys, base=load_builtin(base_name) if needs_base else None,
        mode=load_builtin(mode) if mode else None,
        reference=load_builtin(MODE_REFERENCE) if mode else None,
        blend_s=blend, individuality=sigma,
        individuality_seed=request.individuality_seed or 0)


__all__ = ["ShotRequest", "build_spec", "check_request"]
