r"""usdgaze farm: write an Open Job Description job bundle for a manifest.

example:
  usdgaze farm shots.json -o bundle/
  deadline bundle submit bundle/            # AWS Deadline Cloud
  openjd run bundle/template.yaml -p file://bundle/openjd_parameters.yaml \
      --step Render --run-dependencies      # locally

The bundle holds template.yaml (steps Generate -> Validate -> Render, one task per shot),
parameter_values.yaml (the manifest, the shot range, the output root, this environment's
usdgaze) and asset_references.yaml (the manifest, the model files it names and the output
root, for Deadline Cloud job attachments when the workers share no file system with you).
Give --usdgaze when the workers' usdgaze is not at this environment's path.
"""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("farm", help="write a render-farm job bundle for a manifest",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("manifest", metavar="MANIFEST")
    p.add_argument("-o", "--output", required=True, metavar="BUNDLE")
    p.add_argument("--usdgaze", metavar="COMMAND", help="the usdgaze command on the workers "
                   "(default: this environment's)")
    p.add_argument("--output-root", default="", metavar="DIR",
                   help="outputs there instead of the manifest's output_root")
    p.set_defaults(run=run)

    t = sub.add_parser("task", help="one farm task: a step of one shot (used by job templates)",
                       description="usdgaze task STEP MANIFEST --index N: run one step "
                       "(generate, validate, render) for every character of shot N; prints "
                       "openjd_status / openjd_progress lines.")
    t.add_argument("step", choices=("generate", "validate", "render"))
    t.add_argument("manifest", metavar="MANIFEST")
    which = t.add_mutually_exclusive_group(required=True)
    which.add_argument("--index", type=int, help="the shot's index in the manifest (from 0)")
    which.add_argument("--frame", type=int, help="the same from 1 (for schedulers such as "
                       "OpenCue whose frame numbers start at 1)")
    t.add_argument("--output-root", default="", metavar="DIR")
    t.add_argument("--size", default="960x540", help="render size WxH")
    t.add_argument("--step", dest="render_step", type=int, default=1, help="render every N-th frame")
    t.set_defaults(run=run_task)


def run(args) -> int:
    import sys

    from usdgaze.farm import write_bundle

    manifest = write_bundle(args.manifest, args.output, args.usdgaze, args.output_root)
    folder = args.output.rstrip("/") or "/"
    for ref in manifest.absolute_references:
        print(f"usdgaze: note: {args.manifest} names '{ref}' by an absolute path; without a "
              "shared file system the workers will not find it (make it relative to the "
              "manifest)", file=sys.stderr)
    print(f"wrote {folder}/: template.yaml, parameter_values.yaml, asset_references.yaml "
          "(the Deadline Cloud bundle) and openjd_parameters.yaml (for a local `openjd run`)")
    return 0


def run_task(args) -> int:
    from usdgaze.errors import UsageError
    from usdgaze.farm import run_task as task

    if args.frame is not None and args.frame < 1:
        raise UsageError(f"--frame: {args.frame}; frame numbers start at 1 (shot 1 is --frame 1)")
    index = args.index if args.index is not None else args.frame - 1
    return task(args.step, args.manifest, index, args.output_root, args.size, args.render_step)
