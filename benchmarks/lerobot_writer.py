"""LeRobot 0.6.1's own writer on the benchmark frames (run in the LeRobot venv).

    python lerobot_writer.py OUT_DIR EPISODES LENGTH [streaming]

Prints one JSON line: frames, seconds spent in create/add_frame/save_episode/finalize.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from frames import CAMERAS, episode_frames, episode_vectors  # noqa: E402


def main(out: str, episodes: int, length: int, streaming: bool) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(out)
    shutil.rmtree(root, ignore_errors=True)
    features = {"observation.state": {"dtype": "float32", "shape": (8,), "names": None},
                "action": {"dtype": "float32", "shape": (7,), "names": None}}
    for cam in CAMERAS:
        features[f"observation.images.{cam}"] = {"dtype": "video", "shape": (224, 224, 3),
                                                 "names": ["height", "width", "channels"]}
    spent = 0.0
    t = time.perf_counter()
    ds = LeRobotDataset.create("bench/lerobot", fps=10, features=features, root=root, robot_type="bench",
                               streaming_encoding=streaming)
    spent += time.perf_counter() - t
    for e in range(episodes):
        imgs = episode_frames(e, length)  # generation is not timed
        state, action = episode_vectors(e, length)
        t = time.perf_counter()
        for i in range(length):
            frame = {"observation.state": state[i], "action": action[i], "task": f"task {e % 4}"}
            frame.update({f"observation.images.{c}": imgs[c][i] for c in CAMERAS})
            ds.add_frame(frame)
        ds.save_episode()
        spent += time.perf_counter() - t
    t = time.perf_counter()
    ds.finalize()
    spent += time.perf_counter() - t
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    print(json.dumps({"frames": episodes * length, "seconds": spent, "bytes": size}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), len(sys.argv) > 4 and sys.argv[4] == "streaming")
