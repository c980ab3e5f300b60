"""From (yaw, pitch, blink) to what a rig reads: rotations, Euler angles, quaternions, weights.

Pure numpy, vectorized over samples (no pxr). Matrices act on column vectors. Head space is
spanned by the profile's ``up`` (U) and ``facing`` (F) axes and left L = U x F (for Y up and
facing +Z, the character's left is +X). A gaze (yaw, pitch) is the direction
``cos p cos y F + cos p sin y L + sin p U``; the rotation that turns F onto it with zero
torsion (Fick gimbal: pitch about the carried left axis, then yaw about head up) is
``Rot(U, yaw) @ Rot(L, -pitch)``.
"""

from __future__ import annotations

import numpy as np

AXES = "XYZ"


def head_basis(up, facing) -> np.ndarray:
    """Columns (L, U, F) as a 3x3 matrix."""
    u = np.asarray(up, dtype=np.float64)
    f = np.asarray(facing, dtype=np.float64)
    u, f = u / np.linalg.norm(u), f / np.linalg.norm(f)
    left = np.cross(u, f)
    return np.stack([left / np.linalg.norm(left), u, f], axis=1)


def gaze_directions(yaw_deg, pitch_deg, up, facing) -> np.ndarray:
    """(n, 3) unit directions in the head frame."""
    b = head_basis(up, facing)
    y, p = np.radians(np.asarray(yaw_deg, np.float64)), np.radians(np.asarray(pitch_deg, np.float64))
    local = np.stack([np.cos(p) * np.sin(y), np.sin(p), np.cos(p) * np.cos(y)], axis=-1)
    return local @ b.T


def direction_angles(vectors, up, facing) -> tuple[np.ndarray, np.ndarray]:
    """(yaw, pitch) in degrees of (n, 3) directions in the head frame."""
    b = head_basis(up, facing)
    v = np.asarray(vectors, np.float64)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    c = v @ b  # components along L, U, F
    yaw = np.degrees(np.arctan2(c[..., 0], c[..., 2]))
    pitch = np.degrees(np.arcsin(np.clip(c[..., 1], -1.0, 1.0)))
    return yaw, pitch


def axis_angle_matrices(axis, angle_deg) -> np.ndarray:
    """(n, 3, 3) rotations by ``angle_deg`` about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, np.float64)
    k = k / np.linalg.norm(k)
    a = np.radians(np.asarray(angle_deg, np.float64))
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(a)[:, None, None], np.cos(a)[:, None, None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def fick_matrices(yaw_deg, pitch_deg, up, facing) -> np.ndarray:
    """(n, 3, 3): Rot(U, yaw) @ Rot(L, -pitch)."""
    b = head_basis(up, facing)
    return axis_angle_matrices(b[:, 1], yaw_deg) @ axis_angle_matrices(b[:, 0], -np.asarray(pitch_deg))


def _unit_rotation(order: str, i: int, angle_rad: np.ndarray) -> np.ndarray:
    axis = np.zeros(3)
    axis[i] = 1.0
    return axis_angle_matrices(axis, np.degrees(angle_rad))


def euler_from_matrices(m: np.ndarray, order: str) -> np.ndarray:
    """(n, 3) angles in degrees, as the value of a USD ``xformOp:rotate<order>`` (components
    are the X, Y, Z angles; the first letter of ``order`` is applied first), for rotation
    matrices ``m`` (n, 3, 3; column vectors): m = R_k(c) @ R_j(b) @ R_i(a)."""
    i, j, k = (AXES.index(ch) for ch in order)
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for XYZ, YZX, ZXY
    m = np.asarray(m, np.float64)
    beta = np.arcsin(np.clip(-s * m[:, k, i], -1.0, 1.0))
    alpha = np.arctan2(s * m[:, k, j], m[:, k, k])
    gamma = np.arctan2(s * m[:, j, i], m[:, i, i])
    out = np.empty((m.shape[0], 3))
    out[:, i], out[:, j], out[:, k] = alpha, beta, gamma
    return np.degrees(out)


def matrices_from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """The inverse of :func:`euler_from_matrices` (for tests and asset rest values)."""
    a = np.radians(np.atleast_2d(np.asarray(angles_deg, np.float64)))
    out = np.broadcast_to(np.eye(3), (a.shape[0], 3, 3))
    for ch in order:  # first letter applied first: pre-multiply
        idx = AXES.index(ch)
        out = _unit_rotation(order, idx, a[:, idx]) @ out
    return out


def quat_from_matrices(m: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions x y z w (w >= 0) of rotation matrices (n, 3, 3)."""
    m = np.asarray(m, np.float64)
    # Shepperd's method, branch per sample on the largest of w, x, y, z
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for case in range(4):
        sel = pick == case
        if not sel.any():
            continue
        r = m[sel]
        if case == 0:
            t = np.sqrt(1.0 + tr[sel]) * 2
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / t, (r[:, 0, 2] - r[:, 2, 0]) / t,
                               (r[:, 1, 0] - r[:, 0, 1]) / t, 0.25 * t], axis=1)
        else:
            a = case - 1
            b, c = (a + 1) % 3, (a + 2) % 3
            t = np.sqrt(1.0 + r[:, a, a] - r[:, b, b] - r[:, c, c]) * 2
            v = np.empty((r.shape[0], 4))
            v[:, a] = 0.25 * t
            v[:, b] = (r[:, b, a] + r[:, a, b]) / t
            v[:, c] = (r[:, c, a] + r[:, a, c]) / t
            v[:, 3] = (r[:, c, b] - r[:, b, c]) / t
            q[sel] = v
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def quat_to_matrices(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, np.float64)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def look_weights(side: str, yaw_deg, pitch_deg, blink, saturation: dict[str, float],
                 lid_follow_deg=None) -> dict[str, np.ndarray]:
    """Blend-shape / curve weights 0...1 per role for one eye (subject's side).

    ``lid_follow_deg`` is the pitch-following part of ``usdgaze:upperLid``
    (:func:`usdgaze.synth.lids.lid_follow`): ``upperLidUp`` / ``upperLidDown`` are it over
    the up / down saturation; without it (a layer with lids off) they stay 0.

    In = toward the nose: for the left eye (at the character's left) that is toward the
    character's right, negative yaw; for the right eye positive yaw. Left / right are the
    subject's directions: lookLeft = positive yaw for either eye.

    ``blink`` is the channel as it is: the closure is linear, the share of the lids' travel
    the default character and the check render show (docs/decisions/025).
    """
    yaw = np.asarray(yaw_deg, np.float64)
    pitch = np.asarray(pitch_deg, np.float64)
    side_sat, up, down = saturation["sideways"], saturation["up"], saturation["down"]
    left = np.clip(yaw / side_sat, 0.0, 1.0)
    right = np.clip(-yaw / side_sat, 0.0, 1.0)
    nasal, temporal = (right, left) if side == "left" else (left, right)
    zeros = np.zeros_like(yaw)
    lid = zeros if lid_follow_deg is None else np.asarray(lid_follow_deg, np.float64)
    return {
        "upperLidUp": np.clip(lid / up, 0.0, 1.0),
        "upperLidDown": np.clip(-lid / down, 0.0, 1.0),
        "blink": np.clip(np.asarray(blink, np.float64), 0.0, 1.0),
        "lookUp": np.clip(pitch / up, 0.0, 1.0),
        "lookDown": np.clip(-pitch / down, 0.0, 1.0),
        "lookIn": nasal,
        "lookOut": temporal,
        "lookLeft": left,
        "lookRight": right,
        "squint": zeros,
        "wide": zeros,
    }
