"""A shot to generate: names, seed, frame range and rate; sampling it in time (no USD here)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from usdgaze.errors import UsageError
from usdgaze.model.markov import MarkovModel
from usdgaze.model.control import EmotionControl, ModelSchedule
from usdgaze.synth.curves import EyeCurves, Motion, SynthOptions, sorted_unique, synthesize
from usdgaze.synth.rng import Streams
from usdgaze.synth.timeline import blink_capacity, longest_lid_s

MAX_FRAMES = 1_000_000  # about 11.5 h at 24 fps: more is a typo, not a shot
MAX_SHOT_S = 24 * 3600.0
MIN_FPS, MAX_FPS = 1, 1000
FRAME_LIMIT = 2**31 - 1  # frame numbers are stored as USD ints
# The NTSC rates as editors write them are the exact 1000/1001 rates, as in every DCC.
NTSC_RATES = {"23.976": Fraction(24000, 1001), "29.97": Fraction(30000, 1001),
              "47.952": Fraction(48000, 1001), "59.94": Fraction(60000, 1001),
              "119.88": Fraction(120000, 1001)}
MAX_SEED = 2**31 - 1  # stored as a USD ``int``
SUBFRAME_DIGITS = 3  # sub-frame time codes are rounded to 1/1000 of a frame
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # used with fullmatch: "a\n" is no name
_FRAMES = re.compile(r"^\s*(-?\d+)\s*-\s*(-?\d+)\s*$")


@dataclass(frozen=True)
class FrameRate:
    """A frame rate as the user gave it (``"24"``, ``"24000/1001"``, ``"29.97"``)."""

    text: str
    value: Fraction

    @classmethod
    def parse(cls, text: str) -> "FrameRate":
        raw = str(text).strip()
        try:
            value = NTSC_RATES.get(raw) or Fraction(raw)
        except (ValueError, ZeroDivisionError):
            raise UsageError(f"'{text}' is not a frame rate; give a positive number such as 24, "
                             "29.97 or 24000/1001", field="fps") from None
        # Compare as exact fractions: float() of '1e400' would overflow.
        if value <= 0:
            raise UsageError(f"'{text}' must be a positive frame rate", field="fps")
        if not MIN_FPS <= value <= MAX_FPS:
            raise UsageError(f"{text} is outside {MIN_FPS}-{MAX_FPS} frames per second",
                             field="fps")
        return cls(raw, value)

    def __float__(self) -> float:
        return float(self.value)


def parse_frames(text: str) -> tuple[int, int]:
    """``"1001-1240"`` -> (1001, 1240), inclusive; checks order and size."""
    match = _FRAMES.match(str(text))
    if not match:
        raise UsageError(f"'{text}' is not a range; expected START-END such as 1001-1240",
                         field="frames")
    start, end = int(match.group(1)), int(match.group(2))
    for frame in (start, end):
        if not -FRAME_LIMIT <= frame <= FRAME_LIMIT:
            raise UsageError(f"frame {frame} is outside +/-{FRAME_LIMIT}", field="frames")
    if end < start:
        raise UsageError(f"end {end} is before start {start}", field="frames")
    if end - start + 1 > MAX_FRAMES:
        raise UsageError(f"{end - start + 1} frames is more than the {MAX_FRAMES} a shot may "
                         "have", field="frames")
    return start, end


def check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise UsageError(f"'{seed}' must be a whole number from 0 to {MAX_SEED}", field="seed")
    return seed


def check_prim_name(value: str, what: str) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        from usdgaze.io.paths import shown

        raise UsageError(
            f"'{shown(value, 80)}' must be a USD prim name (letters, digits, _; not starting "
            "with a digit)", field=what
        )
    return value


@dataclass(frozen=True)
class ShotSpec:
    """Everything a shot's output is a pure function of (with the tool version)."""

    shot: str
    character: str
    seed: int
    emotion: str
    model: MarkovModel
    frame_start: int
    frame_end: int
    fps: FrameRate
    options: SynthOptions = field(default_factory=SynthOptions)
    #: intensity, mode, individuality, emotion timeline; None: ``model`` as it is
    control: EmotionControl | None = None

    def __post_init__(self) -> None:
        if self.duration_s > MAX_SHOT_S:
            raise UsageError(
                f"{self.frame_end - self.frame_start + 1} frames at {self.fps.text} fps last "
                f"{self.duration_s / 3600:.1f} h, more than a shot may ({MAX_SHOT_S / 3600:g} h)",
                field="frames")
        if self.options.min_blinks:
            self._check_min_blinks()

    def _check_min_blinks(self) -> None:
        model = self.model_in_time()
        room = blink_capacity(model, self.duration_s, self.options.initial_state)
        if self.options.min_blinks > room:
            raise UsageError(
                f"a {self.duration_s:.3g} s shot has room for {room} blink"
                f"{'' if room == 1 else 's'} of this model (each up to "
                f"{longest_lid_s(model):.2g} s of lid movement), not "
                f"{self.options.min_blinks}", field="min_blinks")

    def model_in_time(self):
        """The model synthesis samples: ``model``, or the schedule its control makes."""
        if self.control is not None and not self.control.is_plain:
            return ModelSchedule.for_shot(self.control, self.character, float(self.fps.value),
                                          self.frame_start)
        return self.model

    @property
    def duration_s(self) -> float:
        return float((self.frame_end - self.frame_start) / self.fps.value)


@dataclass(frozen=True)
class ShotCurves:
    """A shot's curves at its time codes (frames, with sub-frame samples at events)."""

    spec: ShotSpec
    time_codes: np.ndarray
    curves: EyeCurves
    motion: Motion


def sample_time_codes(motion: Motion, spec: ShotSpec) -> np.ndarray:
    """Every frame of the range, plus sub-frame time codes at saccade and blink events."""
    frames = np.arange(spec.frame_start, spec.frame_end + 1, dtype=float)
    fps = float(spec.fps.value)
    events = spec.frame_start + motion.event_times() * fps
    events = np.round(events, SUBFRAME_DIGITS)
    inside = (events > spec.frame_start) & (events < spec.frame_end)
    events = events[inside]
    # Drop events that land on a whole frame (already sampled).
    events = events[np.abs(events - np.round(events)) > 10.0 ** -SUBFRAME_DIGITS / 2]
    return sorted_unique(np.concatenate([frames, events]))


def synthesize_shot(spec: ShotSpec, target=None) -> ShotCurves:
    """Sample the shot's motion and evaluate it at its time codes.

    ``target`` (:class:`usdgaze.usd.target.LookAtTarget` or anything with
    ``track(time_codes, spec)`` returning a :class:`usdgaze.synth.reference.ReferenceTrack`)
    moves the reference onto a look-at target, sample by sample."""
    streams = Streams(spec.seed, spec.shot, spec.character)
    model = spec.model_in_time()
    # Sample a little past the last frame so the final sequence does not end on it.
    motion = synthesize(model, spec.duration_s + 1.0, streams, spec.options,
                        shot_s=spec.duration_s)
    time_codes = sample_time_codes(motion, spec)
    t = (time_codes - spec.frame_start) * float(spec.fps.value.denominator) / float(
        spec.fps.value.numerator
    )
    reference = None if target is None else target.track(time_codes, spec)
    return ShotCurves(spec, time_codes, motion.evaluate(t, reference), motion)
