"""Our sampling cache's frames against LeRobot 0.6.1's own decode + resize of the same store.

The cache renders each camera once: current views as 224x224 JPEG (quality 90), history frames
as 112x112 raw uint8, resized with OpenCV (INTER_AREA down, INTER_LINEAR up). LeRobot's side
decodes with its default backend and resizes with torchvision (`tests/compat/lerobot_resize.py`).
Two encoders of one decoded frame are never bit-equal, so the check is a PSNR floor per size,
which every frame of the episodes compared must reach:

  FLOOR_DB = {224: 40.0, 112: 48.0}

chosen from what was measured (LeRobot's default backend here: torchcodec), worst frame / median:

  real Bridge sample (64x64, resized up)   224 JPEG: 42.5 / 42.8-43.5 dB   112 raw: 57.0 / 57.1 dB
  generated 240x320 camera (resized down)  224 JPEG: 43.2 / 44.0 dB        112 raw: 51.9 / 54.3 dB

The same comparison off by one frame has a median of 25.7-28.2 dB (Bridge) and 34.7-35.3 dB
(generated, slower motion), with the colour order reversed at best 14-21 dB; both are asserted
to fall below the floor, so it tells them apart on this content. A cache built from the next
frame, or with BGR for RGB (cache/build.py broken on purpose), fails this test.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from converters.oxe.convert import OxeOptions, run_oxe
from lola_data import synthetic
from lola_data.cache import build_store_cache
from lola_data.cache.read import SampleCache
from lola_data.store import DatasetSchema, DatasetWriter, episode_key
from oxe_helpers import BRIDGE

FLOOR_DB = {224: 40.0, 112: 48.0}  # current views (JPEG q90), history frames (raw)
SIZES = (224, 112)  # the cache's defaults: current views, history frames
SIDE = Path(__file__).with_name("lerobot_resize.py")


def _psnr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-frame PSNR (dB) of uint8 [F, 3, S, S] stacks."""
    mse = ((a.astype(np.float64) - b.astype(np.float64)) ** 2).reshape(len(a), -1).mean(1)
    return 10 * np.log10(255.0 ** 2 / np.maximum(mse, 1e-10))


def _generated(store: Path) -> None:
    spec = synthetic.SyntheticSpec(cameras=("primary",), height=240, width=320)
    with DatasetWriter(store, "generated", DatasetSchema(fps=10, features=spec.features(), robot_type="synthetic")) as w:
        for e in range(2):
            cols, task = synthetic.episode(spec, 5, e, 24)
            w.add_episode(episode_key(e), cols, task)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("psnr") / "store"
    run_oxe(BRIDGE, root, OxeOptions(progress=False, cache=False))
    _generated(root)
    build_store_cache(root, progress=False)
    return root


def _theirs(root: Path, out: Path, episodes: list[int]) -> dict:
    python = os.environ.get("LEROBOT_PYTHON")
    if not python:
        pytest.fail("LEROBOT_PYTHON is not set to the LeRobot 0.6.1 venv's python: run `make compat`")
    proc = subprocess.run([python, str(SIDE), str(root), str(out), json.dumps(list(SIZES)), json.dumps(episodes)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def _ours(root: Path, camera: str, size: int, rows: np.ndarray) -> np.ndarray:
    cache = SampleCache(root)
    out = np.empty((len(rows), 3, size, size), np.uint8)
    cache.frames(camera, size, rows, out)
    cache.close()
    return out


@pytest.mark.parametrize("name, episodes", [("bridge_dataset", [0, 3]), ("generated", [0, 1])])
def test_cached_frames_match_lerobots_decode_and_resize_within_the_psnr_floor(store, tmp_path, name, episodes):
    root = store / name
    theirs = _theirs(root, tmp_path / "lerobot.npz", episodes)
    rows = theirs["index"]
    cameras = sorted({k.split("/")[0] for k in theirs if "/" in k})
    assert cameras and str(theirs["backend"]) in ("torchcodec", "pyav")
    for key in cameras:
        camera = key.removeprefix("observation.images.")
        for size in SIZES:
            want = theirs[f"{key}/{size}"]
            got = _ours(root, camera, size, rows)
            db = _psnr(got, want)
            shifted = _psnr(got[1:], want[:-1])  # the frame before: what an off-by-one build would hold
            swapped = _psnr(got[:, ::-1], want)  # BGR for RGB
            print(f"{name} {camera} {size} ({theirs['backend']}): worst {db.min():.1f} dB, median {np.median(db):.1f}; "
                  f"off by one: median {np.median(shifted):.1f}, best {shifted.max():.1f}; "
                  f"colour order reversed: best {swapped.max():.1f}")
            assert db.min() >= FLOOR_DB[size], (name, camera, size, float(db.min()), int(rows[db.argmin()]))
            assert np.median(shifted) < FLOOR_DB[size] and swapped.max() < FLOOR_DB[size], (name, camera, size)
