"""The `lola-data` command line (see DESIGN.md). Every error is one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lola_data.errors import LolaDataError, NotImplementedYet

_LATER = {
    "convert franka": "issue #5 (Franka teleoperation and MCAP converter)",
    "teleop": "issue #5 (Franka teleoperation)",
}


def _not_yet(name: str):
    def run(_args: argparse.Namespace) -> None:
        raise NotImplementedYet(f"'{name}' is not implemented yet; it is owned by {_LATER[name]}")
    return run


def _inspect(args: argparse.Namespace) -> None:
    from lola_data.store.summary import render

    print(render(Path(args.store)))


def _validate(args: argparse.Namespace) -> None:
    from lola_data.store.validate import validate_store

    for name, s in validate_store(Path(args.store)).items():
        print(f"ok  {name}: {s['episodes']} episodes, {s['frames']} frames, {s['tasks']} tasks")


def _demo(args: argparse.Namespace) -> None:
    from lola_data.demo import run

    run(Path(args.out))


def _convert_oxe(args: argparse.Namespace) -> None:
    from converters.oxe.convert import OxeOptions, run_oxe

    opt = OxeOptions(datasets=args.datasets.split(",") if args.datasets else None, split=args.split,
                     max_episodes=args.max_episodes, skip_bad=args.skip_bad, registry=_path(args.registry),
                     ray=args.ray is not None, ray_address=args.ray or None, workers=args.workers,
                     cache=not args.no_cache)
    run_oxe(args.src, args.out, opt)


def _converter(conv, name: str, help: str, src_help: str, jobs: str):
    """A `convert <name>` parser with the arguments every converter shares."""
    c = conv.add_parser(name, help=help)
    c.add_argument("src", help=src_help)
    c.add_argument("--out", required=True, help="the store")
    c.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help=f"run {jobs} jobs on Ray (a local cluster when no address is given)")
    c.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray cluster (default 2)")
    c.add_argument("--no-cache", action="store_true", help="do not build the sampling cache afterwards")
    return c


def _add_convert_oxe(conv) -> None:
    c = _converter(conv, "oxe", "Open X-Embodiment RLDS (TFDS folders) -> store, no TensorFlow",
                   "a TFDS data_dir (<name>/<version>/...) or one dataset's version folder", "shard")
    c.add_argument("--datasets", help="comma-separated names or aliases (default: every registry dataset in SRC)")
    c.add_argument("--split", default="train")
    c.add_argument("--max-episodes", type=int, help="at most this many episodes per dataset (the first ones)")
    c.add_argument("--skip-bad", action="store_true", help="skip corrupt shards/episodes, list them in the report")
    c.add_argument("--registry", help="YAML overriding or adding registry entries (see converters/oxe/registry.yaml)")
    c.set_defaults(func=_convert_oxe)


def _convert_agibot(args: argparse.Namespace) -> None:
    from converters.agibot.convert import AgibotOptions, run_agibot
    from converters.agibot.layout import DEFAULT_CAMERAS

    try:
        tasks = [int(t) for t in args.tasks.split(",")] if args.tasks else None
    except ValueError:
        raise LolaDataError(f"--tasks takes comma-separated task ids, got {args.tasks!r}") from None
    cameras = tuple(args.cameras.split(",")) if args.cameras else DEFAULT_CAMERAS
    run_agibot(args.src, args.out, AgibotOptions(tasks=tasks, cameras=cameras, ray=args.ray is not None,
                                                 ray_address=args.ray or None, workers=args.workers,
                                                 cache=not args.no_cache))


def _add_convert_agibot(conv) -> None:
    c = _converter(conv, "agibot", "AgiBot World raw release (task JSON + h5 + mp4) -> store",
                   "the release root (task_info/, observations/, proprio_stats/, parameters/)", "episode")
    c.add_argument("--tasks", help="comma-separated task ids (default: all)")
    c.add_argument("--cameras", help="comma-separated cameras (default: head,hand_left,hand_right; fisheye opt-in)")
    c.set_defaults(func=_convert_agibot)


def _train(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from lola_data.train.config import load_config

    cfg = load_config(args.config)
    model = replace(cfg.model, salr=cfg.model.salr and not args.no_salr, history=cfg.model.history and not args.no_history,
                    freeze_vlm=cfg.model.freeze_vlm or args.freeze_vlm)
    cfg = replace(cfg, model=model, steps=args.steps or cfg.steps, global_batch=args.global_batch or cfg.global_batch,
                  strategy=args.strategy or cfg.strategy)
    if args.params:
        from lola_data.train.report import parameter_report, render_report

        print(render_report(args.config, parameter_report(cfg.model)))
        return
    if not args.store or not args.spec or not args.out:
        raise LolaDataError("train needs --store, --spec and --out (or --params for the parameter report)")
    from lola_data.train.trainer import train

    result = train(cfg, args.store, args.spec, args.out, resume=not args.fresh, overfit=args.overfit)
    if result.losses:
        print(f"trained {result.steps} steps: loss {result.losses[0]:.4f} -> {result.losses[-1]:.4f}, "
              f"{result.samples_per_second:.1f} samples/s; curve: {result.out / 'loss.png'}")


def _add_train(sub) -> None:
    s = sub.add_parser("train", help="train LoLA on a mixture (torchrun-ready)")
    s.add_argument("--config", default="tiny", help="tiny, lola-10b, or a YAML path")
    s.add_argument("--store")
    s.add_argument("--spec")
    s.add_argument("--out", help="run folder (checkpoint, log, loss curve); an existing checkpoint resumes")
    s.add_argument("--steps", type=int)
    s.add_argument("--global-batch", type=int)
    s.add_argument("--strategy", choices=["ddp", "fsdp"])
    s.add_argument("--no-salr", action="store_true", help="ablation: an MLP head adapter instead of SALR")
    s.add_argument("--no-history", action="store_true", help="ablation: current frames only")
    s.add_argument("--freeze-vlm", action="store_true", help="ablation: do not train the VLM")
    s.add_argument("--overfit", action="store_true", help="train on the first batch only (a sanity check)")
    s.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint in --out")
    s.add_argument("--params", action="store_true", help="print the parameter count per component and exit")
    s.set_defaults(func=_train)


def _mix(args: argparse.Namespace) -> None:
    from lola_data.stream.run import MixOptions, run_mix

    opt = MixOptions(samples=args.samples, seed=args.seed, rank=args.rank, world_size=args.world_size,
                     start_step=args.start_step, batch_size=args.batch_size, allow_missing=args.allow_missing,
                     index_only=args.index_only, workers=args.workers, report=_path(args.report),
                     dump_index=_path(args.dump_index), preview=_path(args.preview))
    run_mix(args.spec, args.store, opt)
    for what, p in (("report", opt.report), ("index", opt.dump_index), ("preview", opt.preview)):
        if p:
            print(f"{what}: {p}")


def _path(p: str | None) -> Path | None:
    return Path(p) if p else None


def _add_mix(sub) -> None:
    s = sub.add_parser("mix", help="sample a mixture spec from a store, exactly as training would")
    s.add_argument("--spec", required=True, help="mixture spec YAML (see mixtures/)")
    s.add_argument("--store", required=True)
    s.add_argument("--samples", type=int, default=10_000, help="samples to produce on this rank (default 10000)")
    s.add_argument("--seed", type=int, help="override the spec's seed")
    s.add_argument("--rank", type=int, default=0)
    s.add_argument("--world-size", type=int, default=1)
    s.add_argument("--start-step", type=int, default=0, help="first global batch (resume point)")
    s.add_argument("--batch-size", type=int, help="global batch size (default: the spec's)")
    s.add_argument("--workers", type=int, default=0, help="DataLoader worker processes for assembly")
    s.add_argument("--report", help="write the JSON report here")
    s.add_argument("--dump-index", help="write one parquet row per sample here")
    s.add_argument("--preview", help="write a PNG: one row per dataset and target vs realized fractions")
    s.add_argument("--allow-missing", action="store_true", help="renormalize over the spec's datasets in the store")
    s.add_argument("--index-only", action="store_true", help="schedule only; skip frame decoding and assembly")
    s.set_defaults(func=_mix)


def _cache_build(args: argparse.Namespace) -> None:
    from lola_data.cache import CacheOptions, build_store_cache

    opt = CacheOptions(image_size=args.image_size, image_format=args.image_format, history_size=args.history_size,
                       history_format=args.history_format, resize=args.resize, jpeg_quality=args.jpeg_quality,
                       history_cameras=tuple(args.history_cameras.split(",")) if args.history_cameras else None)
    names = args.datasets.split(",") if args.datasets else None
    for name, m in build_store_cache(args.store, names, opt, force=args.force).items():
        total = sum(m["bytes"].values())
        print(f"ok  {name}: {m['frames']} frames, {len(m['cameras'])} cameras, {total / 2**20:.1f} MiB "
              f"({m['build_seconds']}s), resize {opt.resize}")


def _add_cache(sub) -> None:
    c = sub.add_parser("cache", help="the sampling cache in each dataset's lola/ sidecar").add_subparsers(
        dest="cache_command", required=True)
    s = c.add_parser("build", help="build (or refresh when stale) the sampling cache")
    s.add_argument("store")
    s.add_argument("--datasets", help="comma-separated dataset names (default: all)")
    s.add_argument("--resize", default="stretch", choices=["stretch", "pad", "crop"])
    s.add_argument("--image-size", type=int, default=224)
    s.add_argument("--history-size", type=int, default=112)
    s.add_argument("--image-format", default="jpeg", choices=["jpeg", "raw"])
    s.add_argument("--history-format", default="raw", choices=["jpeg", "raw"])
    s.add_argument("--history-cameras", help="comma-separated cameras that get a history rendition (default: all)")
    s.add_argument("--jpeg-quality", type=int, default=90)
    s.add_argument("--force", action="store_true", help="rebuild even when the cache is fresh")
    s.set_defaults(func=_cache_build)


def _bench(args: argparse.Namespace) -> None:
    from lola_data.stream.bench import BenchOptions, run_bench

    run_bench(BenchOptions(out=Path(args.out), samples=args.samples, workers=tuple(args.workers),
                           rss_samples=args.rss_samples, lerobot_python=args.lerobot_python, report=_path(args.report)))


def _add_bench(sub) -> None:
    s = sub.add_parser("bench", help="stream throughput, decode floor, RSS, and LeRobot 0.6.1 on the same store")
    s.add_argument("--out", default="build/bench", help="folder for the generated benchmark store")
    s.add_argument("--samples", type=int, default=2048, help="samples per measurement")
    s.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    s.add_argument("--rss-samples", type=int, default=20_000, help="samples for the RSS-growth run (0 skips it)")
    s.add_argument("--lerobot-python", help="python of a venv with lerobot 0.6.1 (runs the peer)")
    s.add_argument("--report", help="write the figures as JSON here")
    s.set_defaults(func=_bench)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lola-data", description="Robot data for LoLA-style VLA pretraining.")
    sub = p.add_subparsers(dest="command", required=True)

    conv = sub.add_parser("convert", help="convert a source format into the store").add_subparsers(
        dest="source", required=True)
    _add_convert_oxe(conv)
    _add_convert_agibot(conv)
    for src in ("franka",):
        c = conv.add_parser(src, help=f"(not yet) owned by {_LATER['convert ' + src]}")
        c.add_argument("src")
        c.add_argument("--out", required=True)
        c.set_defaults(func=_not_yet(f"convert {src}"), allow_extra=True)

    _add_mix(sub)
    _add_cache(sub)
    _add_bench(sub)

    _add_train(sub)
    for name in ("teleop",):
        s = sub.add_parser(name, help=f"(not yet) owned by {_LATER[name]}")
        s.set_defaults(func=_not_yet(name), allow_extra=True)

    s = sub.add_parser("inspect", help="a table of the datasets in a store")
    s.add_argument("store")
    s.set_defaults(func=_inspect)

    s = sub.add_parser("validate", help="check every invariant of every dataset in a store")
    s.add_argument("store")
    s.set_defaults(func=_validate)

    s = sub.add_parser("demo", help="run the whole pipeline on generated data")
    s.add_argument("--out", default="demo-out", help="folder for sources, store and reports (default: demo-out)")
    s.set_defaults(func=_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "allow_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        args.func(args)
    except LolaDataError as exc:
        print(f"lola-data: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("lola-data: interrupted; re-run the same command to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
