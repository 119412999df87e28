"""The LeRobot 0.6.1 peer of `lola-data bench`, run with the compatibility venv's python:

    python lerobot_peer.py DATASET_ROOT '[anchor frame rows]' OUT.json [SAMPLES.npz]

Builds the same LoLA sample as our stream, through `LeRobotDataset(..., delta_timestamps)`:
25 primary frames 0.1 s apart ending at t (resized to 112), the 3 current views at 224, the
state, and 16 future actions, normalized with the dataset's mean/std and padded to 32.
Only numpy, torch and lerobot are imported (this file runs outside our package). With
SAMPLES.npz it also saves every sample, which the compatibility suite compares with ours.
"""

import json
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from lerobot.datasets.lerobot_dataset import LeRobotDataset

root, anchors, out = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
dump = sys.argv[4] if len(sys.argv) > 4 else None
ds0 = LeRobotDataset("local/bench", root=root, video_backend="pyav")
fps = ds0.fps
history = [-(24 - n) * 0.1 for n in range(25)]
delta = {"observation.images.primary": history, "action": [k / fps for k in range(16)]}  # the rest: frame t
ds = LeRobotDataset("local/bench", root=root, video_backend="pyav", delta_timestamps=delta)
stats = ds.meta.stats


def norm(x, key, width):
    m, s = torch.as_tensor(stats[key]["mean"]).float(), torch.as_tensor(stats[key]["std"]).float()
    y = (x - m) / torch.where(s < 1e-6, torch.ones_like(s), s)
    return F.pad(y, (0, width - y.shape[-1]))


def sample(i):
    item = ds[i]
    hist = (F.interpolate(item["observation.images.primary"], size=(112, 112), mode="area") * 255).to(torch.uint8)
    current = [item["observation.images.primary"][-1], item["observation.images.secondary"],
               item["observation.images.wrist"]]
    views = torch.stack(current)
    if views.shape[-2:] != (224, 224):  # our stream's `stretch` resize; a no-op on the 224x224 bench store
        views = F.interpolate(views, size=(224, 224), mode="bilinear" if views.shape[-1] < 224 else "area")
    views = (views * 255).to(torch.uint8)
    return {"history": hist, "history_mask": ~item["observation.images.primary_is_pad"], "images": views,
            "state": norm(item["observation.state"], "observation.state", 32),
            "actions": norm(item["action"], "action", 32), "action_mask": ~item["action_is_pad"],
            "instruction": item["task"]}


for i in anchors[:3]:
    sample(i)  # warm-up: decoder creation
t = time.perf_counter()
kept = []
for i in anchors:
    s = sample(i)
    if dump:
        kept.append(s)
elapsed = time.perf_counter() - t
if dump:
    np.savez(dump, **{k: np.stack([np.asarray(x[k]) for x in kept]) for k in kept[0] if k != "instruction"},
             instruction=np.array([x["instruction"] for x in kept]))
assert s["history"].shape == (25, 3, 112, 112) and s["images"].shape == (3, 3, 224, 224)
json.dump({"samples": len(anchors), "seconds": elapsed, "sps": len(anchors) / elapsed, "lerobot": "0.6.1"},
          open(out, "w"))
