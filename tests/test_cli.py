"""The command line: inspect and validate on a real store, one-line errors, stubs that say so."""

from __future__ import annotations

import json
import subprocess
import sys

from helpers import write_dataset


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "lola_data.cli", *args], capture_output=True, text=True)


def test_inspect_and_validate(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, [5, 7])
    out = _cli("inspect", str(tmp_path))
    assert out.returncode == 0
    row = next(line for line in out.stdout.splitlines() if line.startswith("ds "))
    assert row.split()[:4] == ["ds", "2", "12", "10"] and "primary 64x64" in row and "wrist 32x32 png" in row
    ok = _cli("validate", str(tmp_path))
    assert ok.returncode == 0 and "ok  ds: 2 episodes, 12 frames" in ok.stdout


def test_validate_failure_is_one_line_and_nonzero(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, [5])
    info = tmp_path / "ds/meta/info.json"
    d = json.loads(info.read_text())
    d["total_episodes"] = 4
    info.write_text(json.dumps(d))
    bad = _cli("validate", str(tmp_path))
    assert bad.returncode == 1
    assert bad.stderr.count("\n") == 1 and bad.stderr.startswith("lola-data: error: ")
    assert "info.json" in bad.stderr


def test_missing_inputs_are_one_line_errors():
    missing = _cli("inspect", "/nonexistent/store")
    assert missing.returncode == 2 and missing.stderr == (
        "lola-data inspect: error: argument STORE: /nonexistent/store: no such folder (see lola-data inspect --help)\n")
    no_store = _cli("mix", "--spec", "mixtures/pretrain.yaml", "--store", "x")
    assert no_store.returncode == 2 and "argument --store: x: no such folder" in no_store.stderr
    conv = _cli("convert", "franka", "/nonexistent/log.mcap", "--out", "store")
    assert conv.returncode == 1 and "no .mcap file or rosbag2 folder" in conv.stderr
