"""Quaternion kinematics for the reconstruction state (numpy, scalar-first Hamilton).

Conventions as the flight simulator and the canonical log: ``q = (w, x, y, z)`` rotates body
(x forward, y right, z down) vectors into NED, ``v_n = C(q) v_b``, the same rotation as
``scipy.spatial.transform.Rotation.from_quat([x, y, z, w])``. Attitude propagation over ``dt``
at body rate ``omega`` (held constant) is ``q(t + dt) = q (x) exp(omega dt / 2)``; a small
body-axis rotation ``dtheta`` changes ``q`` by ``dq = Xi(q) dtheta / 2`` (Markley & Crassidis,
*Fundamentals of Spacecraft Attitude Determination and Control*, Springer, 2014, ch. 2-3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from models.types import Array


def _cols(a: Array) -> Array:
    """The components of ``a`` (4,) or of each row of ``a`` (m, 4) as the first axis."""
    a = np.asarray(a, dtype=float)
    return a.T if a.ndim > 1 else a


def quat_mul(a: Array, b: Array) -> Array:
    """Hamilton product ``a (x) b`` (of quaternions (4,), or row by row of (m, 4) arrays)."""
    aw, ax, ay, az = _cols(a)
    bw, bx, by, bz = _cols(b)
    out = np.array([aw * bw - ax * bx - ay * by - az * bz,
                    aw * bx + ax * bw + ay * bz - az * by,
                    aw * by - ax * bz + ay * bw + az * bx,
                    aw * bz + ax * by - ay * bx + az * bw])
    return out.T if out.ndim > 1 else out


def quat_exp(rotvec: Array) -> Array:
    """``exp(r/2) = (cos(|r|/2), sin(|r|/2) r/|r|)``, rotation by ``|r|`` about ``r`` (a
    rotation vector (3,), or each row of (m, 3))."""
    r = np.asarray(rotvec, dtype=float)
    if r.ndim > 1:
        angle = np.sqrt(np.sum(r * r, axis=1))
        small = angle < 1e-12
        safe = np.where(small, 1.0, angle)
        c = np.where(small, 1.0, np.cos(0.5 * angle))
        k = np.where(small, 0.5, np.sin(0.5 * safe) / safe)
        return np.column_stack([c, k[:, None] * r])
    angle = float(np.sqrt(r @ r))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * r)])
    return np.array([np.cos(0.5 * angle), *(np.sin(0.5 * angle) / angle * r)])


def dcm(q: Array) -> Array:
    """Body-to-NED rotation matrix of ``q`` (normalised first): (3, 3) for a quaternion
    (4,), (m, 3, 3) for the rows of (m, 4)."""
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=1, keepdims=True) if q.ndim > 1 else np.linalg.norm(q)
    w, x, y, z = _cols(q / norm)
    c = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return np.moveaxis(c, -1, 0) if q.ndim > 1 else c


def xi(q: Array) -> Array:
    """``Xi(q)`` (4x3) with ``q (x) (0, v) = Xi(q) v``."""
    w, x, y, z = q
    return np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]])


def quat_covariance(q: Array, sigma_rad: ArrayLike, sigma_norm: float = 1e-6) -> Array:
    """4x4 covariance of ``q`` for body-axis attitude 1-sigmas ``sigma_rad`` (3)::

        P_q = Xi diag(sigma^2) Xi^T / 4 + sigma_norm^2 q q^T
    """
    x = xi(q)
    return 0.25 * x @ np.diag(np.asarray(sigma_rad, dtype=float) ** 2) @ x.T \
        + sigma_norm**2 * np.outer(q, q)


def quat_from_euler(yaw: float, pitch: float, roll: float) -> Array:
    """Quaternion of 3-2-1 Euler angles, ``C = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
