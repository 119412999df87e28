"""Franka Research 3 kinematics: forward kinematics from the published DH parameters
(Craig's modified convention, as Franka documents them) and a damped least-squares IK step.

FR3 shares the Panda's link geometry; joint limits are FR3's. The tool frame (TCP) is the
Franka Hand's: 0.1034 m along the flange z axis, rotated -45 degrees about it.
"""

from __future__ import annotations

import numpy as np

# a, d, alpha per joint (m, m, rad); theta = q_i
DH = np.array([
    [0.0, 0.333, 0.0],
    [0.0, 0.0, -np.pi / 2],
    [0.0, 0.316, np.pi / 2],
    [0.0825, 0.0, np.pi / 2],
    [-0.0825, 0.384, -np.pi / 2],
    [0.0, 0.0, np.pi / 2],
    [0.088, 0.0, np.pi / 2],
])
FLANGE_D = 0.107
TCP_D = 0.1034
Q_MIN = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
Q_MAX = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


def _mdh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1]])


def _tz(d: float, rz: float = 0.0) -> np.ndarray:
    c, s = np.cos(rz), np.sin(rz)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, d], [0, 0, 0, 1]])


def frames(q: np.ndarray) -> list[np.ndarray]:
    """Base-frame transforms of joint frames 1..7, the flange and the TCP (9 matrices)."""
    out, t = [], np.eye(4)
    for (a, d, alpha), qi in zip(DH, q):
        t = t @ _mdh(a, d, alpha, qi)
        out.append(t)
    flange = t @ _tz(FLANGE_D)
    return out + [flange, flange @ _tz(TCP_D, -np.pi / 4)]


def fk(q: np.ndarray, link: str = "tcp") -> np.ndarray:
    """4x4 pose of the TCP (default) or the flange."""
    f = frames(np.asarray(q, float))
    return f[-1] if link == "tcp" else f[-2]


def jacobian(q: np.ndarray) -> np.ndarray:
    """Geometric 6x7 Jacobian of the TCP (linear rows first) in the base frame."""
    f = frames(np.asarray(q, float))
    p = f[-1][:3, 3]
    j = np.zeros((6, 7))
    for i in range(7):
        z, o = f[i][:3, 2], f[i][:3, 3]  # modified DH: joint i turns about frame i's z
        j[:3, i] = np.cross(z, p - o)
        j[3:, i] = z
    return j


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector taking r to r_target (base frame)."""
    m = r_target @ r.T
    v = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    sin, cos = np.linalg.norm(v) / 2, (np.trace(m) - 1) / 2
    angle = np.arctan2(sin, cos)  # accurate at small angles, unlike arccos
    if sin < 1e-12:
        if cos > 0:
            return np.zeros(3)
        w, vec = np.linalg.eigh((m + m.T) / 2)  # angle ~ pi: the axis from the symmetric part
        return vec[:, np.argmax(w)] * angle
    return v / (2 * sin) * angle


def pose_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    return np.concatenate([target[:3, 3] - current[:3, 3], rotation_error(target[:3, :3], current[:3, :3])])


def ik_step(q: np.ndarray, target: np.ndarray, damping: float = 0.05, max_dq: float = 0.2) -> np.ndarray:
    """One damped least-squares step toward a 4x4 TCP target, within the joint limits."""
    e = pose_error(target, fk(q))
    j = jacobian(q)
    dq = j.T @ np.linalg.solve(j @ j.T + damping ** 2 * np.eye(6), e)
    scale = max(1.0, np.abs(dq).max() / max_dq)
    return np.clip(q + dq / scale, Q_MIN, Q_MAX)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(r: np.ndarray) -> np.ndarray:
    return np.array([np.arctan2(r[2, 1], r[2, 2]), np.arcsin(np.clip(-r[2, 0], -1, 1)), np.arctan2(r[1, 0], r[0, 0])])


def matrix_quat(r: np.ndarray) -> np.ndarray:
    """Rotation matrix -> quaternion (x, y, z, w), w >= 0."""
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2
    y = np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2
    z = np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2
    x, y, z = np.copysign(x, r[2, 1] - r[1, 2]), np.copysign(y, r[0, 2] - r[2, 0]), np.copysign(z, r[1, 0] - r[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
