"""Synthetic robot episodes that the demo, tests and benchmarks generate for themselves.

A 7-joint arm's end effector moves an object across a table; each camera sees the scene from
its own side (a coloured table, a moving disc for the object, a bar for the gripper), so the
videos look like something and compress like real footage rather than noise. Everything is a
pure function of (seed, episode), so two runs produce identical bytes to encode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lola_data.store.features import FeatureSet

JOINTS = [f"joint_{i}" for i in range(1, 8)]
STATE_NAMES = JOINTS + ["gripper_width"]
ACTION_NAMES = ["delta_ee_x", "delta_ee_y", "delta_ee_z", "delta_ee_roll", "delta_ee_pitch", "delta_ee_yaw", "gripper"]
TASKS = ["pick up the red block", "push the cup to the left", "open the drawer", "stack the green cube on the blue one"]


@dataclass(frozen=True)
class SyntheticSpec:
    cameras: tuple[str, ...] = ("primary", "secondary", "wrist")
    height: int = 224
    width: int = 224
    image_cameras: tuple[str, ...] = ()  # stored as PNG "image" features instead of video
    fps: int = 10

    def features(self) -> FeatureSet:
        spec: dict = {
            "observation.state": {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": STATE_NAMES},
            "action": {"dtype": "float32", "shape": [len(ACTION_NAMES)], "names": ACTION_NAMES},
        }
        for cam in self.cameras:
            spec[f"observation.images.{cam}"] = {"dtype": "video", "shape": [self.height, self.width, 3]}
        for cam in self.image_cameras:
            spec[f"observation.images.{cam}"] = {"dtype": "image", "shape": [self.height, self.width, 3]}
        return FeatureSet.from_dict(spec)


def _render(cam_index: int, t: np.ndarray, obj: np.ndarray, grip: np.ndarray, h: int, w: int) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.empty((h, w, 3), np.float32)
    tint = np.array([[90, 120, 160], [150, 110, 80], [80, 140, 90], [120, 120, 120]][cam_index % 4], np.float32)
    base[...] = tint * (0.6 + 0.4 * yy[..., None] / h)
    frames = np.empty((len(t), h, w, 3), np.uint8)
    r = max(3, min(h, w) // 10)
    for i in range(len(t)):
        img = base.copy()
        cx, cy = obj[i, 0] * w, obj[i, 1] * h
        if cam_index % 2:
            cx = w - cx  # the opposite side sees the scene mirrored
        disc = (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
        img[disc] = (220, 40, 40)
        gx = int(np.clip(cx + r * 1.5, 0, w - 1))
        top, bottom = max(0, int(cy - r * grip[i])), min(h, int(cy + r * grip[i]) + 1)
        img[top:bottom, max(0, gx - 2):gx + 2] = (30, 30, 30)
        frames[i] = img.astype(np.uint8)
    return frames


def episode(spec: SyntheticSpec, seed: int, index: int, length: int) -> tuple[dict[str, np.ndarray], str]:
    """(columns, task) of one synthetic episode."""
    rng = np.random.default_rng([seed, index])
    t = np.arange(length) / spec.fps
    start, goal = rng.uniform(0.2, 0.8, 2), rng.uniform(0.2, 0.8, 2)
    alpha = (1 - np.cos(np.pi * np.linspace(0, 1, length))) / 2
    obj = start + (goal - start) * alpha[:, None]
    grip = np.where(alpha < 0.5, 1.0, 0.4).astype(np.float32)
    joints = np.cumsum(rng.normal(0, 0.02, (length, 7)), axis=0).astype(np.float32)
    state = np.concatenate([joints, 0.08 * grip[:, None]], axis=1).astype(np.float32)
    delta = np.diff(np.concatenate([obj, obj[-1:]]), axis=0)
    action = np.zeros((length, 7), np.float32)
    action[:, :2] = delta
    action[:, 3:6] = rng.normal(0, 0.01, (length, 3))
    action[:, 6] = (grip > 0.5).astype(np.float32)
    columns: dict[str, np.ndarray] = {"observation.state": state, "action": action}
    for i, cam in enumerate(spec.cameras + spec.image_cameras):
        columns[f"observation.images.{cam}"] = _render(i, t, obj, grip, spec.height, spec.width)
    return columns, TASKS[index % len(TASKS)]
