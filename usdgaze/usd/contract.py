"""The gaze-layer contract shared by the writer and every reader (docs/design.md, no pxr here).

``samplesSha256`` is the sha256 of the written samples in this order: for each eye prim
(left, then right), for each channel in :data:`HASHED_CHANNELS`: the attribute name in
UTF-8, a NUL byte, the sample count as a little-endian uint64, the time codes as
little-endian float64, then the values (float channels as little-endian float32, the state
tokens as UTF-8 joined by newlines). The optional :data:`UPPER_LID` channel (written when
the layer's ``options.lids`` is ``follow``, docs/decisions/011) follows, hashed the same way,
only on eyes that carry it: layers without it keep the digest they always had.
"""

from __future__ import annotations

import hashlib
from typing import Iterable, Sequence

import numpy as np

# the provenance and its keys are usdgaze/provenance.py's (decision 027)
from usdgaze.provenance import FORMAT_VERSION, PROVENANCE_KEYS, provenance_sha256  # noqa: F401

NAMESPACE = "usdgaze"
YAW, PITCH, BLINK, SIDE, STATE = (f"{NAMESPACE}:{n}" for n in ("yaw", "pitch", "blink", "side", "state"))
#: Upper-lid margin in degrees about the eye centre from its neutral open position, positive
#: up: gain x pitch while open, moving to -lidClosedDeg as the blink closes (decision 011).
UPPER_LID = f"{NAMESPACE}:upperLid"
FLOAT_CHANNELS = (YAW, PITCH, BLINK)
HASHED_CHANNELS = (YAW, PITCH, BLINK, STATE)
OPTIONAL_CHANNELS = (UPPER_LID,)  # hashed after HASHED_CHANNELS where an eye has them
SIDES = ("left", "right")

def samples_sha256(eyes: Sequence[dict[str, tuple[np.ndarray, Sequence]]]) -> str:
    """Digest of both eyes' channels; ``eyes[i][channel] = (time_codes, values)``."""
    digest = hashlib.sha256()
    for eye in eyes:
        for channel in (*HASHED_CHANNELS, *(c for c in OPTIONAL_CHANNELS if c in eye)):
            times, values = eye[channel]
            times = np.asarray(times, dtype="<f8")
            digest.update(channel.encode("utf-8") + b"\0")
            digest.update(np.uint64(times.size).astype("<u8").tobytes())
            digest.update(times.tobytes())
            if channel == STATE:
                digest.update("\n".join(_tokens(values)).encode("utf-8"))
            else:
                digest.update(np.asarray(values, dtype="<f4").tobytes())
    return digest.hexdigest()


def _tokens(values: Iterable) -> list[str]:
    return [str(v) for v in values]


def channel_samples(time_codes: np.ndarray, yaw_deg: np.ndarray, pitch_deg: np.ndarray,
                    blink: np.ndarray, state_names: Sequence[str], state: np.ndarray,
                    upper_lid: np.ndarray | None = None
                    ) -> list[dict[str, tuple[np.ndarray, list]]]:
    """Per eye (left, right) the samples to write: float channels at every time code as
    float32, the state token only where it changes (tokens hold their value); the upper lid
    (2, N) only when given."""
    tc = np.asarray(time_codes, dtype=np.float64)
    state = np.asarray(state)
    changes = np.flatnonzero(np.concatenate([[True], state[1:] != state[:-1]]))
    state_times = tc[changes]
    tokens = [state_names[int(s)] for s in state[changes]]
    eyes = []
    for i in range(2):
        eyes.append({
            YAW: (tc, np.asarray(yaw_deg[i], dtype=np.float32)),
            PITCH: (tc, np.asarray(pitch_deg[i], dtype=np.float32)),
            BLINK: (tc, np.asarray(blink[i] if np.ndim(blink) == 2 else blink, dtype=np.float32)),
            STATE: (state_times, tokens),
        })
        if upper_lid is not None:
            eyes[-1][UPPER_LID] = (tc, np.asarray(upper_lid[i], dtype=np.float32))
    return eyes


def tf_message(exc: BaseException, limit: int = 160) -> str:
    """The last line of a USD error, safe for messages that are not valid UTF-8."""
    try:
        text = str(exc)
    except UnicodeDecodeError:
        return "the file holds text that is not UTF-8"
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    last = lines[-1] if lines else "unreadable"
    # USD prefixes its messages with "Error in '...' at line N of file F -- "
    if " -- " in last:
        last = last.split(" -- ", 1)[1]
    # ... or, in newer releases, "Error in '...' at line N in file F : 'message'"
    if last.startswith("Error in '") and " : " in last:
        last = last.split(" : ", 1)[1]
    return last.strip(" '\"")[:limit] or "unreadable"
