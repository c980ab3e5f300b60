"""Check renders: EXRs hold what the layer holds; the eyes look where the samples say."""

from __future__ import annotations

import numpy as np
import OpenEXR
import pytest
from pxr import Sdf

from usdgaze.generate import generate_to_file
from usdgaze.model.builtin import load_builtin
from usdgaze.render.eyes import EyeRenderer, luminance, pupil_centroids
from usdgaze.render.frames import DATA_CHANNELS, render_layer
from usdgaze.shot import FrameRate, ShotSpec
from usdgaze.usd.gaze_data import read_gaze

BASELINE = __import__("pathlib").Path(__file__).parent / "baselines" / "render_160x90.npy"


def a_layer(path, frames=(1001, 1012), seed=7, fps="24"):
    spec = ShotSpec(shot="sh010", character="hero", seed=seed, emotion="sad",
                    model=load_builtin("sad"), frame_start=frames[0], frame_end=frames[1],
                    fps=FrameRate.parse(fps))
    generate_to_file(spec, path)
    return path


def test_the_exrs_carry_the_layers_samples_and_provenance(tmp_path):
    layer = a_layer(tmp_path / "sh010_gaze.usda")
    result = render_layer(layer, tmp_path / "r", size=(320, 180))
    assert len(result["frames"]) == 12
    data = read_gaze(layer)
    yaw_l = data.eye("left").attributes["usdgaze:yaw"]
    f = OpenEXR.File(str(tmp_path / "r" / "sh010.1005.exr"), separate_channels=True)
    header, channels = f.header(), f.channels()
    assert set(DATA_CHANNELS) | {"R", "G", "B", "A"} <= set(channels)
    value = float(yaw_l.values[np.searchsorted(yaw_l.times, 1005.0)])
    assert channels["gaze.L.yaw"].pixels[0, 0] == pytest.approx(value, abs=1e-6)
    assert np.all(channels["gaze.L.yaw"].pixels == channels["gaze.L.yaw"].pixels[0, 0])
    blink_r = data.eye("right").attributes["usdgaze:blink"]
    assert channels["gaze.R.blink"].pixels[5, 7] == pytest.approx(
        float(blink_r.values[np.searchsorted(blink_r.times, 1005.0)]), abs=1e-6)
    assert header["usdgaze:shot"] == "sh010" and header["usdgaze:frame"] == 1005
    assert header["usdgaze:seed"] == 7 and header["usdgaze:emotion"] == "sad"
    assert header["usdgaze:layer"] == "sh010_gaze.usda"
    assert header["usdgaze:samplesSha256"] == data.provenance["samplesSha256"]
    assert header["framesPerSecond"] == 24
    assert "capDate" not in header  # no wall-clock time
    assert str(header["compression"]).endswith("ZIP_COMPRESSION")
    assert channels["R"].pixels.dtype == np.float16
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(tmp_path / "r" / "sh010.1005.exr")).spec()
    assert spec.getattribute("oiio:ColorSpace") in ("lin_rec709", "lin_rec709_scene")
    assert (tmp_path / "r" / "sh010.contact.exr").exists()
    assert (tmp_path / "r" / "sh010.contact.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "r" / "sh010.curves.png").exists()


def test_the_same_layer_renders_to_the_same_bytes(tmp_path):
    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1003))
    render_layer(layer, tmp_path / "a", size=(160, 90))
    render_layer(layer, tmp_path / "b", size=(160, 90), jobs=2)
    for name in ("sh010.1002.exr", "sh010.contact.exr", "sh010.contact.png", "sh010.curves.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_pupils_move_with_yaw_and_pitch_in_the_documented_directions():
    r = EyeRenderer(320, 180)
    still = pupil_centroids(r.render({"left": 0, "right": 0}, {"left": 0, "right": 0},
                                     {"left": 0, "right": 0}))
    left_turn = pupil_centroids(r.render({"left": 20, "right": 20}, {"left": 0, "right": 0},
                                         {"left": 0, "right": 0}))
    up = pupil_centroids(r.render({"left": 0, "right": 0}, {"left": 15, "right": 15},
                                  {"left": 0, "right": 0}))
    for side in ("left", "right"):
        assert left_turn[side][0] > still[side][0] + 5  # the character's left is image right
        assert up[side][1] < still[side][1] - 5  # image rows grow downward
    assert still["left"][0] > still["right"][0]  # the left eye is on the image's right


def test_pupils_disappear_when_the_lids_close_and_only_pupils_are_near_black():
    r = EyeRenderer(320, 180)
    closed = r.render({"left": 0, "right": 0}, {"left": 0, "right": 0}, {"left": 1, "right": 1})
    assert pupil_centroids(closed) == {"left": None, "right": None}
    # the lids close linearly with the blink: at 0.5 the upper lid crosses the pupil's centre
    # (where a tracker loses it, as the blink model says), at 0.75 it is covered
    def dark(blink):
        img = r.render({"left": 0, "right": 0}, {"left": 0, "right": 0},
                       {"left": blink, "right": blink})
        g = r.eyes["left"]
        box = img[g.y0 : g.y0 + g.size, g.x0 : g.x0 + g.size, :3]
        return int((luminance(box) < 0.05).sum()), pupil_centroids(img)["left"]

    (n_open, c_open), (n_early, _), (n_half, c_half), (n_late, c_late) = (
        dark(b) for b in (0.0, 0.2, 0.5, 0.75))
    assert n_early == n_open > 0
    assert 0.3 * n_open < n_half < 0.7 * n_open and c_half[1] > c_open[1] + 1  # lower half left
    assert n_late == 0 and c_late is None
    open_ = r.render({"left": 5, "right": 5}, {"left": -5, "right": -5}, {"left": 0, "right": 0})
    dark = luminance(open_[..., :3]) < 0.05
    assert 0 < dark.sum() < 0.05 * dark.size
    assert luminance(open_[:5, :5, :3]).mean() == pytest.approx(0.18, abs=1e-6)  # background


def _skin_rows(r, img, side="left"):
    """Rows of lid skin above the eye's centre, in the eye's column."""
    from usdgaze.render.eyes import SKIN

    g = r.eyes[side]
    col = img[g.y0 : g.y0 + g.size // 2, g.x0 + g.size // 2, :3]
    return int((np.abs(col - SKIN).sum(axis=1) < 0.02).sum())


def test_the_upper_lid_follows_pitch_by_its_gain_as_the_default_characters_lids_do():
    r = EyeRenderer(320, 180)
    look = ({"left": 0, "right": 0}, {"left": -20, "right": -20}, {"left": 0, "right": 0})
    still, follow = r.render(*look, lid_pitch_gain=0.0), r.render(*look)
    assert _skin_rows(r, follow) > _skin_rows(r, still) + 3  # looking down, the lid comes down


def test_a_layer_made_with_lids_follow_renders_its_lids_following_pitch(tmp_path):
    """The real path: the render draws the lids the layer records (its usdgaze:upperLid
    channel, decision 011) -- low when the eye looks down, high when it looks up."""
    from usdgaze.cli import main

    layer = tmp_path / "sh010.usda"
    assert main(["generate", "--emotion", "sad", "--seed", "7", "--frames", "1001-1048",
                 "--fps", "24", "--lids", "follow", "--quiet", "-o", str(layer)]) == 0
    data = read_gaze(layer)
    assert data.provenance["options"]["lids"] == "follow"

    def at(frame, side, name):
        attr = data.eye(side).attributes[name]
        return float(attr.values[np.searchsorted(attr.times, frame)])

    frames = range(1001, 1049)
    open_ = [f for f in frames if at(f, "left", "usdgaze:blink") < 0.02]
    down = min(open_, key=lambda f: at(f, "left", "usdgaze:pitch"))
    up = max(open_, key=lambda f: at(f, "left", "usdgaze:pitch"))
    assert at(up, "left", "usdgaze:pitch") - at(down, "left", "usdgaze:pitch") > 4.0
    render_layer(layer, tmp_path / "r", size=(320, 180), frames=(min(down, up), max(down, up)))
    r = EyeRenderer(320, 180)
    g = r.eyes["left"]
    # the eye, without the strips the burn-in and the L / R labels take
    box = (slice(g.y0 + g.size // 8, g.y0 + 3 * g.size // 4), slice(g.x0, g.x0 + g.size))

    def rendered(frame):
        f = OpenEXR.File(str(tmp_path / "r" / f"sh010.{frame:04d}.exr"), separate_channels=True)
        return np.stack([f.channels()[c].pixels for c in "RGB"], axis=-1).astype(np.float64)

    for frame in (down, up):
        yaw, pitch, blink, lid = ({s: at(frame, s, f"usdgaze:{n}") for s in ("left", "right")}
                                  for n in ("yaw", "pitch", "blink", "upperLid"))
        img = rendered(frame)
        want = r.render(yaw, pitch, blink, upper_lid=lid)
        assert np.abs(img[box] - want[box][..., :3]).max() < 2e-3  # half floats
        held = r.render(yaw, pitch, blink, lid_pitch_gain=0.0)  # a lid ignoring the pitch
        assert np.abs(img[box] - held[box][..., :3]).max() > 0.1, frame
    assert _skin_rows(r, rendered(down)) > _skin_rows(r, rendered(up)) + 3


def test_a_small_golden_image_is_reproduced_within_tolerance():
    img = EyeRenderer(160, 90).render({"left": 12, "right": 14}, {"left": -6, "right": -6},
                                      {"left": 0.35, "right": 0.35})
    golden = np.load(BASELINE)
    assert img.shape == golden.shape
    assert np.abs(img - golden).max() < 1e-3


def test_an_edited_layer_still_renders_with_a_warning(tmp_path, capsys):
    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1002))
    edited = Sdf.Layer.FindOrOpen(str(layer))
    edited.SetTimeSample("/hero/Head/Eye_L.usdgaze:yaw", 1001.0, 9.0)
    edited.Save()
    result = render_layer(layer, tmp_path / "r", size=(160, 90))
    assert result["edited"]
    assert "samplesSha256" in capsys.readouterr().err
    f = OpenEXR.File(result["frames"][0], separate_channels=True)
    assert f.channels()["gaze.L.yaw"].pixels[0, 0] == pytest.approx(9.0)


def test_the_render_command_and_its_bad_inputs(run_usdgaze, tmp_path):
    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1004))
    r = run_usdgaze("render", layer, "-o", tmp_path / "out", "--size", "160x90", "--step", "2")
    assert r.code == 0, r.err
    assert sorted(p.name for p in (tmp_path / "out").glob("*.????.exr")) == [
        "sh010.1001.exr", "sh010.1003.exr"]
    r = run_usdgaze("render", tmp_path / "none.usda", "-o", tmp_path / "o2")
    assert r.code == 4 and len(r.err.splitlines()) == 1
    r = run_usdgaze("render", layer, "-o", tmp_path / "o3", "--frames", "900-1002")
    assert r.code == 2 and "outside the layer's range" in r.err
    r = run_usdgaze("render", layer, "-o", tmp_path / "o4", "--size", "huge")
    assert r.code == 2 and "--size" in r.err
    empty = Sdf.Layer.CreateNew(str(tmp_path / "noeyes.usda"))
    Sdf.CreatePrimInLayer(empty, "/World").specifier = Sdf.SpecifierDef
    empty.Save()
    r = run_usdgaze("render", tmp_path / "noeyes.usda", "-o", tmp_path / "o5")
    assert r.code == 2 and "eye prim" in r.err and "Traceback" not in r.err


if __name__ == "__main__":
    np.save(BASELINE, EyeRenderer(160, 90).render({"left": 12, "right": 14},
                                                  {"left": -6, "right": -6},
                                                  {"left": 0.35, "right": 0.35}))


def test_a_font_openimageio_cannot_use_gets_one_line_and_nothing_from_openimageio(tmp_path):
    # OpenImageIO prints a buffer's pending error (on stdout) when the buffer goes; the one
    # line must stay the whole output (a new user saw three more lines before the fix)
    import subprocess
    import sys

    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1002))
    proc = subprocess.run([sys.executable, "-m", "usdgaze", "render", str(layer), "-o",
                           str(tmp_path / "out"), "--size", "160x90", "--font", "nosuchfont"],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""  # where OpenImageIO prints a buffer's forgotten error
    assert proc.stderr.strip().splitlines() == [
        "usdgaze: error: --font: cannot draw text with 'nosuchfont' (a bundled font name or "
        "a full path to a .ttf)"]
    assert not any((tmp_path / "out").glob("*.exr"))


def test_a_composed_shot_renders_in_shot_time(tmp_path):
    a_layer(tmp_path / "gaze.usda", frames=(1001, 1004))
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("gaze.usda")
    shot.subLayerOffsets[0] = Sdf.LayerOffset(10.0)
    shot.timeCodesPerSecond = 24
    shot.startTimeCode, shot.endTimeCode = 1011, 1014
    shot.Save()
    result = render_layer(tmp_path / "shot.usda", tmp_path / "r", size=(160, 90))
    assert [p.rsplit(".", 2)[-2] for p in result["frames"]] == ["1011", "1012", "1013", "1014"]
    assert (tmp_path / "r" / "sh010.curves.png").exists()


def test_a_recorded_shot_name_cannot_write_outside_the_output_folder(tmp_path):
    path = a_layer(tmp_path / "g.usda", frames=(1001, 1001))
    layer = Sdf.Layer.FindOrOpen(str(path))
    data = dict(layer.customLayerData)
    data["usdgaze"] = {**dict(data["usdgaze"]), "shot": "../../escaped"}
    layer.customLayerData = data
    layer.Save()
    render_layer(path, tmp_path / "a" / "r", size=(160, 90))
    assert not list(tmp_path.glob("escaped*")) and not list((tmp_path / "a").glob("escaped*"))
    assert list((tmp_path / "a" / "r").glob("*.1001.exr"))


def test_render_file_names_keep_letters_of_any_script_and_nothing_that_leaves_the_folder():
    from usdgaze.render.frames import safe_stem

    assert safe_stem("ショット_010") == "ショット_010"
    assert safe_stem("ショット_010") != safe_stem("シーン_010")
    for hostile in ("../../etc/passwd", "a/b", "..", "x\x00y", "\u202eevil"):
        stem = safe_stem(hostile)
        assert "/" not in stem and "\x00" not in stem and not stem.startswith(".")


def test_frames_say_aversion_for_the_saccade_state_and_label_each_eye(tmp_path):
    import OpenImageIO as oiio

    from usdgaze.render.frames import RenderJob, burn_in_lines, frame_samples, label_eyes
    from usdgaze.usd.gaze_data import read_gaze

    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1240))
    data = read_gaze(layer)
    samples = frame_samples(data, list(range(1001, 1241)))
    states = {s.state for s in samples}
    assert "saccade" in states  # the layer keeps the model's token
    job = RenderJob(str(tmp_path), "sh010", 320, 180, "half", "zip", {}, "sh010 sad seed 7", "",
                    "DroidSans")
    for s in samples:
        line = burn_in_lines(job, s)[0]
        assert line.endswith({"saccade": "aversion"}.get(s.state, s.state))
        assert "saccade" not in line
    # "L" under the character's left eye, which is on the image's right
    from usdgaze.render.frames import TEXT, label_place

    r = EyeRenderer(320, 180)
    blank = np.zeros((180, 320, 4), np.float32)
    labelled = label_eyes(blank.copy(), r, "DroidSans")
    size, base = label_place(r, 180)

    def drawn(letters):
        buf = oiio.ImageBuf(oiio.ImageSpec(320, 180, 4, oiio.FLOAT))
        for side, letter in letters.items():
            g = r.eyes[side]
            assert oiio.ImageBufAlgo.render_text(buf, int(g.x0 + g.size // 2), base, letter,
                                                 size, "DroidSans", TEXT, alignx="center")
        return buf.get_pixels(oiio.FLOAT)

    assert r.eyes["left"].x0 > r.eyes["right"].x0
    assert np.abs(labelled - drawn({"left": "L", "right": "R"})).max() < 1e-6
    assert np.abs(labelled - drawn({"left": "R", "right": "L"})).max() > 0.5


def test_the_contact_sheet_takes_evenly_spaced_frames_and_says_which(tmp_path):
    import OpenImageIO as oiio

    from usdgaze.render.frames import contact_caption, contact_picks

    assert contact_picks(list(range(36))) == list(range(36))
    assert contact_picks(list(range(37))) == list(range(0, 37, 2))
    assert contact_picks(list(range(240))) == list(range(0, 240, 7))
    layer = a_layer(tmp_path / "g.usda", frames=(1001, 1100))
    result = render_layer(layer, tmp_path / "r", size=(160, 90), step=2)
    spec = oiio.ImageInput.open(result["contact_sheet"][0]).spec()
    frames = [int(f) for f in spec.get_string_attribute("usdgaze:contactFrames").split(",")]
    assert frames == list(range(1001, 1100, 4))  # 50 rendered frames, every 2nd of them
    assert np.unique(np.diff(frames)).tolist() == [4]

    class S:
        def __init__(self, frame):
            self.frame = frame

    assert contact_caption([S(f) for f in frames], "sh010") == \
        "sh010: frames 1001-1097, every 4th frame (25 tiles)"
    assert contact_caption([S(1), S(3)], "a").endswith("every 2nd frame (2 tiles)")
