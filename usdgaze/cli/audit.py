"""usdgaze audit: regenerate a layer from its own recorded inputs and compare.

example:
  usdgaze audit sh010_gaze.usda
  usdgaze audit delivered/sh010_gaze.usdc --models studio_models/ --json

Verdicts: identical (bit-equal), equivalent (within 1e-4 deg), different (the first
differing attribute and time are named), unverifiable (a model not found, metadata
edited). Exit 0 identical or equivalent, 3 different or unverifiable.
"""

from __future__ import annotations

import argparse
import json
import sys


def register(sub) -> None:
    p = sub.add_parser("audit", help="regenerate a layer from its provenance and compare",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("layer", metavar="LAYER")
    p.add_argument("--models", action="append", default=[], metavar="DIR",
                   help="folders of model JSON files to search by sha256 (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable verdict")
    p.set_defaults(run=run)


def run(args) -> int:
    from usdgaze.audit import audit_layer

    result = audit_layer(args.layer, args.models)
    if args.json:
        json.dump({"layer": args.layer, **result.as_dict()}, sys.stdout, indent=2)
        print()
    else:
        line = f"{args.layer}: {result.verdict}"
        if result.reason:
            line += f" - {result.reason}"
        if result.first_difference:
            d = result.first_difference
            who = f"{d['eye']} eye " if d.get("eye") else ""
            time = d.get("time")
            at = f", time {time:.10g}" if isinstance(time, float) and time == time else ""
            line += (f" (first at {who}{d.get('attribute')}{at}: file {d.get('file', '')}, "
                     f"regenerated {d.get('regenerated', '')})")
        print(line)
        if result.digest_matches is False and result.verdict != "unverifiable":
            print("  the samples do not match their recorded samplesSha256")
        for note in result.notes:
            print(f"  note: {note}")
    return 0 if result.ok else 3
