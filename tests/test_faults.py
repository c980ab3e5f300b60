"""Faults: signals mid-write and mid-batch, a full disk, a read-only folder, farm retries.

Real processes (the installed script), real files, real USD. What each test proves is listed
in docs/reliability.md.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from pxr import Sdf

from tests.conftest import installed_script
from usdgaze.usd.gaze_data import read_gaze
from usdgaze.validate.rules import apply_rules


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if ".tmp" in p.name)


def layers(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.usda") if ".tmp" not in p.name)


def gen_args(out: Path, frames: str = "1-24", seed: str = "1") -> list[str]:
    return [installed_script(), "generate", "--emotion", "happy", "--seed", seed, "--frames",
            frames, "--fps", "24", "--quiet", "-o", str(out)]


def a_manifest(folder: Path, shots: list[dict], frames: str = "1-24") -> Path:
    path = folder / "shots.json"
    path.write_text(json.dumps({"version": 1, "output_root": "out",
                                "defaults": {"fps": 24, "emotion": "happy", "frames": frames},
                                "shots": shots}))
    return path


def valid_layer(path: Path) -> bool:
    return Sdf.Layer.FindOrOpen(str(path)) is not None and apply_rules(read_gaze(path)) == []


# --- signals ----------------------------------------------------------------------------------


def interrupt_when(args: list[str], ready, sig=signal.SIGINT, code: int = 130) -> str:
    """Run ``args``, send ``sig`` as soon as ``ready()`` holds; check the exit code, that no
    traceback was printed and that no temporary is left beside the outputs; stderr."""
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline and not ready():
        time.sleep(0.002)
    assert proc.poll() is None, "the command finished before the signal could be sent"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_the_write_of_a_long_shot_leaves_nothing_and_a_rerun_completes(
        sig, code, tmp_path):
    out = tmp_path / "long.usda"
    args = gen_args(out, frames="1-40000")
    # the temporary beside the output exists: USD is writing it
    interrupt_when(args, lambda: temporaries(tmp_path), sig, code)
    left = sorted(p.name for p in tmp_path.iterdir())
    # no temporary, and no partial output: on a loaded machine the write may finish between
    # seeing the temporary and the signal's arrival, and then the output is whole
    assert left in ([], ["long.usda"]), left
    assert not left or valid_layer(out)
    rerun = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert temporaries(tmp_path) == [] and valid_layer(out)


def test_sigint_mid_batch_keeps_finished_shots_and_a_rerun_does_only_the_rest(tmp_path):
    manifest = a_manifest(tmp_path, [{"name": f"sh{k:03d}", "seed": k} for k in range(4)],
                          frames="1-12000")
    args = [installed_script(), "batch", str(manifest), "--jobs", "2"]
    interrupt_when(args, lambda: layers(tmp_path))
    assert temporaries(tmp_path) == []
    finished = layers(tmp_path)
    assert 1 <= len(finished) < 4
    assert all(valid_layer(p) for p in finished)
    rerun = subprocess.run([*args, "--json"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    assert summary["skipped"] == len(finished) and summary["generated"] == 4 - len(finished)
    assert len(layers(tmp_path)) == 4 and all(map(valid_layer, layers(tmp_path)))
    assert temporaries(tmp_path) == []


def _children(pid: int) -> list[int]:
    """Every process whose parent is ``pid`` (read from /proc)."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find workers")
def test_a_killed_batch_parent_leaves_no_worker_and_no_partial_output(tmp_path):
    manifest = a_manifest(tmp_path, [{"name": f"sh{k:03d}", "seed": k} for k in range(4)],
                          frames="1-30000")
    proc = subprocess.Popen([installed_script(), "batch", str(manifest), "--jobs", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and not temporaries(tmp_path):  # a worker is writing
        workers = _children(proc.pid) or workers
        time.sleep(0.005)
    workers = [w for w in _children(proc.pid) or workers]
    assert proc.poll() is None and len(workers) >= 2, "the batch ended before it could be killed"
    proc.kill()
    proc.wait()
    gone_by = time.monotonic() + 10
    while any(map(_alive, workers)) and time.monotonic() < gone_by:
        time.sleep(0.05)
    assert not any(map(_alive, workers)), "pool workers outlived their killed parent"
    assert temporaries(tmp_path) == []  # the writes they were making are gone
    assert all(map(valid_layer, layers(tmp_path)))  # every layer there is whole


def test_a_later_run_removes_the_temporaries_a_killed_generate_left(tmp_path):
    out = tmp_path / "long.usda"
    proc = subprocess.Popen(gen_args(out, frames="1-40000"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(temporaries(tmp_path)) < 2:  # USD's own too
        time.sleep(0.002)
    proc.kill()
    proc.wait()
    stale = temporaries(tmp_path)
    assert len(stale) >= 2, stale  # the reservation and USD's temporary stay after SIGKILL
    # a temporary of the same output whose writer is alive stays
    sleeper = subprocess.Popen(["sleep", "120"])
    try:
        from usdgaze.io.atomic import temporary_name

        busy = tmp_path / temporary_name(out, 0, sleeper.pid)
        busy.write_bytes(b"")
        other = tmp_path / ".other.999999-0.tmp.usda"  # another output's: not this run's
        other.write_bytes(b"")
        rerun = subprocess.run(gen_args(out), capture_output=True, text=True, timeout=300)
        assert rerun.returncode == 0, rerun.stderr
        assert sorted(temporaries(tmp_path)) == sorted([busy.name, other.name])
        assert valid_layer(out)
    finally:
        sleeper.kill()
        sleeper.wait()


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigint_mid_render_leaves_only_whole_exrs_and_a_rerun_completes(jobs, tmp_path):
    import OpenImageIO as oiio

    layer = tmp_path / "g.usda"
    assert subprocess.run(gen_args(layer, frames="1-400"), capture_output=True).returncode == 0
    out = tmp_path / "renders"
    args = [installed_script(), "render", str(layer), "-o", str(out), "--size", "64x36",
            "--jobs", jobs, "--quiet"]
    interrupt_when(args, lambda: len([p for p in out.glob("*.exr") if ".tmp" not in p.name]) >= 5)
    assert temporaries(tmp_path) == []
    frames = sorted(out.glob("g.????.exr"))
    assert 5 <= len(frames) < 400
    for exr in frames:  # whatever was written is a whole image
        image = oiio.ImageInput.open(str(exr))
        assert image is not None, exr
        assert image.read_image() is not None, exr
        image.close()
    rerun = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert len(list(out.glob("g.????.exr"))) == 400 and temporaries(tmp_path) == []


# --- a full disk --------------------------------------------------------------------------------


def _limit_file_size(limit: int):
    def apply() -> None:
        # Writes past the limit fail with EFBIG, as on a full disk, instead of killing.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_write_failing_like_a_full_disk_exits_4_and_keeps_the_earlier_output(tmp_path):
    out = tmp_path / "sh010.usda"
    assert subprocess.run(gen_args(out), capture_output=True).returncode == 0
    before = out.read_bytes()
    proc = subprocess.run(gen_args(out, frames="1-4000", seed="2"), capture_output=True,
                          text=True, preexec_fn=_limit_file_size(512 << 10), timeout=300)
    assert proc.returncode == 4, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and "cannot write" in lines[0]
    assert out.read_bytes() == before  # the earlier output is intact
    assert temporaries(tmp_path) == []


def test_a_batch_on_a_full_disk_fails_that_shot_with_4_and_keeps_the_others(tmp_path):
    manifest = a_manifest(tmp_path, [{"name": "small", "seed": 1},
                                     {"name": "large", "seed": 2, "frames": "1-4000"}])
    proc = subprocess.run([installed_script(), "batch", str(manifest), "--quiet"],
                          capture_output=True, text=True, preexec_fn=_limit_file_size(512 << 10),
                          timeout=300)
    assert proc.returncode == 3, proc.stderr
    summary = json.loads((tmp_path / "out" / "batch_summary.json").read_text())
    status = {s["shot"]: s for s in summary["shots"]}
    assert status["small"]["status"] == "generated"
    assert status["large"]["status"] == "failed" and status["large"]["exit_code"] == 4
    assert valid_layer(tmp_path / "out" / "small" / "small_Character_gaze.usda")
    assert not (tmp_path / "out" / "large").exists()  # nor the folder the failed shot made
    assert temporaries(tmp_path) == []


@pytest.mark.parametrize("command", ["render", "farm"])
def test_a_write_failing_like_a_full_disk_leaves_no_new_output_folder(command, tmp_path):
    """Issue 18, class 10: a command that fails before its first whole output removes the
    folders it created (only those, and only when empty)."""
    layer = tmp_path / "sh010.usda"
    assert subprocess.run(gen_args(layer), capture_output=True).returncode == 0
    manifest = a_manifest(tmp_path, [{"name": "sh010", "seed": 1}])
    out = tmp_path / "new" / "deeper"
    args = {"render": ["render", str(layer), "-o", str(out), "--size", "960x540"],
            "farm": ["farm", str(manifest), "-o", str(out)]}[command]
    proc = subprocess.run([installed_script(), *args], capture_output=True, text=True,
                          preexec_fn=_limit_file_size(200), timeout=300)
    assert proc.returncode == 4, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "new").exists()


@contextmanager
def a_tmpfs(folder: Path, size: str):
    """A real small file system (needs root and mount); skipped where there is none."""
    folder.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode()[:100]}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def test_a_really_full_disk_exits_4_and_keeps_the_earlier_output(tmp_path):
    with a_tmpfs(tmp_path / "disk", "512k") as disk:
        out = disk / "sh010.usda"
        assert subprocess.run(gen_args(out), capture_output=True).returncode == 0
        before = out.read_bytes()
        proc = subprocess.run(gen_args(out, frames="1-4000", seed="2"), capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 4, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
        assert out.read_bytes() == before
        assert temporaries(disk) == []


# --- a read-only output folder -------------------------------------------------------------------


@contextmanager
def read_only(folder: Path):
    """``folder`` made read-only after the block's inputs are in it: permissions for a normal
    user; root ignores those, so there a tmpfs remounted read-only."""
    if os.geteuid() != 0:
        folder.mkdir()
        yield folder
        return
    with a_tmpfs(folder, "16m"):
        yield folder


def _remount_ro(folder: Path) -> None:
    if os.geteuid() != 0:
        for p in [folder, *folder.rglob("*")]:
            if p.is_dir():
                p.chmod(0o555)
        return
    subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)


def test_a_read_only_output_folder_exits_4_for_every_writing_command(tmp_path, capsys):
    from tests.synthetic import a_fittable_recording
    from usdgaze.cli import main

    with read_only(tmp_path / "ro") as ro:
        a_fittable_recording(ro / "rec.csv")
        assert main(["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-24", "--fps",
                     "24", "--quiet", "-o", str(ro / "g.usda")]) == 0
        a_manifest(ro, [{"name": "sh010", "seed": 1}])
        (ro / "out").mkdir()
        _remount_ro(ro)
        before = sorted(p.name for p in ro.rglob("*"))
        capsys.readouterr()
        commands = [
            ["generate", "--emotion", "sad", "--seed", "1", "--frames", "1-24", "--fps", "24",
             "-o", str(ro / "new.usda")],
            ["fit", str(ro / "rec.csv"), "--emotion", "sad", "--reference", "fixed", "-o",
             str(ro / "m.json")],
            ["analyze", str(ro / "rec.csv"), "--events-csv", str(ro / "e.csv")],
            ["render", str(ro / "g.usda"), "-o", str(ro / "out"), "--size", "64x36"],
            ["batch", str(ro / "shots.json")],
            ["farm", str(ro / "shots.json"), "-o", str(ro / "bundle")],
        ]
        try:
            for argv in commands:
                code = main(argv)
                err = capsys.readouterr().err
                assert code == 4, (argv[0], err)
                assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
            assert sorted(p.name for p in ro.rglob("*")) == before
        finally:
            if os.geteuid() != 0:
                for p in [ro, *ro.rglob("*")]:
                    if p.is_dir():
                        p.chmod(0o755)


# --- concurrency and farm retries ------------------------------------------------------------------


def test_two_batches_at_once_write_the_same_bytes_as_one_batch_alone(tmp_path):
    shots = [{"name": f"sh{k:03d}", "seed": k} for k in range(4)]
    alone, together = tmp_path / "alone", tmp_path / "together"
    for folder in (alone, together):
        folder.mkdir()
        a_manifest(folder, shots, frames="1-600")
    assert subprocess.run([installed_script(), "batch", str(alone / "shots.json"), "--quiet"],
                          capture_output=True).returncode == 0
    procs = [subprocess.Popen([installed_script(), "batch", str(together / "shots.json"),
                               "--quiet", "--jobs", "2", "--summary",
                               str(together / f"summary{k}.json")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in range(3)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    want = {p.relative_to(alone): p.read_bytes() for p in (alone / "out").rglob("*.usda")}
    got = {p.relative_to(together): p.read_bytes() for p in (together / "out").rglob("*.usda")}
    assert len(want) == 4 and got == want
    assert temporaries(together) == []


def test_farm_task_retries_give_byte_identical_outputs(tmp_path):
    manifest = a_manifest(tmp_path, [{"name": "sh010", "seed": 3}, {"name": "sh020", "seed": 4}],
                          frames="1-6")

    def task(step: str) -> subprocess.CompletedProcess:
        return subprocess.run([installed_script(), "task", step, str(manifest), "--index", "0",
                               "--size", "64x36"], capture_output=True, text=True, timeout=300)

    shot = tmp_path / "out" / "sh010"
    files = lambda: {p.relative_to(shot): p.read_bytes() for p in shot.rglob("*") if p.is_file()}  # noqa: E731
    for step in ("generate", "validate", "render"):
        assert task(step).returncode == 0
    first = files()
    assert len([p for p in first if p.suffix == ".exr"]) == 7  # 6 frames, a contact sheet
    # a retry after a finished task: nothing changes
    for step in ("generate", "validate", "render"):
        assert task(step).returncode == 0
    assert files() == first
    # a retry on a worker that lost the outputs (or a task killed before its rename)
    shutil.rmtree(shot)
    for step in ("generate", "validate", "render"):
        r = task(step)
        assert r.returncode == 0, r.stderr
    assert files() == first
    assert not (tmp_path / "out" / "sh020").exists()


def test_a_farm_task_cancelled_mid_write_and_retried_writes_what_an_uncancelled_one_writes(
        tmp_path):
    clean, retried = tmp_path / "clean", tmp_path / "retried"
    for folder in (clean, retried):
        folder.mkdir()
        a_manifest(folder, [{"name": "sh010", "seed": 5}], frames="1-40000")

    def task(folder: Path) -> list[str]:
        return [installed_script(), "task", "generate", str(folder / "shots.json"), "--index", "0"]

    assert subprocess.run(task(clean), capture_output=True).returncode == 0
    # the farm cancels the task (SIGTERM) while USD writes the layer's temporary
    interrupt_when(task(retried), lambda: temporaries(retried), signal.SIGTERM, 143)
    assert temporaries(retried) == [] and layers(retried) == []
    r = subprocess.run(task(retried), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    want, got = layers(clean), layers(retried)
    assert [p.relative_to(clean) for p in want] == [p.relative_to(retried) for p in got]
    assert want[0].read_bytes() == got[0].read_bytes()
