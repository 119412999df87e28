"""`lola-data view`: a dataset's episodes, or the training stream, in Rerun (docs/view.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lola_data.cli_args import USAGE_EXIT, comma_ints, existing_dir, existing_file, nonneg_int, output_file, positive_int
from lola_data.errors import LolaDataError

DEFAULT_SAMPLES = 256  # enough to scrub through, quick to write (a view costs more than a mix)


class ViewUsageError(LolaDataError):
    """Flags of the two forms of `view` mixed, or one form's required flag missing."""

    exit_code = USAGE_EXIT


def _check_form(args: argparse.Namespace) -> None:
    stream_only = [f for f, v in (("--samples", args.samples), ("--seed", args.seed), ("--batch-size", args.batch_size),
                                  ("--workers", args.workers)) if v is not None] + \
        (["--allow-missing"] if args.allow_missing else [])
    if args.dataset is not None:
        if args.spec or args.store:
            raise ViewUsageError("view takes STORE/DATASET or --spec with --store, not both")
        if stream_only:
            raise ViewUsageError(f"{stream_only[0]} belongs to `view --spec SPEC --store STORE` (the stream), "
                                 "not to a dataset's episodes")
    else:
        if not (args.spec and args.store):
            raise ViewUsageError("view needs STORE/DATASET, or --spec SPEC with --store STORE")
        if args.episodes is not None:
            raise ViewUsageError("--episodes belongs to `view STORE/DATASET`; the stream view takes --samples")


def _view(args: argparse.Namespace) -> None:
    from lola_data.view import require_rerun

    _check_form(args)
    require_rerun()  # before any work: a missing extra is the first thing a user hears
    where = args.out if args.out else "a spawned Rerun viewer"
    if args.dataset is not None:
        from lola_data.view.episodes import view_episodes

        if not (args.dataset / "meta" / "info.json").exists():
            raise LolaDataError(f"{args.dataset}: not a dataset folder (no meta/info.json); view takes "
                                "STORE/DATASET, e.g. the folder `lola-data inspect STORE` lists")
        logged = view_episodes(args.dataset, args.episodes, args.out)
        print(f"viewed {len(logged)} episodes of {args.dataset.name} ({sum(logged.values())} frames) -> {where}")
        return
    from lola_data.stream.run import MixOptions
    from lola_data.view.stream import view_stream

    opt = MixOptions(samples=args.samples or DEFAULT_SAMPLES, seed=args.seed, batch_size=args.batch_size,
                     workers=args.workers, allow_missing=args.allow_missing)
    report = view_stream(args.spec, args.store, opt, args.out)
    print(f"viewed {report['samples']} stream samples (seed {report['seed']}, batch {report['batch_size']}) -> {where}")


def add_view(sub) -> None:
    s = sub.add_parser("view", help="see a dataset's episodes, or the training stream, in Rerun",
                       description="Write a Rerun recording (.rrd) of a dataset's episodes, or of the training "
                                   "stream's samples exactly as training gets them, or open it in the viewer.",
                       usage="%(prog)s STORE/DATASET [--episodes 0,3] (--out FILE.rrd | --spawn)\n"
                             "       %(prog)s --spec SPEC --store STORE [--samples N] [--seed S] "
                             "(--out FILE.rrd | --spawn)")
    s.add_argument("dataset", nargs="?", type=existing_dir, metavar="STORE/DATASET", help="one dataset's folder")
    s.add_argument("--episodes", type=comma_ints, metavar="0,3", help="episodes to show (default: all)")
    s.add_argument("--spec", type=existing_file, help="mixture spec YAML: view the stream it samples")
    s.add_argument("--store", type=existing_dir, help="the store the spec samples from")
    s.add_argument("--samples", type=positive_int, metavar="N",
                   help=f"stream samples to record (default: {DEFAULT_SAMPLES})")
    s.add_argument("--seed", type=nonneg_int, help="the stream's seed (default: the spec's)")
    s.add_argument("--batch-size", type=positive_int, metavar="B", help="the global batch (default: the spec's)")
    s.add_argument("--workers", type=nonneg_int, metavar="N",
                   help="DataLoader worker processes, as in mix (default: one per usable core, at most 8)")
    s.add_argument("--allow-missing", action="store_true",
                   help="renormalize over the spec's datasets present in the store, with a warning")
    where = s.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=output_file, metavar="FILE.rrd", help="write the recording here")
    where.add_argument("--spawn", action="store_true", help="open the Rerun viewer instead of writing a file")
    s.set_defaults(func=_view)
