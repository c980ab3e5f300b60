"""usdgaze evaluate: score detection and models against real recordings.

example:
  usdgaze evaluate detection --data ../shared/data
  usdgaze evaluate all --data ../shared/data --json evaluation.json

detection   event F1 against the human labels of the IRF recordings (saccades >= 2 deg, blinks)
coherency   held-out log-likelihood per event, first-order chains against order-0
recovery    fit -> generate 10 h -> analyse -> refit: total-variation distance per row
realism     synthetic against real participants: KS distances and time near the partner
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

KINDS = ("detection", "coherency", "recovery", "realism", "all")


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="score detection and models on real data",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("kind", choices=KINDS)
    p.add_argument("--data", default="../shared/data", metavar="DIR",
                   help="folder with the shared recordings (default ../shared/data)")
    p.add_argument("--model", default="talking", help="model for recovery (default talking)")
    p.add_argument("--hours", type=float, default=10.0, help="recovery length (default 10)")
    p.add_argument("--json", metavar="OUT", help="write the full results as JSON")
    p.set_defaults(run=run)


def run(args) -> int:
    from usdgaze.analysis import evaluate as ev
    from usdgaze.errors import ReadError, UsageError

    data = Path(args.data)
    if not data.is_dir():
        raise ReadError(f"{data}: data folder not found")
    if not 0 < args.hours <= 100:
        raise UsageError("--hours: give a length from 0 to 100 hours")
    kinds = KINDS[:-1] if args.kind == "all" else (args.kind,)
    results = {}
    for kind in kinds:
        if kind == "detection":
            r = ev.evaluate_detection(data)
            plain = ev.evaluate_detection(data, refine=False)
            results[kind] = {"refined": r, "node_level": plain}
            print(f"detection: saccade F1 {r['saccade_f1']:.3f}, blink F1 {r['blink_f1']:.3f} "
                  f"(node level without refinement: {plain['saccade_f1']:.3f} / "
                  f"{plain['blink_f1']:.3f}); targets 0.92 / 0.97")
        elif kind == "coherency":
            r = ev.evaluate_coherency(data)
            results[kind] = r
            for label, row in r["labels"].items():
                lo, hi = row["gain_95ci"]
                print(f"coherency {label}: first-order beats order-0 by {row['gain_per_event']:.3f}"
                      f" nats/event (95 % CI {lo:.3f}-{hi:.3f}) over {row['events']} held-out events")
        elif kind == "recovery":
            from usdgaze.cli.inspect import load

            r = ev.evaluate_recovery(load(args.model), args.hours)
            results[kind] = r
            print(f"recovery {r['model']} {r['hours']:g} h: state rows TV max "
                  f"{r['max_state_row_tv']:.3f} (target 0.03), element rows weighted mean "
                  f"{r['element_rows_weighted_mean_tv']:.3f} (target 0.05)")
        elif kind == "realism":
            r = ev.evaluate_realism(data)
            results[kind] = r
            for label, row in r["labels"].items():
                parts = [f"{k}: KS {v['ks_synthetic_vs_real']:.3f} vs halves "
                         f"{v['ks_between_halves']:.3f}" for k, v in row.items()
                         if k != "share_near_reference"]
                share = row["share_near_reference"]
                print(f"realism {label}: " + "; ".join(parts)
                      + f"; share near partner {share['synthetic']:.3f} vs real "
                        f"{share['real']:.3f}")
    if args.json:
        from usdgaze.cli.json_report import dumps
        from usdgaze.io.atomic import write_text_atomic

        write_text_atomic(args.json, dumps(results, indent=2, default=float) + "\n")
    sys.stdout.flush()
    return 0
