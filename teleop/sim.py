"""A simulated FR3 on a table, behind the `Robot` protocol: real FR3 kinematics (kinematics.py),
a damped least-squares IK step per control period, joint limits, first-order gripper width
dynamics, and four rendered cameras (right, left, top-down, wrist) of a simple scene: a wooden
table, three coloured blocks, the arm's links and the gripper's fingers, drawn back to front.
"""

from __future__ import annotations

import cv2
import numpy as np

from teleop import kinematics as kin
from teleop.robot import CAMERAS, RobotState

GRIPPER_MAX = 0.08  # m
GRIPPER_SPEED = 0.1  # m/s
BLOCKS = [((0.55, -0.12, 0.025), (220, 60, 50)), ((0.45, 0.10, 0.025), (60, 160, 70)),
          ((0.62, 0.05, 0.025), (60, 90, 210))]  # centre (m), RGB; 5 cm cubes


def _look_at(eye, target, up=(0, 0, 1)) -> np.ndarray:
    """World -> camera rotation and translation (camera z forward, x right, y down)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    return np.concatenate([r, (-r @ eye)[:, None]], 1)


class SimFranka:
    def __init__(self, height: int = 240, width: int = 320, control_hz: float = 20.0):
        self.h, self.w = height, width
        self.q = kin.Q_READY.copy()
        self.width_m = GRIPPER_MAX
        self.gripper_target = GRIPPER_MAX
        self.target = kin.fk(self.q)
        self.t_ns = 0
        self.f = 0.6 * width  # focal length in pixels (about 80 degrees across)
        self.fixed = {"right": _look_at((0.45, -0.95, 0.65), (0.4, 0.0, 0.15)),
                      "left": _look_at((0.45, 0.95, 0.65), (0.4, 0.0, 0.15)),
                      "top": _look_at((0.5, 0.0, 1.3), (0.5, 0.0, 0.0), up=(1, 0, 0))}

    # --- the Robot protocol -------------------------------------------------------------------

    def read_state(self) -> RobotState:
        return RobotState(self.t_ns, self.q.copy(), float(self.width_m), kin.fk(self.q))

    def send(self, target_pose: np.ndarray, gripper_open: bool) -> None:
        """The control loop's IK step: a few damped least-squares iterations toward the target per
        command, like a tracking controller."""
        self.target = np.array(target_pose, float)
        self.gripper_target = GRIPPER_MAX if gripper_open else 0.0
        for _ in range(3):
            self.q = kin.ik_step(self.q, self.target)

    def advance(self, seconds: float) -> None:
        step = GRIPPER_SPEED * seconds
        self.width_m += float(np.clip(self.gripper_target - self.width_m, -step, step))
        self.t_ns += int(round(seconds * 1e9))

    def grab(self, camera: str) -> tuple[int, np.ndarray]:
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r} (cameras: {', '.join(CAMERAS)})")
        return self.t_ns, self.render(camera)

    # --- rendering ------------------------------------------------------------------------------

    def _extrinsics(self, camera: str) -> np.ndarray:
        if camera in self.fixed:
            return self.fixed[camera]
        tcp = kin.fk(self.q)
        eye = tcp[:3, 3] - 0.09 * tcp[:3, 2] + 0.05 * tcp[:3, 0]  # behind and beside the fingers
        return _look_at(eye, tcp[:3, 3] + 0.15 * tcp[:3, 2], up=tcp[:3, 0])

    def _project(self, ext: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cam = (ext[:, :3] @ np.asarray(pts, float).T + ext[:, 3:]).T
        z = np.maximum(cam[:, 2], 1e-3)
        uv = np.stack([self.f * cam[:, 0] / z + self.w / 2, self.f * cam[:, 1] / z + self.h / 2], 1)
        return uv, cam[:, 2]

    def _cube(self, c, s):
        c = np.asarray(c)
        o = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * s / 2 + c
        faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
        return o, faces

    def render(self, camera: str) -> np.ndarray:
        ext = self._extrinsics(camera)
        img = np.empty((self.h, self.w, 3), np.uint8)
        img[:] = (200, 205, 215)
        yy = np.linspace(0, 1, self.h)[:, None, None]
        img[:] = (img * (0.85 + 0.15 * yy)).astype(np.uint8)
        items = []  # (depth, draw function)
        table = np.array([[0.1, -0.6, 0.0], [0.95, -0.6, 0.0], [0.95, 0.6, 0.0], [0.1, 0.6, 0.0]])
        uv, z = self._project(ext, table)
        if (z > 0.01).all():
            items.append((1e9, lambda uv=uv: cv2.fillConvexPoly(img, uv.astype(np.int32), (160, 120, 80))))
        for centre, colour in BLOCKS:
            pts, faces = self._cube(centre, 0.05)
            uv, z = self._project(ext, pts)
            if (z > 0.01).all():
                for k, face in enumerate(faces):
                    shade = tuple(int(c * (0.75 + 0.05 * k)) for c in colour)
                    items.append((z[list(face)].mean(), lambda uv=uv, f=face, s=shade:
                                  cv2.fillConvexPoly(img, uv[list(f)].astype(np.int32), s)))
        frames = kin.frames(self.q)
        joints = np.array([[0, 0, 0]] + [f[:3, 3] for f in frames[:-1]])
        uv, z = self._project(ext, joints)
        for i in range(len(joints) - 1):
            if z[i] > 0.02 and z[i + 1] > 0.02:
                thick = max(2, int(self.f * 0.06 / max(z[i], 0.1)))
                items.append(((z[i] + z[i + 1]) / 2, lambda a=uv[i], b=uv[i + 1], t=thick:
                              cv2.line(img, tuple(a.astype(int)), tuple(b.astype(int)), (235, 235, 240), t)))
        tcp = frames[-1]
        for side in (-1, 1):  # two fingers, width apart along the hand's y axis
            base = tcp[:3, 3] - 0.05 * tcp[:3, 2] + side * (self.width_m / 2 + 0.006) * tcp[:3, 1]
            tip = base + 0.05 * tcp[:3, 2]
            uv, z = self._project(ext, np.stack([base, tip]))
            if (z > 0.02).all():
                thick = max(2, int(self.f * 0.012 / max(z.mean(), 0.05)))
                items.append((z.min() - 0.01, lambda a=uv[0], b=uv[1], t=thick:
                              cv2.line(img, tuple(a.astype(int)), tuple(b.astype(int)), (40, 40, 45), t)))
        for _, draw in sorted(items, key=lambda it: -it[0]):
            draw()
        return img
