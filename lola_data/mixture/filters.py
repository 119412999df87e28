"""Frame filters of a mixture spec: which anchor frames a dataset's samples may start at.

Three kinds, given per dataset or for all (`filters:` at the top of a spec, applied first):

- `idle`: the robot is idle at t when, over the window of `window` frames starting at t (moved
  back to fit inside the episode, so an episode's last frames are judged on its last `window`
  frames), every dimension of `key` (action or state) ranges over less than `threshold`.
- `noop`: the action is a no-op (OpenVLA's LIBERO rule): its movement dimensions (all but
  `gripper_dim`) have L2 norm below `threshold` and its gripper value equals that of the last
  kept step of the episode (the first step: the norm alone).
- `list`: episodes or frames named in a text file, one `episode` or `episode,frame` per line
  (`#` comments), dropped (`action: drop`) or the only ones kept (`action: keep`).

Filters only choose anchors: a kept anchor's history and action chunk still read the frames
around it. They run on the sampling cache's numeric arrays once when a stream is planned (never
per sample), in order; each removes what the ones before it left, and the mix report shows what
each removed, per dataset. Quotas then hold exactly over the kept anchors.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lola_data.errors import SpecError

KINDS = ("idle", "noop", "list")
IDLE_KEYS = ("action", "state")
LIST_ACTIONS = ("drop", "keep")
OPENVLA_NOOP_THRESHOLD = 1e-4


@dataclass(frozen=True)
class FrameFilter:
    type: str
    threshold: float | None = None  # idle, noop
    window: int | None = None  # idle: frames
    key: str | None = None  # idle: action or state
    gripper_dim: int | None = -1  # noop: the gripper's action dimension; None: every dim is movement
    file: str | None = None  # list: resolved against the spec's folder
    action: str | None = None  # list: drop or keep
    digest: str | None = None  # list: sha1 of the file when the spec was loaded (part of the fingerprint)
    line: int | None = None  # where the filter starts in the spec file

    def label(self) -> str:
        if self.type == "idle":
            return f"idle({self.key} range < {self.threshold:g} over {self.window} frames)"
        if self.type == "noop":
            return f"noop(norm < {self.threshold:g})"
        return f"list({self.action} {Path(self.file).name})"


@dataclass(frozen=True)
class FilterResult:
    """What a dataset's filters kept: global frame rows of the kept anchors, and removals per filter."""

    kept: np.ndarray  # int64, sorted
    frames: int
    removed: tuple[tuple[str, int], ...]  # (filter label, frames it removed)

    def to_json(self) -> dict:
        return {"anchors": self.frames, "kept": int(len(self.kept)),
                "removed": [{"filter": label, "frames": n} for label, n in self.removed]}


def noop_mask(actions: np.ndarray, threshold: float, gripper_dim: int | None = -1) -> np.ndarray:
    """bool [T]: the no-op steps of one episode, previous meaning the last kept step.

    Vectorized: the step before t is either kept, or dropped because its gripper equalled the
    last kept one; either way the last kept gripper value at t is that of step t - 1, except
    while no step has been kept yet (a leading run of still steps, all dropped).
    """
    actions = np.asarray(actions, np.float64)
    movement = actions if gripper_dim is None else np.delete(actions, gripper_dim, axis=1)
    still = np.linalg.norm(movement, axis=1) < threshold
    if gripper_dim is None:
        return still
    grip = actions[:, gripper_dim]
    same = np.concatenate([[False], grip[1:] == grip[:-1]])
    return still & (np.logical_and.accumulate(still) | same)


def idle_mask(values: np.ndarray, threshold: float, window: int) -> np.ndarray:
    """bool [T]: frames of one episode at which `values` [T, D] stay within `threshold` over the window."""
    n = len(values)
    if values.shape[1] == 0:
        return np.zeros(n, bool)
    w = min(window, n)
    windows = np.lib.stride_tricks.sliding_window_view(values, w, axis=0)  # [n - w + 1, D, w]
    span = (windows.max(axis=2) - windows.min(axis=2)).max(axis=1)
    start = np.minimum(np.arange(n), n - w)
    return span[start] < threshold


def _read_list(f: FrameFilter, episodes: np.ndarray, where: str) -> np.ndarray:
    """bool [F]: the frames the list file names."""
    path = Path(f.file)
    data = path.read_bytes() if path.exists() else None
    if data is None or hashlib.sha1(data).hexdigest() != f.digest:
        raise SpecError(where, f.line, "filters.file", f"{path} {'is gone' if data is None else 'changed'} "
                        "since the spec was loaded")
    marked = np.zeros(int(episodes[:, 1].sum()), bool)
    for i, raw in enumerate(data.decode().splitlines(), 1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        parts = [p.strip() for p in text.split(",")]
        try:
            nums = [int(p) for p in parts]
        except ValueError:
            nums = []
        if len(nums) not in (1, 2) or min(nums) < 0:
            raise SpecError(str(path), i, "", f"expected 'episode' or 'episode,frame', got {raw.strip()!r}")
        e = nums[0]
        if e >= len(episodes):
            raise SpecError(str(path), i, "", f"episode {e} is not in the dataset ({len(episodes)} episodes)")
        first, length = (int(x) for x in episodes[e])
        if len(nums) == 1:
            marked[first:first + length] = True
        elif nums[1] >= length:
            raise SpecError(str(path), i, "", f"episode {e} has {length} frames, no frame {nums[1]}")
        else:
            marked[first + nums[1]] = True
    return marked


def _values(f: FrameFilter, state: np.ndarray, action: np.ndarray, dataset: str, spec_path: str) -> np.ndarray:
    """The array a filter tests; a dataset without it, or a gripper dim it lacks, is a spec error."""
    key = "action" if f.type == "noop" else f.key
    values = action if key == "action" else state
    if values.shape[1] == 0:
        raise SpecError(spec_path, f.line, "filters", f"{f.label()}: dataset {dataset!r} has no {key}")
    if f.type == "noop" and f.gripper_dim is not None and not -values.shape[1] <= f.gripper_dim < values.shape[1]:
        raise SpecError(spec_path, f.line, "filters", f"{f.label()}: gripper_dim {f.gripper_dim} is outside "
                        f"the {values.shape[1]}-d action of dataset {dataset!r}")
    return values


def apply_filters(filters: tuple[FrameFilter, ...], episodes: np.ndarray, state: np.ndarray, action: np.ndarray,
                  dataset: str, spec_path: str) -> FilterResult:
    """Run a dataset's filters over its cached arrays (`episodes` [E, 2]: first row, length)."""
    frames = int(episodes[:, 1].sum())
    keep = np.ones(frames, bool)
    removed = []
    for f in filters:
        if f.type == "list":
            marked = _read_list(f, episodes, spec_path)
            flagged = marked if f.action == "drop" else ~marked
        else:
            values = _values(f, state, action, dataset, spec_path)
            flagged = np.zeros(frames, bool)
            for first, length in episodes:
                sl = slice(int(first), int(first + length))
                if f.type == "idle":
                    flagged[sl] = idle_mask(np.asarray(values[sl], np.float64), f.threshold, f.window)
                else:
                    flagged[sl] = noop_mask(values[sl], f.threshold, f.gripper_dim)
        before = int(keep.sum())
        keep &= ~flagged
        removed.append((f.label(), before - int(keep.sum())))
    if not keep.any():
        raise SpecError(spec_path, filters[-1].line if filters else None, "filters",
                        f"the filters remove every one of dataset {dataset!r}'s {frames} frames "
                        f"({', '.join(f'{label}: {n}' for label, n in removed)})")
    return FilterResult(np.nonzero(keep)[0].astype(np.int64), frames, tuple(removed))


def filter_mixture(mixture) -> list[FilterResult | None]:
    """Per present dataset of a `BoundMixture`, what its filters keep (None: no filters), from its
    sampling cache's arrays: one pass per stream plan, and a stale cache is refused as always."""
    from lola_data.cache import SampleCache

    out: list[FilterResult | None] = []
    for m in mixture.present:
        filters = mixture.spec.filters_for(m.entry)
        if not filters:
            out.append(None)
            continue
        cache = SampleCache(mixture.store / m.store_name)
        for e in range(len(cache.episodes)):  # the filters read every row: each against its CRC first
            cache.verify_episode(e)
        out.append(apply_filters(filters, np.asarray(cache.episodes), cache.state, cache.action, m.entry.name,
                                 mixture.spec.path))
        cache.close()
    return out


def render_filters(filtered: dict[str, dict]) -> str:
    """The table `mix` prints: per filtered dataset, anchors kept and what each filter removed."""
    if not filtered:
        return ""
    lines = [f"{'frame filters':<34} {'anchors':>8} {'kept':>8}  removed"]
    for name, f in filtered.items():
        removed = ", ".join(f"{r['filter']}: {r['frames']}" for r in f["removed"])
        lines.append(f"{name:<34} {f['anchors']:>8d} {f['kept']:>8d}  {removed}")
    return "\n".join(lines)
