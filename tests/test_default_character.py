"""The default character's lids, as any USD client composes them (docs/decisions/025)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from usdgaze.character import LOWER_OPEN_DEG, UPPER_OPEN_DEG, lid_margins
from usdgaze.cli import main
from usdgaze.usd.contract import BLINK, PITCH

EYES = {"left": "/Character/Head/Eye_L", "right": "/Character/Head/Eye_R"}
LIDS = {"left": ("/Character/Head/Lid_L_Upper", "/Character/Head/Lid_L_Lower"),
        "right": ("/Character/Head/Lid_R_Upper", "/Character/Head/Lid_R_Lower")}


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    out = tmp_path_factory.mktemp("lids") / "sh010_gaze.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1240", "--fps",
                 "24", "--shot", "sh010", "-o", str(out), "--quiet"]) == 0
    return Usd.Stage.Open(str(out))


def margin_elevation(stage, lid_path: str, eye_path: str, time: float, open_deg: float) -> float:
    """Where the composed stage puts a lid's margin (its front point), in degrees about the
    eye centre in head space: read from the mesh's points and the lid's world transform."""
    lid = stage.GetPrimAtPath(lid_path)
    mesh = UsdGeom.Mesh(lid)
    points = np.asarray(mesh.GetPointsAttr().Get(time))
    e = math.radians(open_deg)
    front = points[np.argmin(np.linalg.norm(points - np.array([0, math.sin(e), math.cos(e)])
                                            * np.linalg.norm(points[0]), axis=1))]
    cache = UsdGeom.XformCache(time)
    world = cache.GetLocalToWorldTransform(lid).Transform(Gf.Vec3d(*map(float, front)))
    centre = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(eye_path)).ExtractTranslation()
    d = world - centre
    return math.degrees(math.atan2(d[1], math.hypot(d[0], d[2])))


def test_lids_close_where_the_blink_is_1_and_open_where_it_is_0(stage):
    for side in ("left", "right"):
        eye = stage.GetPrimAtPath(EYES[side])
        blink = eye.GetAttribute(BLINK)
        times = np.asarray(blink.GetTimeSamples())
        values = np.asarray([blink.Get(t) for t in times])
        shut = float(times[np.argmax(values)])
        assert blink.Get(shut) > 0.95  # a full blink's peak is sampled (the right lid closes up to 4 % less)
        open_ = float(times[np.flatnonzero((values == 0) & (np.abs(
            [eye.GetAttribute(PITCH).Get(t) for t in times]) < 3))[0]])
        upper, lower = LIDS[side]
        up_shut = margin_elevation(stage, upper, EYES[side], shut, UPPER_OPEN_DEG)
        low_shut = margin_elevation(stage, lower, EYES[side], shut, LOWER_OPEN_DEG)
        up_open = margin_elevation(stage, upper, EYES[side], open_, UPPER_OPEN_DEG)
        low_open = margin_elevation(stage, lower, EYES[side], open_, LOWER_OPEN_DEG)
        # closed: the margins meet below the pupil's centre; open: the eye between them
        assert abs(up_shut - low_shut) < 3 and up_shut < -20
        assert up_open > 15 and low_open < -25 and up_open - low_open > 40
        # and the xform ops say the same: rotateX is 0 at the open, straight-ahead rest
        rot = stage.GetPrimAtPath(upper).GetAttribute("xformOp:rotateX")
        assert rot.Get(shut) == pytest.approx(50.0 * blink.Get(shut), abs=0.5)


def test_the_upper_lid_follows_the_pitch_while_open(stage):
    eye = stage.GetPrimAtPath(EYES["left"])
    times = np.asarray(eye.GetAttribute(BLINK).GetTimeSamples())
    pitch = np.asarray([eye.GetAttribute(PITCH).Get(t) for t in times])
    blink = np.asarray([eye.GetAttribute(BLINK).Get(t) for t in times])
    candidates = np.flatnonzero(blink == 0)
    down = float(times[candidates[np.argmin(pitch[candidates])]])
    up = float(times[candidates[np.argmax(pitch[candidates])]])
    assert eye.GetAttribute(PITCH).Get(up) - eye.GetAttribute(PITCH).Get(down) > 5
    rise = (margin_elevation(stage, LIDS["left"][0], EYES["left"], up, UPPER_OPEN_DEG)
            - margin_elevation(stage, LIDS["left"][0], EYES["left"], down, UPPER_OPEN_DEG))
    assert rise == pytest.approx(eye.GetAttribute(PITCH).Get(up)
                                 - eye.GetAttribute(PITCH).Get(down), abs=0.05)


def test_lid_margins_are_linear_in_the_blink_and_cross_the_pupil_at_one_half():
    upper, lower = lid_margins(np.zeros(5), np.array([0.0, 0.25, 0.5, 0.75, 1.0]))
    assert np.allclose(np.diff(upper), -12.5)  # 50 degrees of travel, evenly
    assert upper[2] == pytest.approx(0.0)  # the straight-ahead pupil's centre
    assert upper[-1] == pytest.approx(lower[-1])
    # a layer's own upperLid channel places the upper margin directly
    assert lid_margins([10.0], [0.0], upper_lid_deg=[-7.0])[0][0] == pytest.approx(
        UPPER_OPEN_DEG - 7.0)


def test_a_lids_follow_layer_turns_its_lids_by_its_upper_lid_channel(tmp_path):
    out = tmp_path / "f.usda"
    assert main(["generate", "--emotion", "happy", "--seed", "3", "--frames", "1001-1048",
                 "--fps", "24", "--lids", "follow", "-o", str(out), "--quiet"]) == 0
    stage = Usd.Stage.Open(str(out))
    eye = stage.GetPrimAtPath(EYES["right"])
    rot = stage.GetPrimAtPath(LIDS["right"][0]).GetAttribute("xformOp:rotateX")
    lid = eye.GetAttribute("usdgaze:upperLid")
    times = lid.GetTimeSamples()
    upper, _ = lid_margins([eye.GetAttribute(PITCH).Get(t) for t in times],
                           [eye.GetAttribute(BLINK).Get(t) for t in times],
                           upper_lid_deg=[lid.Get(t) for t in times])
    got = np.asarray([rot.Get(t) for t in times])
    assert np.allclose(got, UPPER_OPEN_DEG - upper, atol=1e-4)
    # since 0.4.0 the channel closes with the blink as the default lids do (decision 032):
    # a rig driven by the channel and the default character show the same lid (0.3.0's
    # channel shut at blink 0.5 and put them degrees apart while blinking)
    blink = np.asarray([eye.GetAttribute(BLINK).Get(t) for t in times])
    assert ((blink > 0.0) & (blink < 1.0)).any()
    assert np.abs(got - (UPPER_OPEN_DEG - lid_margins(
        [eye.GetAttribute(PITCH).Get(t) for t in times], blink)[0])).max() < 1e-3


def test_validate_and_audit_catch_a_lid_turned_by_hand(stage, tmp_path, run_usdgaze):
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(stage.GetRootLayer().realPath)
    edited = tmp_path / "edited.usda"
    layer.Export(str(edited))
    copy = Sdf.Layer.FindOrOpen(str(edited))
    copy.SetTimeSample("/Character/Head/Lid_R_Lower.xformOp:rotateX", 1020.0, -9.0)
    copy.Save()
    r = run_usdgaze("validate", edited)
    assert r.code == 3
    assert "GZ015" in r.out and "Lid_R_Lower xformOp:rotateX" in r.out and "time 1020" in r.out
    r = run_usdgaze("audit", edited)
    assert r.code == 3 and "the lids differ" in r.out and "Lid_R_Lower" in r.out
    assert run_usdgaze("audit", stage.GetRootLayer().realPath).code == 0


def test_a_blend_shape_driven_by_the_blink_closes_as_the_render_and_the_lids_do():
    """ARKit's eyeBlink (and every profile's blink role) is the blink as is: the fraction of
    the lids' travel the default character and the check render show."""
    from usdgaze.rigs.mapping import look_weights

    blink = np.linspace(0.0, 1.0, 11)
    weights = look_weights("left", np.zeros(11), np.zeros(11), blink,
                           {"sideways": 40.0, "up": 30.0, "down": 40.0})
    upper, lower = lid_margins(np.zeros(11), blink)
    travel = (UPPER_OPEN_DEG - upper) / (UPPER_OPEN_DEG - upper[-1])
    assert np.allclose(weights["blink"], travel)
    assert np.allclose((lower - LOWER_OPEN_DEG) / (lower[-1] - LOWER_OPEN_DEG), travel)


def test_the_lids_are_closed_shells_outside_the_eyeballs_facing_out(stage):
    """What a DCC shades: every lid face wound outward (rightHanded), every point outside
    the eyeball, the open upper lid above the iris's top and the lower below its bottom."""
    from usdgaze.usd.writer import EYE_RADIUS_CM

    for side in ("left", "right"):
        for path in LIDS[side]:
            mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
            assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
            points = np.asarray(mesh.GetPointsAttr().Get(), np.float64)
            faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 4)
            assert (np.asarray(mesh.GetFaceVertexCountsAttr().Get()) == 4).all()
            quads = points[faces]
            normals = sum(np.cross(quads[:, i], quads[:, (i + 1) % 4]) for i in range(4))
            assert (np.einsum("ij,ij->i", normals, quads.mean(axis=1)) > 0).all()
            assert np.linalg.norm(points, axis=1).min() > EYE_RADIUS_CM


def covered(stage, side: str, time: float, directions: np.ndarray) -> np.ndarray:
    """Which unit directions from the eye centre (head axes) a lid mesh covers at ``time``:
    each lid spans, about its own X axis, the angles its points span (read from the mesh)."""
    cache = UsdGeom.XformCache(time)
    out = np.zeros(len(directions), bool)
    for path in LIDS[side]:
        prim = stage.GetPrimAtPath(path)
        points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(time), np.float64)
        angles = np.degrees(np.arctan2(points[:, 1], points[:, 2]))
        lo, hi = angles.min(), angles.max()
        turn = prim.GetAttribute("xformOp:rotateX").Get(time)  # +: the lid turns down
        local = np.degrees(np.arctan2(directions[:, 1], directions[:, 2])) + turn
        corner = np.degrees(np.arcsin(np.abs(points[:, 0]).max() / np.linalg.norm(points[0])))
        lat = np.degrees(np.arcsin(np.clip(directions[:, 0], -1, 1)))
        out |= (local >= lo) & (local <= hi) & (np.abs(lat) <= corner)
    return out


def test_shut_lids_cover_the_whole_front_of_the_eye_and_open_ones_the_pupil_not(stage):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    front = d[d[:, 2] > np.cos(np.radians(60))]  # what the skull leaves visible and more
    eye = stage.GetPrimAtPath(EYES["left"])
    blink = eye.GetAttribute(BLINK)
    times = np.asarray(blink.GetTimeSamples())
    values = np.asarray([blink.Get(t) for t in times])
    shut = float(times[np.argmax(values)])
    assert blink.Get(shut) == pytest.approx(1.0)
    assert covered(stage, "left", shut, front).all()
    t_open = float(times[np.flatnonzero(values == 0)[0]])
    yaw, pitch = (np.radians(eye.GetAttribute(n).Get(t_open)) for n in ("usdgaze:yaw", PITCH))
    pupil = np.array([[np.cos(pitch) * np.sin(yaw), np.sin(pitch), np.cos(pitch) * np.cos(yaw)]])
    assert not covered(stage, "left", t_open, pupil).any()
    assert 0.3 < covered(stage, "left", t_open, front).mean() < 0.8
