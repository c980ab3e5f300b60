"""Shot manifests -> every shot's gaze layer, in a process pool, resumable.

A manifest (JSON, YAML or CSV; ``schemas/shots.schema.json``) is read and checked whole
before any shot runs: a bad manifest writes nothing (exit 2). Each shot's output is written
atomically; a shot whose output already exists and records the same inputs is skipped, so
a rerun changes nothing; a failing shot does not stop the others (the batch exits 3);
SIGINT / SIGTERM stop the pool and remove the temporaries of unfinished shots.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from usdgaze.errors import InputError, ReadError, UsageError, UsdgazeError, WriteError

DEFAULT_TEMPLATE = "{shot}/{shot}_{character}_gaze.usda"
MAX_MANIFEST_BYTES = 16 * 1024 * 1024
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
CSV_FIELDS = ("name", "seed", "emotion", "frames", "fps", "intensity", "model", "initial_state",
              "character", "output")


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

    def generate_args(self) -> list[str]:
        args = ["generate", "--seed", str(self.seed), "--frames",
                f"{self.frames[0]}-{self.frames[1]}", "--fps", self.fps, "--shot", self.shot,
                "--character", self.character, "-o", self.output, "--quiet"]
        args += ["--model", self.model_path] if self.model_path else []
        args += ["--emotion", self.emotion] if self.emotion else []
        args += ["--initial-state", self.initial_state] if self.initial_state else []
        return args


@dataclass
class Manifest:
    path: Path
    output_root: Path
    jobs: list[ShotJob] = field(default_factory=list)


def derived_seed(manifest_seed: int, shot: str) -> int:
    """A shot's seed from the manifest's: stable across runs, machines and Python versions."""
    digest = hashlib.sha256(json.dumps(["usdgaze-shot-seed-1", manifest_seed, shot]).encode())
    return int.from_bytes(digest.digest()[:4], "little") & 0x7FFFFFFF


def _load(path: Path) -> Any:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ReadError(f"{path}: manifest not found") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    if size > MAX_MANIFEST_BYTES:
        raise InputError(f"{path}: {size} bytes is too large for a shot manifest")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror})") from None
    suffix = path.suffix.lower()
    if suffix == ".json":
        def no_constants(name):
            raise ValueError(f"{name} is not a number JSON allows")

        try:
            return json.loads(text, parse_constant=no_constants)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
        except (ValueError, RecursionError) as exc:
            raise InputError(f"{path}: not valid JSON ({str(exc)[:80]})") from None
    if suffix in (".yaml", ".yml"):
        import yaml

        try:
            # Aliases can expand a kilobyte into gigabytes ("billion laughs"): refuse them.
            for event in yaml.parse(text, Loader=yaml.SafeLoader):
                if isinstance(event, yaml.AliasEvent):
                    raise InputError(f"{path}: YAML aliases (*name) are not allowed in a manifest")
            return yaml.safe_load(text)  # never yaml.load: no object construction from input
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"line {mark.line + 1}: " if mark else ""
            raise InputError(f"{path}: {where}not valid YAML ({getattr(exc, 'problem', exc)})") from None
        except RecursionError:
            raise InputError(f"{path}: YAML nested too deeply") from None
    if suffix == ".csv":
        return _csv_manifest(path, text)
    raise UsageError(f"{path}: unknown manifest extension; give .json, .yaml, .yml or .csv")


def _csv_manifest(path: Path, text: str) -> dict:
    """One shot per row; columns from CSV_FIELDS (``name`` required); the manifest's output
    root is the CSV's folder."""
    reader = csv.DictReader(io.StringIO(text))
    if not reader.fieldnames or "name" not in reader.fieldnames:
        raise InputError(f"{path}: line 1: a CSV manifest needs a 'name' column")
    unknown = [f for f in reader.fieldnames if f not in CSV_FIELDS]
    if unknown:
        raise InputError(f"{path}: line 1: unknown column '{unknown[0]}' (known: "
                         f"{', '.join(CSV_FIELDS)})")
    shots = []
    for k, row in enumerate(reader, start=2):
        shot: dict[str, Any] = {}
        for key, value in row.items():
            if value is None or value == "":
                continue
            if key == "seed":
                if not re.fullmatch(r"[0-9]+", value.strip()):
                    raise InputError(f"{path}: line {k}: seed '{value}' is not a whole number")
                shot[key] = int(value)
            elif key == "intensity":
                try:
                    shot[key] = float(value)
                except ValueError:
                    raise InputError(f"{path}: line {k}: intensity '{value}' is not a number") from None
            elif key == "character":
                shot["characters"] = [{"name": value}]
            else:
                shot[key] = value
        shots.append(shot)
    return {"version": 1, "output_root": ".", "shots": shots}


def _schema_errors(data: Any) -> list[str]:
    import jsonschema

    from usdgaze.resources import schemas_dir

    schema = json.loads((schemas_dir() / "shots.schema.json").read_text(encoding="utf-8"))
    out = []
    for err in sorted(jsonschema.Draft202012Validator(schema).iter_errors(data),
                      key=lambda e: list(map(str, e.absolute_path))):
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        out.append(f"{where}: {err.message[:160]}")
    return out


def _inside(root: Path, candidate: Path) -> bool:
    try:
        candidate.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def load_manifest(path: str | os.PathLike, output_root: str | None = None) -> Manifest:
    """Read and check a whole manifest; every problem is a one-line InputError (exit 2).

    ``output_root`` (an operator's choice, e.g. a farm job parameter) replaces the manifest's
    own; outputs must still stay inside it."""
    from usdgaze.model.builtin import BUILTIN_NAMES
    from usdgaze.shot import FrameRate, check_prim_name, parse_frames

    path = Path(path)
    data = _load(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: a manifest must be a mapping with 'version' and 'shots'")
    version = data.get("version")
    if version != 1:
        raise InputError(f"{path}: manifest version {version!r}; this usdgaze reads version 1")
    problems = _schema_errors(data)
    if problems:
        raise InputError(f"{path}: {problems[0]}" + (f" (and {len(problems) - 1} more)"
                                                      if len(problems) > 1 else ""))
    base = path.parent
    if output_root:
        root = base / output_root  # a relative override is relative to the manifest too
    else:
        root_text = data.get("output_root", ".")
        if os.path.isabs(root_text):
            raise InputError(f"{path}: output_root '{root_text}' must be relative to the manifest")
        root = (base / root_text)
        if not _inside(base, root):
            raise InputError(f"{path}: output_root '{root_text}' leaves the manifest's folder")
    defaults = data.get("defaults", {})
    template = data.get("output", DEFAULT_TEMPLATE)
    manifest = Manifest(path, root)
    seen_shots: set[str] = set()
    outputs: set[Path] = set()
    for k, shot in enumerate(data["shots"]):
        where = f"{path}: shots[{k}] ({shot.get('name', '?')})"
        name = shot["name"]
        if name in seen_shots:
            raise InputError(f"{where}: duplicate shot name '{name}'")
        seen_shots.add(name)
        merged = {**defaults, **shot}
        try:
            frames = parse_frames(str(merged.get("frames", "")))
            fps = FrameRate.parse(str(merged.get("fps", "")))
        except UsageError as exc:
            raise InputError(f"{where}: {exc}") from None
        model_path = merged.get("model")
        emotion = merged.get("emotion", "")
        if model_path:
            model_file = (base / model_path)
            if not model_file.is_file():
                raise InputError(f"{where}: model file '{model_path}' not found")
            model_path = str(model_file.resolve())
        elif emotion not in BUILTIN_NAMES:
            raise InputError(f"{where}: unknown emotion '{emotion}'; built-in models are: "
                             f"{', '.join(BUILTIN_NAMES)} (or give 'model')")
        if "seed" in shot:
            seed = shot["seed"]
        elif "seed" in data:
            seed = derived_seed(data["seed"], name)
        elif "seed" in defaults:
            seed = defaults["seed"]
        else:
            raise InputError(f"{where}: no seed (give the shot a seed, or the manifest one)")
        characters = shot.get("characters") or [{"name": "Character"}]
        names = set()
        for char in characters:
            cname = char["name"]
            if cname in names:
                raise InputError(f"{where}: duplicate character '{cname}'")
            names.add(cname)
            try:
                check_prim_name(cname, "character")
            except UsageError as exc:
                raise InputError(f"{where}: {exc}") from None
            for unsupported in ("asset", "rig", "eyes"):
                if unsupported in char:
                    raise InputError(f"{where}: characters[].{unsupported} needs rig profiles, "
                                     "which this usdgaze does not have yet")
            tmpl = shot.get("output", template)
            fields = re.findall(r"\{[^{}]*\}", tmpl)
            if any(f not in ("{shot}", "{character}") for f in fields) or \
                    re.sub(r"\{(shot|character)\}", "", tmpl).count("{") or \
                    re.sub(r"\{(shot|character)\}", "", tmpl).count("}"):
                raise InputError(f"{where}: output template '{tmpl}' may use only {{shot}} "
                                 "and {character}")
            rel = tmpl.replace("{shot}", name).replace("{character}", cname)
            if any(len(part) > 200 for part in Path(rel).parts) or \
                    any(part.startswith(".") for part in Path(rel).parts):
                raise InputError(f"{where}: output '{rel}' has a name too long or hidden")
            if os.path.isabs(rel) or ".." in Path(rel).parts:
                raise InputError(f"{where}: output '{rel}' must stay inside output_root")
            out = root / rel
            if not _inside(root, out) or (out.parent.exists() and not _inside(root, out.parent)):
                raise InputError(f"{where}: output '{rel}' leaves output_root (a symlink?)")
            if out.suffix not in (".usda", ".usdc"):
                raise InputError(f"{where}: output '{rel}' must end in .usda or .usdc")
            if out in outputs:
                raise InputError(f"{where}: output '{rel}' is written by two shots")
            outputs.add(out)
            manifest.jobs.append(ShotJob(name, cname, int(seed), emotion, model_path, frames,
                                         fps.text, merged.get("initial_state"), str(out)))
    return manifest


# --- running -------------------------------------------------------------------------------------

INPUT_KEYS = ("shot", "character", "seed", "frameStart", "frameEnd", "fps", "options", "models",
              "version", "formatVersion")


def _expected_inputs(job: ShotJob) -> dict[str, Any]:
    """What the job's output would record about its inputs (samples aside)."""
    from usdgaze import __version__
    from usdgaze.cli.generate import build_spec
    from usdgaze.generate import provenance

    spec = build_spec(_namespace(job))
    prov = provenance(spec, "", "")
    prov["version"] = __version__
    return {k: prov[k] for k in INPUT_KEYS}


def _namespace(job: ShotJob):
    from argparse import Namespace

    return Namespace(seed=job.seed, frames=f"{job.frames[0]}-{job.frames[1]}", fps=job.fps,
                     character=job.character, shot=job.shot, output=job.output,
                     model=job.model_path, emotion=job.emotion or None,
                     initial_state=job.initial_state)


def up_to_date(job: ShotJob) -> bool:
    """The output exists and records exactly the inputs this job would use."""
    from pxr import Sdf, Tf

    if not os.path.isfile(job.output):
        return False
    try:
        layer = Sdf.Layer.OpenAsAnonymous(job.output)
    except Tf.ErrorException:
        return False
    prov = dict(layer.customLayerData.get("usdgaze", {})) if layer else {}
    want = _expected_inputs(job)
    if not all(prov.get(k) == v for k, v in want.items()):
        return False
    # and the samples are still the ones generated (not edited by hand since)
    from usdgaze.usd.contract import samples_sha256
    from usdgaze.usd.gaze_data import read_gaze

    try:
        data = read_gaze(job.output)
        eyes = [{n: (e.attributes[n].times, e.attributes[n].values)
                 for n in ("usdgaze:yaw", "usdgaze:pitch", "usdgaze:blink", "usdgaze:state")}
                for e in (data.eye("left"), data.eye("right"))]
    except (UsdgazeError, KeyError, AttributeError):
        return False
    return samples_sha256(eyes) == prov.get("samplesSha256")


def run_job(job: ShotJob) -> dict[str, Any]:
    """One shot, in a worker: skip when up to date, else generate atomically."""
    t0 = time.perf_counter()
    try:
        if up_to_date(job):
            status = "skipped"
        else:
            from usdgaze.cli.generate import build_spec
            from usdgaze.generate import generate_to_file

            try:
                Path(job.output).parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise WriteError(f"{Path(job.output).parent}: cannot create the shot's folder "
                                 f"({exc.strerror})") from None
            generate_to_file(build_spec(_namespace(job)), job.output)
            status = "generated"
        digest = hashlib.sha256(Path(job.output).read_bytes()).hexdigest()
        return {"shot": job.shot, "character": job.character, "status": status,
                "outputs": [job.output], "sha256": digest,
                "seconds": round(time.perf_counter() - t0, 3)}
    except UsdgazeError as exc:
        return {"shot": job.shot, "character": job.character, "status": "failed",
                "error": str(exc), "exit_code": exc.exit_code, "outputs": [],
                "seconds": round(time.perf_counter() - t0, 3)}


def _remove_temporaries(jobs: list[ShotJob]) -> None:
    """Temporaries of writes a stopped worker left: ``.<stem>.<pid>-<n>.tmp<suffix>``."""
    for job in jobs:
        out = Path(job.output)
        if out.parent.is_dir():
            # ours (.<stem>.<pid>-<n>.tmp.usda) and USD's own (.<stem>...tmp.XXXXXX)
            for p in out.parent.glob(f".{out.stem}.*tmp*"):
                p.unlink(missing_ok=True)


def run_batch(manifest: Manifest, jobs: int = 1, only: list[str] | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> dict[str, Any]:
    selected = [j for j in manifest.jobs if not only or j.shot in only]
    if only:
        unknown = sorted(set(only) - {j.shot for j in manifest.jobs})
        if unknown:
            raise UsageError(f"--only: no shot '{unknown[0]}' in {manifest.path}")
    results: list[dict] = []
    if jobs <= 1 or len(selected) <= 1:
        for k, job in enumerate(selected):
            results.append(run_job(job))
            if progress:
                progress(k + 1, len(selected), results[-1])
    else:
        import multiprocessing as mp
        import sys
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        # fork starts workers at once; it is safe while this process has not started USD's
        # thread pools (it only read the manifest); otherwise spawn.
        ctx = mp.get_context("fork" if "pxr" not in sys.modules else "spawn")
        pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_ignore_signals)
        try:
            futures = {pool.submit(run_job, job): job for job in selected}
            for k, future in enumerate(as_completed(futures)):
                job = futures[future]
                try:
                    res = future.result()
                except BrokenProcessPool:
                    # a worker died (killed, out of memory): its shot, and those it took with
                    # it, fail; the batch still ends
                    res = {"shot": job.shot, "character": job.character, "status": "failed",
                           "error": "the worker process died", "exit_code": 3, "outputs": [],
                           "seconds": 0.0}
                results.append(res)
                if progress:
                    progress(k + 1, len(selected), res)
            pool.shutdown(wait=True)
        except BaseException:
            for p in list(getattr(pool, "_processes", {}).values()):
                p.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            _remove_temporaries(selected)
            raise
        failed = {(r["shot"], r["character"]) for r in results if r["status"] == "failed"}
        _remove_temporaries([j for j in selected if (j.shot, j.character) in failed])
    order = {(j.shot, j.character): i for i, j in enumerate(selected)}
    results.sort(key=lambda r: order[(r["shot"], r["character"])])
    return {"manifest": str(manifest.path), "output_root": str(manifest.output_root),
            "shots": results,
            "failed": sum(r["status"] == "failed" for r in results),
            "generated": sum(r["status"] == "generated" for r in results),
            "skipped": sum(r["status"] == "skipped" for r in results)}


def _ignore_signals() -> None:
    """Workers leave SIGINT / SIGTERM to the parent, which stops the pool and cleans up."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def write_summary(summary: dict, path: Path) -> None:
    from usdgaze.io.atomic import write_text_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(summary, indent=2) + "\n")


__all__ = ["Manifest", "ShotJob", "derived_seed", "load_manifest", "run_batch"]
