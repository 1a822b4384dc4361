"""Unit quaternions q = [w, x, y, z] and the rotations they represent.

Convention: a body-frame vector b maps to the lab frame as R(q) b, with R(q) the usual
active rotation matrix. Quaternion product is Hamilton's. The kinematics are
dq/dt = 1/2 q * (0, w_body) = 1/2 (0, w_lab) * q (the literal q * (0, w_lab) is wrong).
"""
from __future__ import annotations

import math

import numpy as np

from vwsim._numba import jit


@jit
def quat_mul(a, b):
    """Hamilton product a * b of two quaternions [w, x, y, z]."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@jit
def quat_to_matrix(q):
    """Rotation matrix R(q) of a (normalised) quaternion: lab = R @ body."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` (radians) about ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Quaternion (w >= 0) of a proper rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def rotation_between(a, b) -> np.ndarray:
    """The shortest-arc quaternion that turns direction ``a`` onto direction ``b``."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    c = float(np.dot(a, b))
    if c < -1 + 1e-12:  # antiparallel: any perpendicular axis
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return quat_from_axis_angle(perp, math.pi)
    axis = np.cross(a, b)
    q = np.array([1.0 + c, *axis])
    return q / np.linalg.norm(q)


def euler_vector_angles(q) -> tuple[float, float, float]:
    """Rotation angle and the azimuth and polar angles of the rotation axis (Figure 5).

    The rotation R(q) relative to the initial orientation is a turn by
    ``angle`` in [0, pi] about a unit axis n; azimuth = atan2(n_y, n_x), polar = acos(n_z),
    all in radians. For angle = 0 the axis is undefined and both angles are reported as 0.
    """
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    s = math.sqrt(q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    angle = 2.0 * math.atan2(s, q[0])
    if s < 1e-15:
        return 0.0, 0.0, 0.0
    n = q[1:] / s
    return angle, math.atan2(n[1], n[0]), math.acos(max(-1.0, min(1.0, n[2])))
