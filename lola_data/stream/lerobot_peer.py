"""The LeRobot 0.6.1 peer of `lola-data bench`, run with the compatibility venv's python:

    python lerobot_peer.py CONFIG.json OUT.json [SAMPLES.npz]

CONFIG (written by lola_data/stream/peer_config.py from our stream's own plan) fixes the
sample: the current-view feature of each slot (null: a zero image), the history feature and
the seconds of its frames relative to t (the ones our stream uses), the action horizon,
widths, sizes and normalization. The peer builds that sample through
`LeRobotDataset(..., delta_timestamps)` and torch, the way a LeRobot user would: history
resized to the history size, views to the image size, state and actions normalized from
meta/stats.json and padded.

It runs the way a LeRobot user runs it: with LeRobot's own default video backend unless
CONFIG names one (`video_backend`), and reports the backend LeRobot resolved
(`LeRobotDataset.video_backend`, what its `__getitem__` hands to the decoder). `workers` 0
builds the samples in this process's loop; N > 0 through a `torch.utils.data.DataLoader`
with N workers over the same anchors, each batch collated as `DataLoader` does.

Timing mirrors ours: `warmup` anchors, then `anchors` timed, `repeats` times; with `cold`
"start" the dataset's files are evicted from the page cache before each run, with
"every_batch" before every `batch` samples too (clock paused, in-process only). With no
warm-up and one repeat the process does nothing but import, open and build the anchors, so
timing it from outside is LeRobot's whole process. Only numpy, torch and lerobot are
imported (this file runs outside our package). With SAMPLES.npz it also saves every sample,
which the compatibility suite compares with ours.
"""

import json
import os
import resource
import sys
import time
from importlib import metadata
from pathlib import Path

T_START = time.perf_counter()

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

T_IMPORTED = time.perf_counter()
cfg, out = json.loads(Path(sys.argv[1]).read_text()), sys.argv[2]
dump = sys.argv[3] if len(sys.argv) > 3 else None
WORKERS, BATCH = cfg.get("workers", 0), cfg["batch"]
if dump and WORKERS:
    sys.exit("lerobot_peer: SAMPLES.npz is written by the in-process loop only (workers 0)")
if cfg["cold"] == "every_batch" and WORKERS:
    sys.exit("lerobot_peer: cold every_batch needs the in-process loop (workers read ahead)")
if WORKERS and len(cfg["warmup"]) % BATCH:
    sys.exit("lerobot_peer: with workers the warm-up must be whole batches (one loader delivers both)")
torch.set_num_threads(1)  # one core per loader process, as ours (DataLoader workers get 1 anyway)
root = cfg["root"]
fps = json.loads((Path(root) / "meta" / "info.json").read_text())["fps"]
delta = {cfg["history_key"]: cfg["history_dt"], "action": [k / fps for k in range(cfg["horizon"])]}
ds = LeRobotDataset("local/bench", root=root, video_backend=cfg.get("video_backend"), delta_timestamps=delta)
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
            "instruction": item["task"], "process": os.getpid()}


class Samples(torch.utils.data.Dataset):
    """The same samples for a DataLoader: built in its workers, as a LeRobot training script does."""

    def __len__(self):
        return len(ds)

    def __getitem__(self, i):
        return sample(i)


def evict():
    for p in Path(root).rglob("*"):
        if p.is_file():
            fd = os.open(p, os.O_RDONLY)
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
            os.close(fd)


def cpu_seconds():
    """This process and its children that have exited (DataLoader workers, once joined), as ours counts."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def batches(warm, timed):
    """The warm-up's batches and then the timed ones: built in this loop, or delivered by one
    DataLoader's workers (one loader for both, so that its workers are warm when the clock starts)."""
    if not WORKERS:
        for part in (warm, timed):
            for start in range(0, len(part), BATCH):
                yield [sample(i) for i in part[start:start + BATCH]]
        return
    yield from torch.utils.data.DataLoader(Samples(), batch_size=BATCH, sampler=warm + timed, num_workers=WORKERS)


T_FIRST = None  # when the first batch of the first run was complete
PROCESSES = set()  # the processes that built samples: this one, or the DataLoader's workers


def processes(batch):
    return [x["process"] for x in batch] if isinstance(batch, list) else batch["process"].tolist()


def run(kept=None):
    """(wall seconds over the timed anchors, CPU seconds over the whole run); eviction outside both clocks."""
    global T_FIRST
    warm, timed = cfg["warmup"], cfg["anchors"]
    cpu = cpu_seconds()
    it = batches(warm, timed)
    for _ in range(-(-len(warm) // BATCH)):
        next(it)
        T_FIRST = T_FIRST or time.perf_counter()
    seconds = 0.0
    for _ in range(-(-len(timed) // BATCH)):
        if cfg["cold"] == "every_batch":
            evict()
        t = time.perf_counter()
        batch = next(it)
        seconds += time.perf_counter() - t
        PROCESSES.update(processes(batch))
        T_FIRST = T_FIRST or time.perf_counter()
        if kept is not None:
            kept += batch
    assert next(it, None) is None  # the loader ends, so its workers are joined and their CPU time counted
    return seconds, cpu_seconds() - cpu


def resolved_backend():
    """The backend LeRobot's reader hands to `decode_video_frames` (0.6.1 keeps it private)."""
    return getattr(ds.reader, "_video_backend", None) or ds._video_backend


def version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


runs, kept = [], [] if dump else None
for r in range(cfg["repeats"]):
    if cfg["cold"] != "none":
        evict()
    runs.append(run(kept if r == 0 else None))
if dump:
    np.savez(dump, **{k: np.stack([np.asarray(x[k]) for x in kept]) for k in kept[0]
                   if k not in ("instruction", "process")},
             instruction=np.array([x["instruction"] for x in kept]))
n, total = len(cfg["anchors"]), len(cfg["warmup"]) + len(cfg["anchors"])
rates = sorted(n / wall for wall, _ in runs)
cpu_ms = sorted(1000 * cpu / total for _, cpu in runs)
json.dump({"samples": n, "runs": [round(x, 2) for x in rates], "sps": rates[len(rates) // 2],
           "seconds": [round(wall, 3) for wall, _ in runs], "cpu_ms_per_sample": cpu_ms[len(cpu_ms) // 2],
           "import_seconds": T_IMPORTED - T_START, "open_seconds": T_OPEN - T_IMPORTED,
           "first_batch_seconds": T_FIRST - T_OPEN, "workers": WORKERS,
           "sample_processes": len(PROCESSES), "built_in_this_process": os.getpid() in PROCESSES,
           "video_backend": resolved_backend(), "video_backend_asked": cfg.get("video_backend"),
           "versions": {k: version(k) for k in ("lerobot", "torch", "torchcodec", "av")}}, open(out, "w"))
