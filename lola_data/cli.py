"""The `lola-data` command line (docs/contract.md). Every error is one line on stderr."""

from __future__ import annotations

import argparse
import gc
import os
import sys
import traceback
from pathlib import Path

from lola_data import __version__
from lola_data.cli_args import (DefaultsHelpFormatter, OneLineParser, add_store, deprecated_alias, did_you_mean,
                                existing_dir, existing_file, nonneg_int, output_dir, output_file, positive_float,
                                positive_int, required_options, store_datasets, the_store)
from lola_data.cli_cache import add_cache
from lola_data.cli_convert import add_convert
from lola_data.cli_doctor import add_doctor
from lola_data.cli_edit import add_edit, add_export
from lola_data.cli_view import add_view
from lola_data.errors import LolaDataError, UsageError

UNEXPECTED_EXIT = 70  # EX_SOFTWARE: an exception no check anticipated is a defect of lola-data


def _inspect(args: argparse.Namespace) -> None:
    from lola_data.store.summary import render

    store = the_store(args)
    store_datasets(store)
    print(render(store))


def _validate(args: argparse.Namespace) -> None:
    from lola_data.store.validate import validate_store

    store = the_store(args)
    store_datasets(store)
    for name, s in validate_store(store, deep=args.deep).items():
        print(f"ok  {name}: {s['episodes']} episodes, {s['frames']} frames, {s['tasks']} tasks, cache {s['cache']}")


def _demo(args: argparse.Namespace) -> None:
    from lola_data.demo import run

    run(args.out)


def _teleop_record(args: argparse.Namespace) -> None:
    from teleop.inputs import open_input
    from teleop.mapping import TeleopConfig
    from teleop.recorder import Rates, record

    if args.backend != "sim":
        raise LolaDataError(f"backend {args.backend!r}: only 'sim' ships; a real robot implements teleop.robot.Robot "
                            "(docs/teleop.md)")
    from teleop.sim import SimFranka

    source = open_input(args.input, args.profile)
    cfg = TeleopConfig(profile=source.profile, deadman=args.deadman)
    rates = Rates(control=args.control_rate, record=args.record_rate, camera=args.record_rate)  # synchronized
    r = record(SimFranka(), source, args.out, args.instruction, seconds=args.seconds,
               subtasks=args.subtasks.split(";") if args.subtasks else None, cfg=cfg, rates=rates,
               realtime=args.realtime or args.input.startswith("gamepad"))  # a person drives in wall-clock time
    c, t = r["timing"]["control"], r["timing"]["control_step_compute"]
    print(f"recorded {r['control_steps']} control steps, {r['record_steps']} proprio records and {r['camera_frames']} "
          f"frames per camera ({r['seconds']} s, {len(r['subtask_marks'])} sub-task marks) -> {r['out']}")
    print(f"control loop ({r['timing']['clock']} clock): {c['achieved_hz']} Hz achieved of {c['nominal_hz']:g}, "
          f"jitter {c['jitter_ms_std']} ms std / {c['jitter_ms_max']} ms max; step work {t['p50_ms']} ms median, "
          f"{t['max_ms']} ms max, {t['overruns']} overruns")


def _group(sub, name: str, help: str):
    """A command with subcommands of its own (`cache build`, `teleop record`)."""
    return sub.add_parser(name, help=help).add_subparsers(dest=f"{name}_command", required=True)


def _add_teleop(sub) -> None:
    s = _group(sub, "teleop", "Xbox teleoperation and the 20 Hz MCAP recorder").add_parser(
        "record", help="record one episode to MCAP", description="record one teleoperated episode to MCAP")
    s.add_argument("--backend", default="sim", help="robot backend (only the simulated FR3, sim, ships)")
    req = required_options(s)
    req.add_argument("--input", required=True, help="scripted:PATH, replay:FILE.mcap or gamepad[:INDEX]")
    req.add_argument("--out", required=True, type=output_file, metavar="EP.mcap", help="the episode file to write")
    req.add_argument("--instruction", required=True, help="the episode's language instruction")
    s.add_argument("--subtasks", help="sub-task names separated by ';' (X marks the boundaries)")
    s.add_argument("--seconds", type=positive_float, default=30.0, help="at most this long (B ends earlier)")
    s.add_argument("--profile", default="sdl", choices=["sdl", "xpad"], help="joy layout of replayed input")
    s.add_argument("--deadman", help="hold this button to move, e.g. back (default: none, always live)")
    s.add_argument("--control-rate", type=positive_float, default=50.0, help="control loop Hz, at most 50")
    s.add_argument("--record-rate", type=positive_float, default=20.0, help="proprio and camera recording Hz (synchronized)")
    s.add_argument("--realtime", action="store_true", help="pace the simulator in wall-clock time (timing as a "
                   "real robot would see it; always on with a gamepad)")
    s.set_defaults(func=_teleop_record)


def _train(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from lola_data.train.config import CONFIGS, load_config

    known = [p.stem for p in CONFIGS.glob("*.yaml")]
    if args.config not in known and not Path(args.config).is_file():
        if Path(args.config).suffix in (".yaml", ".yml") or "/" in args.config:  # meant as a path
            raise UsageError(f"--config: {args.config}: no such file (a config is {', '.join(sorted(known))} "
                             f"or the path of a YAML file)")
        raise LolaDataError(f"--config: no training config {args.config!r}{did_you_mean(args.config, known)}; "
                            f"or pass a YAML path")
    cfg = load_config(args.config)
    vlm = cfg.model.vlm
    if args.vlm or args.history_as:
        if vlm.kind != "qwen2_5_vl":
            raise LolaDataError(f"{args.config}: --vlm and --history-as need a qwen2_5_vl backbone, not {vlm.kind}")
        vlm = replace(vlm, pretrained=args.vlm or vlm.pretrained, history_as=args.history_as or vlm.history_as)
    model = replace(cfg.model, vlm=vlm, salr=cfg.model.salr and not args.no_salr,
                    history=cfg.model.history and not args.no_history, use_state=cfg.model.use_state and not args.no_state,
                    freeze_vlm=cfg.model.freeze_vlm or args.freeze_vlm)
    workers_from = "--workers" if args.workers is not None else f"config {args.config}'s num_workers"
    cfg = replace(cfg, model=model, steps=_given(args.steps, cfg.steps),
                  global_batch=_given(args.batch_size, cfg.global_batch), seed=_given(args.seed, cfg.seed),
                  num_workers=_workers(_given(args.workers, cfg.num_workers), workers_from),
                  strategy=_given(args.strategy, cfg.strategy))
    if args.params or args.plan:
        _train_report(args, cfg)
        return
    missing = [f"--{k}" for k in ("store", "spec", "out") if getattr(args, k) is None]
    if missing:
        raise LolaDataError(f"train needs {', '.join(missing)} (or --params / --plan for the reports alone)")
    if vlm.kind == "qwen2_5_vl" and vlm.pretrained:  # before the store is opened, not minutes into the run
        from lola_data.train.vlm_qwen import check_reachable

        check_reachable(vlm.pretrained)
    from lola_data.mixture.spec import load_spec
    from lola_data.train.trainer import train

    source = "--batch-size" if args.batch_size is not None else f"config {args.config}"
    seed = (f"seed {cfg.seed} ({'--seed' if args.seed is not None else f'config {args.config}'})"
            if cfg.seed is not None else f"seed {load_spec(args.spec).seed} (the spec's, as mix takes it)")
    print(f"train: config {args.config}, {cfg.steps} steps, global batch {cfg.global_batch} ({source}), "
          f"{seed}, {cfg.num_workers} DataLoader workers -> {args.out}")
    result = train(cfg, args.store, args.spec, args.out, resume=not args.fresh, overfit=args.overfit,
                   allow_missing=args.allow_missing, init=args.init_from)
    if result.dataset_counts:  # batches this run trained on (a finished run resumed trains none)
        print(f"trained to step {result.steps}: loss {result.losses[0]:.4f} -> {result.losses[-1]:.4f}, "
              f"{result.samples_per_second:.1f} samples/s; checkpoint: {result.out / 'checkpoint.pt'}; "
              f"curve: {result.out / 'loss.png'}")
    else:
        print(f"nothing to train: {result.out / 'checkpoint.pt'} is already at step {result.steps} "
              f"(a longer run is another learning-rate schedule: --fresh --steps N starts one over; "
              f"--init-from {result.out} --out NEW_RUN trains a new run from these weights)")


def _workers(requested: int | None, flag: str) -> int | None:
    """Worker processes capped at the usable cores, with one line saying so: more only queue for
    the same cores (64 on 2 cores ran 25x slower), and the samples are the same for any count."""
    from lola_data.stream.loader import usable_cores

    cores = usable_cores()
    if requested is None or requested <= cores:
        return requested
    print(f"lola-data: warning: {flag} {requested} is more than the {cores} CPU cores this process may use; "
          f"running {cores} (the samples are the same for any worker count)", file=sys.stderr)
    return cores


def _given(value, default):
    """The flag's value when it was passed (0 included), else the default."""
    return default if value is None else value


def _data_flags(s: argparse.ArgumentParser, defaults_from: str, workers_default: str, required: bool) -> None:
    """The data flags `mix` and `train` share, with one meaning each."""
    group = required_options(s) if required else s
    group.add_argument("--store", type=existing_dir, required=required, help="the store (a folder of datasets)"
                       + ("" if required else "; required unless --params"))
    group.add_argument("--spec", type=existing_file, required=required, help="mixture spec YAML (see mixtures/)"
                       + ("" if required else "; required unless --params"))
    s.add_argument("--batch-size", type=positive_int, metavar="B",
                   help=f"the global batch, summed over ranks (default: the {defaults_from}'s)")
    s.add_argument("--seed", type=nonneg_int, help="the stream's seed, and train's for weights and noise "
                   "(default: the spec's, in mix and train alike)")
    s.add_argument("--workers", type=nonneg_int, metavar="N",
                   help=f"DataLoader worker processes that assemble samples (default: {workers_default})")
    s.add_argument("--allow-missing", action="store_true",
                   help="renormalize over the spec's datasets present in the store, with a warning")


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
        if gpus % min(per_node, gpus):  # both are positive integers (the argument types)
            raise LolaDataError(f"--gpus {gpus} must be a positive multiple of --gpus-per-node {per_node}")
        if cfg.global_batch % gpus:
            raise LolaDataError(f"{args.config}: global batch {cfg.global_batch} does not split over {gpus} GPUs")
        try:
            memory = parse_bytes(args.gpu_memory)
        except ValueError:
            raise LolaDataError(f"--gpu-memory {args.gpu_memory!r}: expected a size such as 40GiB or 80GB") from None
        print(memory_plan(cfg, gpus, per_node, memory).render(args.config, tokens))


def _add_train(sub) -> None:
    s = sub.add_parser("train", help="train LoLA on a mixture (torchrun-ready)",
                       description="Train LoLA on a mixture (torchrun-ready). An existing checkpoint in --out resumes.",
                       usage="%(prog)s --store STORE --spec SPEC --out RUN [options]\n"
                             "       %(prog)s --params | --plan [--config C]")
    s.add_argument("--config", default="tiny", help="tiny, lola-10b, or a YAML path")
    _data_flags(s, "config", "the config's", required=False)
    s.add_argument("--out", type=output_dir, metavar="RUN",
                   help="run folder (checkpoint, log, loss curve); required unless --params")
    s.add_argument("--steps", type=positive_int, help="train until this step (default: the config's)")
    s.add_argument("--global-batch", dest="batch_size", type=positive_int, action=deprecated_alias("--batch-size"),
                   help=argparse.SUPPRESS)
    s.add_argument("--strategy", choices=["ddp", "fsdp"], help="multi-GPU strategy (default: the config's)")
    s.add_argument("--vlm", help="Qwen2.5-VL checkpoint: hub id or directory (overrides the config's pretrained)")
    s.add_argument("--history-as", choices=["video", "images"], help="the history as one video (default) or images")
    s.add_argument("--init-from", metavar="RUN",
                   help="start from a LoLA run's weights (RUN or RUN/checkpoint.pt), not its optimizer or data state")
    s.add_argument("--no-salr", action="store_true", help="ablation: an MLP head adapter instead of SALR")
    s.add_argument("--no-history", action="store_true", help="ablation: current frames only")
    s.add_argument("--no-state", action="store_true", help="ablation: no robot state (LIBERO 'w/o state')")
    s.add_argument("--freeze-vlm", action="store_true", help="ablation: do not train the VLM")
    s.add_argument("--overfit", action="store_true", help="train on the first batch only (a sanity check)")
    s.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint in --out")
    s.add_argument("--params", action="store_true", help="print the parameter count per component and exit")
    s.add_argument("--plan", action="store_true", help="print the per-GPU memory plan and exit")
    s.add_argument("--gpus", type=positive_int, default=32, help="--plan: GPUs in the run")
    s.add_argument("--gpus-per-node", type=positive_int, default=8, help="--plan: GPUs per node (the shard group)")
    s.add_argument("--gpu-memory", default="40GiB", help="--plan: memory per GPU")
    s.set_defaults(func=_train, resumes=True)  # from its last checkpoint


def _mix(args: argparse.Namespace) -> None:
    from lola_data.stream.run import MixOptions, run_mix

    if args.rank >= args.world_size:
        raise LolaDataError(f"--rank {args.rank} is not below --world-size {args.world_size} (ranks count from 0)")
    opt = MixOptions(samples=args.samples, seed=args.seed, rank=args.rank, world_size=args.world_size,
                     start_step=args.start_step, batch_size=args.batch_size, allow_missing=args.allow_missing,
                     index_only=args.index_only, strict=args.strict, workers=_workers(args.workers, "--workers"),
                     report=args.report, dump_index=args.dump_index, preview=args.preview, html=args.html)
    run_mix(args.spec, args.store, opt)
    for what, p in (("report", opt.report), ("index", opt.dump_index), ("preview", opt.preview), ("html", opt.html)):
        if p:
            print(f"{what}: {p}")


def _add_mix(sub) -> None:
    s = sub.add_parser("mix", help="sample a mixture spec from a store, exactly as training would",
                       description="Sample a mixture spec from a store, assembling every sample as training would; "
                                   "print per-dataset target vs realized counts.")
    _data_flags(s, "spec", "one per usable CPU core, at most 8 and one per batch; 0 runs in-process", required=True)
    s.add_argument("--samples", type=positive_int, default=10_000, help="samples to produce on this rank")
    s.add_argument("--rank", type=nonneg_int, default=0, help="this rank, from 0 to --world-size - 1")
    s.add_argument("--world-size", type=positive_int, default=1, help="ranks sharing each global batch")
    s.add_argument("--start-step", type=nonneg_int, default=0, help="first global batch (resume point)")
    s.add_argument("--report", type=output_file, metavar="JSON", help="write the JSON report here")
    s.add_argument("--dump-index", type=output_file, metavar="PARQUET", help="write one parquet row per sample here")
    s.add_argument("--preview", type=output_file, metavar="IMAGE",
                   help="write a picture, PNG or JPEG by its suffix: one row per dataset, then target vs realized "
                        "fractions")
    s.add_argument("--html", type=output_file, metavar="HTML",
                   help="write a self-contained browser report: targets vs realized, fill audit, filters, samples")
    s.add_argument("--index-only", action="store_true", help="schedule only; skip frame decoding and assembly")
    s.add_argument("--strict", action="store_true",
                   help="fail when a dataset leaves a view slot empty (unless the spec maps it to null) or has NaN/inf")
    s.set_defaults(func=_mix)


def _bench(args: argparse.Namespace) -> None:
    from lola_data.stream.bench import BenchOptions, run_bench

    run_bench(BenchOptions(out=args.out, samples=args.samples, workers=tuple(args.workers),
                           rss_samples=args.rss_samples, lerobot_python=args.lerobot_python, report=args.report))


def _add_bench(sub) -> None:
    s = sub.add_parser("bench", help="stream throughput, decode floor, RSS, and LeRobot 0.6.1 on the same store")
    s.add_argument("--out", type=output_dir, default=Path("build/bench"),
                   help="folder for the generated benchmark store")
    s.add_argument("--samples", type=positive_int, default=1024,
                   help="timed samples per run, both sides (the workers comparison runs 2,048)")
    s.add_argument("--workers", type=nonneg_int, nargs="+", default=[0, 1, 2], metavar="N",
                   help="DataLoader worker counts to compare, run in turn")
    s.add_argument("--rss-samples", type=nonneg_int, default=20_000, help="samples for the RSS-growth run (0 skips it)")
    s.add_argument("--lerobot-python", type=existing_file, metavar="PY",
                   help="python of a venv with lerobot 0.6.1 (runs the peer; default: no peer)")
    s.add_argument("--report", type=output_file, metavar="JSON", help="write the figures as JSON here")
    s.set_defaults(func=_bench)


def _finish(parser: argparse.ArgumentParser) -> None:
    """Every parser shows its defaults, and every verb takes --debug where users type it: at the end."""
    parser.formatter_class = DefaultsHelpFormatter
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs and not any("--debug" in a.option_strings for a in parser._actions):
        parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                            help="show the full traceback of an error")
    for a in subs:
        for child in dict.fromkeys(a.choices.values()):
            _finish(child)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="lola-data", description="Robot data for LoLA-style VLA pretraining: convert sources "
                      "into a LeRobot v3.0 store, sample the paper's mixture exactly, stream it into PyTorch, train.")
    p.add_argument("--version", action="version", version=f"lola-data {__version__}")
    p.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    add_convert(sub)

    _add_mix(sub)
    add_export(sub)
    add_edit(sub)
    add_doctor(sub)
    add_cache(sub)
    _add_bench(sub)
    add_view(sub)

    _add_train(sub)
    _add_teleop(sub)

    s = sub.add_parser("inspect", help="a table of the datasets in a store")
    add_store(s)
    s.set_defaults(func=_inspect)

    s = sub.add_parser("validate", help="check every invariant of every dataset in a store")
    add_store(s)
    s.add_argument("--deep", action="store_true",
                   help="read every source file and every byte of the sampling cache against their CRCs "
                        "(default: sizes, times, headers and a spread of decoded frames)")
    s.set_defaults(func=_validate)

    s = sub.add_parser("demo", help="run the whole pipeline on generated data")
    s.add_argument("--out", type=output_dir, default=Path("demo-out"), help="folder for sources, store and reports")
    s.set_defaults(func=_demo)
    _finish(p)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed in one line
        return exc.code if isinstance(exc.code, int) else 0
    try:
        args.func(args)
    except LolaDataError as exc:
        print(f"lola-data: error: {exc}", file=sys.stderr)
        if getattr(args, "debug", False):
            traceback.print_exc()
        return exc.exit_code
    except BrokenPipeError:  # the reader left (`inspect STORE | head`): not an error of this command
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's exit flush would raise again
        return 141  # 128 + SIGPIPE, as a shell tool killed by the signal
    except KeyboardInterrupt:  # only a verb whose writes are atomic and resumable may promise a resume
        resume = "; re-run the same command to resume" if getattr(args, "resumes", False) else ""
        print(f"lola-data: interrupted{resume}", file=sys.stderr)
        return 130
    except Exception as exc:  # anything else is a defect: one line, the traceback on request
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"lola-data: error: unexpected {type(exc).__name__}: {exc} (a defect of lola-data; "
              f"re-run with --debug for the traceback)", file=sys.stderr)
        return UNEXPECTED_EXIT
    return 0


def entry() -> None:
    """The `lola-data` command. Frozen objects are skipped by the interpreter's last garbage
    collections: with torch loaded that is 0.2-0.3 s off every command's exit."""
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()
