"""`lola-data doctor`: behavioural checks of a store's datasets -> a table, a JSON report and one
`list` frame-filter file per dataset (docs/doctor.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lola_data.cli_args import add_store, check_names, comma_list, existing_file, output_dir, store_datasets, the_store
from lola_data.errors import LolaDataError

SEVERITIES = ("info", "warning", "error")


class FindingsAtSeverity(LolaDataError):
    """`--fail-on`: the store has findings at that severity (bad data: exit 1)."""


def _doctor(args: argparse.Namespace) -> None:
    from lola_data.doctor import load_rules, run_doctor
    from lola_data.doctor.report import render, write_filters, write_report

    store = the_store(args)
    names = store_datasets(store)
    check_names("dataset", args.datasets or (), names, str(store))
    spec = None
    if args.spec is not None:
        from lola_data.mixture.spec import load_spec

        spec = load_spec(args.spec)
    book = load_rules(args.rules)
    report = run_doctor(store, book, datasets=args.datasets, spec=spec, with_images=not args.no_images)
    print(render(report))
    path = write_report(report, args.out)
    filters = write_filters(report, args.out, args.filter_severity)
    print(f"report: {path}")
    print(f"frame filters ({args.filter_severity} and worse): {args.out}/<dataset>.txt for {len(filters)} datasets; "
          f"in a spec: filters: [{{type: list, file: {args.out.name}/<dataset>.txt}}]")
    if args.fail_on:
        worst = SEVERITIES.index(args.fail_on)
        n = sum(1 for d in report["datasets"] for f in d.findings if f.rank >= worst)
        if n:
            raise FindingsAtSeverity(f"{store}: {n} finding(s) at {args.fail_on} or worse (--fail-on {args.fail_on})")


def add_doctor(sub) -> None:
    s = sub.add_parser("doctor", help="behavioural checks of every dataset -> table, JSON, frame-filter files",
                       description="Check what each dataset's data does (frozen or jerky actions, angle wraps, "
                                   "gripper range, timestamps, cameras on the cache's small renditions, duplicates, "
                                   "instructions, LoLA's history and action window); write a JSON report and one "
                                   "`list` frame-filter file per dataset.")
    add_store(s)
    s.add_argument("--datasets", type=comma_list, metavar="A,B", help="comma-separated dataset names (default: all)")
    s.add_argument("--rules", type=existing_file, metavar="YAML", help="threshold and severity overrides")
    s.add_argument("--spec", type=existing_file, metavar="SPEC",
                   help="take each dataset's history and action horizon from this mixture spec")
    s.add_argument("--out", type=output_dir, default=Path("doctor"), metavar="DIR",
                   help="folder for doctor.json and the <dataset>.txt filter files")
    s.add_argument("--filter-severity", choices=SEVERITIES, default="warning",
                   help="findings at this severity or worse go into the filter files")
    s.add_argument("--fail-on", choices=SEVERITIES, help="exit 1 when any finding is at this severity or worse")
    s.add_argument("--no-images", action="store_true", help="skip the camera checks")
    s.set_defaults(func=_doctor)
