"""Reader and pipeline options shared by analyze, fit and evaluate."""

from __future__ import annotations

import math

from usdgaze.io.readers import READERS


def add_reader_options(p) -> None:
    g = p.add_argument_group("reading recordings")
    # the names come from the readers' registry
    g.add_argument("--format", default="auto",
                   help=f"auto (sniffed), {', '.join(READERS)} (default: auto)")
    g.add_argument("--screen-px", nargs=2, type=float, metavar=("W", "H"),
                   help="screen size in pixels (pixel formats)")
    g.add_argument("--screen-mm", nargs=2, type=float, metavar=("W", "H"),
                   help="screen size in millimetres (pixel formats)")
    g.add_argument("--distance-mm", type=float, metavar="D", help="eye-to-screen distance (mm)")
    g.add_argument("--eye", default="average", help="binocular data: average, left or right")
    g.add_argument("--label", help="fixation lists: keep rows with this label (SPEAK, LISTEN, "
                   "DIALOGUE)")
    g.add_argument("--participants", metavar="A-B", help="fixation lists: participant ids A to B "
                   "inclusive")


def add_pipeline_options(p) -> None:
    g = p.add_argument_group("analysis pipeline")
    g.add_argument("--node-rate", type=float, default=60.0, metavar="HZ",
                   help="resampling rate (default 60 Hz, the paper's tracker)")
    g.add_argument("--node-ms", type=float, default=100.0, help="node length (default 100 ms)")
    g.add_argument("--reference", default="median", help="fixed (a given point), median (the "
                   "recording's median gaze) or node (the previous node: free viewing)")
    g.add_argument("--reference-point", default="0,0", metavar="X,Y",
                   help="with --reference fixed: the point in degrees (x + right, y + up)")
    g.add_argument("--threshold-deg", type=float, default=2.0,
                   help="saccade / fixation threshold on θ (default 2)")
    g.add_argument("--blink-share", type=float, default=0.5,
                   help="share of invalid samples that makes a blink node (default 0.5)")
    g.add_argument("--no-refine", action="store_true",
                   help="keep node-level edges even where the tracker rate allows refining")
    g.add_argument("--detector", default="pso",
                   help="sample-level detector: pso (edges where human coders put them, PSOs "
                   "apart, blinks with their lid phases; the default, and what the built-in models' "
                   "blink chains are fitted with) or ek2003 (the original, usdgaze 0.1-0.2)")


def geometry_from(args):
    from usdgaze.errors import UsageError
    from usdgaze.io.recording import ScreenGeometry

    given = [args.screen_px, args.screen_mm, args.distance_mm]
    if all(v is None for v in given):
        return None
    if any(v is None for v in given):
        raise UsageError("screen geometry needs all of --screen-px W H --screen-mm W H "
                         "--distance-mm D")
    return ScreenGeometry(args.screen_px[0], args.screen_px[1], args.screen_mm[0],
                          args.screen_mm[1], args.distance_mm)


def pipeline_from(args):
    from usdgaze.analysis.pipeline import AnalysisOptions
    from usdgaze.errors import UsageError

    try:
        x, y = (float(v) for v in args.reference_point.split(","))
    except ValueError:
        raise UsageError(f"--reference-point: '{args.reference_point}' is not X,Y in degrees") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError("--reference-point: must be finite")
    return AnalysisOptions(node_rate_hz=args.node_rate, node_ms=args.node_ms,
                           reference=args.reference, reference_point=(x, y),
                           threshold_deg=args.threshold_deg,
                           blink_invalid_share=args.blink_share, refine=not args.no_refine,
                           detector=args.detector)


def read_all(paths, args):
    """Every recording of every file, read and checked before any work is done."""
    from usdgaze.io.trackers import parse_id_range, read_recordings

    geometry = geometry_from(args)
    participants = parse_id_range(args.participants) if args.participants else None
    recordings = []
    for path in paths:
        recordings += read_recordings(path, args.format, geometry, args.eye, args.label,
                                      participants)
    return recordings
