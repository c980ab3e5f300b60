"""usdgaze batch: every shot of a manifest, in parallel, resumable.

example:
  usdgaze batch shots.json --jobs 2
  usdgaze batch shots.yaml --only sh010 sh020

The manifest (JSON, YAML or CSV; schemas/shots.schema.json) is checked whole before any
shot runs. Outputs are written atomically; a shot whose output already records the same
inputs is skipped; a failing shot does not stop the others (exit 3). A summary JSON
(status, outputs, sha256, seconds per shot) goes to <output_root>/batch_summary.json;
with --only, the entries of the other shots already there are kept (when that summary is
of this manifest and those shots are unchanged).

exit codes: 0 every shot done or up to date, 2 bad manifest or usage (nothing written),
3 a shot failed, 4 the summary could not be written, 130/143 interrupted / terminated.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("batch", help="run every shot of a manifest", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("manifest", metavar="MANIFEST")
    p.add_argument("--jobs", type=int, default=1, help="shots in parallel (default 1)")
    p.add_argument("--only", nargs="+", metavar="SHOT", help="run only these shots")
    p.add_argument("--summary", metavar="PATH", help="summary JSON (default "
                   "<output_root>/batch_summary.json)")
    p.add_argument("--json", action="store_true", help="print the summary on stdout")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run)


def run(args) -> int:
    from usdgaze.batch import check_summary_target, load_manifest, run_batch, write_summary
    from usdgaze.errors import UsageError

    if args.jobs < 1:
        raise UsageError("--jobs: must be at least 1")
    manifest = load_manifest(args.manifest)
    target = Path(args.summary) if args.summary else manifest.output_root / "batch_summary.json"
    check_summary_target(target)
    manifest.check_writes([("--summary" if args.summary else "the batch summary",
                            str(target))])
    tty = sys.stderr.isatty()

    def progress(done: int, total: int, result: dict) -> None:
        if args.quiet:
            return
        if tty:
            bar = "#" * int(30 * done / total)
            print(f"\rbatch [{bar:<30}] {done}/{total}", end="", file=sys.stderr, flush=True)
            if done == total:
                print(file=sys.stderr)
        else:
            extra = f": {result.get('error')}" if result["status"] == "failed" else ""
            print(f"{done}/{total} {result['shot']} {result['character']} {result['status']}"
                  f"{extra}", file=sys.stderr, flush=True)

    run = run_batch(manifest, args.jobs, args.only, progress)
    written = write_summary(run, target, manifest, merge=bool(args.only))
    if args.json:
        from usdgaze.cli.json_report import emit

        emit(written)
    elif not args.quiet:
        print(f"{run['generated']} generated, {run['skipped']} up to date, "
              f"{run['failed']} failed; summary {target}")
    return 3 if run["failed"] else 0
