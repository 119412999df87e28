"""`lola-data mix` on a store holding a subset of the paper's datasets."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from lola_data.cache import build_store_cache
from lola_data.cli import main
from memory_probe import tree, usage
from stream_helpers import spec_text, write_indexed

PRETRAIN = str(Path(__file__).parents[1] / "mixtures" / "pretrain.yaml")
PRESENT = {"fractal20220817_data": ("fractal20220817_data", 14.3), "bridge_orig": ("bridge_dataset", 13.3),
           "ucsd_kitchen_dataset_converted_externally_to_rlds": ("ucsd_kitchen_dataset_converted_externally_to_rlds", 0.05)}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("mix") / "store"
    for i, name in enumerate(PRESENT):
        write_indexed(root, name, [20, 9 + i], ("primary", "wrist"))
    build_store_cache(root, progress=False)
    return root


def _mix(store, tmp, *extra):
    return main(["mix", "--spec", PRETRAIN, "--store", str(store), "--batch-size", "100", *extra])


def test_missing_datasets_are_a_one_line_error_without_allow_missing(store, capsys):
    assert _mix(store, None, "--samples", "10") == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pretrain.yaml:" in err
    assert "24 of 27 datasets are not in" in err and "--allow-missing" in err


def test_allow_missing_renormalizes_says_so_and_reports_every_dataset(store, tmp_path, capsys):
    report, index, preview = tmp_path / "r.json", tmp_path / "i.parquet", tmp_path / "p.png"
    assert _mix(store, tmp_path, "--allow-missing", "--samples", "1000", "--report", str(report),
                "--dump-index", str(index), "--preview", str(preview)) == 0
    captured = capsys.readouterr()
    assert "warning: 24 of 27 datasets" in captured.err and "renormalized" in captured.err
    r = json.loads(report.read_text())
    assert r["samples"] == 1000 and r["batch_size"] == 100 and r["seed"] == 0 and r["renormalized"]
    assert len(r["datasets"]) == 27 and len(r["missing"]) == 24
    total = sum(w for _, w in PRESENT.values())
    by_name = {d["name"]: d for d in r["datasets"]}
    for store_name, (name, weight) in PRESENT.items():
        d = by_name[name]
        assert d["present"] and d["store_name"] == store_name and d["paper_weight"] == weight
        assert d["target_fraction"] == pytest.approx(weight / total)
        assert abs(d["count"] - d["target_fraction"] * 1000) <= 1.5  # exact quotas, even for 0.05 / 27.65
    assert by_name["kuka"]["count"] == 0 and not by_name["kuka"]["present"]
    assert r["max_running_deviation"] <= 1.5
    assert "bridge_dataset" in captured.out and "(missing)" in captured.out

    table = pq.read_table(index)
    assert table.column_names == ["global_index", "dataset", "dataset_index", "episode_index", "frame_index"]
    assert table.num_rows == 1000 and table.column("global_index").to_pylist() == list(range(1000))
    counts = {n: c for n, c in zip(*np.unique(table.column("dataset").to_numpy(zero_copy_only=False).astype(str),
                                                return_counts=True))}
    assert counts == {d["name"]: d["count"] for d in r["datasets"] if d["count"]}
    img = cv2.imread(str(preview))
    assert img is not None and img.shape[0] > 300


def test_ranks_of_an_index_only_run_split_the_single_process_index(store, tmp_path):
    whole, parts = tmp_path / "all.parquet", [tmp_path / f"r{r}.parquet" for r in range(2)]
    assert _mix(store, tmp_path, "--allow-missing", "--index-only", "--samples", "400", "--dump-index", str(whole)) == 0
    for r, p in enumerate(parts):
        assert _mix(store, tmp_path, "--allow-missing", "--index-only", "--samples", "200", "--rank", str(r),
                    "--world-size", "2", "--dump-index", str(p)) == 0
    merged = sorted(row for p in parts for row in zip(*pq.read_table(p).drop(["dataset"]).to_pydict().values()))
    assert merged == sorted(zip(*pq.read_table(whole).drop(["dataset"]).to_pydict().values()))


def test_assembled_and_index_only_runs_agree_and_start_step_resumes(store, tmp_path):
    a, b, c = tmp_path / "a.parquet", tmp_path / "b.parquet", tmp_path / "c.parquet"
    assert _mix(store, tmp_path, "--allow-missing", "--samples", "300", "--dump-index", str(a)) == 0
    assert _mix(store, tmp_path, "--allow-missing", "--index-only", "--samples", "300", "--dump-index", str(b)) == 0
    assert pq.read_table(a).equals(pq.read_table(b))
    assert _mix(store, tmp_path, "--allow-missing", "--index-only", "--samples", "100", "--start-step", "2",
                "--dump-index", str(c)) == 0
    assert pq.read_table(c).equals(pq.read_table(a).slice(200, 100))


def test_a_store_without_caches_fails_in_one_line_before_any_work(tmp_path, capsys):
    write_indexed(tmp_path / "s", "fractal20220817_data", [10], ("primary",))
    assert main(["mix", "--spec", PRETRAIN, "--store", str(tmp_path / "s"), "--allow-missing", "--workers", "2",
                 "--samples", "10"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("lola-data: error: ") and "no sampling cache; run `lola-data cache build" in err


@pytest.mark.parametrize("workers", ["0", "2"])
def test_a_frame_damaged_mid_run_is_one_line_from_a_worker_too(tmp_path, capsys, workers):
    write_indexed(tmp_path / "s", "fractal20220817_data", [30], ("primary",))
    build_store_cache(tmp_path / "s", progress=False)
    blob = tmp_path / "s/fractal20220817_data/lola/cache/primary.224.jpg"
    offsets = np.load(str(blob) + ".idx.npy")
    with open(blob, "r+b") as fh:  # same size, so only the decode of that frame finds it
        fh.seek(int(offsets[-2]))
        fh.write(b"\x00" * int(offsets[-1] - offsets[-2]))
    assert main(["mix", "--spec", PRETRAIN, "--store", str(tmp_path / "s"), "--allow-missing", "--workers", workers,
                 "--batch-size", "30", "--samples", "120"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("lola-data: error: ") and "primary.224.jpg: frame row 29 is damaged" in last


def _small_spec(tmp_path: Path) -> Path:
    spec = tmp_path / "small.yaml"  # batches of 12 short histories: a batch is 6 MB, not 140
    spec.write_text(spec_text([{"name": n, "weight": w} for n, (_, w) in PRESENT.items()],
                              views=["primary", "wrist"], history={"frames": 6, "spacing_s": 0.1}))
    return spec


def _mix_process(store: Path, spec: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lola_data.cli", "mix", "--spec", str(spec), "--store", str(store),
                             "--batch-size", "12", "--workers", "2", *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _peak_shared(proc: subprocess.Popen) -> int:
    """The most shared memory the run's processes held at once, sampled until it ends."""
    peak = 0
    while proc.poll() is None:
        peak = max(peak, usage(proc.pid)["shared"])
        time.sleep(0.02)
    return peak


def test_dump_index_and_report_hold_no_more_memory_than_a_plain_run(store, tmp_path):
    spec = _small_spec(tmp_path)
    plain = _mix_process(store, spec, "--samples", "360")
    plain_peak = _peak_shared(plain)
    assert plain.returncode == 0, plain.stderr.read()
    flagged = _mix_process(store, spec, "--samples", "360", "--dump-index", str(tmp_path / "i.parquet"),
                           "--report", str(tmp_path / "r.json"))
    flagged_peak = _peak_shared(flagged)
    assert flagged.returncode == 0, flagged.stderr.read()
    assert pq.read_table(tmp_path / "i.parquet").num_rows == 360
    batch = 12 * (2 * 3 * 224 * 224 + 6 * 3 * 112 * 112)  # the contract's images + history bytes
    # the pool's bound, whatever the timing: 2 workers x (prefetch 2 + 3) storages, plus one batch
    # in the consumer's hands and one in flight; kept rows that pinned their batches would hold all 30
    bound = (2 * (2 + 3) + 2) * batch
    assert 0 < plain_peak <= bound and flagged_peak <= bound, (plain_peak, flagged_peak, bound)


def test_a_killed_worker_is_one_line_exit_1_and_leaves_no_shared_memory(store, tmp_path):
    proc = _mix_process(store, _small_spec(tmp_path), "--samples", "100000")
    deadline = time.monotonic() + 60
    while len(workers := set(tree(proc.pid)) - {proc.pid}) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(workers) >= 2, proc.stderr.read()
    time.sleep(0.5)  # mid-stream
    victim = min(workers)
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("lola-data: error: DataLoader worker") and str(victim) in last and "--workers" in last
    assert not [n for n in os.listdir("/dev/shm") if any(f"_{p}_" in n for p in workers | {proc.pid})]
