"""Runs inside the LeRobot 0.6.1 virtual environment (Python 3.12); imports nothing of ours.

    python lerobot_resize.py ROOT OUT.npz SIZES_JSON EPISODES_JSON

Every frame of the given episodes, every camera, as LeRobotDataset returns it (its default video backend: torchcodec
where it loads, else PyAV), resized to each square size the way LeRobot's diffusion policy
resizes its inputs (`torchvision.transforms.Resize`: bilinear, antialiased, on the float
[0, 1] tensor), then rounded to uint8, channel-first: OUT holds `<camera>/<size>` [F, 3, S, S],
`index` [F] (each frame's global index) and `backend`, the video backend that ran.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import torch
import torchvision


def main(root: str, out: str, sizes: str, episodes: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.video_utils import get_safe_default_video_backend

    backend = get_safe_default_video_backend()  # what LeRobotDataset picks when given none
    ds = LeRobotDataset("local/psnr", root=root, episodes=json.loads(episodes), video_backend=backend)
    resize = {s: torchvision.transforms.Resize((s, s)) for s in json.loads(sizes)}
    frames: dict[str, list[np.ndarray]] = {}
    index = []
    for i in range(len(ds)):
        item = ds[i]
        index.append(int(item["index"]))
        for key in ds.meta.video_keys:
            for s, fn in resize.items():
                img = torch.clamp(fn(item[key]), 0, 1)
                frames.setdefault(f"{key}/{s}", []).append(torch.round(img * 255).to(torch.uint8).numpy())
    np.savez(out, backend=np.array(backend), index=np.array(index), **{k: np.stack(v) for k, v in frames.items()})


if __name__ == "__main__":
    main(*sys.argv[1:5])
