"""`proprio_stats.h5` -> the episode's state, action and commanded-frame mask, in either gripper layout.

- Layout: `effector` or `per_arm` (see `vectors.GRIPPERS`), chosen by which gripper state groups
  hold data; an episode with both or neither is skipped with the groups named.
- Empty groups (shape `(0,)`, as real files keep `*/effort`, `*/velocity`, ...) count as absent.
- Action arrays and `action/<group>/index`: the index lists the frames on which that control
  source sent a command. A full-length array (N rows) keeps its rows at the index; a short array
  has one row per index entry. Either way the commands are placed by the index and a frame
  without one holds the last command (frames before the first hold the first), and
  `commanded` is False there, so a consumer can mask those frames out of the loss.
- More rows than frames, an index outside the episode or not increasing, or rows matching
  neither N nor the index: corrupt, skipped.
- `/timestamp` does not set time (frame_index / 30 does); its median rate is reported per
  episode, since it is unreliable in some releases (60 Hz stamps) and ~29 Hz in others.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import h5py
import numpy as np

from converters.agibot import vectors
from converters.agibot.layout import EpisodeSkip

Block = tuple[np.ndarray, np.ndarray]  # values [N, C] float64, commanded [N] bool


@dataclass
class Proprio:
    layout: str
    state: np.ndarray  # float32 [N, 40]
    action: np.ndarray  # float32 [N, 36]
    commanded: np.ndarray  # bool [N, 36]
    uncommanded: dict[str, int] = field(default_factory=dict)  # action group -> frames without a command
    timestamp_hz: float | None = None  # what `/timestamp` says (not used for time: see the module doc)
    notes: list[str] = field(default_factory=list)


def _rows(f: h5py.File, key: str) -> int:
    """Rows of a dataset; 0 for an absent key, a group, a scalar or an empty `(0,)` array."""
    node = f.get(key)
    return int(node.shape[0]) if isinstance(node, h5py.Dataset) and node.ndim else 0


def _frames(f: h5py.File, where: str) -> int:
    n = _rows(f, "state/joint/position")
    if n == 0:
        raise EpisodeSkip(f"{where}: state/joint/position is missing or empty (the episode has no frames)")
    return n


def detect_layout(f: h5py.File, where: str, task_id: int) -> str:
    found = [name for name, arms in vectors.GRIPPERS.items()
             if all(_rows(f, f"state/{key}") for key, _ in arms.values())]
    groups = {name: " + ".join(sorted({f"state/{k}" for k, _ in arms.values()}))
              for name, arms in vectors.GRIPPERS.items()}
    if len(found) != 1:
        which = "both" if found else "neither"
        raise EpisodeSkip(f"{where}: gripper state in {which} of the layouts "
                          f"({'; '.join(f'{n}: {g}' for n, g in groups.items())})")
    layout = found[0]
    want = vectors.GRIPPER_WIDTH[layout]
    for key in sorted({f"state/{k}" for k, _ in vectors.GRIPPERS[layout].values()}):
        width = int(np.prod(f[key].shape[1:]))
        if width > want:
            raise EpisodeSkip(f"{where}: dexterous-hand episodes ({key} is {width}-d, task {task_id}) are not "
                              f"supported; leave task {task_id} out with --tasks")
        if width < want:
            raise EpisodeSkip(f"{where}: {key} has {width} column(s) per frame, the {layout} layout has {want}")
    return layout


def _values(f: h5py.File, key: str, rows: int) -> np.ndarray:
    return np.asarray(f[key][()], dtype=np.float64).reshape(rows, -1)


def _present(f: h5py.File, key: str, where: str, notes: list[str], filled: str, required: str) -> int:
    """Rows of `key`; 0 for an absent optional group (noted as `filled`), a skip for a required one."""
    m = _rows(f, key)
    if m == 0:
        if key not in vectors.OPTIONAL:
            raise EpisodeSkip(f"{where}: {key} {required}")
        notes.append(f"{key} is missing or empty: {filled}")
    return m


def _state_block(f: h5py.File, key: str, n: int, where: str, notes: list[str]) -> Block | None:
    m = _present(f, key, where, notes, "zeros", "is missing or empty")
    if m == 0:
        return None
    if m != n:
        raise EpisodeSkip(f"{where}: {key} has {m} rows, the episode has {n} frames")
    return _values(f, key, n), np.ones(n, bool)


def _index(f: h5py.File, index_key: str, n: int, where: str) -> np.ndarray:
    raw = np.asarray(f[index_key][()])
    index = raw.astype(np.int64) if raw.dtype.kind in "iuf" else None
    if index is None or raw.ndim != 1 or not np.array_equal(index, raw):
        raise EpisodeSkip(f"{where}: {index_key} is not a list of frame numbers (dtype {raw.dtype}, shape {raw.shape})")
    out = np.nonzero((index < 0) | (index >= n))[0]
    if out.size:
        i = int(out[0])
        raise EpisodeSkip(f"{where}: {index_key}[{i}] = {int(index[i])} is outside the episode's frames [0, {n})")
    back = np.nonzero(np.diff(index) <= 0)[0]
    if back.size:
        i = int(back[0]) + 1
        raise EpisodeSkip(f"{where}: {index_key} is not increasing: [{i - 1}] = {int(index[i - 1])}, "
                          f"then [{i}] = {int(index[i])}")
    return index


def _action_block(f: h5py.File, key: str, n: int, where: str, notes: list[str],
                  uncommanded: dict[str, int]) -> Block | None:
    group = key.rsplit("/", 1)[0]
    m = _present(f, key, where, notes, "zeros, never commanded", "has no commands")
    if m == 0:
        return None
    if m > n:
        raise EpisodeSkip(f"{where}: {key} has {m} rows, more than the {n} frames (corrupt)")
    values = _values(f, key, m)
    index_key = f"{group}/index"
    k = _rows(f, index_key)
    if k == 0:
        if m < n:
            raise EpisodeSkip(f"{where}: {key} has {m} of {n} rows and no {index_key} to place them")
        if index_key in f and group not in uncommanded:
            notes.append(f"{index_key} is empty: every frame of the full-length {group} arrays counts as commanded")
            uncommanded[group] = 0
        return values, np.ones(n, bool)
    index = _index(f, index_key, n, where)
    if m == n:
        sent = values[index]  # full length: the index marks the rows that were commands
    elif m == k:
        sent = values
    else:
        raise EpisodeSkip(f"{where}: {key} has {m} rows and {index_key} {k} entries for {n} frames "
                          f"(neither one row per frame nor one per index entry)")
    commanded = np.zeros(n, bool)
    commanded[index] = True
    if k < n:
        if group not in uncommanded:
            notes.append(f"{group}: {k} of {n} frames commanded ({index_key}, {'full-length' if m == n else 'short'} "
                         f"arrays); the other {n - k} hold the last command ({int(index[0])} before the first hold "
                         f"the first) and are False in {vectors.COMMANDED}")
        uncommanded[group] = n - k
    slot = np.searchsorted(index, np.arange(n), side="right") - 1  # the last command at or before t
    return sent[np.maximum(slot, 0)], commanded


def _vector(layout: vectors.Layout, n: int, where: str, read: Callable[[str], Block | None]) -> Block:
    out = np.zeros((n, len(layout)), np.float32)
    mask = np.zeros((n, len(layout)), bool)
    blocks: dict[str, Block | None] = {}
    for i, (key, name, col) in enumerate(layout):
        if key not in blocks:
            blocks[key] = read(key)
        if blocks[key] is None:
            continue
        values, commanded = blocks[key]
        if col >= values.shape[1]:
            raise EpisodeSkip(f"{where}: {key} has {values.shape[1]} column(s) per frame; {name} is column {col}")
        out[:, i] = 1 - values[:, col] if key in vectors.INVERTED else values[:, col]
        mask[:, i] = commanded
    return out, mask


def _gripper_check(state: np.ndarray, action: np.ndarray, notes: list[str]) -> None:
    """State opening (mm) and commanded opening should move together where the gripper moves."""
    for arm in vectors.ARMS:
        s = state[:, vectors.STATE_NAMES.index(f"{arm}_gripper_opening_mm")]
        a = action[:, vectors.ACTION_NAMES.index(f"{arm}_gripper_open")]
        if s.std() > 1e-3 and a.std() > 1e-3:
            corr = float(np.corrcoef(s, a)[0, 1])
            if corr < -0.5:
                notes.append(f"{arm} gripper: state opening and commanded opening move in opposite directions "
                             f"(correlation {corr:.2f}); check the release's sign convention")


def read_proprio(f: h5py.File, where: str, task_id: int) -> Proprio:
    n = _frames(f, where)
    layout = detect_layout(f, where, task_id)
    notes: list[str] = []
    uncommanded: dict[str, int] = {}
    state, _ = _vector(vectors.STATE[layout], n, where, lambda k: _state_block(f, k, n, where, notes))
    action, commanded = _vector(vectors.ACTION[layout], n, where,
                                lambda k: _action_block(f, k, n, where, notes, uncommanded))
    _gripper_check(state, action, notes)
    return Proprio(layout, state, action, commanded, {g: c for g, c in uncommanded.items() if c},
                   _timestamp_hz(f), notes)


def _timestamp_hz(f: h5py.File) -> float | None:
    """The median frame rate `/timestamp` (ns) implies; None without two increasing stamps."""
    if _rows(f, "timestamp") < 2:
        return None
    steps = np.diff(np.asarray(f["timestamp"][()], dtype=np.float64).reshape(-1))
    step = float(np.median(steps))
    return round(1e9 / step, 2) if step > 0 else None
