"""Submit a usdgaze manifest to OpenCue: Generate, Validate and Render layers, one frame per
shot, each frame running `usdgaze task STEP MANIFEST --index N`.

usage: python farm_scripts/opencue_submit.py MANIFEST [--usdgaze COMMAND] [--show SHOW]

Needs OpenCue's pyoutline (`outline`), configured for your cuebot.
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("manifest")
    parser.add_argument("--usdgaze", default="usdgaze")
    parser.add_argument("--show", default="testing")
    parser.add_argument("--shot", default="usdgaze")
    args = parser.parse_args(argv)

    from usdgaze.batch import load_manifest

    manifest = load_manifest(args.manifest)  # a bad manifest stops here, before submitting
    shots = list(dict.fromkeys(j.shot for j in manifest.jobs))
    try:
        import outline
        import outline.cuerun
        import outline.modules.shell
    except ImportError:
        print("opencue_submit: pyoutline is not installed (pip install opencue-pyoutline)",
              file=sys.stderr)
        return 2
    job = outline.Outline(f"usdgaze_{len(shots)}_shots", shot=args.shot, show=args.show)
    previous = None
    for step in ("generate", "validate", "render"):
        # OpenCue frames are 1-based; #IFRAME# is the frame number, which --frame takes
        layer = outline.modules.shell.Shell(
            step, command=[args.usdgaze, "task", step, str(manifest.path.resolve()), "--frame",
                           "#IFRAME#"], range=f"1-{len(shots)}")
        if previous is not None:
            layer.depend_on(previous)
        job.add_layer(layer)
        previous = layer
    outline.cuerun.launch(job, use_pycuerun=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
