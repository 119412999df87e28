"""The samples a report shows: per dataset, its first few samples of the run, assembled by the
stream's own assembler (the bytes training got), as small pictures and an action plot.

The picks come from the schedule of the steps the run covered, in stream order, so the report
shows samples the run really produced, whatever the worker count. Pictures are thumbnails
(JPEG, views and history frames halved by decimation, which is said on the page): the page
must stay small enough to open, and full-size pixels are what `view --spec` records.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import cv2
import numpy as np

from lola_data.mixture.schedule import Rows
from lola_data.stream.loader import StreamPlan

JPEG_QUALITY = 85
_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf")


@dataclass
class Shown:
    """One sample as the report shows it."""

    dataset: str
    episode: int
    frame: int
    global_index: int
    instruction: str
    views: list[tuple[str, str | None]]  # (slot, data URI or None where the slot is masked)
    history: list[tuple[float, bool, str]]  # (offset s, real frame, data URI), oldest first
    actions_svg: str


def data_uri(chw: np.ndarray) -> str:
    """A channel-first RGB frame, halved, as an inline JPEG."""
    hwc = cv2.merge([chw[0, ::2, ::2], chw[1, ::2, ::2], chw[2, ::2, ::2]])
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(hwc, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def first_samples(plan: StreamPlan, report: dict, per_dataset: int) -> dict[int, list[tuple[int, int, int, int]]]:
    """present-dataset position -> its first `per_dataset` samples of the run (global, dataset, episode, frame)."""
    per_step = plan.per_rank(report["world_size"])
    wanted = len(plan.mixture.present)
    picks: dict[int, list] = {}
    left = report["samples"]
    for step in range(report["start_step"], report["start_step"] + report["steps"]):
        rows = plan.schedule.rows(step, report["rank"], report["world_size"])
        for b in range(min(per_step, left)):
            d = int(rows.dataset[b])
            if len(picks.setdefault(d, [])) < per_dataset:
                picks[d].append((int(rows.global_index[b]), d, int(rows.episode[b]), int(rows.frame[b])))
        left -= per_step
        if left <= 0 or (len(picks) == wanted and all(len(p) == per_dataset for p in picks.values())):
            break
    return picks


def _actions_svg(actions: np.ndarray, mask: np.ndarray, width: int = 260, height: int = 120) -> str:
    """The normalized action chunk: one line per real dimension over the chunk's steps; steps past
    the episode end (masked) are left out and a dashed line marks where the real chunk ends."""
    steps = mask.any(1)
    dims = np.nonzero(mask.any(0))[0]
    real = actions[steps][:, dims] if dims.size else np.zeros((0, 0))
    lo, hi = (float(real.min()), float(real.max())) if real.size else (-1.0, 1.0)
    if hi - lo < 1e-6:
        lo, hi = lo - 1, hi + 1
    h = actions.shape[0]
    x = np.linspace(6, width - 6, h)

    def y(v: np.ndarray) -> np.ndarray:
        return height - 14 - (v - lo) / (hi - lo) * (height - 24)

    parts = [f'<svg class="actions" width="{width}" height="{height}" viewBox="0 0 {width} {height}" '
             f'xmlns="http://www.w3.org/2000/svg" role="img" aria-label="normalized action chunk">',
             f'<rect width="{width}" height="{height}" fill="#fafafa" stroke="#ddd"/>']
    n_real = int(steps.sum())
    for k, d in enumerate(dims):
        pts = " ".join(f"{x[t]:.1f},{yy:.1f}" for t, yy in zip(np.nonzero(mask[:, d])[0], y(actions[mask[:, d], d])))
        parts.append(f'<polyline fill="none" stroke="{_COLORS[k % len(_COLORS)]}" stroke-width="1.2" points="{pts}"/>')
    if n_real < h:
        xe = (x[n_real - 1] + x[n_real]) / 2 if n_real else x[0]
        parts.append(f'<line x1="{xe:.1f}" y1="4" x2="{xe:.1f}" y2="{height - 12}" stroke="#c00" '
                     f'stroke-dasharray="3,3"/><text x="{xe - 3:.1f}" y="12" font-size="9" fill="#c00" '
                     f'text-anchor="end">episode end'
                     f'</text>')
    parts.append(f'<text x="4" y="{height - 2}" font-size="9" fill="#555">{len(dims)} dims, {n_real}/{h} real '
                 f'steps, range {lo:.2f}..{hi:.2f}</text></svg>')
    return "".join(parts)


def shown_samples(plan: StreamPlan, report: dict, per_dataset: int) -> dict[str, list[Shown]]:
    """dataset name -> its shown samples, in stream order."""
    picks = first_samples(plan, report, per_dataset)
    present = plan.mixture.present
    out: dict[str, list[Shown]] = {}
    slots = list(plan.spec.sample.views)
    for d in sorted(picks):
        g, ds, ep, fr = (np.array(c) for c in zip(*picks[d]))
        batch = plan.assembler.batch(Rows(g, ds, ep, fr))
        name = present[d].entry.name
        out[name] = []
        for b in range(len(g)):
            images, image_mask = batch["images"][b].numpy(), batch["image_mask"][b].tolist()
            views = [(slot, data_uri(images[v]) if image_mask[v] else None) for v, slot in enumerate(slots)]
            hist = batch["history"][b].numpy()
            history = [(float(dt), bool(ok), data_uri(hist[j])) for j, (dt, ok) in
                       enumerate(zip(batch["history_dt"][b].tolist(), batch["history_mask"][b].tolist()))]
            out[name].append(Shown(name, int(ep[b]), int(fr[b]), int(g[b]), batch["instruction"][b], views, history,
                                   _actions_svg(batch["actions"][b].numpy(), batch["action_mask"][b].numpy())))
    return out
