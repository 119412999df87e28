"""Writing LIBERO task files in the release's layout (see layout.py), with h5py: the tests'
fixtures and the demo's source. Values are planted by the caller; images come from the
project's synthetic scene renderer and are stored upside down, as the release renders them."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from lola_data import synthetic


@dataclass
class PlantedDemo:
    actions: np.ndarray  # [T, 7], gripper -1 open / +1 close
    ee_pos: np.ndarray  # [T, 3]
    ee_ori: np.ndarray  # [T, 3]
    gripper_states: np.ndarray  # [T, 2]
    joint_states: np.ndarray  # [T, 7]
    agentview_rgb: np.ndarray  # uint8 [T, H, W, 3], upside down
    eye_in_hand_rgb: np.ndarray


def synthetic_demo(seed: int, length: int, size: int = 128, noops: tuple[int, ...] = ()) -> PlantedDemo:
    """A demo whose steps `noops` are exact no-ops (zero movement, gripper command unchanged)."""
    spec = synthetic.SyntheticSpec(cameras=("primary", "wrist"), height=size, width=size)
    cols, _ = synthetic.episode(spec, seed, 0, length)
    rng = np.random.default_rng(seed)
    actions = np.concatenate([rng.uniform(-0.5, 0.5, (length, 6)),
                              np.where(cols["action"][:, 6:7] > 0.5, -1.0, 1.0)], axis=1).astype(np.float32)
    for t in noops:  # keep them apart and off gripper changes: then each is a no-op on its own
        actions[t, :6] = 0
        if t:
            actions[t, 6] = actions[t - 1, 6]
    ee = np.cumsum(actions[:, :6] * 0.01, axis=0)
    flip = lambda x: np.ascontiguousarray(x[:, ::-1, ::-1])  # noqa: E731
    return PlantedDemo(actions=actions, ee_pos=ee[:, :3], ee_ori=ee[:, 3:],
                       gripper_states=np.stack([0.04 * (actions[:, 6] < 0)] * 2, axis=1).astype(np.float64),
                       joint_states=cols["observation.state"][:, :7].astype(np.float64),
                       agentview_rgb=flip(cols["observation.images.primary"]),
                       eye_in_hand_rgb=flip(cols["observation.images.wrist"]))


def write_task_file(path: Path, instruction: str, demos: list[PlantedDemo],
                    problem: str = "LIBERO_Tabletop_Manipulation") -> Path:
    """One `<task>_demo.hdf5` with the release's groups, datasets and attributes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_name"] = problem
        data.attrs["problem_info"] = json.dumps({"problem_name": problem.lower(), "domain_name": "robosuite",
                                                 "language_instruction": instruction})
        data.attrs["macros_image_convention"] = "opengl"
        data.attrs["bddl_file_name"] = f"bddl_files/{path.parent.name}/{path.stem.removesuffix('_demo')}.bddl"
        data.attrs["env_args"] = json.dumps({"type": 1, "env_name": problem, "env_kwargs": {"control_freq": 20}})
        total = 0
        for i, d in enumerate(demos):
            g = data.create_group(f"demo_{i}")
            obs = g.create_group("obs")
            for key in ("gripper_states", "joint_states", "ee_pos", "ee_ori", "agentview_rgb", "eye_in_hand_rgb"):
                obs.create_dataset(key, data=getattr(d, key))
            obs.create_dataset("ee_states", data=np.concatenate([d.ee_pos, d.ee_ori], axis=1))
            n = len(d.actions)
            g.create_dataset("actions", data=d.actions.astype(np.float64))
            dones = np.zeros(n, np.uint8)
            dones[-1] = 1
            g.create_dataset("dones", data=dones)
            g.create_dataset("rewards", data=dones.copy())
            g.create_dataset("states", data=np.zeros((n, 47)))
            g.create_dataset("robot_states", data=np.zeros((n, 9)))
            g.attrs["num_samples"] = n
            total += n
        data.attrs["num_demos"] = len(demos)
        data.attrs["total"] = total
    return path
