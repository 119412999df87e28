"""`lola-data convert libero`: the LIBERO HDF5 release -> one store dataset per suite.

One job per task file (in-process, or a Ray task each); every demo is an episode keyed
`<file stem>/demo_<n>`, so a re-run skips what is sealed or staged and the episode order is
the release's whatever ran the jobs. Ray jobs only stage; each suite is sealed once at the
end. The cleaning applied (cleaning.py) is recorded in `lola/source.json`, and a resume with
different cleaning is refused rather than mixing two kinds of episodes in one dataset.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from converters.libero import release
from converters.libero.cleaning import Cleaning
from converters.libero.layout import ACTION_ENCODING, CAMERAS, FPS, GRIPPER_OPS, RLDS_NAME, STATE_NAMES, LiberoError
from converters.oxe.action_encodings import ACTION_ENCODINGS
from converters.report import write_report
from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet
from lola_data.store import layout as store_layout
from lola_data.store import metadata as md
from lola_data.store.seal import seal


@dataclass
class LiberoOptions:
    suites: list[str] | None = None
    cleaning: Cleaning = field(default_factory=Cleaning)
    ray: bool = False
    ray_address: str | None = None
    workers: int = 2
    progress: bool = True
    cache: bool = True


@dataclass
class FileResult:
    suite: str
    file: str
    episodes: int = 0
    frames: int = 0
    source_steps: int = 0
    noops_dropped: int = 0
    resumed: int = 0  # demos already in the store or staged (their steps and no-ops are counted too)


def schema_for(suite: str, first: release.DemoRef, cleaning: Cleaning, src: Path) -> DatasetSchema:
    shapes = release.image_shapes(first, cleaning)
    encoding = ACTION_ENCODINGS[ACTION_ENCODING]
    spec: dict = {"observation.state": {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": list(STATE_NAMES)},
                  "action": {"dtype": "float32", "shape": [7], "names": list(encoding.names)}}
    for view, shape in shapes.items():
        spec[f"observation.images.{view}"] = {"dtype": "video", "shape": list(shape)}
    source = {"converter": "converters.libero", "dataset": suite, "source_path": str(src), "fps": FPS,
              "cameras": dict(CAMERAS), "state": "obs/ee_pos, obs/ee_ori (axis-angle), obs/gripper_states, "
                                                  "obs/joint_states, concatenated",
              "action_encoding": ACTION_ENCODING, "action_encoding_meaning": encoding.meaning,
              "gripper": f"actions[:, 6] through {' then '.join(GRIPPER_OPS)} (-1 open / +1 close -> 1 open)",
              "instruction": "data.attrs['problem_info'].language_instruction of each task file",
              "cleaning": cleaning.to_json(), "same_form_as": RLDS_NAME.format(suite=suite)}
    return DatasetSchema(fps=FPS, features=FeatureSet.from_dict(spec), robot_type="panda", source=source)


def _check_same_cleaning(store: Path, suite: str, cleaning: Cleaning) -> None:
    for path in (store / suite / store_layout.SOURCE_PATH, store_layout.staging_dir(store, suite) / "schema.json"):
        if path.exists():
            d = md.read_json(path)
            had = d.get("source", d).get("cleaning")
            if had is not None and had != cleaning.to_json():
                raise LiberoError(f"{path}: {suite} was converted with cleaning {had}, this run asks for "
                                  f"{cleaning.to_json()}; use another --out store or the same options")


def convert_file(suite: str, path: Path, writer: DatasetWriter, cleaning: Cleaning, on_episode=None) -> FileResult:
    res = FileResult(suite, str(path))
    for ref in release.demos(suite, path):
        if writer.done(ref.key):  # an earlier run (or a killed attempt) staged or sealed it
            steps, dropped = release.count_noops(ref, cleaning)
            res.resumed += 1
            res.source_steps += steps
            res.noops_dropped += dropped
            continue
        demo = release.read_demo(ref, cleaning)
        writer.add_episode(ref.key, demo.columns, demo.instruction)
        res.episodes += 1
        res.frames += len(demo.columns["action"])
        res.source_steps += demo.source_steps
        res.noops_dropped += demo.noops_dropped
        if on_episode:
            on_episode()
    return res


def _file_task(suite: str, path: str, store: str, schema: DatasetSchema, cleaning: Cleaning) -> FileResult:
    from converters.ray_pool import maybe_die

    writer = DatasetWriter(Path(store), suite, schema, threads=1, auto_seal=False)
    try:
        return convert_file(suite, Path(path), writer, cleaning, maybe_die)
    finally:
        writer.close(seal_staged=False)


def run_libero(src: str | Path, store: str | Path, opt: LiberoOptions) -> dict:
    src, store = Path(src), Path(store)
    files = release.suite_files(src, opt.suites)
    schemas = {}
    for suite, paths in files.items():
        _check_same_cleaning(store, suite, opt.cleaning)
        listed = [release.demos(suite, p) for p in paths]  # every file's layout and instruction, up front
        schemas[suite] = schema_for(suite, listed[0][0], opt.cleaning, src)
    jobs = [(suite, p) for suite, paths in files.items() for p in paths]
    print(f"converting {len(jobs)} LIBERO task files of {len(files)} suite(s) -> {store}{' on Ray' if opt.ray else ''}")
    results: list[FileResult] = []
    t0 = time.perf_counter()
    with tqdm(total=len(jobs), desc="libero", unit="file", disable=not opt.progress) as bar:
        if opt.ray:
            from converters.ray_pool import run_on_ray

            args = [(s, str(p), str(store), schemas[s], opt.cleaning) for s, p in jobs]
            run_on_ray(_file_task, args, address=opt.ray_address, workers=opt.workers,
                       on_result=lambda _a, res: (results.append(res), bar.update(1)))
            for suite in files:
                seal(store, suite, schemas[suite])  # tasks only stage: one seal per suite, in key order
        else:
            for suite, paths in files.items():
                with DatasetWriter(store, suite, schemas[suite]) as writer:
                    for p in paths:
                        results.append(convert_file(suite, p, writer, opt.cleaning))
                        bar.update(1)
    seconds = time.perf_counter() - t0
    report = _report(src, store, opt, files, results, seconds)
    if opt.cache:
        build_store_cache(store, list(files), progress=opt.progress)
    path = write_report(store, "libero", report)
    for suite, s in report["suites"].items():
        print(f"{suite}: {s['episodes']} episodes ({s['resumed']} already there), {s['frames']} frames, "
              f"{s['noops_dropped']} no-op steps dropped of {s['source_steps']}")
    print(f"{seconds:.1f}s; report: {path}")
    return report


def _report(src: Path, store: Path, opt: LiberoOptions, files: dict, results: list[FileResult], seconds: float) -> dict:
    suites = {}
    for suite in files:
        mine = [r for r in results if r.suite == suite]
        suites[suite] = {k: sum(getattr(r, k) for r in mine)
                         for k in ("episodes", "frames", "source_steps", "noops_dropped", "resumed")}
        suites[suite]["files"] = len(mine)
    frames = sum(s["frames"] for s in suites.values())
    return {"src": str(src), "store": str(store), "ray": opt.ray, "cleaning": opt.cleaning.to_json(),
            "seconds": round(seconds, 3), "frames": frames,
            "frames_per_second": round(frames / seconds, 1) if seconds else None, "suites": suites,
            "per_file": [r.__dict__ for r in sorted(results, key=lambda r: r.file)]}
