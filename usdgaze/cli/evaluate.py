"""usdgaze evaluate: score detection and models against real recordings.

example:
  usdgaze evaluate detection --data ../shared/data
  usdgaze evaluate all --data ../shared/data --json evaluation.json

detection   against the human labels of the IRF recordings, per file and pooled: event F1
            (any overlap; IoU >= 0.5) of saccades >= 2 deg, PSOs and blinks, the median
            |onset| / |offset| error of matched events, the blink duration ratio
coherency   held-out log-likelihood per event, first-order chains against order-0
recovery    fit -> generate 10 h -> analyse -> refit: total-variation distance per row
realism     synthetic against real participants: KS distances and time near the partner
freeviewing models fitted on the free-viewing recordings (--reference node and median):
            time within 2 deg of the reference, saccade and blink rates, generated vs real
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

KINDS = ("detection", "coherency", "recovery", "realism", "freeviewing", "all")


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


DETECTION_TARGETS = ("saccades >= 0.90, blinks >= 0.85; any overlap >= 0.95 / 0.97; "
                     "|onset|, |offset| <= 4 ms; blink duration ratio 0.75-1.25")


def _ms(v: float) -> str:
    return "-" if v != v else f"{v:.0f}"


def _detection_line(row: dict) -> str:
    """One file (or the pool): per kind, F1 by both rules and the matched events' timing."""
    parts = []
    for name in ("saccade", "pso", "blink"):
        k = row[name]
        part = (f"{name} F1 {k['overlap']['f1']:.3f} / IoU {k['iou']['f1']:.3f} "
                f"(onset {_ms(k['median_abs_onset_error_ms'])} ms, offset "
                f"{_ms(k['median_abs_offset_error_ms'])} ms")
        if name == "blink":
            ratio = k["duration_ratio"]
            part += f", duration ratio {'-' if ratio != ratio else f'{ratio:.2f}'}"
        parts.append(part + ")")
    return f"{row['file']}: " + "; ".join(parts)


def run(args) -> int:
    from usdgaze.analysis import evaluate as ev
    from usdgaze.errors import ReadError, UsageError

    data = Path(args.data)
    if not data.is_dir():
        raise ReadError(f"{data}: data folder not found")
    if not 0 < args.hours <= 100:
        raise UsageError("--hours: give a length from 0 to 100 hours")
    if args.json:
        import os

        from usdgaze.io.paths import check_writes

        shared = [("a recording of --data", os.path.join(folder, name))
                  for folder, _, names in os.walk(data) for name in names]
        model = [("the --model file", args.model)] if Path(args.model).is_file() else []
        check_writes([("--json", args.json)], [*model, *shared])
    kinds = KINDS[:-1] if args.kind == "all" else (args.kind,)
    results = {}
    for kind in kinds:
        if kind == "detection":
            r = ev.evaluate_detection(data)
            plain = ev.evaluate_detection(data, refine=False)
            results[kind] = {"refined": r, "node_level": plain}
            for row in r["files"] + [{"file": "pooled"} | r["pooled"]]:
                print(_detection_line(row))
            print(f"detection: saccade F1 {r['saccade_f1']:.3f}, blink F1 {r['blink_f1']:.3f} "
                  f"(any overlap; IoU >= 0.5: {r['saccade_iou_f1']:.3f} / "
                  f"{r['blink_iou_f1']:.3f}; node level without refinement: "
                  f"{plain['saccade_f1']:.3f} / {plain['blink_f1']:.3f}); targets IoU "
                  f"{DETECTION_TARGETS}")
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
        elif kind == "freeviewing":
            r = ev.evaluate_free_viewing(data)
            results[kind] = r
            real = r["real"]
            for ref, row in r["references"].items():
                met = [k for k, v in row["meets"].items() if v]
                print(f"free viewing, fitted with --reference {ref}: within 2 deg of the "
                      f"reference {row['share_within_2deg']:.3f} (real "
                      f"{real['share_within_2deg']:.3f}), saccades "
                      f"{row['saccades_per_min']:.1f}/min ({real['saccades_per_min']:.1f}), "
                      f"blinks {row['blinks_per_min']:.1f}/min ({real['blinks_per_min']:.1f}); "
                      f"targets met: {', '.join(met) if met else 'none'}")
    if args.json:
        from usdgaze.cli.json_report import dumps
        from usdgaze.io.atomic import write_text_atomic

        write_text_atomic(args.json, dumps(results, indent=2, default=float) + "\n")
    sys.stdout.flush()
    return 0
