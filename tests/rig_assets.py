"""Small character assets built with pxr for the rig tests (no hand-written .usda)."""

from __future__ import annotations

from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

ARKIT = [f"eye{part}{side}" for side in ("Left", "Right")
         for part in ("Blink", "LookIn", "LookOut", "LookUp", "LookDown", "Squint", "Wide")]
LIDS = ["lidBlink_L", "lidBlink_R"]
JOINTS = ["Root", "Root/Head", "Root/Head/Eye_L", "Root/Head/Eye_R", "Root/Jaw"]


def _stage(path: Path, root_type: str, name: str = "Alice") -> tuple[Usd.Stage, Usd.Prim]:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = stage.DefinePrim(f"/{name}", root_type)
    stage.SetDefaultPrim(root)
    return stage, root


def xform_asset(path: Path, *, eye_rotate: str | None = None, eye_parents_differ=False) -> Path:
    """/Alice (translate, rotate, scale) / Head (rotated, non-uniformly scaled) / Eye_L, Eye_R
    (translate only; with ``eye_rotate`` the left eye has its own rotate op of that order,
    a non-zero rest value and a scale after it)."""
    stage, root = _stage(path, "Xform")
    xf = UsdGeom.Xformable(root)
    xf.AddTranslateOp().Set(Gf.Vec3d(10, 0, -5))
    xf.AddRotateXYZOp().Set(Gf.Vec3f(0, 30, 0))
    xf.AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    head = UsdGeom.Xform.Define(stage, "/Alice/Head")
    head.AddTranslateOp().Set(Gf.Vec3d(0, 160, 0))
    head.AddRotateXYZOp().Set(Gf.Vec3f(10, -15, 5))
    head.AddScaleOp().Set(Gf.Vec3f(1.0, 1.2, 0.9))
    UsdGeom.Sphere.Define(stage, "/Alice/Head/Skull").GetRadiusAttr().Set(9.0)
    for side, x in (("L", 3.15), ("R", -3.15)):
        parent = f"/Alice/Head/Socket_{side}" if eye_parents_differ else "/Alice/Head"
        if eye_parents_differ:
            UsdGeom.Xform.Define(stage, parent)
        eye = UsdGeom.Xform.Define(stage, f"{parent}/Eye_{side}")
        eye.AddTranslateOp().Set(Gf.Vec3d(x, 2.5, 7.6))
        if eye_rotate and side == "L":
            add = getattr(eye, f"AddRotate{eye_rotate}Op")
            add().Set(Gf.Vec3f(4.0, -3.0, 2.0))
            eye.AddScaleOp().Set(Gf.Vec3f(1.1, 1.1, 1.1))
        UsdGeom.Sphere.Define(stage, f"{parent}/Eye_{side}/Eyeball").GetRadiusAttr().Set(1.2)
    stage.Save()
    return path


def skel_asset(path: Path, *, blend_shapes=(*ARKIT, *LIDS), joints=JOINTS,
               animation_source: bool = False) -> Path:
    """SkelRoot /Alice with a Skeleton (eye joints under a head joint) and a Face mesh
    bound to it, with blend shapes."""
    stage, root = _stage(path, "SkelRoot")
    skel = UsdSkel.Skeleton.Define(stage, "/Alice/Skel")
    skel.GetJointsAttr().Set(list(joints))
    offsets = {"Root": (0, 100, 0), "Root/Head": (0, 60, 2), "Root/Head/Eye_L": (3.15, 2.5, 7.6),
               "Root/Head/Eye_R": (-3.15, 2.5, 7.6), "Root/Jaw": (0, -5, 4)}
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*offsets.get(j, (0, 0, 0)))) for j in joints]
    if "Root/Head" in joints:  # a head joint tilted in its rest pose
        i = list(joints).index("Root/Head")
        rest[i] = Gf.Matrix4d(1).SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), 8)) * rest[i]
    skel.GetRestTransformsAttr().Set(Vt.Matrix4dArray(rest))
    world = UsdSkel.ConcatJointTransforms(UsdSkel.Topology(list(joints)), Vt.Matrix4dArray(rest))
    skel.GetBindTransformsAttr().Set(world)
    mesh = UsdGeom.Mesh.Define(stage, "/Alice/Face")
    mesh.GetPointsAttr().Set([(-5, 150, 0), (5, 150, 0), (5, 170, 0), (-5, 170, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set([1])
    binding.CreateJointWeightsPrimvar(True, 1).Set([1.0])
    binding.CreateGeomBindTransformAttr().Set(Gf.Matrix4d(1))
    if blend_shapes:
        binding.CreateBlendShapesAttr().Set(list(blend_shapes))
        targets = []
        for name in blend_shapes:
            shape = UsdSkel.BlendShape.Define(stage, f"/Alice/Face/{name}")
            shape.CreateOffsetsAttr().Set([(0, -1, 0)])
            shape.CreatePointIndicesAttr().Set([2])
            targets.append(shape.GetPath())
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    skel_binding = UsdSkel.BindingAPI.Apply(root)
    skel_binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    if animation_source:
        anim = UsdSkel.Animation.Define(stage, "/Alice/BodyAnim")
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [anim.GetPath()])
    stage.Save()
    return path


def plain_asset(path: Path) -> Path:
    """A character with no eye rig at all (MetaHuman curves land on a Scope of their own)."""
    stage, root = _stage(path, "Xform", "Hero")
    UsdGeom.Mesh.Define(stage, "/Hero/Body")
    stage.Save()
    return path


def composed(gaze: Path, asset: Path) -> Usd.Stage:
    """A shot stage: the gaze layer sublayered over the asset."""
    shot = Sdf.Layer.CreateAnonymous(".usda")
    shot.subLayerPaths = [str(gaze), str(asset)]
    return Usd.Stage.Open(shot)


def shot_with_character(folder: Path, gaze: Path, asset: Path, arc: str = "reference",
                        name: str = "shot.usda", fps: float = 24.0) -> Path:
    """A shot stage the way layouts are built: ``/World/<root>_01`` brings in a character
    layer (which sublayers the gaze layer over the asset) by ``arc``: ``reference``,
    ``payload``, ``variant`` (a reference inside the selected variant of a variant set) or
    ``instance`` (an instanceable reference)."""
    character = folder / "character.usda"
    layer = Sdf.Layer.CreateNew(str(character))
    layer.subLayerPaths = [gaze.name, asset.name]
    root = Sdf.Layer.FindOrOpen(str(asset)).defaultPrim
    layer.defaultPrim = root
    layer.timeCodesPerSecond = layer.framesPerSecond = fps
    layer.Save()
    stage = Usd.Stage.CreateNew(str(folder / name))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    prim = stage.DefinePrim(f"/World/{root}_01", "Xform")
    if arc == "payload":
        prim.GetPayloads().AddPayload(character.name)
    elif arc == "variant":
        variants = prim.GetVariantSets().AddVariantSet("look")
        variants.AddVariant("gaze")
        variants.SetVariantSelection("gaze")
        with variants.GetVariantEditContext():
            prim.GetReferences().AddReference(character.name)
    else:
        prim.GetReferences().AddReference(character.name)
        if arc == "instance":
            prim.SetInstanceable(True)
    stage.GetRootLayer().Save()
    return folder / name
