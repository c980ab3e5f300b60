"""A moving reference: the look-at target in head space, sample by sample (no pxr here).

Head axes are (L, U, F): the character's left, up and facing (docs/design.md; decision 008). The
reference direction is the target seen from the point between the eyes; the Markov gaze
offset is added to it (yaw and pitch, degrees), and both eyes converge on the point at the
target's distance along that direction, so with a zero offset each eye looks exactly at the
target (docs/decisions/010-look-at-target.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Vergence is computed on a point at least this far away: nearer, the eyes would cross
#: beyond what validation allows (GZ009, 20 deg for 63 mm).
MIN_DISTANCE_M = 0.2


def direction(yaw_deg, pitch_deg) -> np.ndarray:
    """(..., 3) unit vectors in (L, U, F) for yaw (toward L) and pitch (toward U)."""
    y, p = np.radians(yaw_deg), np.radians(pitch_deg)
    return np.stack([np.cos(p) * np.sin(y), np.sin(p), np.cos(p) * np.cos(y)], axis=-1)


def angles(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(yaw, pitch) in degrees of (..., 3) vectors in (L, U, F)."""
    v = np.asarray(v, dtype=float)
    yaw = np.degrees(np.arctan2(v[..., 0], v[..., 2]))
    pitch = np.degrees(np.arctan2(v[..., 1], np.hypot(v[..., 0], v[..., 2])))
    return yaw, pitch


@dataclass(frozen=True)
class ReferenceTrack:
    """The target per sample time, relative to the point between the eyes.

    ``point_m`` (N, 3): the target in head axes (L, U, F), metres. ``eyes_m`` (2, N, 3) or
    (2, 3): the left and right eye centres in the same frame.
    """

    point_m: np.ndarray
    eyes_m: np.ndarray

    @property
    def distance_m(self) -> np.ndarray:
        return np.linalg.norm(self.point_m, axis=-1)

    def reference_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference direction (yaw, pitch), degrees, of the target from between the eyes."""
        return angles(self.point_m)

    def eye_angles(self, offset_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each eye's (yaw, pitch), shape (2, N), looking at the point the cyclopean gaze,
        turned by ``offset_deg`` (2, N) from the reference direction, meets at the target's
        distance."""
        ref_yaw, ref_pitch = self.reference_angles()
        dist = np.maximum(self.distance_m, MIN_DISTANCE_M)
        gaze = direction(ref_yaw + offset_deg[0], ref_pitch + offset_deg[1]) * dist[:, None]
        eyes = np.asarray(self.eyes_m, dtype=float)
        if eyes.ndim == 2:
            eyes = eyes[:, None, :]
        return angles(gaze[None, :, :] - eyes)

    def at(self, index: np.ndarray) -> "ReferenceTrack":
        eyes = self.eyes_m if np.ndim(self.eyes_m) == 2 else self.eyes_m[:, index]
        return ReferenceTrack(self.point_m[index], eyes)


def interpolate(times: np.ndarray, known_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear (N, 3) values at ``times`` from samples (M, 3) at ``known_times``
    (held beyond the ends), vectorized per component."""
    values = np.asarray(values, dtype=float)
    return np.stack([np.interp(times, known_times, values[:, k]) for k in range(values.shape[1])],
                    axis=-1)
