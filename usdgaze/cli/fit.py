r"""usdgaze fit: recordings (one emotion or mode) -> a model JSON file.

example:
  usdgaze fit fixations_all.csv --format fixations --label SPEAK \
      --screen-px 2250 1500 --screen-mm 637 439 --distance-mm 675 \
      --emotion talking -o talking.json
  usdgaze generate --model talking.json --seed 1 --frames 1001-1240 --fps 24 -o sh.usda

Several recordings are pooled. The output validates against schemas/model.schema.json and
records which files (by name and sha256) and which options made it.
"""

from __future__ import annotations

import argparse
import sys

from usdgaze.cli.recording_args import add_pipeline_options, add_reader_options


def register(sub) -> None:
    p = sub.add_parser("fit", help="fit a model from recordings", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+", metavar="REC")
    p.add_argument("--emotion", required=True, help="emotion or mode label of the recordings")
    p.add_argument("--name", help="model name (default: the emotion)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.json")
    p.add_argument("--alpha", type=float, default=0.5,
                   help="Dirichlet smoothing toward the marginal (default 0.5)")
    p.add_argument("--classes", metavar="FILE.json", help="class edges per element")
    p.add_argument("--blinks-from", metavar="MODEL", help="take the blink chains from this model "
                   "(a file or a built-in name), for recordings without blinks")
    add_reader_options(p)
    add_pipeline_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from usdgaze.analysis.fitting import fit_recordings, read_classes
    from usdgaze.cli.recording_args import pipeline_from, read_all
    from usdgaze.errors import UsageError
    from usdgaze.io.model_file import write_model
    from usdgaze.model.fit import DEFAULT_CLASSES

    if not args.output.endswith(".json"):
        raise UsageError(f"-o: '{args.output}' must be a .json model file")
    for flag, value in (("--emotion", args.emotion), ("--name", args.name)):
        if value is not None and not value.strip():
            raise UsageError(f"{flag}: the label is empty")
    from usdgaze.io.paths import check_writes

    check_writes([("-o", args.output)],
                 [*(("the recording", r) for r in args.recordings),
                  ("the --classes file", args.classes), ("the --blinks-from model",
                                                          args.blinks_from)])
    opts = pipeline_from(args)
    classes = read_classes(args.classes) if args.classes else DEFAULT_CLASSES
    blinks_from = None
    if args.blinks_from:
        from usdgaze.model.builtin import load_model

        blinks_from = load_model(args.blinks_from)
    recordings = read_all(args.recordings, args)
    model = fit_recordings(recordings, args.name or args.emotion, args.emotion, opts,
                           args.alpha, classes,
                           description=f"Fitted on {len(recordings)} recording(s).",
                           blinks_from=blinks_from)
    write_model(model, args.output)
    seqs = model.provenance.get("sequences", {})
    print(f"wrote {args.output}: {model.name} ({model.emotion}), {len(recordings)} recording(s), "
          + ", ".join(f"{n} {k}" for k, n in seqs.items()) + f"; sha256 {model.sha256[:12]}",
          file=sys.stdout)
    return 0
