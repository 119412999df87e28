"""`lola-data mix --preview PNG`: what the stream feeds the model, at a glance.

One row per dataset (its first sample in the run): the current view slots, the history
strip (oldest left; masked frames greyed) and the instruction; below, target vs realized
fraction per dataset on a log scale, so a 0.05% dataset is as visible as a 14% one.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lola_data.store.atomic import atomic_write  # noqa: E402
from lola_data.stream.loader import StreamPlan  # noqa: E402

_THUMB = 112  # pixels per current view in the sheet


def _row_image(batch: dict) -> np.ndarray:
    views = batch["images"][0].numpy().transpose(0, 2, 3, 1)[:, ::2, ::2]  # 224 -> 112 by decimation
    hist = batch["history"][0].numpy().transpose(0, 2, 3, 1)[:, ::2, ::2]  # 112 -> 56
    mask = batch["history_mask"][0].numpy()
    hist = np.where(mask[:, None, None, None], hist, (hist * 0.3 + 90).astype(np.uint8))
    cols = (len(hist) + 1) // 2
    pad = np.zeros((cols * 2 - len(hist), *hist.shape[1:]), np.uint8)
    strip = np.concatenate([hist, pad]).reshape(2, cols, *hist.shape[1:])
    strip = np.concatenate([np.concatenate(list(r), axis=1) for r in strip], axis=0)  # [112, cols*56, 3]
    gap = np.full((_THUMB, 8, 3), 255, np.uint8)
    return np.concatenate([*[np.concatenate([v, gap], axis=1) for v in views], strip], axis=1)


def write_preview(path: Path, plan: StreamPlan, first_seen: dict[int, int], report: dict) -> Path:
    from lola_data.mixture.schedule import Rows

    present = plan.mixture.present
    shown = sorted(first_seen)
    fig_h = 1.25 * len(shown) + 0.28 * len(report["datasets"]) + 1.5
    fig = plt.figure(figsize=(14, fig_h))
    grid = fig.add_gridspec(len(shown) + 1, 1, height_ratios=[1.25] * len(shown) + [0.28 * len(report["datasets"]) + 0.6])
    for r, k in enumerate(shown):
        d, e, f = plan.schedule.sample(first_seen[k])
        batch = plan.assembler.batch(Rows(np.array([first_seen[k]]), np.array([d]), np.array([e]), np.array([f])))
        ax = fig.add_subplot(grid[r])
        ax.imshow(_row_image(batch))
        ax.set_axis_off()
        slots = ", ".join(s for s, ok in zip(plan.spec.sample.views, batch["image_mask"][0].tolist()) if ok)
        kept = report.get("filters", {}).get(present[k].entry.name)
        filtered = f"  (anchors kept {kept['kept']} of {kept['anchors']}: " + ", ".join(
            f"{r['filter']} -{r['frames']}" for r in kept["removed"]) + ")" if kept else ""
        ax.set_title(f"{present[k].entry.name}  ep {e} frame {f}  [{slots}]  \"{batch['instruction'][0]}\"{filtered}",
                     loc="left", fontsize=9)
    ax = fig.add_subplot(grid[-1])
    names = [d["name"] for d in report["datasets"]]
    y = np.arange(len(names))
    ax.barh(y - 0.2, [d["target_fraction"] * 100 for d in report["datasets"]], 0.4, label="target", color="#8da0cb")
    ax.barh(y + 0.2, [d["fraction"] * 100 for d in report["datasets"]], 0.4, label="realized", color="#fc8d62")
    ax.set_yticks(y, names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("% of samples (log scale)")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{report['samples']} samples, batch {report['batch_size']}, seed {report['seed']}: "
                 f"max running deviation {report['max_running_deviation']:.2f} samples", fontsize=9, loc="left")
    fig.tight_layout()
    tmp = Path(path).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    atomic_write(Path(path), tmp.read_bytes())
    tmp.unlink()
    return Path(path)
