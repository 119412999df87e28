"""`lola-data demo`: the main job on data the project generates itself.

So far: generate a small multi-camera robot dataset, write it through the store writer (with
small file caps so several data and video files are produced), validate the store and print
its inspect table. Later capabilities (converters, mixture, training) extend this script.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from lola_data import synthetic
from lola_data.store.reader import DatasetReader
from lola_data.store.seal import DatasetSchema
from lola_data.store.summary import render
from lola_data.store.validate import validate_store
from lola_data.store.writer import DatasetWriter, episode_key


def _camera_sheet(root: Path, path: Path, length: int) -> Path:
    """One row per camera: frames of episode 0 decoded from the store's mp4 files."""
    reader = DatasetReader(root)
    picks = np.linspace(0, length - 1, 5).astype(int)
    rows = [np.concatenate(list(reader.video_frames(0, key, picks)), axis=1) for key in reader.features.video_keys]
    cv2.imwrite(str(path), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))
    reader.close()
    return path


def run(out: Path, episodes: int = 12, length: int = 40, seed: int = 0) -> dict:
    if out.exists():
        shutil.rmtree(out)  # the demo always shows a full run from nothing
    store = out / "store"
    reports = out / "reports"
    reports.mkdir(parents=True)
    spec = synthetic.SyntheticSpec()
    schema = DatasetSchema(fps=spec.fps, features=spec.features(), robot_type="synthetic_arm",
                           data_file_mb=0.05, video_file_mb=0.5,
                           source={"converter": "lola_data.synthetic", "dataset": "demo_synthetic",
                                   "action_encoding": "delta EEF xyz + rpy + gripper (1 = open)"})
    print(f"[1/3] writing {episodes} synthetic episodes x {length} frames, cameras {', '.join(spec.cameras)} "
          f"at {spec.width}x{spec.height} -> {store}")
    t0 = time.perf_counter()
    with DatasetWriter(store, "demo_synthetic", schema) as writer:
        for i in tqdm(range(episodes), desc="episodes", unit="ep"):
            columns, task = synthetic.episode(spec, seed, i, length)
            writer.add_episode(episode_key(i), columns, task)
    write_s = time.perf_counter() - t0
    frames = episodes * length
    print(f"      {frames} frames in {write_s:.1f}s ({frames / write_s:.0f} frames/s)")
    print("[2/3] validating the store")
    summary = validate_store(store)
    print(f"      valid: {json.dumps(summary)}")
    print("[3/3] inspect")
    print(render(store))
    sheet = _camera_sheet(store / "demo_synthetic", reports / "cameras.png", length)
    print(f"camera views read back from the store: {sheet}")
    report = {"store": str(store), "write_seconds": round(write_s, 3), "frames": frames, "validate": summary}
    (reports / "demo.json").write_text(json.dumps(report, indent=2))
    print(f"report: {reports / 'demo.json'}")
    return report
