"""Where a shot stage put a gaze layer, and whether the shot still plays what it delivers.

An audit proves a delivered gaze layer is what its recorded inputs produce; in a shot the
layer arrives through composition (sublayers, references, payloads, variants, instances),
its prims under other paths. :func:`path_map` maps the layer's paths to the stage's (from
the eyes, whose paths are known on both sides); :func:`first_override` names the first
attribute or relationship the gaze layer authors whose composed value comes from somewhere
else (a stronger layer of the shot, or an asset composed over it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pxr import Sdf


def _common_tail(a: Sdf.Path, b: Sdf.Path) -> tuple[Sdf.Path, Sdf.Path]:
    while a.name == b.name and a.GetParentPath() != Sdf.Path.absoluteRootPath \
            and b.GetParentPath() != Sdf.Path.absoluteRootPath and a.pathElementCount > 1:
        a, b = a.GetParentPath(), b.GetParentPath()
    return a, b


def path_map(eyes, layer: str) -> Callable[[Sdf.Path], Sdf.Path] | None:
    """Layer path -> stage path for the gaze layer ``layer`` (a real path), from the first
    eye whose samples come from it; None when no eye does."""
    eye = next((e for e in eyes if e.layer == layer and e.layer_path), None)
    if eye is None:
        return None
    source, target = _common_tail(Sdf.Path(eye.layer_path), Sdf.Path(eye.path))
    return lambda path: path.ReplacePrefix(source, target)


def shot_path(eyes, layer: str, where: str) -> str | None:
    """Where the shot has the gaze layer ``layer``'s path ``where`` (strings), None when no
    eye's samples come from that layer."""
    mapping = path_map(eyes, layer)
    return None if mapping is None else str(mapping(Sdf.Path(where)))


def first_override_of(stage, eyes, layer_path: str) -> dict[str, Any] | None:
    """:func:`first_override` for the gaze layer at ``layer_path``."""
    return first_override(stage, eyes, Sdf.Layer.FindOrOpen(layer_path))


def _has_value(spec) -> bool:
    return spec.HasDefaultValue() or bool(spec.layer.GetNumTimeSamplesForPath(spec.path))


def first_override(stage, eyes, layer: Sdf.Layer) -> dict[str, Any] | None:
    """The first property (in path order) the gaze layer authors a value or targets for,
    whose composed opinion in ``stage`` comes from another layer: where, and from which."""
    mapping = path_map(eyes, layer.realPath or layer.identifier)
    if mapping is None:
        return None
    paths: list[Sdf.Path] = []
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: paths.append(p) if p.IsPropertyPath() else None)
    for path in sorted(paths):
        spec = layer.GetObjectAtPath(path)
        where = mapping(path)
        prim = stage.GetPrimAtPath(where.GetPrimPath())
        if not prim:
            continue
        if isinstance(spec, Sdf.RelationshipSpec):
            rel = prim.GetRelationship(path.name)
            want = [mapping(t) for t in spec.targetPathList.GetAddedOrExplicitItems()]
            if rel and want and list(rel.GetTargets()) != want:
                return {"attribute": str(where), "reason": "its targets are overridden in the "
                        f"shot ({[str(t) for t in rel.GetTargets()][:2]})"}
            continue
        if not _has_value(spec):
            continue
        attr = prim.GetAttribute(path.name)
        if not attr:
            continue
        strongest = next((s for s in attr.GetPropertyStack() if _has_value(s)), None)
        if strongest is not None and strongest.layer != layer:
            name = strongest.layer.realPath or strongest.layer.identifier
            return {"attribute": str(where), "reason": f"overridden by {name}"}
    return None
