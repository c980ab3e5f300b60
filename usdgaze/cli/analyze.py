"""usdgaze analyze: one recording -> its nodes and sequences (the detection fitting uses).

example:
  usdgaze analyze lookAtPoint_EL_S1.npy --reference node --events-csv s1_events.csv
  usdgaze analyze rec.csv --reference fixed --reference-point 0,2 --nodes-csv nodes.csv

The events CSV has one row per sequence: state,t_start,t_end,magnitude_deg,direction_deg
(state saccade, fixation or blink; seconds from the recording's start; direction 0 = the
subject's left, 90 = up). With --reference node at sample level, the post-saccadic
oscillations are rows of their own (state pso, between a saccade and the fixation after
it); fitting counts their time in that fixation. The nodes CSV:
t_start,t_end,state,theta_deg. A file holding several recordings (fixation lists) adds a
column naming each row's recording.
"""

from __future__ import annotations

import argparse
import math
import sys

from usdgaze.cli.recording_args import add_pipeline_options, add_reader_options


def register(sub) -> None:
    p = sub.add_parser("analyze", help="detect nodes, states and sequences in a recording",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording", metavar="REC")
    p.add_argument("--events-csv", metavar="OUT", help="write the sequences here")
    p.add_argument("--nodes-csv", metavar="OUT", help="write the nodes here")
    add_reader_options(p)
    add_pipeline_options(p)
    p.set_defaults(run=run)


def _num(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6g}"


def event_rows(analysis) -> list[tuple[str, float, float, float, float]]:
    """The sequences in time order, with each PSO cut out of the start of the fixation
    it opens."""
    from usdgaze.model.markov import FIXATION, STATES

    psos = sorted(analysis.extra.get("pso", ()))
    out, k = [], 0
    for s in analysis.sequences:
        start = s.t_start
        if s.state == FIXATION:
            while k < len(psos) and psos[k][1] <= start:
                k += 1
            if k < len(psos) and abs(psos[k][0] - start) < 1e-9 and psos[k][1] < s.t_end:
                out.append(("pso", psos[k][0], psos[k][1], math.nan, math.nan))
                start = psos[k][1]
                k += 1
        out.append((STATES[s.state], start, s.t_end, s.magnitude_deg, s.direction_deg))
    return out


def run(args) -> int:
    from usdgaze.analysis.pipeline import analyze_all
    from usdgaze.cli.recording_args import pipeline_from, read_all
    from usdgaze.io.tables import write_csv
    from usdgaze.model.markov import STATES

    from usdgaze.io.paths import check_writes

    check_writes([("--events-csv", args.events_csv), ("--nodes-csv", args.nodes_csv)],
                 [("the recording", args.recording)])
    opts = pipeline_from(args)
    recordings = read_all([args.recording], args)
    analyses = analyze_all(recordings, opts)
    several = len(analyses) > 1
    extra = ["recording"] if several else []
    if args.events_csv:
        rows = []
        for a in analyses:
            t0 = float(a.recording.t[0])
            for state, t_start, t_end, mag, direction in event_rows(a):
                row = [state, _num(t_start - t0), _num(t_end - t0), _num(mag), _num(direction)]
                rows.append(row + ([a.recording.name] if several else []))
        write_csv(args.events_csv,
                  ["state", "t_start", "t_end", "magnitude_deg", "direction_deg"] + extra, rows)
    if args.nodes_csv:
        rows = []
        for a in analyses:
            t0 = float(a.recording.t[0])
            n = a.nodes
            for k in range(n.state.size):
                row = [_num(n.t_start[k] - t0), _num(n.t_end[k] - t0), STATES[n.state[k]],
                       _num(n.theta_deg[k])]
                rows.append(row + ([a.recording.name] if several else []))
        write_csv(args.nodes_csv, ["t_start", "t_end", "state", "theta_deg"] + extra, rows)
    counts = {state: 0 for state in STATES}
    total = 0.0
    for a in analyses:
        total += a.recording.duration_s
        for s in a.sequences:
            counts[STATES[s.state]] += 1
    refined = sum(a.refined for a in analyses)
    print(f"{args.recording}: {len(analyses)} recording(s), {total:.1f} s; sequences: "
          + ", ".join(f"{n} {k}" for k, n in counts.items())
          + f"; edges refined at sample level in {refined}", file=sys.stdout)
    return 0
