"""The LeRobot 0.6.1 peer of `lola-data bench`, run with the compatibility venv's python:

    python lerobot_peer.py CONFIG.json OUT.json [SAMPLES.npz]

CONFIG (written by lola_data/stream/peer_config.py from our stream's own plan) fixes the
sample: the current-view feature of each slot (null: a zero image), the history feature and
the seconds of its frames relative to t (the ones our stream uses), the action horizon,
widths, sizes and normalization. The peer builds that sample through
`LeRobotDataset(..., delta_timestamps)` and torch, the way a LeRobot user would: history
resized to the history size, views to the image size, state and actions normalized from
meta/stats.json and padded. Timing mirrors ours: `warmup` anchors, then `anchors` timed,
`repeats` times; with `cold` "start" the dataset's files are evicted from the page cache
before each run, with "every_batch" before every `batch` samples too (clock paused).
Only numpy, torch and lerobot are imported (this file runs outside our package). With
SAMPLES.npz it also saves every sample, which the compatibility suite compares with ours.
"""

import json
import os
import sys
import time
from pathlib import Path

T_START = time.perf_counter()

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

T_IMPORTED = time.perf_counter()
cfg, out = json.loads(Path(sys.argv[1]).read_text()), sys.argv[2]
dump = sys.argv[3] if len(sys.argv) > 3 else None
torch.set_num_threads(1)  # one core per loader process, as ours
root = cfg["root"]
fps = json.loads((Path(root) / "meta" / "info.json").read_text())["fps"]
delta = {cfg["history_key"]: cfg["history_dt"], "action": [k / fps for k in range(cfg["horizon"])]}
ds = LeRobotDataset("local/bench", root=root, video_backend="pyav", delta_timestamps=delta)
T_OPEN = time.perf_counter()
stats = ds.meta.stats


def normalizer(key):
    s = stats[key]
    if cfg["normalization"] == "q01_q99":
        lo, hi = torch.as_tensor(s["q01"]).float(), torch.as_tensor(s["q99"]).float()
        offset, scale = (lo + hi) / 2, (hi - lo) / 2
    else:
        offset, scale = torch.as_tensor(s["mean"]).float(), torch.as_tensor(s["std"]).float()
    return offset, torch.where(scale.abs() < 1e-6, torch.ones_like(scale), scale)


NORM = {k: normalizer(k) for k in ("observation.state", "action")}


def norm(x, key, width):
    offset, scale = NORM[key]
    return F.pad((x - offset) / scale, (0, width - x.shape[-1]))


def resize(frames, size):
    if frames.shape[-2:] == (size, size):
        return frames
    return F.interpolate(frames, size=(size, size), mode="area" if frames.shape[-1] > size else "bilinear")


def sample(i):
    item = ds[i]
    size = cfg["image_size"]
    hist = (resize(item[cfg["history_key"]], cfg["history_size"]) * 255).to(torch.uint8)
    views = []
    for key in cfg["views"]:
        if key is None:
            views.append(torch.zeros(3, size, size, dtype=torch.uint8))
            continue
        img = item[key][-1] if key == cfg["history_key"] else item[key]
        views.append((resize(img[None], size)[0] * 255).to(torch.uint8))
    return {"history": hist, "history_mask": ~item[f"{cfg['history_key']}_is_pad"], "images": torch.stack(views),
            "state": norm(item["observation.state"], "observation.state", cfg["state_width"]),
            "actions": norm(item["action"], "action", cfg["action_width"]), "action_mask": ~item["action_is_pad"],
            "instruction": item["task"]}


def evict():
    for p in Path(root).rglob("*"):
        if p.is_file():
            fd = os.open(p, os.O_RDONLY)
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
            os.close(fd)


T_FIRST = None  # when the first batch of the first warm-up was complete


def run(anchors, kept=None):
    """(wall, CPU) seconds to build every sample of `anchors` (eviction outside both clocks)."""
    global T_FIRST
    seconds = cpu = 0.0
    for start in range(0, len(anchors), cfg["batch"]):
        if cfg["cold"] == "every_batch":
            evict()
        t, c = time.perf_counter(), time.process_time()
        for i in anchors[start:start + cfg["batch"]]:
            s = sample(i)
            if kept is not None:
                kept.append(s)
        seconds, cpu = seconds + time.perf_counter() - t, cpu + time.process_time() - c
        T_FIRST = T_FIRST or time.perf_counter()
    return seconds, cpu


runs, kept = [], [] if dump else None
for r in range(cfg["repeats"]):
    if cfg["cold"] != "none":
        evict()
    run(cfg["warmup"])
    runs.append(run(cfg["anchors"], kept if r == 0 else None))
if dump:
    np.savez(dump, **{k: np.stack([np.asarray(x[k]) for x in kept]) for k in kept[0] if k != "instruction"},
             instruction=np.array([x["instruction"] for x in kept]))
n = len(cfg["anchors"])
rates = sorted(n / wall for wall, _ in runs)
cpu_ms = sorted(1000 * cpu / n for _, cpu in runs)
json.dump({"samples": n, "runs": [round(x, 2) for x in rates], "sps": rates[len(rates) // 2],
           "cpu_ms_per_sample": cpu_ms[len(cpu_ms) // 2],
           "import_seconds": T_IMPORTED - T_START, "open_seconds": T_OPEN - T_IMPORTED,
           "first_batch_seconds": T_FIRST - T_OPEN, "lerobot": "0.6.1"}, open(out, "w"))
