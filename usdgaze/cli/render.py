"""usdgaze render: check EXRs of what a gaze layer (or composed shot stage) holds.

example:
  usdgaze render sh010_gaze.usda -o renders/
  usdgaze render shot.usda -o renders/ --frames 1001-1048 --step 2 --size 640x360 --jobs 2

Writes <shot>.<frame>.exr (RGBA plus data channels gaze.L.yaw ... gaze.R.blink, usdgaze:*
header attributes, ZIP by default), <shot>.contact.exr / .png and <shot>.curves.png.
Files are named after the recorded shot: frames of that shot another layer file rendered
into DIR (an edited copy of the delivery, say) are refused unless --force.
"""

from __future__ import annotations

import argparse
import sys


def register(sub) -> None:
    p = sub.add_parser("render", help="check EXRs, a contact sheet and curves of a layer",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", metavar="PATH")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--frames", metavar="A-B", help="frame range (default: the layer's)")
    p.add_argument("--step", type=int, default=1, help="render every N-th frame")
    p.add_argument("--size", default="960x540", metavar="WxH")
    p.add_argument("--jobs", type=int, default=1, help="frames in parallel")
    p.add_argument("--pixel-type", default="half", choices=("half", "float"),
                   help="RGBA storage (data channels are always float)")
    p.add_argument("--compression", default="zip", help="EXR compression (default zip, lossless)")
    p.add_argument("--font", help="burn-in font: a bundled name or a full path to a .ttf")
    p.add_argument("--force", action="store_true",
                   help="replace frames of this shot that another layer file rendered into DIR")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run)


def run(args) -> int:
    from pathlib import Path

    from usdgaze.errors import ReadError
    from usdgaze.render.frames import render_layer
    from usdgaze.shot import parse_frames

    if not Path(args.path).exists():
        raise ReadError(f"{args.path}: file not found")
    frames = parse_frames(args.frames) if args.frames else None
    from usdgaze.render.frames import parse_size

    size = parse_size(args.size)
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if args.quiet:
            return
        if tty:
            bar = "#" * int(30 * done / total)
            print(f"\rrendering [{bar:<30}] {done}/{total}", end="", file=sys.stderr, flush=True)
            if done == total:
                print(file=sys.stderr)
        elif done == total or done % max(1, total // 10) == 0:
            print(f"rendered {done}/{total} frames", file=sys.stderr, flush=True)

    result = render_layer(args.path, args.output, frames, args.step, size, args.jobs,
                          args.pixel_type, args.compression, progress, args.font, args.force)
    if not args.quiet:
        n = len(result["frames"])
        print(f"wrote {n} frame{'' if n == 1 else 's'}, {result['contact_sheet'][0]}, "
              f"{result['curves']}")
    return 0
