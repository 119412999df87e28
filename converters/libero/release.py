"""Reading a LIBERO release: which suite files exist, and one demo as canonical columns."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from converters.libero.cleaning import Cleaning, clean_images, noop_mask
from converters.libero.layout import CAMERAS, GRIPPER_OPS, STATE_PARTS, STATE_WIDTHS, SUITES, LiberoError
from converters.oxe.standardize import GRIPPER

_DEMO = re.compile(r"^demo_(\d+)$")


@dataclass(frozen=True)
class DemoRef:
    suite: str
    path: Path
    demo: str  # "demo_<n>"

    @property
    def key(self) -> str:
        """The store's source key: file stem and demo number, zero-padded so keys sort as the release."""
        return f"{self.path.stem}/demo_{int(self.demo[5:]):06d}"


@dataclass
class Demo:
    columns: dict[str, np.ndarray]
    instruction: str
    source_steps: int
    noops_dropped: int


def suite_files(src: Path, suites: list[str] | None) -> dict[str, list[Path]]:
    """Suite -> its .hdf5 files, sorted. `src` is a folder of suite folders or one suite folder."""
    src = Path(src)
    if not src.is_dir():
        raise LiberoError(f"{src}: not a folder (give the LIBERO datasets folder or one suite's folder)")
    found = {src.name: src} if src.name in SUITES else {d.name: d for d in sorted(src.iterdir()) if d.name in SUITES}
    if not found:
        raise LiberoError(f"{src}: no LIBERO suite folder ({', '.join(SUITES)}) here")
    unknown = [s for s in suites or [] if s not in SUITES]
    if unknown:
        raise LiberoError(f"unknown LIBERO suite(s) {', '.join(unknown)} (known: {', '.join(SUITES)})")
    absent = [s for s in suites or [] if s not in found]
    if absent:
        raise LiberoError(f"{src}: no folder for suite(s) {', '.join(absent)} (found: {', '.join(found)})")
    out = {}
    for name in suites or list(found):
        files = sorted(found[name].glob("*.hdf5"))
        if not files:
            raise LiberoError(f"{found[name]}: no .hdf5 files in this suite folder")
        out[name] = files
    return out


def _open(path: Path) -> h5py.File:
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise LiberoError(f"{path}: not a readable HDF5 file ({exc})") from None


def demos(suite: str, path: Path) -> list[DemoRef]:
    with _open(path) as f:
        if "data" not in f:
            raise LiberoError(f"{path}: no 'data' group (not a LIBERO/robomimic file)")
        names = [k for k in f["data"].keys() if _DEMO.match(k)]
        instruction(path, f)  # a file without one fails here, before any conversion starts
    if not names:
        raise LiberoError(f"{path}: 'data' holds no demo_<n> groups")
    return [DemoRef(suite, path, n) for n in sorted(names, key=lambda n: int(n[5:]))]


def instruction(path: Path, f: h5py.File) -> str:
    raw = f["data"].attrs.get("problem_info")
    if raw is None:
        raise LiberoError(f"{path}: data has no 'problem_info' attribute (the language instruction lives there)")
    try:
        text = json.loads(raw)["language_instruction"]
    except (ValueError, KeyError, TypeError) as exc:
        raise LiberoError(f"{path}: data.attrs['problem_info'] has no language_instruction ({exc!r})") from None
    text = " ".join(text) if isinstance(text, list) else str(text)  # some releases store it as a word list
    if not text.strip():
        raise LiberoError(f"{path}: data.attrs['problem_info'] has an empty language_instruction")
    return text.strip()


def image_shapes(ref: DemoRef, cleaning: Cleaning) -> dict[str, tuple[int, int, int]]:
    """View -> stored [H, W, 3] of a demo's cameras after cleaning (what sizes the dataset)."""
    with _open(ref.path) as f:
        g = f["data"][ref.demo]
        out = {}
        for key, view in CAMERAS.items():
            if f"obs/{key}" not in g:
                raise LiberoError(f"{ref.path}: {g.name}/obs/{key} is missing")
            h, w, c = g["obs"][key].shape[1:]
            out[view] = (cleaning.resize, cleaning.resize, c) if cleaning.resize else (h, w, c)
    return out


def _array(path: Path, g: h5py.Group, key: str, length: int | None, width: int | None = None) -> np.ndarray:
    if key not in g:
        raise LiberoError(f"{path}: {g.name}/{key} is missing")
    a = g[key][()]
    if length is not None and len(a) != length:
        raise LiberoError(f"{path}: {g.name}/{key} has {len(a)} steps, actions have {length}")
    if width is not None and (a.ndim != 2 or a.shape[1] != width):
        raise LiberoError(f"{path}: {g.name}/{key} has shape {a.shape}, expected [T, {width}]")
    return a


def count_noops(ref: DemoRef, cleaning: Cleaning) -> tuple[int, int]:
    """(steps, no-op steps the cleaning drops) of a demo, from its actions alone (for resumed demos)."""
    with _open(ref.path) as f:
        actions = _array(ref.path, f["data"][ref.demo], "actions", None, 7)
    dropped = int(noop_mask(actions, cleaning.drop_noops).sum()) if cleaning.drop_noops is not None else 0
    return len(actions), dropped


def read_demo(ref: DemoRef, cleaning: Cleaning) -> Demo:
    with _open(ref.path) as f:
        text = instruction(ref.path, f)
        g = f["data"][ref.demo]
        actions = _array(ref.path, g, "actions", None, 7).astype(np.float32)
        n = len(actions)
        if n == 0:
            raise LiberoError(f"{ref.path}: {g.name} has no steps")
        obs = g["obs"] if "obs" in g else None
        if obs is None:
            raise LiberoError(f"{ref.path}: {g.name}/obs is missing")
        state = np.concatenate([_array(ref.path, obs, k, n, STATE_WIDTHS[k]) for k in STATE_PARTS], axis=1)
        images = {view: _array(ref.path, obs, key, n) for key, view in CAMERAS.items()}
    for view, frames in images.items():
        if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[3] != 3:
            raise LiberoError(f"{ref.path}: {ref.demo} {view} images are {frames.dtype} {frames.shape}, "
                              "expected uint8 [T, H, W, 3]")
    keep = ~noop_mask(actions, cleaning.drop_noops) if cleaning.drop_noops is not None else np.ones(n, bool)
    if not keep.any():
        raise LiberoError(f"{ref.path}: {ref.demo}: every one of its {n} steps is a no-op "
                          f"(threshold {cleaning.drop_noops})")
    grip = actions[:, 6]
    for op in GRIPPER_OPS:
        grip = GRIPPER[op](grip)
    actions[:, 6] = grip
    columns = {"observation.state": state.astype(np.float32)[keep], "action": actions[keep]}
    for view, frames in images.items():
        columns[f"observation.images.{view}"] = clean_images(frames[keep], cleaning)
    return Demo(columns, text, n, int((~keep).sum()))
