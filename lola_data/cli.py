"""The `lola-data` command line (see DESIGN.md). Every error is one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lola_data.errors import LolaDataError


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


def _convert_franka(args: argparse.Namespace) -> None:
    from converters.franka.convert import FrankaOptions, run_franka

    run_franka(args.src, args.out, FrankaOptions(topics=_path(args.topics), fps=args.fps, instruction=args.instruction,
                                                 cache=not args.no_cache))


def _add_convert_franka(conv) -> None:
    c = conv.add_parser("franka", help="Franka teleop logs (.mcap files, folders of them, rosbag2 folders) -> store")
    c.add_argument("src", help="an .mcap file, a folder of them, or a rosbag2 folder")
    c.add_argument("--out", required=True, help="the store")
    c.add_argument("--topics", help="topic map YAML (roles -> topics, tolerances; see docs/teleop.md)")
    c.add_argument("--fps", type=int, default=20)
    c.add_argument("--instruction", help="instruction for logs without our episode metadata")
    c.add_argument("--no-cache", action="store_true", help="do not build the sampling cache afterwards")
    c.set_defaults(func=_convert_franka)


def _teleop_record(args: argparse.Namespace) -> None:
    from teleop.inputs import open_input
    from teleop.mapping import TeleopConfig
    from teleop.recorder import record

    if args.backend != "sim":
        raise LolaDataError(f"backend {args.backend!r}: only 'sim' ships; a real robot implements teleop.robot.Robot "
                            "(docs/teleop.md)")
    from teleop.sim import SimFranka

    source = open_input(args.input, args.profile)
    cfg = TeleopConfig(profile=source.profile, deadman=args.deadman)
    r = record(SimFranka(), source, args.out, args.instruction, seconds=args.seconds,
               subtasks=args.subtasks.split(";") if args.subtasks else None, cfg=cfg)
    print(f"recorded {r['control_steps']} control steps and {r['camera_frames']} frames per camera "
          f"({r['seconds']} s, {len(r['subtask_marks'])} sub-task marks) -> {r['out']}")


def _group(sub, name: str, help: str):
    """A command with subcommands of its own (`cache build`, `teleop record`)."""
    return sub.add_parser(name, help=help).add_subparsers(dest=f"{name}_command", required=True)


def _add_teleop(sub) -> None:
    s = _group(sub, "teleop", "Xbox teleoperation and the 20 Hz MCAP recorder").add_parser(
        "record", help="record one episode to MCAP")
    s.add_argument("--backend", default="sim", help="robot backend (sim)")
    s.add_argument("--input", required=True, help="scripted:PATH, replay:FILE.mcap or gamepad[:INDEX]")
    s.add_argument("--out", required=True, help="episode .mcap")
    s.add_argument("--instruction", required=True)
    s.add_argument("--subtasks", help="sub-task names separated by ';' (X marks the boundaries)")
    s.add_argument("--seconds", type=float, default=30.0, help="at most this long (B ends earlier)")
    s.add_argument("--profile", default="sdl", choices=["sdl", "xpad"], help="joy layout of replayed input")
    s.add_argument("--deadman", help="hold this button to move (e.g. back)")
    s.set_defaults(func=_teleop_record)


def _train(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from lola_data.train.config import load_config

    cfg = load_config(args.config)
    vlm = cfg.model.vlm
    if args.vlm or args.history_as:
        if vlm.kind != "qwen2_5_vl":
            raise LolaDataError(f"{args.config}: --vlm and --history-as need a qwen2_5_vl backbone, not {vlm.kind}")
        vlm = replace(vlm, pretrained=args.vlm or vlm.pretrained, history_as=args.history_as or vlm.history_as)
    model = replace(cfg.model, vlm=vlm, salr=cfg.model.salr and not args.no_salr,
                    history=cfg.model.history and not args.no_history, use_state=cfg.model.use_state and not args.no_state,
                    freeze_vlm=cfg.model.freeze_vlm or args.freeze_vlm)
    cfg = replace(cfg, model=model, steps=args.steps or cfg.steps, global_batch=args.global_batch or cfg.global_batch,
                  strategy=args.strategy or cfg.strategy)
    if args.params or args.plan:
        _train_report(args, cfg)
        return
    if not args.store or not args.spec or not args.out:
        raise LolaDataError("train needs --store, --spec and --out (or --params / --plan)")
    from lola_data.train.trainer import train

    result = train(cfg, args.store, args.spec, args.out, resume=not args.fresh, overfit=args.overfit,
                   init=args.init_from)
    if result.losses:
        print(f"trained {result.steps} steps: loss {result.losses[0]:.4f} -> {result.losses[-1]:.4f}, "
              f"{result.samples_per_second:.1f} samples/s; curve: {result.out / 'loss.png'}")


def _train_report(args: argparse.Namespace, cfg) -> None:
    from lola_data.train.plan import memory_plan, parse_bytes, token_budget
    from lola_data.train.report import parameter_report, render_report

    tokens = token_budget(cfg) if cfg.model.vlm.kind == "qwen2_5_vl" else None
    if args.params:
        print(render_report(args.config, parameter_report(cfg.model), tokens))
    if args.plan:
        if tokens is None:
            raise LolaDataError(f"{args.config}: --plan sizes the qwen2_5_vl backbone; this config is {cfg.model.vlm.kind}")
        gpus, per_node = args.gpus, args.gpus_per_node
        if gpus < 1 or per_node < 1 or gpus % min(per_node, gpus):
            raise LolaDataError(f"--gpus {gpus} must be a positive multiple of --gpus-per-node {per_node}")
        if cfg.global_batch % gpus:
            raise LolaDataError(f"{args.config}: global batch {cfg.global_batch} does not split over {gpus} GPUs")
        try:
            memory = parse_bytes(args.gpu_memory)
        except ValueError:
            raise LolaDataError(f"--gpu-memory {args.gpu_memory!r}: expected a size such as 40GiB or 80GB") from None
        print(memory_plan(cfg, gpus, per_node, memory).render(args.config, tokens))


def _add_train(sub) -> None:
    s = sub.add_parser("train", help="train LoLA on a mixture (torchrun-ready)")
    s.add_argument("--config", default="tiny", help="tiny, lola-10b, or a YAML path")
    s.add_argument("--store")
    s.add_argument("--spec")
    s.add_argument("--out", help="run folder (checkpoint, log, loss curve); an existing checkpoint resumes")
    s.add_argument("--steps", type=int)
    s.add_argument("--global-batch", type=int)
    s.add_argument("--strategy", choices=["ddp", "fsdp"])
    s.add_argument("--vlm", help="Qwen2.5-VL checkpoint: hub id or directory (overrides the config's pretrained)")
    s.add_argument("--history-as", choices=["video", "images"], help="the history as one video (default) or images")
    s.add_argument("--init-from", help="start from a LoLA run's weights (RUN or RUN/checkpoint.pt), not its state")
    s.add_argument("--no-salr", action="store_true", help="ablation: an MLP head adapter instead of SALR")
    s.add_argument("--no-history", action="store_true", help="ablation: current frames only")
    s.add_argument("--no-state", action="store_true", help="ablation: no robot state (LIBERO 'w/o state')")
    s.add_argument("--freeze-vlm", action="store_true", help="ablation: do not train the VLM")
    s.add_argument("--overfit", action="store_true", help="train on the first batch only (a sanity check)")
    s.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint in --out")
    s.add_argument("--params", action="store_true", help="print the parameter count per component and exit")
    s.add_argument("--plan", action="store_true", help="print the per-GPU memory plan and exit")
    s.add_argument("--gpus", type=int, default=32, help="--plan: GPUs in the run")
    s.add_argument("--gpus-per-node", type=int, default=8, help="--plan: GPUs per node (the shard group)")
    s.add_argument("--gpu-memory", default="40GiB", help="--plan: memory per GPU")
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
    s = _group(sub, "cache", "the sampling cache in each dataset's lola/ sidecar").add_parser(
        "build", help="build (or refresh when stale) the sampling cache")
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
    _add_convert_franka(conv)

    _add_mix(sub)
    _add_cache(sub)
    _add_bench(sub)

    _add_train(sub)
    _add_teleop(sub)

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
    args = build_parser().parse_args(argv)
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
