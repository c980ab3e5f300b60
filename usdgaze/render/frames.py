"""Check renders of a written gaze layer: EXR frames, a contact sheet and a curve plot.

Everything is read back from the layer (or composed shot stage) on disk, never from the
in-memory curves, so a reviewer sees what was delivered. EXRs carry RGBA plus the frame's
sample values as data channels ``gaze.L.yaw`` ... ``gaze.R.blink`` and the provenance as
``usdgaze:*`` header attributes; no wall-clock time goes in (OpenImageIO's ``DateTime`` is
set empty), so the same layer renders to the same bytes.
"""

from __future__ import annotations

import os
import re
import unicodedata
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from usdgaze import __version__
from usdgaze.character import LID_CLOSED_DEG, LID_PITCH_GAIN, lid_options
from usdgaze.provenance import recorded
from usdgaze.errors import InputError, UsageError, WriteError, ref, shown
from usdgaze.usd.contract import BLINK, FLOAT_CHANNELS, PITCH, SIDES, STATE, UPPER_LID, YAW

DATA_CHANNELS = tuple(f"gaze.{s[0].upper()}.{c.split(':')[1]}" for s in SIDES
                      for c in FLOAT_CHANNELS)
COMPRESSIONS = ("zip", "zips", "piz", "none", "rle", "pxr24", "b44", "dwaa")
TEXT = (0.92, 0.92, 0.92, 1.0)
#: what a person reads for a state token: the paper's saccade sequence is the gaze held away
#: from the partner (the layer keeps the token)
STATE_WORDS = {"saccade": "aversion"}


def state_word(token: str) -> str:
    return STATE_WORDS.get(token, token)
# Scanlines per write in write_exr (a multiple of every compression's block height, 1, 16 or
# 32 lines, so no block is split between two writes) and rows per step of the contact
# sheet's sRGB encoding.
EXR_STRIP = 64


@dataclass(frozen=True)
class FrameSamples:
    frame: int
    yaw: dict[str, float]
    pitch: dict[str, float]
    blink: dict[str, float]
    state: str
    upper_lid: dict[str, float] | None = None  # where the layer has usdgaze:upperLid


@dataclass(frozen=True)
class RenderJob:
    """What every frame of a render shares (small, so it pickles to worker processes)."""

    out_dir: str
    shot: str
    width: int
    height: int
    pixel_type: str  # "half" | "float"
    compression: str
    header: dict[str, Any]
    burn_in: str  # shot, emotion and seed; frame and state are added per frame
    warning: str
    font: str
    #: the default character's lids as the layer records them (decisions 011, 025): the upper
    #: lid follows the pitch by the gain, or sits where the layer's usdgaze:upperLid says
    lid_closed_deg: float = LID_CLOSED_DEG
    lid_pitch_gain: float = LID_PITCH_GAIN


def _value_at(times: np.ndarray, values, frame: float):
    k = int(np.searchsorted(times, frame))
    if k < len(times) and times[k] == frame:
        return values[k]
    return None


def _held(times: np.ndarray, tokens, frame: float) -> str:
    k = int(np.searchsorted(times, frame, side="right")) - 1
    return str(tokens[k]) if k >= 0 and tokens is not None and len(tokens) else ""


MAX_ANGLE_DEG = 180.0  # yaw and pitch a render can draw; a gaze layer stays within +-90


def check_layout(data) -> None:
    """Before anything is written: the samples a render draws have one layout. Each eye's
    yaw, pitch and blink (and upper lid, where present) are sampled at the same time codes
    as the left yaw, every time and value is finite, angles (the upper lid's too) within
    +-180 degrees and blink within 0 ... 1. A layer that breaks this is one InputError line naming the attribute
    and time, not a crash halfway through the frames."""
    reference = data.eye("left").attributes.get(YAW) if data.eye("left") else None
    for side in SIDES:
        eye = data.eye(side)
        for name in (YAW, PITCH, BLINK, UPPER_LID):
            attr = eye.attributes.get(name) if eye is not None else None
            if attr is None:
                if name == UPPER_LID:
                    continue
                raise InputError(f"{data.source}: no {side} eye {name} to render")
            where = f"{data.source}: {eye.path}.{name}"
            times = np.asarray(attr.times, dtype=np.float64)
            if times.size == 0:
                raise InputError(f"{where} has no time samples")
            if not np.isfinite(times).all():
                raise InputError(f"{where} has a time code that is not a finite number")
            ref = np.asarray(reference.times, dtype=np.float64)
            if times.size != ref.size or not np.array_equal(times, ref):
                extra = np.setdiff1d(times, ref)
                lost = np.setdiff1d(ref, times)
                what = (f"has a sample at time {extra[0]:g} that the left yaw has not" if extra.size
                        else f"has no sample at time {lost[0]:g}" if lost.size
                        else f"has {times.size} samples, the left yaw {ref.size}")
                raise InputError(f"{where} {what}; every channel is sampled at the same times")
            try:
                values = np.asarray(attr.values, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"{where} holds values that are not numbers") from None
            low, high = (0.0, 1.0) if name == BLINK else (-MAX_ANGLE_DEG, MAX_ANGLE_DEG)
            with np.errstate(invalid="ignore"):
                slack = 1e-6 if name == BLINK else 0.0  # float32 of a closure near 0 or 1
                bad = ~(np.isfinite(values) & (values >= low - slack) & (values <= high + slack))
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"{where}: the sample at time {times[i]:g} is {values[i]:.6g}, "
                                 f"outside {low:g} ... {high:g}")


def frame_samples(data, frames: list[int]) -> list[FrameSamples]:
    """The layer's samples at each requested frame (every frame is sampled in a gaze layer)."""
    out = []
    eyes = {side: data.eye(side) for side in SIDES}
    for frame in frames:
        vals: dict[str, dict[str, float]] = {YAW: {}, PITCH: {}, BLINK: {}}
        for side, eye in eyes.items():
            for name in (YAW, PITCH, BLINK):
                attr = eye.attributes.get(name)
                v = None if attr is None else _value_at(attr.times, attr.values, float(frame))
                if v is None or not np.isfinite(v):
                    raise InputError(f"{data.source}: {eye.path}.{name} has no finite sample at "
                                     f"frame {frame}")
                vals[name][side] = float(v)
        st = eyes["left"].attributes.get(STATE)
        state = _held(st.times, st.values, float(frame)) if st is not None else ""
        lids = None
        if all(UPPER_LID in eye.attributes for eye in eyes.values()):
            lids = {}
            for side, eye in eyes.items():
                attr = eye.attributes[UPPER_LID]
                v = _value_at(attr.times, attr.values, float(frame))
                lids[side] = float(v) if v is not None and np.isfinite(v) else 0.0
        out.append(FrameSamples(frame, vals[YAW], vals[PITCH], vals[BLINK], state, lids))
    return out


def header_attributes(data) -> dict[str, Any]:
    prov = data.provenance
    return {
        "usdgaze:shot": str(recorded(prov, "shot", default="")),
        "usdgaze:seed": int(recorded(prov, "seed", int, -1)),
        "usdgaze:emotion": str(recorded(prov, "emotion", default="")),
        "usdgaze:layer": Path(data.source).name,
        "usdgaze:version": __version__,
        "usdgaze:samplesSha256": str(recorded(prov, "samples_sha256", default="")),
    }


def _refuse_other_layers_frames(out: Path, shot: str, frames: list[int], layer: str) -> None:
    """A frame of this shot already in ``out`` that another layer file rendered."""
    import OpenImageIO as oiio

    for frame in frames:
        existing = out / f"{shot}.{frame:04d}.exr"
        if not existing.is_file():
            continue
        spec = oiio.ImageInput.open(str(existing))
        if spec is None:
            oiio.geterror()  # not an image of ours (a partial one): rendering replaces it
            continue
        try:
            other = spec.spec().get_string_attribute("usdgaze:layer", "")
        finally:
            spec.close()
        if other and other != layer:
            raise UsageError(f"{existing}: holds frame {frame} of shot {shot} rendered from "
                             f"{other}, not {layer}; render into another folder, or pass "
                             f"{ref('force')} to replace it")
        return  # one frame tells: the rest were rendered with it


def _fps_rational(fps: float) -> tuple[int, int]:
    from fractions import Fraction

    f = Fraction(fps).limit_denominator(1001)
    return f.numerator, f.denominator


def write_exr(path: Path, rgba: np.ndarray, samples: FrameSamples, job: RenderJob,
              fps: tuple[int, int]) -> None:
    import OpenImageIO as oiio

    from usdgaze.io.atomic import atomic_path

    h, w, _ = rgba.shape
    # The frame goes out in strips of EXR_STRIP scanlines through one reused buffer (RGBA
    # and the constant data channels interleaved) rather than as one whole-frame copy:
    # that keeps about 30 MiB at 960x540 (our copy and OpenImageIO's conversion of it) out of
    # the render's peak memory, and is a little faster. The file's bytes are the same.
    names = list(DATA_CHANNELS)
    values = [samples.yaw["left"], samples.pitch["left"], samples.blink["left"],
              samples.yaw["right"], samples.pitch["right"], samples.blink["right"]]
    if samples.upper_lid is not None:  # a layer with lids (decision 011)
        names += [f"gaze.{s[0].upper()}.upperLid" for s in SIDES]
        values += [samples.upper_lid[s] for s in SIDES]
    strip = np.empty((min(h, EXR_STRIP), w, 4 + len(names)), dtype=np.float32)
    strip[..., 4:] = np.asarray(values, dtype=np.float32)
    rgb_type = oiio.TypeHalf if job.pixel_type == "half" else oiio.TypeFloat
    spec = oiio.ImageSpec(w, h, strip.shape[2], rgb_type)
    spec.channelnames = ("R", "G", "B", "A", *names)
    spec.channelformats = (rgb_type,) * 4 + (oiio.TypeFloat,) * len(names)
    spec.attribute("compression", job.compression)
    spec.attribute("oiio:ColorSpace", "lin_rec709")
    spec.attribute("DateTime", "")  # no wall-clock time in the file
    spec.attribute("framesPerSecond", oiio.TypeRational, fps)
    spec.attribute("usdgaze:frame", int(samples.frame))
    for key, value in job.header.items():
        spec.attribute(key, value)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise WriteError(f"{path}: cannot write ({oiio.geterror() or 'OpenImageIO'})")

        def rows(y0: int, y1: int) -> np.ndarray:
            strip[: y1 - y0, :, :4] = rgba[y0:y1]
            return strip[: y1 - y0]

        ok = write_strips(out, h, rows)
        ok = out.close() and ok
        if not ok:
            raise WriteError(f"{path}: cannot write ({out.geterror() or 'disk full?'})")


def write_strips(out, height: int, rows: Callable[[int, int], np.ndarray]) -> bool:
    """Write an opened image EXR_STRIP scanlines at a time, ``rows(y0, y1)`` giving them:
    the same file as one ``write_image`` without OpenImageIO converting a whole-image copy."""
    for y in range(0, height, EXR_STRIP):
        end = min(height, y + EXR_STRIP)
        if not out.write_scanlines(y, end, 0, rows(y, end)):
            return False
    return True


def _draw_text(buf, x: int, y: int, text: str, size: int, font: str, **align) -> None:
    """OpenImageIO's render_text, or one clear error: a font it cannot use leaves an error
    pending on the buffer, which OpenImageIO would print when the buffer goes; it is
    taken off first."""
    import OpenImageIO as oiio

    if not oiio.ImageBufAlgo.render_text(buf, x, y, text, size, font, TEXT, **align):
        buf.geterror()
        oiio.geterror()
        raise UsageError(f"cannot draw text with '{font}' (a bundled font name or a "
                         "full path to a .ttf)", field="font")


def burn_in(rgba: np.ndarray, lines: list[str], font: str) -> np.ndarray:
    """Text in the top-left corner, drawn by OpenImageIO into just that strip of the image."""
    import OpenImageIO as oiio

    h, w, _ = rgba.shape
    size = max(12, h // 30)
    strip = min(h, 12 + size * (len(lines) + 1))
    buf = oiio.ImageBuf(oiio.ImageSpec(w, strip, 4, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, w, 0, strip, 0, 1, 0, 4), np.ascontiguousarray(rgba[:strip]))
    for k, line in enumerate(lines):
        _draw_text(buf, 12, 12 + size * (k + 1), line, size, font)
    rgba[:strip] = buf.get_pixels(oiio.FLOAT).reshape(strip, w, 4)
    return rgba


def _caption(sheet: np.ndarray, text: str, font: str) -> None:
    """One line of 14-pixel text in the sheet's top strip."""
    import OpenImageIO as oiio

    h, w = 26, sheet.shape[1]
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 4, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 4), np.ascontiguousarray(sheet[:h]))
    _draw_text(buf, 8, 19, text, 14, font)
    sheet[:h] = buf.get_pixels(oiio.FLOAT).reshape(h, w, 4)


def label_place(renderer, height: int) -> tuple[int, int]:
    """(text size, baseline row) of the eye labels: just under the eyes."""
    size = max(12, height // 30)
    g = next(iter(renderer.eyes.values()))
    return size, min(height - 4, int(g.y0 + 0.5 * g.size + 0.95 * g.radius) + size)


def label_eyes(rgba: np.ndarray, renderer, font: str) -> np.ndarray:
    """"L" and "R" under the character's left and right eye (the left on the image's
    right), drawn by OpenImageIO into the strip of rows they take."""
    import OpenImageIO as oiio

    h, w, _ = rgba.shape
    size, base = label_place(renderer, h)
    y0 = max(0, base - size - 4)
    y1 = min(h, base + 6)
    buf = oiio.ImageBuf(oiio.ImageSpec(w, y1 - y0, 4, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, w, 0, y1 - y0, 0, 1, 0, 4), np.ascontiguousarray(rgba[y0:y1]))
    for side, letter in (("left", "L"), ("right", "R")):
        g = renderer.eyes[side]
        _draw_text(buf, int(g.x0 + g.size // 2), base - y0, letter, size, font,
                   alignx="center")
    rgba[y0:y1] = buf.get_pixels(oiio.FLOAT).reshape(y1 - y0, w, 4)
    return rgba


_RENDERER = None


#: glibc's mallopt parameter for the size from which an allocation gets its own mapping
_M_MMAP_THRESHOLD = -3


def _map_large_arrays() -> None:
    """Keep glibc giving every allocation of 1 MiB or more its own mapping, returned to the
    system when freed. By default glibc raises that threshold each time such a block is
    freed, after which a frame's image-sized arrays come from the heap and stay resident
    between frames: 8 MiB of a 960x540 render's peak (decision 037). A no-op elsewhere."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").mallopt(_M_MMAP_THRESHOLD, 1024 * 1024)
    except (OSError, AttributeError):
        pass


def _give_back_memory() -> None:
    """Return freed heap pages to the system between the render's phases (glibc keeps
    them otherwise, and the next phase's peak stacks on them); a no-op elsewhere."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _renderer(job: RenderJob):
    global _RENDERER
    from usdgaze.render.eyes import EyeRenderer

    if _RENDERER is None or (_RENDERER.width, _RENDERER.height) != (job.width, job.height):
        _RENDERER = EyeRenderer(job.width, job.height)
    return _RENDERER


def burn_in_lines(job: RenderJob, samples: FrameSamples) -> list[str]:
    """What a frame says: shot, emotion, seed, frame and the state in words; a warning."""
    lines = [f"{job.burn_in}  frame {samples.frame}  {state_word(samples.state)}"]
    return lines + [job.warning] if job.warning else lines


def render_one(job: RenderJob, samples: FrameSamples, fps: tuple[int, int]) -> str:
    renderer = _renderer(job)
    rgba = renderer.render(samples.yaw, samples.pitch, samples.blink, samples.upper_lid,
                           job.lid_closed_deg, job.lid_pitch_gain)
    rgba = burn_in(rgba, burn_in_lines(job, samples), job.font)
    rgba = label_eyes(rgba, renderer, job.font)
    path = Path(job.out_dir) / f"{job.shot}.{samples.frame:04d}.exr"
    write_exr(path, rgba, samples, job, fps)
    return str(path)


def _worker(args):
    job, samples, fps = args
    return render_one(job, samples, fps)


def parse_size(text: str) -> tuple[int, int]:
    """``"960x540"`` -> (960, 540), within 64x36 ... 8192x8192."""
    m = re.match(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$", text)
    if not m:
        raise UsageError(f"'{text}' is not WxH such as 960x540", field="size")
    w, h = int(m.group(1)), int(m.group(2))
    if not (64 <= w <= 8192 and 36 <= h <= 8192):
        raise UsageError(f"{w}x{h} is outside 64x36 ... 8192x8192", field="size")
    return w, h


def safe_stem(name: str) -> str:
    """A file-name stem that stays in the output folder whatever the recorded shot says."""
    # letters and digits of any script stay (a Japanese shot name keeps its frames apart
    # from another's); separators, controls and everything else become _
    stem = re.sub(r"[^\w.-]", "_", unicodedata.normalize("NFC", name)).lstrip(".") or "shot"
    return stem[:120]


def default_font() -> str:
    return "DroidSans"


def render_layer(path: str | os.PathLike, out_dir: str | os.PathLike,
                 frames: tuple[int, int] | None = None, step: int = 1,
                 size: tuple[int, int] = (960, 540), jobs: int = 1, pixel_type: str = "half",
                 compression: str = "zip", progress: Callable[[int, int], None] | None = None,
                 font: str | None = None, force: bool = False) -> dict[str, Any]:
    """Render a layer's frames, its contact sheet and its curve plot into ``out_dir``.

    Files are named after the recorded shot, so two layers of one shot (a delivery and an
    edit of it) would overwrite each other's frames: unless ``force``, frames already there
    that another layer file rendered are refused (UsageError)."""
    from usdgaze.usd.gaze_data import read_gaze

    _map_large_arrays()
    if step < 1:
        raise UsageError("must be a whole number of at least 1", field="step")
    if jobs < 1:
        raise UsageError("must be at least 1", field="jobs")
    if compression not in COMPRESSIONS:
        raise UsageError(f"'{shown(compression)}' is not one of {', '.join(COMPRESSIONS)}",
                         field="compression")
    if pixel_type not in ("half", "float"):
        raise UsageError("half or float", field="pixel_type")
    data = read_gaze(path)
    missing = [s for s in SIDES if data.eye(s) is None]
    if missing:
        raise InputError(f"{path}: no {' or '.join(missing)} eye prim (usdgaze:side); not a "
                         "gaze layer or shot stage")
    prov = data.provenance or {}
    meta = data.layer_meta or {}
    if data.mode == "stage" and meta.get("startTimeCode") is not None \
            and meta.get("endTimeCode") is not None:
        first, last = meta["startTimeCode"], meta["endTimeCode"]  # the shot places the layer
    else:
        first = recorded(prov, "frame_start", default=data.start)
        last = recorded(prov, "frame_end", default=data.end)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
               for v in (first, last)):
        raise InputError(f"{path}: the recorded frame range {first!r}-{last!r} is not numbers")
    first, last = int(first), int(last)
    check_layout(data)
    lo, hi = (first, last) if frames is None else frames
    if lo < first or hi > last or hi < lo:
        raise UsageError(f"{lo}-{hi} is outside the layer's range {first}-{last}", field="frames")
    wanted = list(range(lo, hi + 1, step))
    samples = frame_samples(data, wanted)
    from usdgaze.io.paths import check_output_name

    check_output_name("-o", out_dir)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise WriteError(f"{out}: cannot write renders: not a folder")
    shot = safe_stem(str(recorded(prov, "shot") or Path(path).stem))
    _check_render_writes(data, path, out, shot, wanted)
    header = header_attributes(data)
    if not force and out.is_dir():
        _refuse_other_layers_frames(out, shot, wanted, header["usdgaze:layer"])
    from usdgaze.io.atomic import new_folder

    with new_folder(out, "-o"):  # a render that fails before any frame leaves no folder
        return _render_into(data, path, out, shot, samples, size, jobs, pixel_type,
                            compression, progress, font, header)


def render_job(prov: dict, out: Path, shot: str, size, pixel_type: str, compression: str,
               header: dict, warning: str, font: str | None) -> RenderJob:
    """What every frame (and the contact sheet) of a render of this layer shares: the lids
    follow what the layer records (decisions 011, 025)."""
    gain, closed = lid_options(prov)
    return RenderJob(str(out), shot, size[0], size[1], pixel_type, compression, header,
                     f"{shot}  {recorded(prov, 'emotion', default='')}  seed "
                     f"{recorded(prov, 'seed', default='')}",
                     warning, font or default_font(), lid_closed_deg=closed, lid_pitch_gain=gain)


def contact_sheet_of(path: str | os.PathLike, out_dir: str | os.PathLike,
                     size: tuple[int, int] = (960, 540)) -> list[str]:
    """The contact sheet ``usdgaze render PATH -o OUT_DIR --size WxH`` writes, without its
    frames: the same tiles from the same samples (docs/figures/make_figures.py)."""
    from usdgaze.usd.gaze_data import read_gaze

    data = read_gaze(path)
    check_layout(data)
    prov = data.provenance or {}
    first = int(recorded(prov, "frame_start", default=data.start))
    last = int(recorded(prov, "frame_end", default=data.end))
    samples = frame_samples(data, list(range(first, last + 1)))
    shot = safe_stem(str(recorded(prov, "shot") or Path(path).stem))
    out = Path(out_dir)
    job = render_job(prov, out, shot, size, "half", "zip", header_attributes(data), "", None)
    return contact_sheet(samples, out, shot, job)


def _render_into(data, path, out: Path, shot: str, samples, size, jobs: int, pixel_type: str,
                 compression: str, progress, font, header: dict) -> dict[str, Any]:
    from usdgaze.validate.rules import check_samples_sha256

    prov = data.provenance or {}
    edited = check_samples_sha256(data, {"id": "GZ011", "severity": "warning"},
                                  {"provenance": prov})
    warning = ""
    if edited:
        warning = "WARNING: samples differ from the recorded samplesSha256 (edited by hand?)"
        print(f"usdgaze: warning: {path}: {warning[9:]}", file=sys.stderr)
    job = render_job(prov, out, shot, size, pixel_type, compression, header, warning, font)
    fps = _fps_rational(data.fps)
    written: list[str] = []
    tasks = [(job, s, fps) for s in samples]
    if jobs == 1 or len(tasks) == 1:
        for k, task in enumerate(tasks):
            written.append(_worker(task))
            if progress:
                progress(k + 1, len(tasks))
    else:
        import multiprocessing as mp

        # spawn, not fork: OpenImageIO and USD keep thread pools that a fork would deadlock
        pool = mp.get_context("spawn").Pool(jobs)
        try:
            for k, name in enumerate(pool.imap(_worker, tasks, chunksize=2)):
                written.append(name)
                if progress:
                    progress(k + 1, len(tasks))
            pool.close()
        except BaseException:
            pool.terminate()
            pool.join()
            for tmp in out.glob(f".{shot}.*.tmp*"):  # writes the stopped workers left
                tmp.unlink(missing_ok=True)
            raise
        pool.join()
    global _RENDERER
    _RENDERER = None  # the frames' geometry (24 MiB at 960x540) is not needed for the sheet
    _give_back_memory()
    sheet = contact_sheet(samples, out, shot, job)
    _give_back_memory()
    from usdgaze.render.plot import plot_gaze_layer

    curves = out / f"{shot}.curves.png"
    from usdgaze.io.atomic import atomic_path

    with atomic_path(curves) as tmp:
        plot_gaze_layer(path, tmp)
    return {"frames": written, "contact_sheet": sheet, "curves": str(curves), "edited": bool(edited)}


def _check_render_writes(data, path, out: Path, shot: str, frames: list[int]) -> None:
    """No render output may be a file the layer or its stage reads (io/paths.py)."""
    from usdgaze.io.paths import check_writes

    names = [f"{shot}.{f:04d}.exr" for f in frames] + [
        f"{shot}.contact.exr", f"{shot}.contact.png", f"{shot}.curves.png"]
    layers = [("the layer", path)]
    if data.stage is not None:
        layers += [("a layer the stage reads", layer.realPath)
                   for layer in data.stage.GetUsedLayers() if layer.realPath]
    check_writes([(f"-o: {name}", out / name) for name in names], layers)


def contact_picks(samples: list, max_tiles: int = 36) -> list:
    """Every k-th of the rendered frames, the smallest k that gives at most ``max_tiles``:
    evenly spaced, starting at the first."""
    k = max(1, -(-len(samples) // max_tiles))
    return samples[::k]


def contact_caption(pick: list[FrameSamples], shot: str) -> str:
    if len(pick) < 2:
        return f"{shot}: frame {pick[0].frame}" if pick else shot
    step = pick[1].frame - pick[0].frame
    suffix = "th" if 10 <= step % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(step % 10, "th")
    every = "every frame" if step == 1 else f"every {step}{suffix} frame"
    return f"{shot}: frames {pick[0].frame}-{pick[-1].frame}, {every} ({len(pick)} tiles)"


def contact_sheet(samples: list[FrameSamples], out: Path, shot: str, job: RenderJob,
                  columns: int = 6, max_tiles: int = 36) -> list[str]:
    """Up to 36 evenly spaced frames as tiles (:func:`contact_picks`), under a caption that
    says which: ``<shot>.contact.exr`` and ``.png``; the EXR also lists them
    (``usdgaze:contactFrames``).

    Tiles are rendered from the same samples at tile size (sharper and much cheaper than
    shrinking the written frames).
    """
    import OpenImageIO as oiio

    from usdgaze.io.atomic import atomic_path
    from usdgaze.render.eyes import EyeRenderer

    pick = contact_picks(samples, max_tiles)
    tile_w, tile_h = max(64, job.width // 4), max(36, job.height // 4)
    renderer = EyeRenderer(tile_w, tile_h)
    cols = min(columns, len(pick))
    rows = (len(pick) + columns - 1) // columns
    caption = 14 + 12
    sheet = np.full((caption + rows * tile_h, cols * tile_w, 4), 0.1, dtype=np.float32)
    sheet[..., 3] = 1.0
    for k, smp in enumerate(pick):
        tile = burn_in(renderer.render(smp.yaw, smp.pitch, smp.blink, smp.upper_lid,
                                       job.lid_closed_deg, job.lid_pitch_gain),
                       [f"{smp.frame} {state_word(smp.state)}"], job.font)
        r, c = divmod(k, columns)
        y = caption + r * tile_h
        sheet[y : y + tile_h, c * tile_w : (c + 1) * tile_w] = tile
    _caption(sheet, contact_caption(pick, shot), job.font)
    h, w, _ = sheet.shape
    exr, png = out / f"{shot}.contact.exr", out / f"{shot}.contact.png"
    spec = oiio.ImageSpec(w, h, 4, oiio.TypeHalf)
    spec.attribute("compression", job.compression)
    spec.attribute("oiio:ColorSpace", "lin_rec709")
    spec.attribute("DateTime", "")
    for key, value in job.header.items():
        spec.attribute(key, value)
    spec.attribute("usdgaze:contactFrames", ",".join(str(p.frame) for p in pick))
    pspec = oiio.ImageSpec(w, h, 4, oiio.TypeUInt8)
    pspec.attribute("DateTime", "")

    def write(target, image_spec, pixels):
        with atomic_path(target) as tmp:
            writer = oiio.ImageOutput.create(str(tmp))
            if writer is None or not writer.open(str(tmp), image_spec) or not write_strips(
                    writer, h, lambda y0, y1, px=pixels: px[y0:y1]) or not writer.close():
                raise WriteError(f"{target}: cannot write ({oiio.geterror() or 'disk full?'})")

    write(exr, spec, sheet)  # linear
    # then the same array, in place, becomes the PNG's display values: clipped and sRGB
    # encoded EXR_STRIP rows at a time (the same element-wise values as over the whole
    # sheet, without sheet-sized temporaries at the render's peak)
    display = np.clip(sheet, 0.0, 1.0, out=sheet)
    for y in range(0, h, EXR_STRIP):
        rgb = display[y : y + EXR_STRIP, :, :3]
        rgb[...] = np.where(rgb <= 0.0031308, rgb * 12.92, 1.055 * np.power(rgb, 1 / 2.4) - 0.055)
    write(png, pspec, display)
    return [str(exr), str(png)]
