"""The fill audit: per dataset, how much of each sample the store really filled.

Computed from the batches themselves (masks, indices), so it describes what a model was fed,
not what the assembler meant to do: the fraction of samples with each view slot filled, real
vs padded history frames and how many distinct frames a history holds, real state and action
dimensions, padded action steps, empty instructions, and NaN/inf values masked out. Every mix
report and preview shows it; `train` logs it for its first batches; `mix --strict` makes an
empty slot or a non-finite value an error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lola_data.errors import LolaDataError


@dataclass
class DatasetFill:
    name: str
    slots: tuple[str, ...]
    explicit_empty: tuple[str, ...]  # slots the spec maps to null for this dataset
    samples: int = 0
    view_filled: np.ndarray = field(default=None)  # [V] samples with each slot filled
    history_real: int = 0
    history_total: int = 0
    history_distinct: int = 0  # summed over samples
    state_dims: int = 0
    action_dims: int = 0
    action_steps_real: int = 0
    action_steps_total: int = 0
    empty_instructions: int = 0
    non_finite: int = 0

    def __post_init__(self) -> None:
        if self.view_filled is None:
            self.view_filled = np.zeros(len(self.slots), np.int64)

    def to_json(self) -> dict:
        n = max(self.samples, 1)
        return {"dataset": self.name, "samples": self.samples,
                "views_filled": {s: round(float(c) / n, 4) for s, c in zip(self.slots, self.view_filled)},
                "history_real_fraction": round(self.history_real / max(self.history_total, 1), 4),
                "history_distinct_mean": round(self.history_distinct / n, 2),
                "state_dims": self.state_dims, "action_dims": self.action_dims,
                "action_steps_real_fraction": round(self.action_steps_real / max(self.action_steps_total, 1), 4),
                "empty_instructions": self.empty_instructions, "non_finite": self.non_finite}


class FillAudit:
    def __init__(self, sources: list, slots: tuple[str, ...]):
        """`sources`: the plan's `DatasetSource`s (their spec index, name, view map, history offsets)."""
        self.datasets = {src.index: DatasetFill(src.name, slots, src.explicit_empty) for src in sources}
        self.history_back = {src.index: src.history_back for src in sources}

    def add(self, batch: dict, take: int | None = None) -> None:
        """Count the first `take` samples of a batch (all of them by default)."""
        take = len(batch["instruction"]) if take is None else take
        ds = batch["dataset_index"][:take].numpy()
        image_mask = batch["image_mask"][:take].numpy()
        history_mask = batch["history_mask"][:take].numpy()
        state_mask = batch["state_mask"][:take].numpy()
        action_mask = batch["action_mask"][:take].numpy()
        frames = batch["frame_index"][:take].numpy()
        non_finite = batch["non_finite"][:take].numpy()
        for k in np.unique(ds):
            sel = ds == k
            d = self.datasets[int(k)]
            d.samples += int(sel.sum())
            d.view_filled += image_mask[sel].sum(0)
            d.history_real += int(history_mask[sel].sum())
            d.history_total += int(history_mask[sel].size)
            rows = np.maximum(frames[sel, None] - self.history_back[int(k)][None, :], 0)
            d.history_distinct += int(((np.diff(np.sort(rows, 1), axis=1) != 0).sum(1) + 1).sum())
            d.state_dims = max(d.state_dims, int(state_mask[sel].sum(1).max()))
            steps = action_mask[sel].any(2)
            d.action_dims = max(d.action_dims, int(action_mask[sel].sum(2).max()))
            d.action_steps_real += int(steps.sum())
            d.action_steps_total += int(steps.size)
            d.non_finite += int(non_finite[sel].sum())
            d.empty_instructions += sum(1 for i in np.nonzero(sel)[0] if not batch["instruction"][i].strip())

    def to_json(self) -> list[dict]:
        return [d.to_json() for d in self.datasets.values() if d.samples]

    def problems(self) -> list[str]:
        """What `--strict` refuses: a slot a dataset never filled without the spec saying so, NaN/inf."""
        out = []
        for d in self.datasets.values():
            if not d.samples:
                continue
            empty = [s for s, c in zip(d.slots, d.view_filled) if c == 0 and s not in d.explicit_empty]
            if empty:
                out.append(f"dataset {d.name!r}: view slot(s) {', '.join(empty)} empty in all {d.samples} samples "
                           "(map a camera, or map the slot to null in the spec to declare it empty)")
            if d.non_finite:
                out.append(f"dataset {d.name!r}: {d.non_finite} NaN/inf values in state or actions were masked")
        return out

    def check_strict(self) -> None:
        problems = self.problems()
        if problems:
            raise LolaDataError(f"--strict: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))


def render_audit(rows: list[dict]) -> str:
    if not rows:
        return ""
    slots = list(rows[0]["views_filled"])
    head = f"{'fill audit':<34} " + " ".join(f"{s[:9]:>9}" for s in slots) + \
        f" {'history':>8} {'distinct':>8} {'state':>5} {'action':>6} {'no-text':>7} {'nan':>5}"
    lines = [head]
    for r in rows:
        views = " ".join(f"{r['views_filled'][s]:>9.0%}" for s in slots)
        lines.append(f"{r['dataset']:<34} {views} {r['history_real_fraction']:>8.0%} "
                     f"{r['history_distinct_mean']:>8.1f} {r['state_dims']:>5d} {r['action_dims']:>6d} "
                     f"{r['empty_instructions']:>7d} {r['non_finite']:>5d}")
    return "\n".join(lines)
