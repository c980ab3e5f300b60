"""A deterministic numpy renderer of the two eyes seen from the front.

Orthographic view of two spheres (sclera, iris, pupil) turned by each eye's yaw and pitch,
set in a face region (skin, brows, sockets), with upper and lower lids placed as the default
character's lid geometry places them (usdgaze.character: linear in the blink, the upper lid
following the pitch). The character faces the camera, so its
left eye (and a positive yaw) appears on the image's right, and a positive pitch moves the
pupils up. Linear light; the background is mid-grey (0.18) and the pupil is the only
near-black element (luminance < 0.05), so any tool can find it.

Edges are anti-aliased analytically: every boundary (eyeball outline, iris, pupil, lid
edges) is a smooth step one pixel wide in that boundary's own distance, so there is no
supersampling. What does not change between frames (each pixel's position on the sphere,
its shading, the socket) is computed once per image size; a frame is a few dot products
and blends over the two eye boxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdgaze.character import LID_CLOSED_DEG, LID_PITCH_GAIN, lid_margins

BACKGROUND = 0.18
SCLERA = np.array([0.85, 0.84, 0.80], dtype=np.float32)
IRIS = np.array([0.16, 0.34, 0.52], dtype=np.float32)
PUPIL = np.array([0.012, 0.012, 0.014], dtype=np.float32)
SKIN = np.array([0.62, 0.43, 0.34], dtype=np.float32)
SOCKET = SKIN * 0.8
LID_EDGE = np.array([0.36, 0.22, 0.18], dtype=np.float32)
BROW = np.array([0.16, 0.10, 0.07], dtype=np.float32)
IRIS_RADIUS = math.radians(26.0)  # angular radius on the eyeball, seen from its centre
PUPIL_RADIUS = math.radians(10.0)
_COS_IRIS, _SIN_IRIS = math.cos(IRIS_RADIUS), math.sin(IRIS_RADIUS)
_COS_PUPIL, _SIN_PUPIL = math.cos(PUPIL_RADIUS), math.sin(PUPIL_RADIUS)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB (the last axis)."""
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


@dataclass(frozen=True)
class EyeGeometry:
    """One eye's box: per pixel its place on the sphere and what never moves."""

    x0: int
    y0: int
    size: int
    radius: float  # pixels
    nx: np.ndarray  # surface normal, camera space (x right, y up, z toward the camera)
    ny: np.ndarray
    nz: np.ndarray
    u: np.ndarray  # normalised coordinates, +v up: u as one row (1, size), v as one column
    v: np.ndarray
    ball: np.ndarray  # coverage of the eyeball disc, 0 ... 1
    shade: np.ndarray  # Lambert term toward the camera
    base: np.ndarray  # (size, size, 3) background and socket skin
    socket: np.ndarray  # coverage of the socket ellipse
    curve: np.ndarray  # sqrt(1 - u^2), one row: a lid margin's height at u over its height at 0


def _step(distance: np.ndarray) -> np.ndarray:
    """Coverage from a signed distance in pixels (positive inside), one pixel wide."""
    return np.clip(distance + 0.5, 0.0, 1.0)


def _step_in_place(distance: np.ndarray) -> np.ndarray:
    """:func:`_step` in the distance's own array (a float array it may overwrite)."""
    distance += 0.5
    return np.clip(distance, 0.0, 1.0, out=distance)


class EyeRenderer:
    """Renders frames of one size; build once, call :meth:`render` per frame."""

    def __init__(self, width: int = 960, height: int = 540) -> None:
        if width < 64 or height < 36 or width > 8192 or height > 8192:
            raise ValueError(f"image size {width}x{height} is outside 64x36 ... 8192x8192")
        self.width, self.height = width, height
        radius = 0.165 * min(width, 1.9 * height)
        cy = 0.5 * height
        # the character's left eye on the image's right
        self.eyes = {
            "left": self._geometry(0.5 * width + 1.3 * radius, cy, radius),
            "right": self._geometry(0.5 * width - 1.3 * radius, cy, radius),
        }
        self.base = np.full((height, width, 4), BACKGROUND, dtype=np.float32)
        self.base[..., 3] = 1.0
        self.base[..., :3] = self._face(width, height, 0.5 * width, cy, radius)
        for g in self.eyes.values():
            box = self.base[g.y0 : g.y0 + g.size, g.x0 : g.x0 + g.size, :3]
            box += (SOCKET - box) * g.socket[..., None]
            g.base[...] = box

    @staticmethod
    def _face(width: int, height: int, cx: float, cy: float, radius: float) -> np.ndarray:
        """The face region around the eyes: skin over the background, and a brow above each
        eye (the character's own left brow on the image's right)."""
        # float32 rows and columns broadcast, image-sized arrays worked in place: the face
        # costs a few image-sized float32s (a render's peak memory is made here)
        f32 = np.float32
        u = ((np.arange(width, dtype=f32) + 0.5 - cx) / radius)[None, :]
        v = (-(np.arange(height, dtype=f32) + 0.5 - cy) / radius)[:, None]
        face = (u / 3.2) ** 2 + ((v + 0.3) / 2.6) ** 2
        np.sqrt(face, out=face)
        np.subtract(1.0, face, out=face)
        face *= f32(radius * 2.6)
        face = _step_in_place(face)
        out = np.multiply((SKIN - BACKGROUND)[None, None, :], face[..., None])
        out += BACKGROUND
        for ex in (-1.3, 1.3):
            du = u - ex
            # an arch 1.5 radii above the eye, thickest in its middle
            centre = 1.45 + 0.12 * np.clip(1.0 - (du / 1.1) ** 2, 0.0, 1.0)
            half = 0.10 * np.clip(1.0 - (du / 1.15) ** 2, 0.0, 1.0)
            brow = np.subtract(v, centre)
            np.abs(brow, out=brow)
            np.subtract(half, brow, out=brow)
            brow *= f32(radius)
            brow = _step_in_place(brow)
            brow *= (np.abs(du) < 1.15)
            brow *= face
            change = np.subtract(BROW, out)
            change *= brow[..., None]
            out += change
            del change, brow
        return out.astype(np.float32, copy=False)

    @staticmethod
    def _geometry(cx: float, cy: float, radius: float) -> EyeGeometry:
        size = int(math.ceil(2.6 * radius)) + 2
        x0, y0 = int(round(cx - size / 2)), int(round(cy - size / 2))
        # float32 throughout, rows and columns broadcast: float64 temporaries of the box made
        # a render's peak memory (28 MiB an eye at 960x540, against 8 kept)
        f32 = np.float32
        u = ((np.arange(size, dtype=f32) + f32(x0 + 0.5 - cx)) / f32(radius))[None, :]
        v = (-(np.arange(size, dtype=f32) + f32(y0 + 0.5 - cy)) / f32(radius))[:, None]
        u, v = np.broadcast_to(u, (size, size)).copy(), np.broadcast_to(v, (size, size)).copy()
        r = np.sqrt(u * u + v * v)
        z = np.sqrt(np.clip(1.0 - r * r, 0.0, 1.0))
        # pixels just outside the rim take the rim's normal so the blend there is clean
        rim = np.maximum(r, f32(1.0))
        nx, ny = u / rim, v / rim
        del rim
        socket = _step((1.0 - np.sqrt((u / f32(1.22)) ** 2 + (v / f32(1.12)) ** 2))
                       * f32(radius * 1.1))
        ball = _step((1.0 - r) * f32(radius))
        del r
        base = np.zeros(u.shape + (3,), dtype=f32)  # the face under the box, filled in by __init__
        # all float32 already (float32 arrays with Python numbers stay float32): no copies
        # u (and the lid curve, a function of u alone) is the same in every row, v in every
        # column: kept as one row and one column (4 MiB less per render at 960x540; the
        # products with them broadcast to the same values)
        u_row, v_col = u[:1].copy(), v[:, :1].copy()
        return EyeGeometry(x0, y0, size, radius, nx, ny, z, u_row, v_col, ball,
                           0.35 + 0.65 * z, base, socket,
                           np.sqrt(np.clip(1.0 - u_row * u_row, 0.0, 1.0)))

    def render(self, yaw_deg: dict[str, float], pitch_deg: dict[str, float],
               blink: dict[str, float],
               upper_lid: dict[str, float] | None = None,
               lid_closed_deg: float = LID_CLOSED_DEG,
               lid_pitch_gain: float = LID_PITCH_GAIN) -> np.ndarray:
        """Linear RGBA float32 (height, width, 4) for one frame.

        The lids are where :func:`usdgaze.character.lid_margins` puts the default
        character's: closing linearly with the blink (the upper margin crosses the pupil's
        centre at 0.5 and meets the lower lid at 1) and the open upper lid riding with the
        pitch by ``lid_pitch_gain``, as real lids do (the layer's recorded gain; 0 holds it
        still). With ``upper_lid`` (the layer's ``usdgaze:upperLid``, degrees)
        the upper lid is drawn where that channel puts it.
        """
        img = self.base.copy()
        for side, g in self.eyes.items():
            upper, lower = lid_margins(
                pitch_deg[side], blink[side],
                None if upper_lid is None else float(upper_lid[side]),
                lid_pitch_gain, lid_closed_deg)
            img[g.y0 : g.y0 + g.size, g.x0 : g.x0 + g.size, :3] = self._eye(
                g, yaw_deg[side], pitch_deg[side], float(np.clip(blink[side], 0.0, 1.0)),
                float(upper), float(lower))
        return img

    @staticmethod
    def _eye(g: EyeGeometry, yaw: float, pitch: float, b: float, upper_deg: float,
             lower_deg: float) -> np.ndarray:
        y, p = math.radians(yaw), math.radians(pitch)
        gx, gy, gz = math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p)
        cos_a = g.nx * gx + g.ny * gy + g.nz * gz
        # angular distance from the gaze axis, in pixels on the image (about radius per radian
        # near the centre of the visible disc)
        # distance to a circle of angular radius R, to first order: (cos a - cos R) / sin R
        # (the same operations in the same order as plain expressions, partly in place: a
        # frame's temporaries are a render's peak memory)
        scale = g.radius * np.maximum(g.nz, 0.25)
        iris = _step((cos_a - _COS_IRIS) * (scale / _SIN_IRIS))[..., None]
        pupil = _step((cos_a - _COS_PUPIL) * (scale / _SIN_PUPIL))[..., None]
        del cos_a, scale
        colour = np.multiply(IRIS - SCLERA, iris)
        colour += SCLERA
        del iris
        toward_pupil = np.subtract(PUPIL, colour)
        toward_pupil *= pupil
        colour += toward_pupil
        del pupil, toward_pupil
        colour *= g.shade[..., None]
        colour -= g.base
        colour *= g.ball[..., None]
        out = g.base + colour
        del colour
        # lids: each margin a half great circle through the eye's corners, as the default
        # character's lid meshes are, seen from the front: v = sin(elevation) x sqrt(1 - u^2)
        # (usdgaze.character.lid_margins, linear in the blink: the upper margin crosses the
        # straight-ahead pupil's centre at blink 0.5, and meets the lower one at 1)
        px = g.radius
        above = (g.v - math.sin(math.radians(upper_deg)) * g.curve) * px
        below = (math.sin(math.radians(lower_deg)) * g.curve - g.v) * px
        lid = np.maximum(_step(above), _step(below)) * g.socket
        edge_band = np.maximum(_step(3.0 - np.abs(above - 3.0)), _step(2.5 - np.abs(below - 2.5)))
        edge_band *= g.ball  # the margins end at the eye's corners
        edge_band *= g.socket
        skin = (LID_EDGE - SKIN) * edge_band[..., None]
        del edge_band
        skin += SKIN
        skin -= out
        skin *= lid[..., None]
        out += skin
        return out


def pupil_centroids(rgba: np.ndarray, threshold: float = 0.05) -> dict[str, tuple[float, float] | None]:
    """(x, y) centroid of the near-black pixels in each image half (left half = the
    character's right eye); None where no pupil is visible."""
    dark = luminance(rgba[..., :3]) < threshold
    h, w = dark.shape
    out = {}
    for side, sl in (("right", slice(0, w // 2)), ("left", slice(w // 2, w))):
        ys, xs = np.nonzero(dark[:, sl])
        out[side] = None if xs.size == 0 else (float(xs.mean() + sl.start), float(ys.mean()))
    return out
