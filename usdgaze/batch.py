"""Shot manifests -> every shot's gaze layer, in a process pool, resumable.

A manifest (JSON, YAML or CSV; ``schemas/shots.schema.json``) is read and checked whole
before any shot runs: a bad manifest writes nothing (exit 2). Each shot's output is written
atomically; a shot whose output already exists and records the same inputs is skipped, so
a rerun changes nothing; a failing shot does not stop the others (the batch exits 3);
SIGINT / SIGTERM stop the pool and remove the temporaries of unfinished shots.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from usdgaze.errors import InputError, ReadError, UsageError, UsdgazeError, WriteError
from usdgaze.errors import shown as shown_value
from usdgaze.options import BY_NAME

if TYPE_CHECKING:
    from usdgaze.request import ShotRequest

DEFAULT_TEMPLATE = "{shot}/{shot}_{character}_gaze.usda"
#: manifest settings that are ``generate`` options of the same name (usdgaze/options.py)
CONTROL_KEYS = tuple(BY_NAME)


@dataclass(frozen=True)
class ShotJob:
    shot: str
    character: str
    seed: int
    emotion: str
    model_path: str | None
    frames: tuple[int, int]
    fps: str
    initial_state: str | None
    output: str  # absolute path under output_root
    asset: str | None = None  # absolute path of the character asset
    rig: str | None = None  # a built-in rig profile name or an absolute profile path
    eyes: tuple[str, str] | None = None
    #: emotion control and stylisation settings given for the shot: (name, value) pairs
    controls: tuple[tuple[str, Any], ...] = ()
    target: str | None = None  # look-at target prim
    target_stage: str | None = None  # absolute path of the stage holding it
    usd_format: str | None = None  # "usda" for a text .usd output; None: crate (or by suffix)

    def request(self) -> "ShotRequest":
        """The shot request this job makes, as the command line would make it."""
        from usdgaze.request import ShotRequest

        return ShotRequest(seed=self.seed, frames=f"{self.frames[0]}-{self.frames[1]}",
                           fps=self.fps, output=self.output, shot=self.shot,
                           character=self.character, emotion=self.emotion or None,
                           model=self.model_path, initial_state=self.initial_state,
                           asset=self.asset, rig=self.rig, eyes=self.eyes, target=self.target,
                           target_stage=self.target_stage, **dict(self.controls))

    def generate_args(self) -> list[str]:
        args = ["generate", "--seed", str(self.seed), "--frames",
                f"{self.frames[0]}-{self.frames[1]}", "--fps", self.fps, "--shot", self.shot,
                "--character", self.character, "-o", self.output, "--quiet"]
        args += ["--model", self.model_path] if self.model_path else []
        args += ["--emotion", self.emotion] if self.emotion else []
        args += ["--initial-state", self.initial_state] if self.initial_state else []
        args += ["--asset", self.asset] if self.asset else []
        args += ["--rig", self.rig] if self.rig else []
        args += ["--eyes", ",".join(self.eyes)] if self.eyes else []
        for name, value in self.controls:
            args += [BY_NAME[name].flag, f"{value}"]
        args += ["--target", self.target] if self.target else []
        args += ["--target-stage", self.target_stage] if self.target_stage else []
        args += ["--usd-format", self.usd_format] if self.usd_format else []
        return args

    @property
    def rig_args(self) -> dict[str, Any]:
        """``generate_to_file``'s asset / rig / eyes / target arguments."""
        return {"asset": self.asset, "rig": self.rig, "eyes": self.eyes, "target": self.target,
                "target_stage": self.target_stage}


@dataclass
class Manifest:
    path: Path
    output_root: Path
    jobs: list[ShotJob] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)  # files it references (model files)
    absolute_references: list[str] = field(default_factory=list)  # written as absolute paths
    #: where each job's output came from, for messages (same order as ``jobs``)
    output_labels: list[str] = field(default_factory=list)

    def reads(self) -> list[tuple[str, str]]:
        """Every file the manifest's shots read: the manifest, models, assets, rigs, stages."""
        return [("the manifest", str(self.path)),
                *((f"'{Path(f).name}', a file the manifest names", f) for f in self.inputs)]

    def writes(self) -> list[tuple[str, str]]:
        return list(zip(self.output_labels, (j.output for j in self.jobs)))

    def check_writes(self, extra: list[tuple[str, str]] = ()) -> None:
        """Refuse, before any shot runs, an output that is an input or another output."""
        from usdgaze.io.paths import check_writes

        check_writes([*self.writes(), *extra], self.reads())


def derived_seed(manifest_seed: int, shot: str) -> int:
    """A shot's seed from the manifest's: stable across runs, machines and Python versions."""
    digest = hashlib.sha256(json.dumps(["usdgaze-shot-seed-1", manifest_seed, shot]).encode())
    return int.from_bytes(digest.digest()[:4], "little") & 0x7FFFFFFF


def _schema_errors(data: Any, locate=None) -> list[str]:
    import jsonschema

    from usdgaze.io.manifest_file import describe_schema_error
    from usdgaze.resources import schemas_dir

    schema = json.loads((schemas_dir() / "shots.schema.json").read_text(encoding="utf-8"))
    # A field that fails its own rule is also "unevaluated" for the shot's mapping: name the
    # field's own failure first.
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(data),
                    key=lambda e: (e.validator == "unevaluatedProperties",
                                   list(map(str, e.absolute_path))))
    own = [e for e in errors if e.validator != "unevaluatedProperties"]
    errors = [e for e in errors if e.validator != "unevaluatedProperties" or not any(
        list(o.absolute_path)[:len(e.absolute_path)] == list(e.absolute_path) for o in own)]
    return [describe_schema_error(err, locate) for err in errors]


def _inside(root: Path, candidate: Path) -> bool:
    try:
        candidate.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def load_manifest(path: str | os.PathLike, output_root: str | None = None) -> Manifest:
    """Read and check a whole manifest; every problem is a one-line InputError (exit 2).

    Every shot is checked as ``generate`` would check it (frames, rate, seed, names, model
    file, shot length), so no shot fails later for a reason the manifest already shows.
    ``output_root`` (an operator's choice, e.g. a farm job parameter) replaces the manifest's
    own; outputs must still stay inside it."""
    path = Path(path)
    data = _checked_data(path)
    # absolute (not resolved: a symlinked output folder stays as the user named it)
    base = Path(os.path.abspath(path.parent))
    manifest = Manifest(path, _output_root(path, data, base, output_root))
    seen_shots: set[str] = set()
    outputs: set[str] = set()
    for k, shot in enumerate(data["shots"]):
        where = f"{path}: shots[{k}] ({shown_value(shot.get('name', '?'), 60)})"
        _add_shot(manifest, data, shot, where, base, seen_shots, outputs)
    try:
        manifest.check_writes()
    except UsageError as exc:
        raise InputError(str(exc)) from None
    return manifest


def manifest_key(field: str) -> str:
    """A request field as a manifest spells it (a shot's name is its ``name``)."""
    return "name" if field == "shot" else field


def _checked_data(path: Path) -> dict:
    """The manifest's data, read and checked against its schema."""
    from usdgaze.io.manifest_file import read_manifest_data

    data, locate = read_manifest_data(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: a manifest must be a mapping with 'version' and 'shots'")
    version = data.get("version")
    if version != 1 or isinstance(version, bool):
        raise InputError(f"{path}: manifest version {version!r}; this usdgaze reads version 1")
    problems = _schema_errors(data, locate)
    if problems:
        raise InputError(f"{path}: {problems[0]}" + (f" (and {len(problems) - 1} more)"
                                                      if len(problems) > 1 else ""))
    return data


def _output_root(path: Path, data: dict, base: Path, override: str | None) -> Path:
    if override:
        return Path(os.path.abspath(base / override))  # relative: to the manifest too
    root_text = data.get("output_root", ".")
    if os.path.isabs(root_text):
        raise InputError(f"{path}: output_root '{root_text}' must be relative to the manifest")
    root = Path(os.path.abspath(base / root_text))
    if not _inside(base, root):
        raise InputError(f"{path}: output_root '{root_text}' leaves the manifest's folder")
    return root


def _add_shot(manifest: Manifest, data: dict, shot: dict, where: str, base: Path,
              seen_shots: set[str], outputs: set[str]) -> None:
    """One manifest shot, checked, as one job per character."""
    from usdgaze.model.builtin import BUILTIN_NAMES
    from usdgaze.shot import FrameRate, check_prim_name, parse_frames

    name = shot["name"]
    try:
        check_prim_name(name, "shot")  # the schema's pattern lets "sh010\n" through
    except UsageError as exc:
        raise InputError(f"{where}: {exc.spelled(manifest_key)}") from None
    if name.casefold() in seen_shots:
        raise InputError(f"{where}: duplicate shot name '{name}' (shot names that differ "
                         "only in case are one folder on case-insensitive storage)")
    seen_shots.add(name.casefold())
    defaults = data.get("defaults", {})
    merged = {**defaults, **shot}
    try:
        frames = parse_frames(str(merged.get("frames", "")))
        fps = FrameRate.parse(str(merged.get("fps", "")))
    except UsageError as exc:
        raise InputError(f"{where}: {exc.spelled(manifest_key)}") from None
    model_path = merged.get("model")
    emotion = merged.get("emotion", "")
    if model_path:
        model_path = _reference(model_path, base, manifest, where, "model file")
    elif emotion not in BUILTIN_NAMES and not (not emotion and "emotion_timeline" in merged):
        raise InputError(f"{where}: unknown emotion '{shown_value(emotion)}'; built-in "
                         f"models are: {', '.join(BUILTIN_NAMES)} (or give 'model')")
    seed = _shot_seed(data, shot, where)
    # a shot's own timeline replaces the emotion and intensity it would inherit
    inherited = {"intensity"} if "emotion_timeline" in shot else set()
    if "emotion_timeline" in merged and "emotion" not in shot and "model" not in shot:
        emotion, model_path = "", None
    controls = tuple((key, merged[key]) for key in CONTROL_KEYS if key in merged
                     and not (key in inherited and key not in shot))
    stage = merged.get("target_stage")
    if stage is not None:
        stage = _reference(stage, base, manifest, where, "target stage")
    names = set()
    for char in shot.get("characters") or [{"name": "Character"}]:
        cname = char["name"]
        if cname in names:
            raise InputError(f"{where}: duplicate character '{cname}'")
        names.add(cname)
        try:
            check_prim_name(cname, "character")
        except UsageError as exc:
            raise InputError(f"{where}: {exc.spelled(manifest_key)}") from None
        asset, rig, eyes = _character_rig(char, base, manifest, f"{where}: {cname}")
        out = _output_path(shot.get("output", data.get("output", DEFAULT_TEMPLATE)), name,
                           cname, manifest.output_root, where, outputs)
        target = char.get("target")
        job = ShotJob(name, cname, int(seed), emotion, model_path, frames, fps.text,
                      merged.get("initial_state"), str(out), asset, rig, eyes, controls,
                      target, stage if target else None,  # the stage is for targets only
                      merged.get("usd_format"))
        _check_job(job, where)
        manifest.jobs.append(job)
        manifest.output_labels.append(f"{where}: output")


def _shot_seed(data: dict, shot: dict, where: str) -> int:
    if "seed" in shot:
        return shot["seed"]
    if "seed" in data:
        return derived_seed(data["seed"], shot["name"])
    if "seed" in data.get("defaults", {}):
        return data["defaults"]["seed"]
    raise InputError(f"{where}: no seed (give the shot a seed, or the manifest one)")


def _output_path(tmpl: str, name: str, cname: str, root: Path, where: str,
                 outputs: set[str]) -> Path:
    """A job's output from the template: inside ``root``, a name a file system takes, a USD
    extension, written by no other job (also on case-insensitive storage)."""
    from usdgaze.io.paths import check_output_name

    fields = re.findall(r"\{[^{}]*\}", tmpl)
    if any(f not in ("{shot}", "{character}") for f in fields) or \
            re.sub(r"\{(shot|character)\}", "", tmpl).count("{") or \
            re.sub(r"\{(shot|character)\}", "", tmpl).count("}"):
        raise InputError(f"{where}: output template '{tmpl}' may use only {{shot}} "
                         "and {character}")
    rel = tmpl.replace("{shot}", name).replace("{character}", cname)
    try:
        check_output_name(f"{where}: output", rel)
    except UsageError as exc:
        raise InputError(str(exc)) from None
    if any(part.startswith(".") for part in Path(rel).parts):
        raise InputError(f"{where}: output '{shown_value(rel, 80)}' is hidden (a name "
                         "starting with '.')")
    if os.path.isabs(rel) or ".." in Path(rel).parts:
        raise InputError(f"{where}: output '{rel}' must stay inside output_root")
    out = root / rel
    if not _inside(root, out) or (out.parent.exists() and not _inside(root, out.parent)):
        raise InputError(f"{where}: output '{rel}' leaves output_root (a symlink?)")
    if out.suffix not in (".usd", ".usda", ".usdc"):  # .usd: crate, as USD writes it
        raise InputError(f"{where}: output '{rel}' must end in .usd, .usda or .usdc")
    folded = str(out).casefold()
    if folded in outputs:
        raise InputError(f"{where}: output '{rel}' is written by two shots (names "
                         "that differ only in case are one file on case-insensitive "
                         "storage)")
    outputs.add(folded)
    return out


def _reference(text: str, base: Path, manifest: Manifest, where: str, what: str) -> str:
    """A file the manifest names, relative to its folder: checked, made absolute, and listed
    among the manifest's inputs (farm bundles attach them)."""
    if os.path.isabs(text) and text not in manifest.absolute_references:
        manifest.absolute_references.append(text)
    file = Path(os.path.abspath(base / text))
    if not file.is_file():
        raise InputError(f"{where}: {what} '{text}' not found")
    if str(file) not in manifest.inputs:
        manifest.inputs.append(str(file))
    return str(file)


def _character_rig(char: dict, base: Path, manifest: Manifest, where: str):
    """(asset, rig, eyes) of one manifest character; a rig profile file resolves against the
    manifest's folder, a built-in name stays a name."""
    from usdgaze.rigs import BUILTIN_RIGS

    asset = char.get("asset")
    rig = char.get("rig")
    eyes = tuple(char["eyes"]) if char.get("eyes") else None
    if asset is None and rig is None and eyes is None:
        return None, None, None
    if asset is None:
        raise InputError(f"{where}: 'rig' and 'eyes' need the character's 'asset'")
    if rig is None:
        raise InputError(f"{where}: 'asset' needs a 'rig' ({', '.join(BUILTIN_RIGS)} or a "
                         "profile file)")
    asset = _reference(asset, base, manifest, where, "asset")
    if rig not in BUILTIN_RIGS:
        rig = _reference(rig, base, manifest, where, "rig profile")
    return asset, rig, eyes


def _check_job(job: ShotJob, where: str) -> None:
    """What ``generate`` would refuse for this job (a model file that is no model, a shot
    longer than a shot may be, a missing eye prim or joint), refused now; built-in models load
    into this process's cache, which forked workers inherit."""
    from usdgaze.generate import prepare_rig
    from usdgaze.request import build_spec

    from usdgaze.usd.writer import check_usd_format

    try:
        check_usd_format(job.output, job.usd_format)  # for .usd outputs only
        build_spec(job.request())
        target = prepare_rig(job.asset, job.rig, job.eyes)
        if job.target is not None:
            from usdgaze.usd.target import prepare_target

            prepare_target(job.target, job.target_stage, job.asset, target)
    except UsageError as exc:  # InputError and ModelError included
        raise InputError(f"{where}: {exc.spelled(manifest_key)}") from None
    except ReadError as exc:
        raise ReadError(f"{where}: {exc}") from None


# --- running -------------------------------------------------------------------------------------

def _expected_inputs(job: ShotJob) -> dict[str, Any]:
    """What the job's output would record about its inputs (samples aside)."""
    from usdgaze.generate import prepare_rig, provenance
    from usdgaze.provenance import input_values
    from usdgaze.request import build_spec

    spec = build_spec(job.request())
    target = prepare_rig(job.asset, job.rig, job.eyes)
    if target is not None:
        spec = target.constrain(spec)
    look = None
    if job.target is not None:
        from usdgaze.usd.target import prepare_target

        look = prepare_target(job.target, job.target_stage, job.asset, target).provenance()
    prov = provenance(spec, "", "", None if target is None else target.provenance(), look)
    return input_values(prov)


def up_to_date(job: ShotJob) -> bool:
    """The output exists, records exactly the inputs this job would use, and still holds the
    samples generated (not edited by hand since)."""
    from usdgaze.provenance import input_values, recorded
    from usdgaze.usd.contract import samples_sha256
    from usdgaze.usd.gaze_data import hashed_channels, read_gaze

    if not os.path.isfile(job.output):
        return False
    try:
        data = read_gaze(job.output)
        prov = data.provenance or {}
        if input_values(prov) != _expected_inputs(job):
            return False
        if job.usd_format is not None and _file_format(job.output) != job.usd_format:
            return False  # the same shot, asked for in the other of USD's two encodings
        return samples_sha256(hashed_channels(data)) == recorded(prov, "samples_sha256")
    except UsdgazeError:
        return False


def _file_format(path: str) -> str:
    """``usdc`` for a crate file, else ``usda`` (USD's two encodings of a layer file)."""
    with open(path, "rb") as fh:
        return "usdc" if fh.read(8) == b"PXR-USDC" else "usda"


def job_digest(job: ShotJob) -> str:
    """A digest of everything the manifest says about one output (to match summary entries)."""
    fields = dataclasses.asdict(job)
    if fields["usd_format"] is None:  # as before the key existed: earlier summaries match
        del fields["usd_format"]
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _failure(job: ShotJob, error: str, exit_code: int, seconds: float = 0.0) -> dict[str, Any]:
    return {"shot": job.shot, "character": job.character, "status": "failed", "error": error,
            "exit_code": exit_code, "outputs": [], "seconds": round(seconds, 3),
            "inputs_sha256": job_digest(job)}


def run_job(job: ShotJob) -> dict[str, Any]:
    """One shot, in a worker: skip when up to date, else generate atomically.

    Every failure, expected or not, becomes a "failed" result: one shot never stops the
    others (an unexpected one keeps its exception's type in the message, exit code 1)."""
    t0 = time.perf_counter()
    try:
        if up_to_date(job):
            status = "skipped"
        else:
            from usdgaze.generate import generate_to_file
            from usdgaze.request import build_spec

            from usdgaze.io.atomic import new_folder

            # a shot that fails leaves no empty folder of its own behind
            with new_folder(Path(job.output).parent, "the shot's folder"):
                generate_to_file(build_spec(job.request()), job.output,
                                 usd_format=job.usd_format, **job.rig_args)
            status = "generated"
        try:
            digest = hashlib.sha256(Path(job.output).read_bytes()).hexdigest()
        except OSError as exc:
            raise ReadError(f"{job.output}: cannot read it back ({exc.strerror})") from None
        return {"shot": job.shot, "character": job.character, "status": status,
                "outputs": [job.output], "sha256": digest,
                "seconds": round(time.perf_counter() - t0, 3), "inputs_sha256": job_digest(job)}
    except UsdgazeError as exc:
        return _failure(job, exc.spelled(manifest_key), exc.exit_code, time.perf_counter() - t0)
    except OSError as exc:
        return _failure(job, f"{exc.filename or job.output}: cannot write ({exc.strerror})", 4,
                        time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a bug; the other shots still run
        return _failure(job, f"unexpected error (a bug): {type(exc).__name__}: {exc}"[:300], 1,
                        time.perf_counter() - t0)


def _remove_temporaries(jobs: list[ShotJob], pids: set[int]) -> None:
    """Temporaries the given processes left (``.<stem>.<pid>-<n>@<host>.tmp<suffix>``,
    usdgaze/io/atomic.py); those of
    another batch writing the same shots at the same time are not ours to remove."""
    for job in jobs:
        out = Path(job.output)
        if out.parent.is_dir():
            for p in out.parent.glob(f".{out.stem}.*-*.tmp*"):
                if any(f".{out.stem}.{pid}-" in p.name for pid in pids):
                    p.unlink(missing_ok=True)


def run_batch(manifest: Manifest, jobs: int = 1, only: list[str] | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> dict[str, Any]:
    """Run the manifest's shots (or ``only`` those) with ``jobs`` workers; the summary."""
    selected = [j for j in manifest.jobs if not only or j.shot in only]
    if only:
        unknown = sorted(set(only) - {j.shot for j in manifest.jobs})
        if unknown:
            raise UsageError(f"no shot '{unknown[0]}' in {manifest.path}", field="only")
    results: list[dict] = []
    workers = min(jobs, len(selected))  # never more processes than shots
    if workers <= 1:
        try:
            for k, job in enumerate(selected):
                results.append(run_job(job))
                if progress:
                    progress(k + 1, len(selected), results[-1])
        except BaseException:
            _remove_temporaries(selected, {os.getpid()})
            raise
    else:
        results = _run_pool(selected, workers, progress)
    order = {(j.shot, j.character): i for i, j in enumerate(selected)}
    results.sort(key=lambda r: order[(r["shot"], r["character"])])
    return summarize(manifest, results)


def _run_pool(selected: list[ShotJob], workers: int,
              progress: Callable[[int, int, dict], None] | None) -> list[dict]:
    import multiprocessing as mp
    import sys
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    # fork starts workers at once; it is safe while this process has not started USD's
    # thread pools (it only read the manifest); otherwise spawn.
    ctx = mp.get_context("fork" if "pxr" not in sys.modules else "spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))
    results: list[dict] = []
    pids: set[int] = set()
    try:
        futures = {pool.submit(_run_job_in_worker, job): job for job in selected}
        pids = set(getattr(pool, "_processes", {}) or {})
        for k, future in enumerate(as_completed(futures)):
            job = futures[future]
            try:
                res = future.result()
            except BrokenProcessPool:
                # a worker died (killed, out of memory): its shot, and those it took with
                # it, fail; the batch still ends
                res = _failure(job, "the worker process died", 3)
            results.append(res)
            if progress:
                progress(k + 1, len(selected), res)
        pool.shutdown(wait=True)
    except BaseException:
        pids |= set(getattr(pool, "_processes", {}) or {})
        for p in list((getattr(pool, "_processes", {}) or {}).values()):
            p.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        _remove_temporaries(selected, pids)
        raise
    failed = {(r["shot"], r["character"]) for r in results if r["status"] == "failed"}
    _remove_temporaries([j for j in selected if (j.shot, j.character) in failed], pids)
    return results


def summarize(manifest: Manifest, results: list[dict]) -> dict[str, Any]:
    return {"manifest": str(Path(os.path.abspath(manifest.path))),
            "output_root": str(manifest.output_root),
            "shots": results,
            "failed": sum(r["status"] == "failed" for r in results),
            "generated": sum(r["status"] == "generated" for r in results),
            "skipped": sum(r["status"] == "skipped" for r in results)}


class ParentGone(BaseException):
    """Raised in a worker whose batch process died: the shot stops, its temporary goes."""


_IN_JOB = False


def _worker_init(parent: int) -> None:
    """Workers leave SIGINT to the parent, which stops the pool and cleans up, and end
    when the parent ends, however it ended: a ``SIGKILL``-ed batch leaves no worker behind.

    SIGTERM -- from the parent stopping the pool, or sent by the kernel when the parent dies
    (Linux's parent-death signal; elsewhere a thread watching the parent's pid) -- stops the
    shot being written (its temporary is removed on the way out) and ends the worker."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_terminated)
    if not _die_with_parent(signal.SIGTERM):
        import threading

        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # died before the signal was armed
        os._exit(143)


def _worker_terminated(signum, frame) -> None:
    if _IN_JOB:
        raise ParentGone()  # unwinds through the atomic write, which removes the temporary
    os._exit(143)


def _die_with_parent(signum: int) -> bool:
    """Ask Linux to send ``signum`` when the parent dies (prctl PR_SET_PDEATHSIG)."""
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(1, int(signum), 0, 0, 0) == 0  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    import signal

    while os.getppid() == parent:
        time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)


def _run_job_in_worker(job: ShotJob) -> dict[str, Any]:
    global _IN_JOB
    _IN_JOB = True
    try:
        return run_job(job)
    except ParentGone:
        from usdgaze.io.atomic import remove_live_temporaries

        remove_live_temporaries()
        os._exit(143)
    finally:
        _IN_JOB = False


def merge_summaries(new: dict, old: Any, manifest: Manifest) -> dict:
    """``new`` (a run of some shots) completed with ``old``'s entries for the other shots.

    An old entry is kept only when ``old`` is a summary of this same manifest file and the
    entry's shot is still in the manifest with the same inputs (``inputs_sha256``): an entry
    from another manifest, or for a shot since edited or removed, is dropped, never shown
    as if it were current."""
    if not isinstance(old, dict) or old.get("manifest") != new["manifest"] or \
            not isinstance(old.get("shots"), list):
        return new
    current = {(j.shot, j.character): job_digest(j) for j in manifest.jobs}
    fresh = {(r["shot"], r["character"]) for r in new["shots"]}
    kept = []
    for entry in old["shots"]:
        if not isinstance(entry, dict):
            continue
        key = (entry.get("shot"), entry.get("character"))
        if key in current and key not in fresh and entry.get("inputs_sha256") == current[key] \
                and entry.get("status") in ("generated", "skipped", "failed"):
            kept.append(entry)
    order = {(j.shot, j.character): i for i, j in enumerate(manifest.jobs)}
    shots = sorted(kept + new["shots"], key=lambda r: order[(r["shot"], r["character"])])
    return summarize(manifest, shots)


def write_summary(summary: dict, path: Path, manifest: Manifest | None = None,
                  merge: bool = False) -> dict:
    """Write the summary atomically; with ``merge``, keep the other shots' entries of the
    summary already there (see :func:`merge_summaries`). Returns what was written.

    The read-merge-write holds an exclusive lock on the summary's folder, so two ``--only``
    runs finishing at once both keep their shots."""
    from usdgaze.io.atomic import write_text_atomic

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"{path}: cannot write the summary ({exc.strerror})") from None
    if path.is_dir():
        raise WriteError(f"{path}: cannot write the summary: it is a folder")
    with _folder_lock(path.parent):
        if merge and manifest is not None:
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old = None  # none yet, or not a summary: this run's shots only
            summary = merge_summaries(summary, old, manifest)
        write_text_atomic(path, json.dumps(summary, indent=2) + "\n")
    return summary


def check_summary_target(path: Path) -> None:
    """Refuse, before any shot runs, a summary that could not be written at the end."""
    if path.is_dir():
        raise WriteError(f"{path}: cannot write the summary: it is a folder (no shot was run)")
    folder = Path(os.path.abspath(path)).parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise WriteError(f"{path}: cannot write the summary: '{folder}' is not a folder "
                         "(no shot was run)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise WriteError(f"{path}: cannot write the summary: '{folder}' is not writable "
                         "(no shot was run)")


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock (a rare race between two --only runs)
        yield
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


__all__ = ["Manifest", "ShotJob", "derived_seed", "load_manifest", "merge_summaries",
           "run_batch", "write_summary"]
