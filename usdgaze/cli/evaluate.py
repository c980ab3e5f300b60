"""usdgaze evaluate: score detection and models against real recordings.

example:
  usdgaze evaluate detection --data ../shared/data
  usdgaze evaluate all --data ../shared/data --json evaluation.json

detection   against the human labels of the IRF recordings, per file and pooled: event F1
            (any overlap; IoU >= 0.5) of saccades >= 2 deg, PSOs and blinks, the median
            |onset| / |offset| error of matched events, the blink duration ratio
coherency   held-out log-likelihood per event, first-order chains against order-0
recovery    fit -> generate 10 h -> analyse -> refit: total-variation distance per row
sequences   synthetic against real participants at the paper's level: KS distances of
            sequences and time near the partner
realism     at the level a viewer sees: 10-minute shots of --models written as layers, every
            sample read back, a plain I-VT fixation detector (30 deg/s, merge < 75 ms and
            < 0.5 deg, from 105.5 ms: the lists' 10-sample floor; --min-fixation-ms)
            against the real conversation fixation lists
            (talking / happy vs SPEAK, listening vs LISTEN); --layers measures given layers
            instead; --plots DIR draws the histograms and the main sequence
freeviewing models fitted on the free-viewing recordings (--reference node and median):
            time within 2 deg of the reference, saccade and blink rates, generated vs real

  usdgaze evaluate realism --seeds 1,2,3 --plots figures/
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

KINDS = ("detection", "coherency", "recovery", "sequences", "realism", "freeviewing",
         "all")


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="score detection and models on real data",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("kind", choices=KINDS)
    p.add_argument("--data", default="../shared/data", metavar="DIR",
                   help="folder with the shared recordings (default ../shared/data)")
    p.add_argument("--model", default="talking", help="model for recovery (default talking)")
    p.add_argument("--hours", type=float, default=10.0, help="recovery length (default 10)")
    p.add_argument("--json", metavar="OUT", help="write the full results as JSON")
    p.add_argument("--models", default="talking,listening",
                   help="realism: models to shoot, comma-separated (default talking,listening)")
    p.add_argument("--seeds", default="1,2,3", help="realism: seeds, comma-separated (default 1,2,3)")
    p.add_argument("--minutes", type=float, default=10.0, help="realism: shot length (default 10)")
    p.add_argument("--fps", default="60", help="realism: shot frame rate (default 60)")
    p.add_argument("--layers", nargs="+", metavar="LAYER",
                   help="realism: measure these gaze layers (compared with --label) instead")
    p.add_argument("--label", default="SPEAK", choices=("SPEAK", "LISTEN"),
                   help="realism: the real list --layers are compared with (default SPEAK)")
    p.add_argument("--plots", metavar="DIR", help="realism: write realism.png here")
    p.add_argument("--min-fixation-ms", type=float, default=None, metavar="MS",
                   help="realism: the fixation detector's shortest fixation on layers "
                        "(default: the real lists' 10-sample floor, 105.5 ms; 60 is the "
                        "targets' own detector, docs/realism.md)")
    p.add_argument("--glissade", type=float, default=0.0, metavar="DEG",
                   help="realism: shoot with a post-saccadic glissade of up to DEG (default 0: "
                        "off, as generate)")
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
        raise ReadError(f"{data}: data folder not found (give the recordings' folder with --data DIR)")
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
            from usdgaze.model.builtin import load_model

            r = ev.evaluate_recovery(load_model(args.model), args.hours)
            results[kind] = r
            print(f"recovery {r['model']} {r['hours']:g} h: state rows TV max "
                  f"{r['max_state_row_tv']:.3f} (target 0.03), element rows weighted mean "
                  f"{r['element_rows_weighted_mean_tv']:.3f} (target 0.05)")
        elif kind == "realism":
            results[kind] = run_realism(args, data)
        elif kind == "sequences":
            r = ev.evaluate_realism(data)
            results[kind] = r
            for label, row in r["labels"].items():
                parts = [f"{k}: KS {v['ks_synthetic_vs_real']:.3f} vs halves "
                         f"{v['ks_between_halves']:.3f}" for k, v in row.items()
                         if k != "share_near_reference"]
                share = row["share_near_reference"]
                print(f"sequences {label}: " + "; ".join(parts)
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


def _list(text: str, flag: str, kind=str) -> list:
    from usdgaze.errors import UsageError

    try:
        items = [kind(v.strip()) for v in str(text).split(",") if v.strip()]
    except ValueError:
        items = []
    if not items:
        raise UsageError(f"{flag}: '{text}' is not a comma-separated list")
    return items


def layer_samples(path) -> dict:
    """Every sample of a gaze layer read back: t (s), yaw / pitch / blink (2, N)."""
    import numpy as np

    from usdgaze.usd.contract import BLINK, PITCH, YAW
    from usdgaze.usd.reader import read_gaze_layer

    layer = read_gaze_layer(path)
    eyes = layer.eyes()
    times = eyes[0][YAW][0]

    def channel(name):
        return np.stack([np.interp(times, e[name][0], e[name][1].astype(float))
                         if e[name][0].size != times.size or not np.array_equal(e[name][0], times)
                         else e[name][1].astype(float) for e in eyes])

    return {"t": (times - times[0]) / layer.time_codes_per_second, "yaw": channel(YAW),
            "pitch": channel(PITCH), "blink": channel(BLINK)}


def run_realism(args, data: Path) -> dict:
    import functools

    from usdgaze.analysis import realism as rl
    from usdgaze.errors import ReadError, UsageError

    lists = data / "conversation_dembinsky2024" / "fixations_all.csv"
    if not lists.is_file():
        raise ReadError(f"{lists}: the conversation fixation lists are not there")
    if not 0 < args.minutes <= 60:
        raise UsageError("--minutes: give a shot length of more than 0 and at most 60 minutes")
    if not 0.0 <= args.glissade <= 1.0:
        raise UsageError("--glissade: give a glissade size from 0 to 1 degree")
    if args.min_fixation_ms is not None and not 0.0 < args.min_fixation_ms <= 1000.0:
        raise UsageError("--min-fixation-ms: give a shortest fixation of more than 0 and at "
                         "most 1000 ms")
    floor = None if args.min_fixation_ms is None else args.min_fixation_ms / 1000.0
    real_cache: dict[str, dict] = {}

    def real(label):
        if label not in real_cache:
            real_cache[label] = rl.real_reference(lists, label, args.minutes)
        return real_cache[label]

    # the real 1 kHz recordings' saccades, on the same measure (None when absent), read once
    real_kinematics = functools.cache(lambda: rl.real_kinematics(data))

    results: dict[str, dict] = {}
    if args.layers:
        r = real(args.label)
        results["layers"] = {"label": args.label, "real": r,
                             "seeds": [dict(rl.compare_shot(layer_samples(p), r, None, floor),
                                            seed=str(p))  # a verdict names the layer
                                       for p in args.layers]}
    else:
        for name in _list(args.models, "--models"):
            results[name] = _realism_of_model(args, name, real, real_kinematics, floor)
    used = sorted({round(1000 * s["min_fixation_s"]) for r in results.values() for s in r["seeds"]})
    print("realism at the fixation level (synthetic range over seeds, fixations of at least "
          f"{'/'.join(str(v) for v in used)} ms; the real lists merged as the detector merges, "
          "on the same measures; in brackets their range over stretches of "
          f"{args.minutes:g} minutes of whole participants, and the lists as listed, unmerged):")
    for line in rl.table_lines(results):
        print(line)
    print("the realism targets (docs/realism.md), per seed; beside them the real lists' "
          f"stretches of {args.minutes:g} minutes that meet the same target against the "
          "pooled lists:")
    for line in rl.verdict_lines(results):
        print(line)
    for name, verdicts in rl.target_verdicts(results).items():
        results[name]["targets"] = verdicts
    if args.plots:
        folder = Path(args.plots)
        if not folder.is_dir():
            raise ReadError(f"{folder}: --plots folder not found")
        rl.plot(results, folder / "realism.png")
        print(f"wrote {folder / 'realism.png'}")
    return _plain(results)


def _realism_of_model(args, name: str, real, real_kinematics, floor: float | None) -> dict:
    """Shots of one model, one per seed, written, read back and measured (the kinematics on
    the same shot at 1 kHz) against the real lists of its label."""
    import tempfile

    import numpy as np

    from usdgaze.analysis import realism as rl
    from usdgaze.generate import generate_to_file
    from usdgaze.model.builtin import load_model
    from usdgaze.shot import FrameRate, ShotSpec
    from usdgaze.synth.curves import SynthOptions

    fps = FrameRate.parse(args.fps)
    frames = int(round(args.minutes * 60 * float(fps.value)))
    model = load_model(name)
    label = rl.REAL_LABEL.get(model.name, rl.REAL_LABEL.get(name, "SPEAK"))
    per_seed = []
    for seed in _list(args.seeds, "--seeds", int):
        spec = ShotSpec(shot=f"realism_{model.name}", character="Character", seed=seed,
                        emotion=model.emotion, model=model, frame_start=1,
                        frame_end=frames, fps=fps,
                        options=SynthOptions(glissade_deg=args.glissade))
        with tempfile.TemporaryDirectory(prefix="usdgaze-realism-") as tmp:
            out = Path(tmp) / f"{spec.shot}_s{seed}.usdc"
            shot = generate_to_file(spec, out)
            samples = layer_samples(out)
        # kinematics need the curves between samples: the same shot at 1 kHz
        t = np.arange(0.0, spec.duration_s, 0.001)
        c = shot.motion.evaluate(t)
        dense = {"t": t, "yaw": c.yaw_deg, "pitch": c.pitch_deg, "blink": c.blink_eyes}
        m = rl.compare_shot(samples, real(label), dense, floor)
        m["seed"] = seed
        m["samples_per_channel"] = int(samples["t"].size)
        per_seed.append(m)
    return {"label": label, "real": real(label), "seeds": per_seed,
            "real_kinematics": real_kinematics()}


def _plain(value):
    """JSON-ready: arrays become lists of their summary, not every value."""
    import numpy as np

    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return {"n": int(value.size), "median": float(np.median(value)) if value.size else None}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value
