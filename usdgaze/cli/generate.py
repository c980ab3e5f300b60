r"""usdgaze generate: one shot's gaze and blinks as a USD layer.

example:
  usdgaze generate --emotion sad --seed 7 --frames 1001-1240 --fps 24 -o sh010_gaze.usda
  usdgaze generate --emotion sad --seed 7 --frames 1001-1240 --fps 24 \
      --asset alice.usd --rig xform --eyes Head/Eye_L,Head/Eye_R -o sh010_alice_gaze.usda
  usdgaze generate --emotion happy --seed 7 --frames 1001-1240 --fps 24 \
      --target /Bob/Head --target-stage sh010.usda --lids follow --gaze-blink 33 \
      -o sh010_gaze.usda

The layer holds a default character (head and two eyes) whose eye prims carry time-sampled
usdgaze:yaw, usdgaze:pitch and usdgaze:blink on every frame, plus sub-frame samples at
saccade and blink events, and everything needed to regenerate it byte for byte.
With --asset and --rig it instead authors a layer to compose over that asset: overs for the
asset's prims (eye rotations, a SkelAnimation, blend-shape weights or curves, as the rig
profile says) and usdgaze_L / usdgaze_R channel scopes where the rig has no eye prims.
With --target the reference gaze and vergence follow that prim (found in --target-stage,
else in --asset) frame by frame; --lids follow adds usdgaze:upperLid (degrees, following
pitch, closing with the blink); --gaze-blink DEG makes larger gaze shifts start a blink.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

STATE_CHOICES = ("saccade", "fixation", "blink")


def _seed(text: str) -> int:
    from usdgaze.errors import UsageError

    try:
        if not (text.strip().lstrip("+-").isdigit() and text.isascii()):
            raise ValueError
        value = int(text, 10)
    except ValueError:
        raise UsageError(f"--seed: '{text}' is not a whole number") from None
    return value


def _eyes(text: str) -> tuple[str, str]:
    from usdgaze.errors import UsageError

    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise UsageError(f"--eyes: '{text}' is not LEFT,RIGHT (two prim paths or joint names)")
    return parts[0], parts[1]


def register(sub) -> None:
    p = sub.add_parser(
        "generate", help="one shot's gaze animation as a USD layer",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--emotion", help="built-in model name (neutral, happy, angry, sad, talking, "
                   "listening); with --model, the emotion label to record (default: the model's)")
    p.add_argument("--model", metavar="FILE.json", help="a model file instead of a built-in")
    p.add_argument("--seed", required=True, type=_seed, help="non-negative integer seed")
    p.add_argument("--frames", required=True, metavar="START-END",
                   help="inclusive frame range, e.g. 1001-1240 (a negative start needs the = "
                   "form: --frames=-10-20)")
    p.add_argument("--fps", required=True, help="frame rate: 24, 25, 30, 24000/1001, ...; "
                   "23.976, 29.97, 59.94 mean the exact NTSC rates (30000/1001 ...)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="output layer: .usd or .usdc (binary crate) or .usda (text)")
    p.add_argument("--usd-format", choices=("usdc", "usda"), default=None,
                   help="what a .usd output holds: usdc (crate, USD's default) or usda (text)")
    p.add_argument("--shot", help="shot name (default: the output file's stem)")
    p.add_argument("--character", default="Character",
                   help="character name, the root prim of the layer (default: Character)")
    p.add_argument("--initial-state", choices=STATE_CHOICES,
                   help="fix the first state (the paper's animator option)")
    p.add_argument("--asset", metavar="CHAR.usd",
                   help="character asset the layer composes over (needs --rig)")
    p.add_argument("--rig", metavar="PROFILE",
                   help="rig profile: default, xform, usdskel, arkit, metahuman or a JSON file")
    p.add_argument("--eyes", metavar="LEFT,RIGHT", type=_eyes,
                   help="the subject's left and right eye prims (xform; absolute or relative to "
                   "the asset's default prim) or joints (usdskel), overriding the profile's")
    p.add_argument("--target", metavar="PRIM",
                   help="look-at target prim (e.g. the partner's head, may be animated): the "
                   "reference gaze and vergence follow its world position frame by frame")
    p.add_argument("--target-stage", metavar="SHOT.usd",
                   help="stage holding --target (default: the --asset stage)")
    p.add_argument("--lids", choices=("follow", "off"), default="off",
                   help="follow: write usdgaze:upperLid, the upper lid following pitch "
                   "(default off, which keeps earlier outputs unchanged)")
    p.add_argument("--gaze-blink", metavar="DEG", type=float, default=0.0,
                   help="gaze shifts larger than DEG trigger a blink at their onset (33 after "
                   "Evinger et al. 1994; default 0 = off)")
    emotion = p.add_argument_group("emotion control (beyond the paper)")
    emotion.add_argument("--intensity", type=_number("--intensity"), default=1.0,
                         metavar="ALPHA",
                         help="0 = the base model, 1 = the emotion as fitted (default), up to 3 "
                         "exaggerates (geometric interpolation of every probability row)")
    emotion.add_argument("--base", default=None, metavar="MODEL",
                         help="the model intensity 0 means (built-in name; default neutral)")
    emotion.add_argument("--mode", choices=("talking", "listening"),
                         help="the character speaks or listens: the emotion's difference from "
                         "ordinary conversation applied to that mode")
    emotion.add_argument("--emotion-timeline", metavar="FRAME:EMOTION[@ALPHA],...",
                         help="emotion changes inside the shot, e.g. 1001:happy,1049:sad@1.5 "
                         "(replaces --emotion and --intensity)")
    emotion.add_argument("--blend", type=_number("--blend"), default=None, metavar="SECONDS",
                         help="how long a timeline change takes (default 0.5 s)")
    emotion.add_argument("--individuality", type=_number("--individuality"), default=0.0,
                         metavar="SIGMA",
                         help="perturb the model per character (0 = none, 0.1 = subtle, max 1); "
                         "the same character name and --individuality-seed give the same person")
    emotion.add_argument("--individuality-seed", type=_seed, default=None, metavar="N",
                         help="which person --individuality makes of the character (default "
                         "0); another seed, another manner, the same from shot to shot")
    style = p.add_argument_group("stylisation")
    style.add_argument("--saccade-scale", type=_number("--saccade-scale"), default=1.0,
                       metavar="S", help="scale the gaze shifts (0-3; 1 = as the model says)")
    style.add_argument("--micro-scale", type=_number("--micro-scale"), default=1.0, metavar="S",
                       help="scale drift and microsaccades (0-3)")
    style.add_argument("--blink-scale", type=_number("--blink-scale"), default=1.0, metavar="S",
                       help="scale lid closure (0-1; 0 = no visible blinks)")
    style.add_argument("--min-blinks", type=_seed, default=0, metavar="N",
                       help="at least N blinks start inside the shot (for short shots)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(run=run)


def _number(flag: str):
    def parse(text: str) -> float:
        from usdgaze.errors import UsageError

        try:
            value = float(text)
        except ValueError:
            raise UsageError(f"{flag}: '{text}' is not a number") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise UsageError(f"{flag}: '{text}' is not a finite number")
        return value
    return parse


STYLE_LIMITS = {"saccade_scale": 3.0, "micro_scale": 3.0, "blink_scale": 1.0}
MAX_MIN_BLINKS = 1000


def build_control(args, emotion: str, model, start: int):
    """The shot's EmotionControl from the arguments (None: the model as it is)."""
    from usdgaze.errors import UsageError
    from usdgaze.model.builtin import load_builtin
    from usdgaze.model.control import (
        MAX_INDIVIDUALITY,
        MODE_REFERENCE,
        EmotionControl,
        EmotionKey,
        check_intensity,
        parse_timeline,
    )

    intensity = check_intensity(getattr(args, "intensity", 1.0))
    timeline = getattr(args, "emotion_timeline", None)
    mode = getattr(args, "mode", None)
    sigma = getattr(args, "individuality", 0.0)
    if not 0.0 <= sigma <= MAX_INDIVIDUALITY:
        raise UsageError(f"--individuality: '{sigma:g}' must be from 0 to {MAX_INDIVIDUALITY:g}")
    blend = getattr(args, "blend", None)
    blend = 0.5 if blend is None else blend
    if not 0.0 <= blend <= 60.0:
        raise UsageError(f"--blend: '{blend:g}' must be from 0 to 60 seconds")
    from usdgaze.model.builtin import BUILTIN_NAMES

    base_name = getattr(args, "base", None) or "neutral"
    if base_name not in BUILTIN_NAMES:
        raise UsageError(f"--base: unknown model '{base_name}'; built-in models are: "
                         f"{', '.join(BUILTIN_NAMES)}")
    if timeline:
        if getattr(args, "intensity", 1.0) != 1.0:
            raise UsageError("--intensity: give intensities inside --emotion-timeline "
                             "(FRAME:EMOTION@ALPHA)")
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
        individuality_seed=getattr(args, "individuality_seed", None) or 0)


def build_spec(args):
    """Turn parsed arguments into a checked ShotSpec (all checks before any work)."""
    from dataclasses import replace

    from usdgaze.errors import UsageError
    from usdgaze.shot import (
        FrameRate,
        ShotSpec,
        SynthOptions,
        check_prim_name,
        check_seed,
        parse_frames,
    )

    seed = check_seed(args.seed)
    start, end = parse_frames(args.frames)
    fps = FrameRate.parse(args.fps)
    character = check_prim_name(args.character, "character")
    shot = args.shot if args.shot is not None else Path(args.output).stem
    if not shot:
        raise UsageError("--shot: the shot name is empty")
    if getattr(args, "emotion_timeline", None) and (args.model or args.emotion):
        raise UsageError("--emotion-timeline: names the shot's emotions itself; leave out "
                         f"--{'model' if args.model else 'emotion'}")
    if args.model:
        from usdgaze.io.model_file import read_model

        model = read_model(args.model)
        emotion = args.emotion or model.emotion
    else:
        from usdgaze.model.builtin import load_builtin

        if not args.emotion and getattr(args, "emotion_timeline", None):
            from usdgaze.model.control import parse_timeline

            args.emotion = parse_timeline(args.emotion_timeline, load_builtin)[0].model.name
        if not args.emotion:
            raise UsageError("--emotion: give an emotion (or a model file with --model)")
        model = load_builtin(args.emotion.strip())
        emotion = args.emotion.strip()
    style = {}
    for name, limit in STYLE_LIMITS.items():
        value = getattr(args, name, 1.0)
        if not 0.0 <= value <= limit:
            raise UsageError(f"--{name.replace('_', '-')}: '{value:g}' must be from 0 to {limit:g}")
        style[name] = float(value)
    min_blinks = getattr(args, "min_blinks", 0)
    if not 0 <= min_blinks <= MAX_MIN_BLINKS:
        raise UsageError(f"--min-blinks: '{min_blinks}' must be from 0 to {MAX_MIN_BLINKS}")
    options = replace(SynthOptions(), initial_state=args.initial_state, min_blinks=min_blinks,
                      **style)
    options = _lid_options(args, options)
    control = build_control(args, emotion, model, start)
    if control is not None and len(control.keys) > 1:
        emotion = control.keys[0].emotion
        model = control.keys[0].model
    return ShotSpec(shot=shot, character=character, seed=seed, emotion=emotion, model=model,
                    frame_start=start, frame_end=end, fps=fps, options=options, control=control)


def _lid_options(args, options):
    """--lids / --gaze-blink onto the options (docs/decisions/011)."""
    import math
    from dataclasses import replace

    from usdgaze.errors import UsageError

    gaze_blink = getattr(args, "gaze_blink", 0.0) or 0.0
    if not math.isfinite(gaze_blink) or not 0.0 <= gaze_blink <= 180.0:
        raise UsageError(f"--gaze-blink: {gaze_blink:g} must be 0 (off) or an angle up to 180 deg")
    return replace(options, lids=getattr(args, "lids", "off") or "off",
                   gaze_blink_deg=float(gaze_blink))


def _check_inputs_are_not_the_output(args) -> None:
    """Refuse what would overwrite an input, and options given without what they modify."""
    import os

    from usdgaze.errors import UsageError

    out = os.path.realpath(args.output)
    for flag, value in (("--asset", args.asset), ("--target-stage", args.target_stage),
                        ("--model", args.model)):
        if value and os.path.realpath(value) == out:
            raise UsageError(f"-o: '{args.output}' is the {flag} file; writing it would "
                             "replace that input")
    from usdgaze.model.builtin import BUILTIN_NAMES

    if args.base is not None and args.base not in BUILTIN_NAMES:
        raise UsageError(f"--base: unknown model '{args.base}'; built-in models are: "
                         f"{', '.join(BUILTIN_NAMES)}")
    if args.eyes is not None and args.asset is None:
        raise UsageError("--eyes: name eye prims of an asset (--asset CHAR.usd --rig ...)")
    unused = [(args.blend is not None and not args.emotion_timeline, "--blend",
               "--emotion-timeline"),
              (args.base is not None and args.intensity == 1.0 and not args.emotion_timeline,
               "--base", "--intensity"),
              (args.individuality_seed is not None and not args.individuality,
               "--individuality-seed", "--individuality")]
    for given, flag, needs in unused:
        if given:
            raise UsageError(f"{flag}: has no effect without {needs}")


def describe_emotion(spec) -> str:
    """The emotion as the summary line shows it: a timeline's changes, an intensity, a mode
    and individuality, not only the first emotion."""
    control = spec.control
    if control is None:
        return spec.emotion
    parts = []
    for i, key in enumerate(control.keys):
        text = key.emotion + (f" @ {key.intensity:g}" if key.intensity != 1.0 else "")
        parts.append(text if i == 0 else f"{text} from frame {key.frame}")
    text = " -> ".join(parts)
    if control.mode is not None:
        text += f", {control.mode.name} mode"
    if control.individuality:
        text += f", individuality {control.individuality:g}"
    return text


def run(args) -> int:
    from usdgaze.generate import generate_to_file
    from usdgaze.usd.writer import check_output_path

    check_output_path(args.output, args.usd_format)
    _check_inputs_are_not_the_output(args)
    spec = build_spec(args)
    result = generate_to_file(spec, args.output, asset=args.asset, rig=args.rig, eyes=args.eyes,
                              target=args.target, target_stage=args.target_stage,
                              usd_format=args.usd_format)
    if not args.quiet:
        n = len(result.time_codes)
        print(f"wrote {args.output}: shot {spec.shot}, {describe_emotion(spec)}, seed {spec.seed}, "
              f"frames {spec.frame_start}-{spec.frame_end} at {spec.fps.text} fps, "
              f"{n} samples per channel"
              + (f", over {args.asset} ({args.rig} rig)" if args.asset else ""), file=sys.stdout)
    return 0
