"""Tracker readers: every format to degrees; every bad file named with its line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SHARED_DATA
from usdgaze.errors import InputError, ReadError
from usdgaze.io.recording import ScreenGeometry
from usdgaze.io.trackers import read_recordings, sniff_format

needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(),
                                reason=f"real recordings not found at {SHARED_DATA}")
GEOMETRY = ScreenGeometry(1920, 1080, 533, 301, 565)


def a_generic_csv(path, rate=250.0, seconds=2.0, extra_rows=()):
    t = np.arange(0, seconds, 1 / rate)
    lines = ["t,x,y,valid"] + [f"{v:.6f},{np.sin(v):.4f},{np.cos(v):.4f},1" for v in t]
    lines += list(extra_rows)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_generic_csv_reads_seconds_and_degrees(tmp_path):
    rec = read_recordings(a_generic_csv(tmp_path / "r.csv"))[0]
    assert rec.format == "generic" and rec.rate_hz == pytest.approx(250.0)
    assert rec.x[10] == pytest.approx(np.sin(rec.t[10]), abs=1e-4)
    assert rec.valid.all()


def test_the_fast_reader_and_the_exact_fallback_read_the_same_numbers(tmp_path):
    # A clean file goes through pyarrow; one padded cell sends the same numbers through
    # numpy.loadtxt; an empty cell plus the padding through the per-cell text path.
    t = np.arange(0, 3, 1 / 500)
    rows = [f"{v:.6f},{np.sin(7 * v):.5f},{np.cos(3 * v):.5f},{int(k % 97 != 5)}"
            for k, v in enumerate(t)]
    clean = tmp_path / "clean.csv"
    clean.write_text("t,x,y,valid\n" + "\n".join(rows) + "\n")
    padded = list(rows)
    padded[7] = padded[7].replace(",", ", ", 1)
    spaced = tmp_path / "spaced.csv"
    spaced.write_text("t,x,y,valid\n" + "\n".join(padded) + "\n")
    holed = list(padded)
    holed[11] = ",".join(holed[11].split(",")[:1] + ["", "", "1"])
    empty = tmp_path / "empty.csv"
    empty.write_text("t,x,y,valid\n" + "\n".join(holed) + "\n")
    a, b, c = (read_recordings(p)[0] for p in (clean, spaced, empty))
    for rec in (b, c):
        np.testing.assert_array_equal(rec.t, a.t)
    np.testing.assert_array_equal(b.x, a.x)
    np.testing.assert_array_equal(b.valid, a.valid)
    assert not c.valid[11] and np.isnan(c.x[11])
    keep = np.arange(t.size) != 11
    np.testing.assert_array_equal(c.x[keep], a.x[keep])
    assert a.valid.sum() == t.size - len(range(5, t.size, 97))


def test_an_empty_or_nan_gaze_marks_the_sample_invalid_whatever_valid_says(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("t,x,y,valid\n0,1,1,1\n0.01,,1,1\n0.02,nan,1,1\n0.03,1,1,0\n0.04,1,1,1\n")
    rec = read_recordings(path)[0]
    assert rec.valid.tolist() == [True, False, False, False, True]


def test_pixels_turn_into_degrees_around_the_screen_centre(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("t,x_px,y_px\n" + "".join(f"{k / 100},960,540\n" for k in range(5))
                    + "0.05,1920,540\n0.06,960,0\n")
    rec = read_recordings(path, geometry=GEOMETRY)[0]
    assert rec.x[0] == pytest.approx(0.0) and rec.y[0] == pytest.approx(0.0)
    assert rec.x[5] == pytest.approx(np.degrees(np.arctan2(533 / 2, 565)))  # right is +x
    assert rec.y[6] > 14  # the top of the screen is up


def test_a_tobii_pro_lab_export_averages_valid_eyes(tmp_path):
    head = ("Recording timestamp [μs]\tSensor\tGaze point X [DACS px]\tGaze point Y [DACS px]\t"
            "Gaze point left X [DACS px]\tGaze point left Y [DACS px]\tGaze point right X "
            "[DACS px]\tGaze point right Y [DACS px]\tValidity left\tValidity right")
    rows = [head]
    for k in range(40):
        rows.append(f"{k * 8333}\tEye Tracker\t960\t540\t950\t540\t970\t540\tValid\tValid")
    rows.append("333320\tGyroscope\t\t\t\t\t\t\t\t")
    rows.append("341653\tEye Tracker\t\t\t\t\t\t\tInvalid\tInvalid")
    (tmp_path / "t.tsv").write_text("\n".join(rows) + "\n")
    rec = read_recordings(tmp_path / "t.tsv", geometry=GEOMETRY)[0]
    assert rec.format == "tobii" and rec.t.size == 41  # the gyroscope row is skipped
    assert rec.x[0] == pytest.approx(0.0, abs=1e-9)
    assert rec.rate_hz == pytest.approx(120, rel=0.01) and not rec.valid[-1]
    right = read_recordings(tmp_path / "t.tsv", "tobii", GEOMETRY, eye="right")[0]
    assert right.x[0] > 0


def test_an_eyelink_asc_reads_binocular_samples_and_blinks(tmp_path):
    lines = ["** CONVERTED FROM x.edf", "MSG 1000 GAZE_COORDS 0.00 0.00 1919.00 1079.00",
             "START 1000 LEFT RIGHT SAMPLES EVENTS",
             "SAMPLES GAZE LEFT RIGHT RATE 500.00 TRACKING CR FILTER 2"]
    for k in range(200):
        t = 1000 + 2 * k
        if 100 <= k < 130:
            lines.append(f"{t}\t   .\t   .\t    0.0\t   .\t   .\t    0.0\t.....")
        else:
            lines.append(f"{t}\t 950.0\t 540.0\t 1000.0\t 970.0\t 540.0\t 1000.0\t.....")
    lines += ["SBLINK L 1200", "EBLINK L 1200 1258 60"]
    (tmp_path / "e.asc").write_text("\n".join(lines) + "\n")
    rec = read_recordings(tmp_path / "e.asc", geometry=GEOMETRY)[0]
    assert rec.format == "eyelink" and rec.rate_hz == pytest.approx(500)
    assert rec.x[0] == pytest.approx(0.0, abs=1e-9)
    assert not rec.valid[100:130].any() and rec.valid[:100].all()
    with pytest.raises(InputError, match="give screen_px W H"):
        read_recordings(tmp_path / "e.asc")


def test_a_real_eyelink_recording_reads_with_its_blink(run_usdgaze, tmp_path):
    # tests/data/README.md: an edf2asc conversion from an EyeLink CL, 1000 Hz, left eye,
    # with calibration blocks, INPUT lines and an input column in every sample.
    path = Path(__file__).parent / "data" / "eyelink_raccoons.asc"
    rec = read_recordings(path, geometry=GEOMETRY)[0]
    assert rec.format == "eyelink" and rec.t.size == 433
    assert rec.rate_hz == pytest.approx(1000.0)
    # SBLINK L 148263 ... EBLINK L 148263 148347: 85 samples without gaze, all invalid
    invalid = np.flatnonzero(~rec.valid)
    assert invalid.size == 85 and rec.t[invalid[0]] == pytest.approx(0.317)
    assert rec.t[invalid[-1]] == pytest.approx(0.401)
    assert rec.x[0] > 0  # 1006.9 px is right of the 960 px centre: + is the subject's right
    out = tmp_path / "events.csv"
    r = run_usdgaze("analyze", path, "--screen-px", "1920", "1080", "--screen-mm", "533",
                    "301", "--distance-mm", "565", "--events-csv", out)
    assert r.code == 0, r.err
    blinks = [row.split(",") for row in out.read_text().splitlines()[1:]
              if row.startswith("blink")]
    assert len(blinks) == 1
    assert float(blinks[0][1]) == pytest.approx(0.317, abs=0.002)
    assert float(blinks[0][2]) == pytest.approx(0.402, abs=0.002)


def test_pupil_labs_gaze_uses_the_3d_gaze_point_and_confidence(tmp_path):
    rows = ["gaze_timestamp,world_index,confidence,norm_pos_x,norm_pos_y,gaze_point_3d_x,"
            "gaze_point_3d_y,gaze_point_3d_z"]
    for k in range(100):
        conf = 0.3 if k == 50 else 0.95
        rows.append(f"{1000 + k / 200:.4f},{k // 8},{conf},0.5,0.5,100,-100,1000")
    (tmp_path / "gaze_positions.csv").write_text("\n".join(rows) + "\n")
    rec = read_recordings(tmp_path / "gaze_positions.csv")[0]
    assert rec.format == "pupil" and rec.t[0] == 0.0
    assert rec.x[0] == pytest.approx(np.degrees(np.arctan2(100, 1000)))
    assert rec.y[0] > 0  # the camera's y points down; gaze up is +y here
    assert not rec.valid[50] and rec.valid[49]


@needs_data
def test_the_shared_irf_and_gazebase_files_read_with_their_labels():
    irf = read_recordings(SHARED_DATA / "irf_lookAtPoint_EL" / "lookAtPoint_EL_S1.npy")[0]
    assert irf.format == "irf" and irf.rate_hz == pytest.approx(1000)
    assert irf.events is not None and set(np.unique(irf.events)) >= {1, 2, 5}
    gb = read_recordings(SHARED_DATA / "gazebase_vd1" / "S_1001_S1_VD1.csv")[0]
    assert gb.format == "gazebase" and 59 < gb.duration_s < 61 and 0.9 < gb.valid.mean() < 1


@needs_data
def test_fixation_lists_filter_by_label_and_participants():
    path = SHARED_DATA / "conversation_dembinsky2024" / "fixations_all.csv"
    geometry = ScreenGeometry(2250, 1500, 637, 439, 675)
    recs = read_recordings(path, "auto", geometry, label="LISTEN", participants=(3, 5))
    assert recs and {r.label for r in recs} == {"LISTEN"}
    assert {r.participant for r in recs} == {"3", "4", "5"}
    assert all(r.rate_hz == pytest.approx(60) for r in recs)


def test_a_fixation_lists_pause_runs_onset_to_onset_inside_a_segment():
    # decision 033: inside a segment the pause holds the previous fixation's duration; a
    # segment's first row keeps its pause as the gap
    from usdgaze.io.trackers import gaps_before_ms

    gaps = gaps_before_ms([200.0, 150.0, 120.0, 300.0], [900.0, 211.1, 150.0, 700.0],
                          ["a", "a", "a", "b"])
    assert gaps.tolist() == pytest.approx([0.0, 11.1, 0.0, 700.0])


@needs_data
def test_the_shared_fixation_lists_follow_their_sample_index_inside_a_segment():
    import csv

    from usdgaze.io.trackers import gaps_before_ms

    path = SHARED_DATA / "conversation_dembinsky2024" / "fixations_all.csv"
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["participant"] == "0" and r["label"] == "SPEAK"]
    rate = float(np.median([1000 * float(r["length_samples"]) / float(r["duration_ms"])
                            for r in rows]))
    gaps = gaps_before_ms([float(r["duration_ms"]) for r in rows],
                          [float(r["pause_after_ms"]) for r in rows], [r["segment"] for r in rows])
    same = [a["segment"] == b["segment"] for a, b in zip(rows, rows[1:])]
    by_index = [(int(b["start_idx"]) - int(a["start_idx"]) - int(a["length_samples"])) / rate * 1000
                for a, b in zip(rows, rows[1:])]
    inside = np.asarray(same)
    assert inside.sum() > 100
    assert np.allclose(gaps[1:][inside], np.asarray(by_index)[inside], atol=0.5)


BAD_CSV = {
    "empty": ("", "empty file"),
    "header only": ("t,x,y,valid\n", "header only"),
    "wrong header": ("time,x,y,valid\n0,1,1,1\n", "unknown recording format"),
    "short row": ("t,x,y,valid\n0,1,1,1\n0.01,1\n", "line 3"),
    "text in a number": ("t,x,y,valid\n0,1,1,1\n0.01,abc,1,1\n", "line 3: x 'abc'"),
    "infinite gaze": ("t,x,y,valid\n0,1,1,1\n0.01,inf,1,1\n0.02,1,1,1\n", "line 3: x is infinite"),
    "time going back": ("t,x,y,valid\n0,1,1,1\n0.01,1,1,1\n0.005,1,1,1\n", "line 4: time"),
    "time repeating": ("t,x,y,valid\n0,1,1,1\n0.01,1,1,1\n0.01,1,1,1\n", "does not increase"),
    "rate too low": ("t,x,y,valid\n0,1,1,1\n0.1,1,1,1\n0.2,1,1,1\n", "below the 30 Hz"),
    "no valid samples": ("t,x,y,valid\n0,1,1,0\n0.01,1,1,0\n", "no valid samples"),
    "empty time": ("t,x,y,valid\n0,1,1,1\n,1,1,1\n0.02,1,1,1\n", "line 3: t"),
    "nan validity": ("t,x,y,valid\n0,1,1,1\n0.01,1,1,nan\n0.02,1,1,1\n", "line 3: valid"),
    "overflowing number": ("t,x,y,valid\n0,1,1,1\n0.01,1e400,1,1\n0.02,1,1,1\n",
                           "line 3: x is infinite"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_a_bad_recording_is_refused_naming_the_file_and_line(case, tmp_path):
    text, expected = BAD_CSV[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_recordings(path)
    assert str(path) in str(info.value) and expected in str(info.value)


def test_binary_garbage_and_missing_files_are_clear_errors(tmp_path):
    garbage = tmp_path / "g.csv"
    garbage.write_bytes(b"\x00\xff" * 100)
    with pytest.raises(InputError, match="binary"):
        read_recordings(garbage, "generic")
    with pytest.raises(ReadError, match="not found"):
        read_recordings(tmp_path / "none.csv")
    with pytest.raises(InputError, match="^format: "):
        read_recordings(garbage, "edf")


def test_the_format_is_sniffed_from_the_header(tmp_path):
    for header, fmt in [("t,x,y,valid", "generic"), ("t,x_px,y_px", "pixels"),
                        ("n,x,y,val,dP", "gazebase"), ("gaze_timestamp,confidence", "pupil"),
                        ("Recording timestamp [ms]\tGaze point X", "tobii")]:
        path = tmp_path / "f.txt"
        path.write_text(header + "\n")
        assert sniff_format(path) == fmt


def test_every_reader_codes_a_lost_eye_at_zero_pixels_or_pupil_zero_as_invalid(tmp_path):
    # EyeLink (monocular) exports writing 0.0 for gaze and pupil while the eye is lost
    lines = ["START 1000 LEFT SAMPLES EVENTS", "SAMPLES GAZE LEFT RATE 1000.00"]
    for k in range(300):
        lost = 100 <= k < 200
        lines.append(f"{1000 + k}\t{'0.0' if lost else '950.0'}\t{'0.0' if lost else '540.0'}"
                     f"\t{'0.0' if lost else str(900 + k)}\t...")
    (tmp_path / "e.asc").write_text("\n".join(lines) + "\n")
    rec = read_recordings(tmp_path / "e.asc", geometry=GEOMETRY)[0]
    assert not rec.valid[100:200].any() and rec.valid[:100].all() and rec.valid[200:].all()
    assert rec.pupil is not None and rec.pupil[0] == 900 and rec.pupil[299] == 1199
    # pixel CSV: (0, 0) px without a valid column
    rows = ["t,x_px,y_px"] + [f"{k / 500:.4f},{0 if 50 <= k < 80 else 960},"
                              f"{0 if 50 <= k < 80 else 540}" for k in range(200)]
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    rec = read_recordings(tmp_path / "p.csv", "pixels", GEOMETRY)[0]
    assert not rec.valid[50:80].any() and rec.valid[:50].all() and rec.valid[80:].all()
    # generic CSV with a pupil column: pupil 0 is a lost eye even where valid says 1
    rows = ["t,x,y,valid,pupil"] + [f"{k / 500:.4f},1.0,2.0,1,{0 if 10 <= k < 20 else 4.5}"
                                    for k in range(100)]
    (tmp_path / "g.csv").write_text("\n".join(rows) + "\n")
    rec = read_recordings(tmp_path / "g.csv")[0]
    assert not rec.valid[10:20].any() and rec.valid[20:].all() and rec.pupil[0] == 4.5


def test_tobii_keeps_the_pupil_size_and_treats_zero_pixels_as_lost(tmp_path):
    head = ("Recording timestamp [ms]\tGaze point X\tGaze point Y\tPupil diameter left\t"
            "Pupil diameter right")
    rows = [head] + [f"{k * 4}\t{0 if 20 <= k < 30 else 960}\t{0 if 20 <= k < 30 else 540}\t"
                     f"{'' if 20 <= k < 30 else 3.0}\t{'' if 20 <= k < 30 else 3.4}"
                     for k in range(60)]
    (tmp_path / "t.tsv").write_text("\n".join(rows) + "\n")
    rec = read_recordings(tmp_path / "t.tsv", geometry=GEOMETRY)[0]
    assert not rec.valid[20:30].any() and rec.valid[:20].all()
    assert rec.pupil[0] == pytest.approx(3.2) and np.isnan(rec.pupil[25])


@needs_data
def test_gazebase_keeps_the_pupil_size():
    gb = read_recordings(SHARED_DATA / "gazebase_vd1" / "S_1001_S1_VD1.csv")[0]
    assert gb.pupil is not None and gb.pupil[0] == 3150
    assert np.isnan(gb.pupil[~gb.valid]).all()


def test_every_registered_reader_is_sniffed_read_and_offered_by_the_cli(tmp_path, capsys):
    from tests.test_catalogue import HEADERS, SUFFIX, irf, npy, text_file
    from usdgaze.cli import main
    from usdgaze.io.readers import READERS

    for name in READERS:
        path = tmp_path / (f"{name}.npy" if name == "irf" else f"{name}{SUFFIX[name]}")
        path.write_bytes(npy(irf()) if name == "irf" else text_file(name))
        assert sniff_format(path) == name
        recs = read_recordings(path, geometry=GEOMETRY)
        assert recs and all(r.format == name for r in recs)
    assert set(READERS) == set(HEADERS) | {"irf"}
    assert main(["analyze", "--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())
    assert f"auto (sniffed), {', '.join(READERS)} (default: auto)" in shown


def test_a_reader_added_to_the_registry_is_all_a_new_format_needs(tmp_path, monkeypatch):
    from usdgaze.io import readers
    from usdgaze.io.recording import finish

    def read_two_columns(path, options):
        t, x = np.loadtxt(path, delimiter=";", skiprows=1, unpack=True)
        return [finish(str(path), "semicolons", t, x, np.zeros_like(x), np.ones(t.size, bool))]

    monkeypatch.setitem(readers.READERS, "semicolons", readers.Reader(
        "semicolons", read_two_columns, sniff=lambda line, fields: line == "time;x"))
    path = tmp_path / "r.txt"
    path.write_text("time;x\n" + "".join(f"{k / 100:.2f};{k % 7}\n" for k in range(200)))
    assert sniff_format(path) == "semicolons"
    for fmt in ("auto", "semicolons"):
        rec = read_recordings(path, fmt)[0]
        assert rec.format == "semicolons" and rec.rate_hz == pytest.approx(100.0)
    with pytest.raises(InputError, match="is not one of auto, generic, .*, semicolons"):
        read_recordings(path, "edf")
