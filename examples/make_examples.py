"""Make the small assets the README's examples use, through pxr (no hand-written .usda).

    python examples/make_examples.py            # writes them beside this script

* ``alice.usd``  — an xform character: ``/Alice`` / ``Head`` / ``Eye_L``, ``Eye_R`` (spheres
  with a translate each), Y up, centimetres, facing +Z; for ``--rig xform``.
* ``kai.usda``   — a skinned UsdSkel face: ``/Kai`` (SkelRoot) with a Skeleton whose eye
  joints are ``Root/Head/Eye_L`` / ``Eye_R`` and a face mesh carrying the 14 ARKit eye blend
  shapes; for ``--rig usdskel`` and ``--rig arkit``.
* ``sh010.usda`` — a shot stage, 24 fps, frames 1001-1240, with the partner ``/Bob/Head``
  1.5 m in front of the character, moving a little; for ``--target /Bob/Head``.

The committed files are this script's output (``tests/test_readme.py`` checks it).
"""

from __future__ import annotations

import sys
from pathlib import Path

from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

ARKIT = [f"eye{part}{side}" for side in ("Left", "Right")
         for part in ("Blink", "LookIn", "LookOut", "LookUp", "LookDown", "Squint", "Wide")]
JOINTS = ["Root", "Root/Head", "Root/Head/Eye_L", "Root/Head/Eye_R"]


def _stage(path: Path, root_type: str, name: str) -> tuple[Usd.Stage, Usd.Prim]:
    path.unlink(missing_ok=True)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = stage.DefinePrim(f"/{name}", root_type)
    stage.SetDefaultPrim(root)
    return stage, root


def alice(path: Path) -> Path:
    stage, _ = _stage(path, "Xform", "Alice")
    head = UsdGeom.Xform.Define(stage, "/Alice/Head")
    head.AddTranslateOp().Set(Gf.Vec3d(0, 160, 0))
    UsdGeom.Sphere.Define(stage, "/Alice/Head/Skull").GetRadiusAttr().Set(9.0)
    for side, x in (("L", 3.15), ("R", -3.15)):
        eye = UsdGeom.Xform.Define(stage, f"/Alice/Head/Eye_{side}")
        eye.AddTranslateOp().Set(Gf.Vec3d(x, 2.5, 7.6))
        UsdGeom.Sphere.Define(stage, f"/Alice/Head/Eye_{side}/Eyeball").GetRadiusAttr().Set(1.2)
    stage.Save()
    return path


def kai(path: Path) -> Path:
    stage, root = _stage(path, "SkelRoot", "Kai")
    skel = UsdSkel.Skeleton.Define(stage, "/Kai/Skel")
    skel.GetJointsAttr().Set(JOINTS)
    offsets = {"Root": (0, 100, 0), "Root/Head": (0, 60, 2), "Root/Head/Eye_L": (3.15, 2.5, 7.6),
               "Root/Head/Eye_R": (-3.15, 2.5, 7.6)}
    rest = Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*offsets[j])) for j in JOINTS])
    skel.GetRestTransformsAttr().Set(rest)
    skel.GetBindTransformsAttr().Set(UsdSkel.ConcatJointTransforms(UsdSkel.Topology(JOINTS), rest))
    mesh = UsdGeom.Mesh.Define(stage, "/Kai/Face")
    mesh.GetPointsAttr().Set([(-5, 150, 0), (5, 150, 0), (5, 170, 0), (-5, 170, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set([1])
    binding.CreateJointWeightsPrimvar(True, 1).Set([1.0])
    binding.CreateGeomBindTransformAttr().Set(Gf.Matrix4d(1))
    binding.CreateBlendShapesAttr().Set(ARKIT)
    targets = []
    for name in ARKIT:
        shape = UsdSkel.BlendShape.Define(stage, f"/Kai/Face/{name}")
        shape.CreateOffsetsAttr().Set([(0, -1, 0)])
        shape.CreatePointIndicesAttr().Set([2])
        targets.append(shape.GetPath())
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    UsdSkel.BindingAPI.Apply(root).CreateSkeletonRel().SetTargets([skel.GetPath()])
    stage.Save()
    return path


def shot(path: Path) -> Path:
    """The partner faces the character (who stands at the origin facing +Z) from 1.5 m."""
    stage, _ = _stage(path, "Xform", "Bob")
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    stage.SetStartTimeCode(1001)
    stage.SetEndTimeCode(1240)
    bob = UsdGeom.Xform(stage.GetPrimAtPath("/Bob"))
    bob.AddTranslateOp().Set(Gf.Vec3d(0, 0, 150))
    bob.AddRotateYOp().Set(180.0)
    head = UsdGeom.Xform.Define(stage, "/Bob/Head")
    move = head.AddTranslateOp()
    for frame, x in ((1001, 0.0), (1100, 12.0), (1240, -8.0)):  # Bob shifts his weight
        move.Set(Gf.Vec3d(x, 162, 0), frame)
    UsdGeom.Sphere.Define(stage, "/Bob/Head/Skull").GetRadiusAttr().Set(9.0)
    stage.Save()
    return path


def main(argv: list[str]) -> int:
    folder = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    for make, name in ((alice, "alice.usd"), (kai, "kai.usda"), (shot, "sh010.usda")):
        print(f"wrote {make(folder / name)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
