"""usdgaze inspect: print a model's tables; with --plots, draw them to PNG files.

example:
  usdgaze inspect talking.json
  usdgaze inspect sad --plots figures/        # a built-in model by name
  (--plots needs the [plots] extra: pip install 'usdgaze[plots]')
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("inspect", help="print (and plot) a model's tables", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", metavar="MODEL", help="a model JSON file or a built-in name")
    p.add_argument("--plots", metavar="DIR", help="write transition matrices, direction rose and "
                   "duration histograms as PNG files here")
    p.set_defaults(run=run)


def _row(values, widths=None) -> str:
    widths = widths or [6] * len(values)
    return " ".join(f"{v:{w}.3f}" for v, w in zip(values, widths))


def format_tables(model) -> str:
    from usdgaze.model.literature import mean_value
    from usdgaze.model.markov import ELEMENTS, STATES

    widths = [max(6, len(s)) for s in STATES]  # whole state names, never cut
    out = [f"model {model.name} (emotion {model.emotion})  sha256 {model.sha256}",
           model.description, "",
           "states             " + " ".join(f"{s:>{w}}" for s, w in zip(STATES, widths)),
           "initial            " + _row(model.initial, widths)]
    for i, s in enumerate(STATES):
        out.append(f"from {s:<14}" + _row(model.transitions[i], widths))
    for state, names in ELEMENTS.items():
        for name in names:
            out += _chain_lines(f"{state}.{name}", model.element(state, name), mean_value)
    level = model.fixation_level
    if level is None:
        out += ["", "fixation level: none (a version-1 model: one resting point per sequence)"]
    else:
        from usdgaze.model.fixation_level import CHAINS

        layout = ("whole runs chosen by their fit to the sequence (version 3, decision 045)"
                  if level.run_end is not None else
                  "drawn until they fill the sequence (version 2)")
        out += ["", f"fixation level: fixations inside sequences, {layout}"]
        for group, names in CHAINS.items():
            for name in names:
                chain = level.chain(group, name)
                out += _chain_lines(f"fixation_level.{group}.{name}", chain, mean_value)
                if name == "duration_s" and level.run_end is not None:
                    out.append("run ends after     " + " ".join(
                        f"{v:13.3f}" for v in level.run_end[group]))
    prov = model.provenance
    if prov:
        out += ["", "provenance: " + ", ".join(f"{k}={v}" for k, v in sorted(prov.items())
                                               if k in ("source", "fitted_on", "segments",
                                                        "seconds", "sequences"))]
    return "\n".join(out)


def _chain_lines(title: str, c, mean_value) -> list[str]:
    out = ["", f"{title}  ({c.scale}, long-run mean {mean_value(c):.3g})",
           "classes            " + " ".join(
               f"{f'{a:.3g}-{b:.3g}':>13}" for a, b in zip(c.edges[:-1], c.edges[1:])),
           "initial            " + " ".join(f"{v:13.3f}" for v in c.initial)]
    for k, row in enumerate(c.transitions):
        out.append(f"from class {k:<8}" + " ".join(f"{v:13.3f}" for v in row))
    return out


def run(args) -> int:
    from usdgaze.model.builtin import load_model

    model = load_model(args.model)
    print(format_tables(model), file=sys.stdout)
    if args.plots:
        from usdgaze.errors import WriteError
        from usdgaze.render.model_plots import write_model_plots

        folder = Path(args.plots)
        if not folder.exists():  # as render -o does
            try:
                folder.mkdir(parents=True)
            except OSError as exc:
                raise WriteError(f"{folder}: cannot create the folder ({exc.strerror})") from None
        for path in write_model_plots(model, folder):
            print(f"wrote {path}", file=sys.stdout)
    return 0
