"""`lola-data mix --preview PNG`: what the stream feeds the model, at a glance.

The file's suffix picks the format, .png or .jpg/.jpeg; any other suffix is refused before the
run (writing PNG bytes under a .jpg name, as an image library would not, misleads every viewer).

One row per dataset (its first sample in the run): the current view slots, each labelled with
its slot name (a slot the dataset has no camera for is a grey "no camera" tile, as the model
sees zeros there), the history strip (oldest first, each frame labelled with its offset in
seconds from the anchor; frames before the episode start are hatched and marked "pad": the
stream repeats the first frame there and masks it) and the instruction; below, target vs
realized percentage per dataset on a linear axis with the numbers on the bars.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lola_data.store.atomic import atomic_write  # noqa: E402
from lola_data.stream.loader import StreamPlan  # noqa: E402

PREVIEW_FORMATS = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg"}  # suffix -> matplotlib format
_THUMB = 112  # pixels per current view in the sheet
_LABEL = 16  # pixels of the label band above each tile
_GAP = 8
_INK, _PAD_INK, _GREY = (20, 20, 20), (200, 30, 30), 150


def _text(img: np.ndarray, text: str, x: int, y: int, scale: float = 0.4, color=_INK) -> None:
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


def _labelled(tile: np.ndarray, label: str, color=_INK, scale: float = 0.4) -> np.ndarray:
    band = np.full((_LABEL, tile.shape[1], 3), 255, np.uint8)
    _text(band, label, 2, _LABEL - 4, scale, color)
    return np.concatenate([band, tile], axis=0)


def _no_camera(size: int) -> np.ndarray:
    tile = np.full((size, size, 3), _GREY, np.uint8)
    _text(tile, "no camera", 10, size // 2 + 4, 0.45, (255, 255, 255))
    return tile


def _padded(tile: np.ndarray) -> np.ndarray:
    """A frame before the episode start: faded and hatched."""
    out = np.ascontiguousarray(tile * 0.35 + 150, dtype=np.uint8)
    n = out.shape[0]
    for k in range(-n, n, 10):
        cv2.line(out, (k, n), (k + n, 0), _PAD_INK, 1, cv2.LINE_AA)
    return out


def _row_image(batch: dict, slots: list[str]) -> np.ndarray:
    views = batch["images"][0].numpy().transpose(0, 2, 3, 1)[:, ::2, ::2]  # 224 -> 112 by decimation
    present = batch["image_mask"][0].tolist()
    tiles = [_labelled(v if ok else _no_camera(_THUMB), slot) for v, ok, slot in zip(views, present, slots)]
    hist = batch["history"][0].numpy().transpose(0, 2, 3, 1)[:, ::2, ::2]  # 112 -> 56
    mask = batch["history_mask"][0].tolist()
    dt = batch["history_dt"][0].tolist()
    frames = [_labelled(h if ok else _padded(h), f"{t:+.2f}s" if ok else "pad", _INK if ok else _PAD_INK, 0.33)
              for h, ok, t in zip(hist, mask, dt)]
    cols = (len(frames) + 1) // 2
    blank = np.full_like(frames[0], 255)
    frames += [blank] * (2 * cols - len(frames))
    strip = np.concatenate([np.concatenate(frames[r * cols:(r + 1) * cols], axis=1) for r in range(2)], axis=0)
    height = max(t.shape[0] for t in tiles + [strip])
    gap = np.full((height, _GAP, 3), 255, np.uint8)

    def fit(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a, np.full((height - a.shape[0], a.shape[1], 3), 255, np.uint8)], axis=0)

    parts = [p for t in tiles for p in (fit(t), gap)]
    return np.concatenate([*parts, gap, fit(strip)], axis=1)


def _bars(ax, report: dict) -> None:
    names = [d["name"] + ("" if d["present"] else " (missing)") for d in report["datasets"]]
    target = np.array([d["target_fraction"] * 100 for d in report["datasets"]])
    realized = np.array([d["fraction"] * 100 for d in report["datasets"]])
    y = np.arange(len(names))
    ax.barh(y - 0.2, target, 0.4, label="target %", color="#8da0cb")
    ax.barh(y + 0.2, realized, 0.4, label="realized %", color="#fc8d62")
    for k in (k for k, d in enumerate(report["datasets"]) if d["present"]):
        ax.text(target[k], y[k] - 0.2, f" {target[k]:.2f}", va="center", fontsize=6)
        ax.text(realized[k], y[k] + 0.2, f" {realized[k]:.2f}", va="center", fontsize=6)
    ax.set_yticks(y, names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, max(float(target.max(initial=0)), float(realized.max(initial=0)), 1.0) * 1.15)
    ax.set_xlabel("% of samples")
    ax.legend(loc="lower right", fontsize=8)
    dev = report["max_running_deviation"]
    shown = "n/a (less than one batch)" if dev is None else f"{dev:.2f} samples"
    ax.set_title(f"{report['samples']} samples, batch {report['batch_size']}, seed {report['seed']}: "
                 f"max running deviation {shown}", fontsize=9, loc="left")


def _fill_line(report: dict, k: int, plan: StreamPlan) -> str:
    """The dataset's fill audit in one line, so the picture shows what was padded over the whole run."""
    fill = {r["dataset"]: r for r in report.get("fill") or []}.get(plan.mixture.present[k].entry.name)
    if fill is None:
        return ""
    views = " ".join(f"{slot} {share:.0%}" for slot, share in fill["views_filled"].items())
    return (f"\nfill over {fill['samples']} samples: {views}; history {fill['history_real_fraction']:.0%} real, "
            f"{fill['history_distinct_mean']:.1f} distinct frames; NaN/inf masked {fill['non_finite']}; "
            f"empty instructions {fill['empty_instructions']}")


def write_preview(path: Path, plan: StreamPlan, first_seen: dict[int, int], report: dict) -> Path:
    from lola_data.mixture.schedule import Rows

    present = plan.mixture.present
    sample = plan.spec.sample
    shown = sorted(first_seen)
    bars_h = 0.28 * len(report["datasets"]) + 0.6
    fig = plt.figure(figsize=(14, 1.6 * len(shown) + bars_h + 0.9))
    grid = fig.add_gridspec(len(shown) + 1, 1, height_ratios=[1.6] * len(shown) + [bars_h])
    for r, k in enumerate(shown):
        d, e, f = plan.schedule.sample(first_seen[k])
        batch = plan.assembler.batch(Rows(np.array([first_seen[k]]), np.array([d]), np.array([e]), np.array([f])))
        ax = fig.add_subplot(grid[r])
        ax.imshow(_row_image(batch, list(sample.views)))
        ax.set_axis_off()
        kept = report.get("filters", {}).get(present[k].entry.name)
        filtered = f"  (anchors kept {kept['kept']} of {kept['anchors']}: " + ", ".join(
            f"{r['filter']} -{r['frames']}" for r in kept["removed"]) + ")" if kept else ""
        ax.set_title(f"{present[k].entry.name}  ep {e} frame {f}  \"{batch['instruction'][0]}\"{filtered}"
                     f"{_fill_line(report, k, plan)}",
                     loc="left", fontsize=9)
    _bars(fig.add_subplot(grid[-1]), report)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))
    fig.suptitle(f"per dataset: the current view slots, then the history of {sample.history_view} oldest first, "
                 f"labelled in seconds from the anchor frame; hatched \"pad\" = before the episode start "
                 f"(first frame repeated, masked)", x=0.01, ha="left", fontsize=9)
    encoded = io.BytesIO()
    fig.savefig(encoded, dpi=80, format=PREVIEW_FORMATS[Path(path).suffix.lower()])
    plt.close(fig)
    atomic_write(Path(path), encoded.getvalue())
    return Path(path)
