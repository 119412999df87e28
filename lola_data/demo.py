"""`lola-data demo`: the main job on data the project generates itself.

So far: generate three small robot datasets (different camera sets and frame rates) and write
them through the store writer (with small file caps so several data and video files are
produced); generate two small RLDS datasets in the real TFDS on-disk format and convert them
with `convert oxe`; generate a small AgiBot World raw release (two tasks, one episode with a
short action array, one corrupt) and convert it with `convert agibot`; record two scripted Xbox-teleop episodes on
the simulated FR3 to MCAP and convert them with `convert franka`; validate the store, print its inspect table, build the sampling caches,
and mix everything with `mixtures/demo.yaml` exactly as training would (report, index,
preview, browser report; its first samples for Rerun, stream.rrd); train the tiny LoLA on that
stream and draw its loss curve; fine-tune that run on the
Franka data alone (`--init-from`, `mixtures/franka_finetune.yaml`); convert a generated LIBERO
release, mix it with `mixtures/libero.yaml` and its no-op filter (demo_libero.py), and fine-tune
the pretrained run on it too.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from converters.agibot.convert import AgibotOptions, run_agibot
from converters.agibot.raw_writer import EpisodeSpec, write_release
from converters.franka.convert import FrankaOptions, run_franka
from converters.oxe.convert import OxeOptions, run_oxe
from converters.oxe.demo_sources import write_demo_sources
from lola_data import synthetic
from lola_data.cache import build_store_cache
from lola_data.demo_libero import LIBERO_SPEC, run_libero_demo
from lola_data.errors import LolaDataError
from lola_data.store.atomic import remove_tree
from lola_data.store.reader import DatasetReader
from lola_data.store.seal import DatasetSchema
from lola_data.store.summary import render
from lola_data.store.validate import validate_store
from lola_data.store.writer import DatasetWriter, episode_key
from lola_data.stream.run import MixOptions, run_mix
from lola_data.train.config import load_config
from lola_data.train.trainer import train
from teleop.inputs import ScriptedInput
from teleop.recorder import record
from teleop.sim import SimFranka

DEMO_SPEC = Path(__file__).parents[1] / "mixtures" / "demo.yaml"
FINETUNE_SPEC = Path(__file__).parents[1] / "mixtures" / "franka_finetune.yaml"
FINETUNE_STEPS = 6
# two scripted teleop episodes on the simulated FR3 (the Xbox mapping: stick, triggers, A, X)
TELEOP = [("pick up the red block", ["reach the block", "lift it"],
           [{"seconds": 1.2, "left_y": 0.7, "left_x": -0.5}, {"seconds": 0.8, "left_trigger": 1.0},
            {"seconds": 0.15, "buttons": ["a"]}, {"seconds": 0.5}, {"seconds": 0.1, "buttons": ["x"]},
            {"seconds": 1.0, "right_trigger": 1.0}]),
          ("push the green block left", ["approach", "push"],
           [{"seconds": 1.0, "left_y": 0.5, "left_x": 0.6}, {"seconds": 0.6, "left_trigger": 1.0, "buttons": ["lb"]},
            {"seconds": 0.1, "buttons": ["x"]}, {"seconds": 1.4, "left_x": 0.8}, {"seconds": 0.1, "buttons": ["b"]}])]
# two AgiBot tasks: one episode's end-effector commands cover only 12 of its 45 frames, and one
# episode's action array is longer than its frames (corrupt: skipped and reported)
AGIBOT_TASKS = {327: [EpisodeSpec(1, 45), EpisodeSpec(2, 45, short_action={"action/end": 12})],
                390: [EpisodeSpec(3, 36), EpisodeSpec(4, 30, long_action=True)]}
# (name, cameras, fps, episodes): the datasets mixtures/demo.yaml names
DATASETS = [("demo_synthetic", ("primary", "secondary", "wrist"), 10, 12),
            ("demo_two_cam", ("primary", "wrist"), 5, 6),
            ("demo_one_cam", ("top",), 15, 4)]


def _camera_sheet(root: Path, path: Path, length: int) -> Path:
    """One row per camera, one column per picked frame of episode 0, decoded from the store's mp4
    files; labelled by dataset, camera and frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reader = DatasetReader(root)
    picks = np.linspace(0, length - 1, 5).astype(int)
    keys = reader.features.video_keys
    fig, axes = plt.subplots(len(keys), len(picks), figsize=(1.6 * len(picks), 1.7 * len(keys)), squeeze=False)
    for r, key in enumerate(keys):
        for c, img in enumerate(reader.video_frames(0, key, picks)):
            ax = axes[r][c]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"frame {picks[c]} ({picks[c] / reader.fps:.1f} s)", fontsize=8)
            if c == 0:
                ax.set_ylabel(key.removeprefix("observation.images."), fontsize=8)
    reader.close()
    fig.suptitle(f"{root.name}, episode 0: every camera as stored (mp4), decoded back", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _write(store: Path, name: str, cameras: tuple[str, ...], fps: int, episodes: int, length: int, seed: int) -> int:
    spec = synthetic.SyntheticSpec(cameras=cameras, fps=fps)
    schema = DatasetSchema(fps=fps, features=spec.features(), robot_type="synthetic_arm",
                           data_file_mb=0.05, video_file_mb=0.5,
                           source={"converter": "lola_data.synthetic", "dataset": name,
                                   "action_encoding": "delta EEF xyz + rpy + gripper (1 = open)"})
    with DatasetWriter(store, name, schema) as writer:
        for i in tqdm(range(episodes), desc=name, unit="ep"):
            columns, task = synthetic.episode(spec, seed, i, length)
            writer.add_episode(episode_key(i), columns, task)
    return episodes * length


VIEW_SAMPLES = 128  # the first two batches of the stream, in Rerun: enough to scrub through, quick to write


def _view_stream(store: Path, out: Path) -> None:
    """The stream's first samples as a Rerun recording, where the [view] extra is installed."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        print(f"      skipped {out.name}: `lola-data view` needs the [view] extra (pip install 'lola-data[view]')")
        return
    from lola_data.view.stream import view_stream

    view_stream(DEMO_SPEC, store, MixOptions(samples=VIEW_SAMPLES, progress=False), out)
    print(f"stream in Rerun ({VIEW_SAMPLES} samples, `rerun {out.name}` opens it): {out}")


MARKER = ".lola-data-demo"  # marks a folder as demo output, which the next demo may replace


def _fresh_output(out: Path) -> None:
    """The demo shows a full run from nothing: it replaces an earlier demo's output, and nothing else."""
    if out.exists() and not out.is_dir():
        raise LolaDataError(f"demo --out {out}: is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not (out / MARKER).exists():
            raise LolaDataError(f"demo --out {out}: the folder is not empty and is not an earlier demo's output; "
                                "name a new or empty folder")
        remove_tree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by `lola-data demo`; the next demo run replaces this folder\n")


def run(out: Path, length: int = 40, seed: int = 0, samples: int = 2048, train_steps: int = 40) -> dict:
    _fresh_output(out)
    store = out / "store"
    reports = out / "reports"
    reports.mkdir(parents=True)
    print(f"[1/9] writing {len(DATASETS)} synthetic datasets ({length} frames per episode) -> {store}")
    t0 = time.perf_counter()
    frames = 0
    for name, cameras, fps, episodes in DATASETS:
        print(f"      {name}: {episodes} episodes, cameras {', '.join(cameras)}, {fps} fps")
        frames += _write(store, name, cameras, fps, episodes, length, seed)
    write_s = time.perf_counter() - t0
    print(f"      {frames} frames in {write_s:.1f}s ({frames / write_s:.0f} frames/s)")
    print(f"[2/9] generating two RLDS datasets (TFDS format) in {out / 'sources' / 'oxe'} and converting them")
    src = write_demo_sources(out / "sources" / "oxe")
    oxe = run_oxe(src, store, OxeOptions(cache=False))
    print(f"[3/9] generating an AgiBot World raw release in {out / 'sources' / 'agibot'} and converting it")
    raw = write_release(out / "sources" / "agibot", AGIBOT_TASKS)
    agibot = run_agibot(raw, store, AgibotOptions(cache=False, skip_bad=True))
    print(f"[4/9] recording {len(TELEOP)} scripted teleop episodes on the simulated FR3 and converting them")
    logs = out / "sources" / "franka"
    logs.mkdir(parents=True)
    for i, (instruction, subtasks, steps) in enumerate(TELEOP):
        r = record(SimFranka(height=120, width=160), ScriptedInput(steps=steps), logs / f"episode_{i}.mcap",
                   instruction, seconds=20, subtasks=subtasks)
        print(f"      {r['out']}: {r['control_steps']} control steps, {r['camera_frames']} frames x 4 cameras")
    franka = run_franka(logs, store, FrankaOptions(cache=False))
    print("[5/9] validating the store")
    summary = validate_store(store)
    print(f"      valid: {json.dumps(summary)}")
    print("[6/9] inspect")
    print(render(store))
    sheet = _camera_sheet(store / "demo_synthetic", reports / "cameras.png", length)
    print(f"camera views read back from the store: {sheet}")
    print("[7/9] building the sampling caches (224 JPEG current views, 112 raw history frames)")
    caches = build_store_cache(store)
    for name, m in caches.items():
        print(f"      {name}: {sum(m['bytes'].values()) / 2**20:.1f} MiB in {m['build_seconds']}s")
    validate_store(store, deep=True)
    print("      validate --deep: every source file and every cached frame match their CRC-32C")
    print(f"[8/9] mixing {samples} samples with {DEMO_SPEC.name}, assembled exactly as training would")
    opt = MixOptions(samples=samples, report=reports / "mix.json", dump_index=reports / "mix-index.parquet",
                     preview=reports / "mix-preview.png", html=reports / "mix.html")
    mix = run_mix(DEMO_SPEC, store, opt)
    print(f"mix report: {opt.report}\nmix index: {opt.dump_index}\nmix preview: {opt.preview}\n"
          f"mix browser report: {opt.html}")
    _view_stream(store, reports / "stream.rrd")
    print(f"[9/9] training the tiny LoLA (SALR + flow-matching expert) for {train_steps} steps on the same stream")
    cfg = replace(load_config("tiny"), steps=train_steps, log_every=10, ckpt_every=train_steps)
    run = train(cfg, store, DEMO_SPEC, out / "train")
    head, tail = sum(run.losses[:5]) / 5, sum(run.losses[-5:]) / 5
    print(f"      loss {head:.3f} (first 5 steps) -> {tail:.3f} (last 5), {run.samples_per_second:.1f} samples/s; "
          f"curve: {out / 'train' / 'loss.png'}")
    print(f"      fine-tuning that run for {FINETUNE_STEPS} steps on the Franka teleop data ({FINETUNE_SPEC.name})")
    tune = replace(cfg, steps=FINETUNE_STEPS, warmup=2, ckpt_every=FINETUNE_STEPS)  # both fine-tunes
    tuned = train(tune, store, FINETUNE_SPEC, out / "finetune", init=out / "train")
    print("[libero] a generated LIBERO release (4 suites, HDF5) converted, then mixed with libero.yaml's no-op filter")
    libero = run_libero_demo(out, store, reports)
    print(f"      fine-tuning the pretrained run for {FINETUNE_STEPS} steps on LIBERO ({LIBERO_SPEC.name}, no-op "
          "anchors filtered)")
    libero_run = train(tune, store, LIBERO_SPEC, out / "finetune-libero", init=out / "train")
    libero["finetune"] = {"steps": libero_run.steps, "losses": libero_run.losses}
    report = {"store": str(store), "write_seconds": round(write_s, 3), "frames": frames, "validate": summary,
              "oxe": {k: oxe[k] for k in ("datasets", "episodes", "frames", "episodes_per_second")},
              "agibot": {"episodes": agibot["episodes"], "skipped": agibot["skipped"]},
              "franka": {"logs": len(franka["logs"]), "frames": sum(x["frames"] for x in franka["logs"])},
              "train": {"steps": run.steps, "loss_first5": head, "loss_last5": tail,
                        "samples_per_second": run.samples_per_second},
              "finetune": {"steps": tuned.steps, "losses": tuned.losses},
              "mix": {"samples": mix["samples"], "samples_per_second": mix["samples_per_second"],
                      "max_running_deviation": mix["max_running_deviation"]}, "libero": libero}
    (reports / "demo.json").write_text(json.dumps(report, indent=2))
    print(f"report: {reports / 'demo.json'}")
    return report
