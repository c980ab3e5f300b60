"""Make ``edited.usda``: a copy of a gaze layer as someone might have touched it by hand.

    python examples/make_edited.py sh010_gaze.usda edited.usda

Two edits, through Sdf (the way a DCC or a script would make them), on the default
character's layout: the right eye's blink pushed to 1.5 at frame 1020 (``validate`` finds
it: outside 0 ... 1), and the left eye's yaw nudged by 0.01 deg at frame 1050, its rotate op
with it (``validate`` cannot tell, ``audit`` can). The provenance is left as it was.
"""

from __future__ import annotations

import shutil
import sys

from pxr import Gf, Sdf


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    source, target = argv[1], argv[2]
    shutil.copyfile(source, target)
    layer = Sdf.Layer.FindOrOpen(target)
    blink = layer.GetAttributeAtPath("/Character/Head/Eye_R.usdgaze:blink")
    layer.SetTimeSample(blink.path, 1020.0, 1.5)
    yaw = layer.GetAttributeAtPath("/Character/Head/Eye_L.usdgaze:yaw")
    nudged = layer.QueryTimeSample(yaw.path, 1050.0) + 0.01
    layer.SetTimeSample(yaw.path, 1050.0, nudged)
    rotate = layer.GetAttributeAtPath("/Character/Head/Eye_L.xformOp:rotateXYZ")
    if rotate is not None:
        r = layer.QueryTimeSample(rotate.path, 1050.0)
        layer.SetTimeSample(rotate.path, 1050.0, Gf.Vec3f(r[0], nudged, r[2]))
    layer.Save()
    print(f"wrote {target}: blink 1.5 at frame 1020 (right eye), yaw +0.01 deg at 1050 (left eye)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
