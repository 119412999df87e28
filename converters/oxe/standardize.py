"""One decoded RLDS episode -> the store's columns, following a registry recipe.

Target layout (Octo/OpenVLA's `EEF_POS`): action = 3 position dims, 3 rotation dims, gripper
absolute with 1 = open, 0 = closed (what the numbers are per dataset: action_encodings.py);
state = the recipe's parts with a name per dimension; images RGB uint8 per view slot; the
instruction per frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from converters.oxe.registry import Part, Recipe
from lola_data.errors import LolaDataError

class EpisodeError(LolaDataError):
    """A decoded episode cannot be standardized (empty, a key missing, wrong widths)."""


@dataclass(frozen=True)
class Standardized:
    columns: dict[str, np.ndarray]
    tasks: list[str]
    gripper_clipped: int = 0  # frames whose gripper fell outside [0, 1] after the recipe's operations

    @property
    def length(self) -> int:
        return len(self.tasks)


# --- gripper operations (the semantics Octo's data_utils documents) -------------------------

def binarize(x: np.ndarray) -> np.ndarray:
    """> 0.95 open (1), < 0.05 closed (0); values in between take the next decisive value."""
    out = np.empty_like(x, dtype=np.float32)
    carry = float(x[-1])
    for i in range(len(x) - 1, -1, -1):
        if x[i] > 0.95 or x[i] < 0.05:
            carry = 1.0 if x[i] > 0.95 else 0.0
        out[i] = carry
    return out


def rel2abs(x: np.ndarray) -> np.ndarray:
    """Relative commands (> 0.1 close, < -0.1 open) held as an absolute state (1 open, 0 closed);
    before the first command the gripper is in the opposite state of it (open if none)."""
    cmd = np.where(x < -0.1, 1.0, np.where(x > 0.1, -1.0, 0.0))  # +1 opening, -1 closing
    nonzero = np.flatnonzero(cmd)
    state = -cmd[nonzero[0]] if nonzero.size else 1.0
    out = np.empty_like(x, dtype=np.float32)
    for i, c in enumerate(cmd):
        state = c if c != 0 else state
        out[i] = state
    return out / 2 + 0.5


GRIPPER = {"binarize": binarize, "rel2abs": rel2abs, "invert": lambda x: 1 - x, "clip": lambda x: np.clip(x, 0, 1)}


def quat2euler(q: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternions [T, 4] -> roll, pitch, yaw [T, 3] for R = Rz(yaw) Ry(pitch) Rx(roll),
    as tensorflow_graphics' euler.from_quaternion (the references' conversion), gimbal lock included:
    at pitch +-90 degrees only roll - yaw is defined, and it all goes to roll."""
    x, y, z, w = q.astype(np.float64).T
    r20 = 2 * (x * z - w * y)  # -sin(pitch)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = -np.arcsin(np.clip(r20, -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    lock = np.abs(np.abs(r20) - 1) < 1e-6
    sign = np.where(r20 < 0, -1.0, 1.0)
    roll = np.where(lock, np.arctan2(-sign * 2 * (x * y - w * z), -sign * 2 * (x * z + w * y)), roll)
    pitch = np.where(lock, -sign * np.pi / 2, pitch)
    yaw = np.where(lock, 0.0, yaw)
    return np.stack([roll, pitch, yaw], 1)


# --- reading a recipe's parts out of the steps -------------------------------------------------

def _lookup(step: dict, key: str) -> Any:
    node: Any = step
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def _column(steps: list[dict], key: str) -> np.ndarray:
    return np.stack([np.asarray(_lookup(s, key)) for s in steps])


def _part(steps: list[dict], p: Part) -> np.ndarray:
    t = len(steps)
    if p.zeros:
        return np.zeros((t, p.zeros), np.float32)
    if p.const is not None:
        return np.full((t, 1), p.const, np.float32)
    arr = _column(steps, p.key).astype(np.float32).reshape(t, -1)[:, p.start:p.stop]
    if p.wrap == "invert":
        return 1 - arr
    if p.wrap == "quat2euler":
        return quat2euler(arr).astype(np.float32)
    return arr


def _vector(steps: list[dict], parts: tuple[Part, ...]) -> np.ndarray:
    if not parts:
        return np.zeros((len(steps), 0), np.float32)
    return np.concatenate([_part(steps, p) for p in parts], axis=1)


def _instruction(value: Any, codepoints: bool, where: str) -> str:
    if codepoints:  # UTF-8 bytes as int32, zero-padded: the text ends at the first 0
        codes = np.asarray(value).astype(np.int64).ravel()
        zeros = np.flatnonzero(codes == 0)
        codes = codes[:zeros[0]] if zeros.size else codes
        if ((codes < 0) | (codes > 255)).any():
            raise EpisodeError(f"{where}: instruction holds values outside 0-255, not UTF-8 bytes")
        value = bytes(codes.astype(np.uint8))
    if not isinstance(value, bytes):
        return str(value)
    try:
        return value.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise EpisodeError(f"{where}: instruction is not valid UTF-8 ({exc})") from exc


def standardize(recipe: Recipe, episode: dict, where: str) -> Standardized | None:
    """Columns and per-frame tasks of one episode; None when the recipe's `keep_if` drops it."""
    if recipe.keep_if:
        if recipe.keep_if not in episode:
            raise EpisodeError(f"{where}: episode field {recipe.keep_if!r} is missing (registry entry "
                               f"{recipe.name!r} keeps episodes by it)")
        if not bool(episode[recipe.keep_if]):
            return None
    steps = list(episode["steps"])
    if not steps:
        raise EpisodeError(f"{where}: empty episode (no steps)")
    try:
        state = _vector(steps, recipe.state)
        action = _vector(steps, recipe.action)
        tasks = [_instruction(_lookup(s, recipe.language_key), recipe.language_codepoints, f"{where}, step {t}")
                 for t, s in enumerate(steps)]
        images = {slot: _column(steps, f"observation.{key}") for slot, key in recipe.cameras.items()}
    except KeyError as exc:
        raise EpisodeError(f"{where}: step key {exc.args[0]!r} is missing (registry entry {recipe.name!r})") from exc
    if action.shape[1] != 7:
        raise EpisodeError(f"{where}: the action recipe gives {action.shape[1]} dims, not 7")
    if state.shape[1] != len(recipe.state_names):
        raise EpisodeError(f"{where}: the state recipe gives {state.shape[1]} dims for {len(recipe.state_names)} names")
    for op in recipe.gripper:
        action[:, 6] = GRIPPER[op](action[:, 6])
    if recipe.relabel == "state_delta":  # Bridge: movement from consecutive states; the last step has no next
        if len(steps) < 2:
            raise EpisodeError(f"{where}: relabeling needs at least 2 steps, the episode has {len(steps)}")
        action[:-1, :6] = state[1:, :6] - state[:-1, :6]
        action, state, tasks = action[:-1], state[:-1], tasks[:-1]
        images = {k: v[:-1] for k, v in images.items()}
    outside = int(((action[:, 6] < 0) | (action[:, 6] > 1)).sum())  # reported: the references leave these
    action[:, 6] = np.clip(action[:, 6], 0, 1)
    for slot, key in recipe.cameras.items():
        if key in recipe.bgr:
            images[slot] = images[slot][..., ::-1]
    columns = {"action": action}
    if state.shape[1]:
        columns["observation.state"] = state
    columns.update({f"observation.images.{slot}": np.ascontiguousarray(img) for slot, img in images.items()})
    return Standardized(columns, tasks, outside)
