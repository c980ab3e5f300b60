"""usdgaze models: list the built-in models and where their numbers come from.

example:
  usdgaze models
  usdgaze models --json
"""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("models", help="list built-in models with their provenance",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.set_defaults(run=run)


def run(args) -> int:
    from usdgaze.model.builtin import BUILTIN_NAMES, load_builtin

    rows = []
    for name in BUILTIN_NAMES:
        m = load_builtin(name)
        prov = m.provenance
        rows.append({
            "name": m.name, "emotion": m.emotion, "sha256": m.sha256,
            "description": m.description, "source": prov.get("source", ""),
            "fitted_on": prov.get("fitted_on", ""),
            "emotion_labelled_data": prov.get("emotion_labelled_data", False),
            "notes": prov.get("notes", []),
        })
    if args.json:
        from usdgaze.cli.json_report import emit

        emit(rows)
        print()
        return 0
    for r in rows:
        print(f"{r['name']:<10} {r['sha256'][:12]}  {r['description']}")
        print(f"{'':<10} source: {r['source']}; fitted on: {r['fitted_on']}")
        if not r["emotion_labelled_data"]:
            print(f"{'':<10} no emotion-labelled recordings behind it")
        for note in r["notes"]:
            print(f"{'':<10} - {note}")
    return 0
