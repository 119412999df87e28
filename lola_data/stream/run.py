"""`lola-data mix`: run the stream for N samples exactly as training would, count what came
out per dataset, and write the report, the index dump and the preview."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from lola_data.errors import UsageError
from lola_data.mixture.filters import render_filters
from lola_data.mixture.schedule import Rows
from lola_data.store.atomic import atomic_write, atomic_write_json
from lola_data.stream.audit import FillAudit, render_audit
from lola_data.stream.loader import LolaDataLoader, StreamPlan, default_workers


@dataclass
class MixOptions:
    samples: int = 10_000
    seed: int | None = None
    rank: int = 0
    world_size: int = 1
    start_step: int = 0
    batch_size: int | None = None  # global batch; the spec's when None
    allow_missing: bool = False
    index_only: bool = False
    strict: bool = False  # an empty view slot or a NaN/inf value is an error, not an audit line
    workers: int | None = None  # DataLoader workers; None: one per usable core (loader.default_workers)
    report: Path | None = None
    dump_index: Path | None = None
    preview: Path | None = None
    html: Path | None = None  # the browser report (lola_data/view/html.py)
    progress: bool = True
    # called with each assembled batch and how many of its samples count, before the next batch
    # is taken (pooled storages are reused): `view --spec` logs the very batches mix counts
    on_batch: Callable[[dict, int], None] | None = None


def _rows_of(batch: dict) -> Rows:
    """Copies, never views: a view of a batch tensor keeps its storage alive, and the index dump
    keeps the rows of every batch of the run."""
    return Rows(*(np.array(batch[k].numpy()) for k in ("global_index", "dataset_index", "episode_index",
                                                         "frame_index")))


def _max_running_deviation(per_batch: list[np.ndarray], targets: np.ndarray) -> float | None:
    """Largest |delivered running count - target| of any dataset after any whole batch, from the
    samples that came out (not from the quota that chose them); None when there is no whole batch."""
    if not per_batch:
        return None
    running = np.cumsum(np.stack(per_batch), axis=0)
    delivered = running.sum(1, keepdims=True)
    return float(np.abs(running - delivered * targets[None, :]).max())


def run_mix(spec: str | Path | StreamPlan, store: str | Path, opt: MixOptions) -> dict:
    """`spec` may be a plan already made from spec, store and `opt`'s data flags (`view --spec`)."""
    if opt.preview:  # found before sampling, not after it
        from lola_data.stream.preview import PREVIEW_FORMATS

        if Path(opt.preview).suffix.lower() not in PREVIEW_FORMATS:
            raise UsageError(f"--preview {opt.preview}: the suffix picks the format: "
                             f"{', '.join(PREVIEW_FORMATS)}")
    plan = spec if isinstance(spec, StreamPlan) else StreamPlan(store, spec, opt.batch_size, opt.seed,
                                                                  opt.allow_missing)
    if plan.mixture.warning:
        print(f"lola-data: warning: {plan.mixture.warning}", file=sys.stderr)
    per_step = plan.per_rank(opt.world_size)
    steps = -(-opt.samples // per_step)
    if opt.samples % per_step:
        print(f"lola-data: note: {opt.samples} samples are not a whole number of this rank's batches of {per_step} "
              f"(global batch {plan.global_batch}); the last batch is cut, and the counts match the targets exactly "
              f"only at batch boundaries", file=sys.stderr)
    present = plan.mixture.present
    spec_index = {plan.spec.datasets.index(m.entry): k for k, m in enumerate(present)}
    counts = np.zeros(len(present), np.int64)
    dump: list[Rows] = []
    first_seen: dict[int, int] = {}
    audit, workers = None, 0
    if not opt.index_only:  # opens every cache: a missing or stale one fails here, before the progress bar
        workers = default_workers(steps) if opt.workers is None else opt.workers
        audit = FillAudit(plan.assembler.sources, plan.spec.sample.views)
    t0 = time.perf_counter()
    # closed on an error too, so the one-line error starts on a line of its own
    with tqdm(total=opt.samples, desc="mix", unit="sample", disable=not opt.progress) as bar:
        if opt.index_only:
            batches = ((plan.schedule.rows(s, opt.rank, opt.world_size), None)
                       for s in range(opt.start_step, opt.start_step + steps))
        else:
            loader = LolaDataLoader(plan, opt.rank, opt.world_size, workers, opt.start_step, steps)
            batches = ((_rows_of(b), b) for b in loader)
        done, per_batch = 0, []
        for rows, batch in batches:
            take = min(len(rows), opt.samples - done)
            labels = (rows.dataset[:take] if opt.index_only
                      else np.array([spec_index[int(d)] for d in rows.dataset[:take]]))
            rows = Rows(rows.global_index[:take], labels, rows.episode[:take], rows.frame[:take])
            if batch is not None:
                audit.add(batch, take)
                if opt.on_batch:
                    opt.on_batch(batch, take)
            batch_counts = np.bincount(labels, minlength=len(present))
            if take == per_step:  # the running deviation is taken at whole-batch boundaries
                per_batch.append(batch_counts)
            counts += batch_counts
            for k in np.unique(labels):
                first_seen.setdefault(int(k), int(rows.global_index[np.argmax(labels == k)]))
            if opt.dump_index:
                dump.append(rows)
            done += take
            bar.update(take)
    seconds = time.perf_counter() - t0
    targets = np.array([float(m.target) for m in present])
    report = _report(plan, opt, counts, done, seconds, steps, _max_running_deviation(per_batch, targets))
    report["workers"] = workers
    report["fill"] = audit.to_json() if audit else None
    report["filters"] = {m.entry.name: f.to_json() for m, f in zip(present, plan.filtering) if f}
    for row in report["fill"] or []:  # the audit rows say how many anchors the filters left
        if row["dataset"] in report["filters"]:
            row["filtered"] = report["filters"][row["dataset"]]
    print(render_table(report))
    if report["filters"]:
        print(render_filters(report["filters"]))
    if audit:
        print(render_audit(report["fill"]))
    if opt.report:
        atomic_write_json(opt.report, report)
    if opt.dump_index:
        _write_index(opt.dump_index, dump, [m.entry.name for m in present],
                     [plan.spec.datasets.index(m.entry) for m in present])
    if opt.preview:
        from lola_data.stream.preview import write_preview

        write_preview(opt.preview, plan, first_seen, report)
    if opt.html:
        from lola_data.view.html import write_html

        write_html(opt.html, plan, report)
    if opt.strict and audit:
        audit.check_strict()
    return report


def _report(plan: StreamPlan, opt: MixOptions, counts: np.ndarray, samples: int, seconds: float, steps: int,
            deviation: float) -> dict:
    by_name = {m.store_name: int(c) for m, c in zip(plan.mixture.present, counts)}
    datasets = []
    for m in plan.mixture.members:
        count = by_name.get(m.store_name, 0) if m.present else 0
        datasets.append({"name": m.entry.name, "store_name": m.store_name, "present": m.present,
                         "paper_weight": m.entry.weight, "target_fraction": float(m.target), "count": count,
                         "fraction": count / samples if samples else 0.0, "episodes": m.episodes, "frames": m.frames,
                         "note": m.entry.note})
    return {"spec": plan.spec.path, "spec_fingerprint": plan.spec.fingerprint, "store": str(plan.mixture.store),
            "samples": samples, "seed": plan.seed, "batch_size": plan.global_batch, "rank": opt.rank,
            "world_size": opt.world_size, "start_step": opt.start_step, "steps": steps,
            "assembled": not opt.index_only, "seconds": round(seconds, 3),
            "samples_per_second": round(samples / seconds, 1) if seconds else None,
            "weighting": plan.spec.weighting, "paper_weight_total": plan.spec.total_weight,
            "missing": plan.mixture.missing, "renormalized": bool(plan.mixture.missing),
            "max_running_deviation": deviation, "datasets": datasets}


def render_table(report: dict) -> str:
    lines = [f"{'dataset':<34} {'weight':>7} {'target':>8} {'count':>8} {'realized':>8}"]
    for d in report["datasets"]:
        shown = d["name"] if d["present"] else f"{d['name']} (missing)"
        lines.append(f"{shown:<34} {d['paper_weight']:>7g} {d['target_fraction']:>8.3%} {d['count']:>8d} "
                     f"{d['fraction']:>8.3%}")
    speed = f", {report['samples_per_second']} samples/s" if report["samples_per_second"] else ""
    if report["assembled"]:
        speed += f", {report['workers']} workers" if report["workers"] else ", in-process"
    dev = report["max_running_deviation"]
    shown = "n/a (less than one batch)" if dev is None else f"{dev:.2f} samples"
    lines.append(f"{report['samples']} samples ({'assembled' if report['assembled'] else 'index only'}{speed}), "
                 f"batch {report['batch_size']}, seed {report['seed']}, rank {report['rank']}/{report['world_size']}, "
                 f"max running deviation {shown}")
    return "\n".join(lines)


def _write_index(path: Path, parts: list[Rows], names: list[str], spec_index: list[int]) -> None:
    cat = {f: np.concatenate([getattr(p, f) for p in parts]) if parts else np.array([], np.int64)
           for f in ("global_index", "dataset", "episode", "frame")}
    table = pa.table({"global_index": cat["global_index"],
                      "dataset": pa.DictionaryArray.from_arrays(pa.array(cat["dataset"], pa.int32()), pa.array(names)),
                      "dataset_index": pa.array(np.asarray(spec_index, np.int32)[cat["dataset"]]),
                      "episode_index": cat["episode"], "frame_index": cat["frame"]})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    atomic_write(Path(path), sink.getvalue().to_pybytes())
