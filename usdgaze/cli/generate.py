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

STATE_CHOICES = ("saccade", "fixation", "blink")


def _whole(flag: str):
    """The parser of a whole-number flag, naming that flag when the text is no number."""
    def parse(text: str) -> int:
        from usdgaze.errors import UsageError

        try:
            if not (text.strip().lstrip("+-").isdigit() and text.isascii()):
                raise ValueError
            value = int(text, 10)
        except ValueError:
            raise UsageError(f"{flag}: '{text}' is not a whole number") from None
        return value
    return parse


_seed = _whole("--seed")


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
    add_options(p, "lids")
    emotion = p.add_argument_group("emotion control (beyond the paper)")
    add_options(emotion, "emotion")
    emotion.add_argument("--base", default=None, metavar="MODEL",
                         help="the model intensity 0 means (built-in name; default neutral)")
    emotion.add_argument("--individuality-seed", type=_whole("--individuality-seed"), default=None, metavar="N",
                         help="which person --individuality makes of the character (default "
                         "0); another seed, another manner, the same from shot to shot")
    add_options(p.add_argument_group("stylisation"), "style")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(run=run)


def add_options(parser, group: str) -> None:
    """The flags of the options of ``group`` (usdgaze/options.py, decision 027)."""
    from usdgaze.options import OPTIONS

    for option in OPTIONS:
        if option.group != group:
            continue
        kind = {float: _number(option.flag), int: _whole(option.flag)}.get(option.type)
        extra = {"choices": option.choices} if option.choices else {}
        if option.metavar:
            extra["metavar"] = option.metavar
        parser.add_argument(option.flag, type=None if option.choices else kind,
                            default=option.default, help=option.help, **extra)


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
    from usdgaze.request import ShotRequest, build_spec
    from usdgaze.usd.writer import check_output_path

    check_output_path(args.output, args.usd_format)
    spec = build_spec(ShotRequest.from_values(args))
    result = generate_to_file(spec, args.output, asset=args.asset, rig=args.rig, eyes=args.eyes,
                              target=args.target, target_stage=args.target_stage,
                              usd_format=args.usd_format)
    if not args.quiet:
        n = len(result.time_codes)
        print(f"wrote {args.output}: shot {spec.shot}, {describe_emotion(spec)}, seed {spec.seed}, "
              f"frames {spec.frame_start}-{spec.frame_end} at {spec.fps.text} fps, "
              f"{n} sample{'s' if n != 1 else ''} per channel"
              + (f", over {args.asset} ({args.rig} rig)" if args.asset else ""), file=sys.stdout)
    return 0
