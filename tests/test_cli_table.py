"""Every verb checks its input: a table of (argv, exit status, message fragment), run in-process
through `main(argv)`. Usage mistakes exit 2, bad data exits 1; none prints a traceback or falls
through to the 'unexpected' path (exit 70)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from lola_data.cache import build_store_cache
from lola_data.cli import UNEXPECTED_EXIT, main
from shared_fixtures import FIXTURES
from stream_helpers import arm_store, write_indexed

BRIDGE = FIXTURES / "rlds" / "bridge_dataset"
PROGRESS = re.compile(r"\d+/\d+ \[[^\]]*/s\]$")  # a tqdm bar line, closed before the error line
PRETRAIN = str(Path(__file__).parents[1] / "mixtures" / "pretrain.yaml")


@pytest.fixture(scope="module")
def paths(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("table")
    store, _ = arm_store(root)
    (root / "afile.txt").write_text("not a folder\n")
    (root / "empty").mkdir()
    (root / "tiny.mcap").write_bytes(b"\x89MCA")  # shorter than the 8-byte magic
    (root / "bad_registry.yaml").write_text("bridge_dataset:\n  fps: -5\n")
    (root / "script_list.yaml").write_text("- {seconds: 0.2, left_y: 0.5}\n")
    write_indexed(root / "partial", "bridge_dataset", [12], ("primary",))
    broken = root / "broken"
    write_indexed(broken, "arm", [12, 9], ("primary", "wrist"))
    build_store_cache(broken, progress=False)
    blob = broken / "arm" / "lola" / "cache" / "primary.224.jpg"
    blob.write_bytes(blob.read_bytes()[: blob.stat().st_size // 2])
    return {"store": str(store), "spec": str(root / "arm.yaml"), "file": str(root / "afile.txt"),
            "empty": str(root / "empty"), "dataset": str(store / "arm"), "tiny_mcap": str(root / "tiny.mcap"),
            "bad_registry": str(root / "bad_registry.yaml"), "broken": str(broken), "bridge": str(BRIDGE),
            "rlds": str(BRIDGE.parent), "out": str(root / "out"), "pretrain": PRETRAIN, "root": str(root),
            "partial": str(root / "partial")}


MIX = "mix --spec {spec} --store {store} --index-only"
TRAIN = "train --store {store} --spec {spec} --out {out}/run"
CASES = [
    # numbers: zero and negative values are errors, never a default
    (f"{TRAIN} --steps 0", 2, "argument --steps: must be an integer >= 1, got '0'"),
    (f"{TRAIN} --steps -2", 2, "argument --steps: must be an integer >= 1"),
    (f"{TRAIN} --global-batch 0", 2, "argument --global-batch: must be an integer >= 1"),
    (f"{TRAIN} --global-batch -4", 2, "argument --global-batch: must be an integer >= 1"),
    (f"{TRAIN} --batch-size 0", 2, "argument --batch-size: must be an integer >= 1"),
    (f"{TRAIN} --seed -1", 2, "argument --seed: must be an integer >= 0"),
    (f"{MIX} --batch-size 0", 2, "argument --batch-size: must be an integer >= 1"),
    (f"{MIX} --batch-size -5", 2, "argument --batch-size: must be an integer >= 1"),
    (f"{MIX} --samples 0", 2, "argument --samples: must be an integer >= 1"),
    (f"{MIX} --samples -1", 2, "argument --samples: must be an integer >= 1"),
    (f"{MIX} --samples many", 2, "argument --samples: must be an integer, got 'many'"),
    (f"{MIX} --world-size 0", 2, "argument --world-size: must be an integer >= 1"),
    (f"{MIX} --rank 3 --world-size 2", 1, "--rank 3 is not below --world-size 2"),
    (f"{MIX} --rank -1", 2, "argument --rank: must be an integer >= 0"),
    (f"{MIX} --start-step -1", 2, "argument --start-step: must be an integer >= 0"),
    (f"{MIX} --seed -3", 2, "argument --seed: must be an integer >= 0"),
    (f"{MIX} --workers -1", 2, "argument --workers: must be an integer >= 0"),
    (f"{MIX} --world-size 5", 1, "global batch 12 does not divide by world size 5"),
    ("convert oxe {rlds} --out {out}/s --max-episodes 0", 2, "argument --max-episodes: must be an integer >= 1"),
    ("convert oxe {rlds} --out {out}/s --ray-cpus 0", 2, "argument --ray-cpus: must be an integer >= 1"),
    ("convert franka {tiny_mcap} --out {out}/s --fps -20", 2, "argument --fps: must be an integer >= 1"),
    ("convert franka {tiny_mcap} --out {out}/s --fps 0", 2, "argument --fps: must be an integer >= 1"),
    ("teleop record --input scripted:x.yaml --out {out}.mcap --instruction go --seconds -1", 2,
     "argument --seconds: must be a number > 0"),
    ("convert oxe {rlds} --out {out}/s --registry {bad_registry}", 1, "bridge_dataset: fps must be a number > 0"),
    ("cache build {store} --history-cameras nosuch", 1, "--history-cameras: no camera 'nosuch'"),
    ("cache build {store} --history-cameras wirst", 1, "did you mean 'wrist'?"),
    ("cache build {store} --jpeg-quality 500", 2, "argument --jpeg-quality: must be an integer from 1 to 100"),
    ("cache build {store} --image-size 0", 2, "argument --image-size: must be an integer from 16 to 1024"),
    # files and folders
    (f"{MIX} --report /nonexistent/dir/r.json", 2, "the folder /nonexistent/dir does not exist"),
    ("mix --spec nope.yaml --store {store}", 2, "argument --spec: nope.yaml: no such file"),
    ("mix --spec {spec} --store {file}", 2, "is a file, not a folder"),
    ("mix --store {store}", 2, "the following arguments are required: --spec"),
    ("mix --spec {broken}/x.yaml --store {store}", 2, "no such file"),
    ("mix --spec {spec} --store {broken} --samples 24", 1, "primary.224.jpg: damaged sampling cache"),
    ("convert oxe {file} --out {out}/s", 2, "is a file, not a folder"),
    ("convert oxe {rlds} --out {file}", 2, "argument --out: {file}: is a file, not a folder"),
    ("convert oxe {rlds} --out {file}/sub", 2, "is a file, not a folder"),
    ("convert oxe {rlds} --out {out}/s --registry nope.yaml", 2, "argument --registry: nope.yaml: no such file"),
    ("convert oxe {empty} --out {out}/s", 1, "neither a TFDS data_dir"),
    ("convert franka {tiny_mcap} --out {out}/s", 1, "not a readable MCAP file"),
    ("convert agibot /nonexistent --out {out}/s", 2, "argument SRC: /nonexistent: no such folder"),
    ("convert agibot {empty} --out {out}/s --cameras heda", 1, "--cameras: no AgiBot camera 'heda' (did you mean 'head'?)"),
    ("convert agibot {empty} --out {out}/s --tasks 327,x", 2, "argument --tasks: must be comma-separated integers"),
    ("convert oxe {rlds} --out {out}/s --datasets bridge,", 2, "argument --datasets: must be comma-separated names"),
    ("teleop record --input scripted:x.yaml --out /nonexistent/dir/x.mcap --instruction go", 2,
     "the folder /nonexistent/dir does not exist"),
    ("teleop record --input scripted:x.yaml --out {out}.mcap", 2, "the following arguments are required: --instruction"),
    (f"{TRAIN} --config tiyn", 1, "no training config 'tiyn' (did you mean 'tiny'?)"),
    (f"{TRAIN} --out {{file}}", 2, "argument --out: {file}: is a file, not a folder"),
    ("train --store {store} --spec {spec}", 1, "train needs --out"),
    ("demo --out {file}", 2, "argument --out: {file}: is a file, not a folder"),
    ("bench --samples 0", 2, "argument --samples: must be an integer >= 1"),
    # stores that are not stores
    ("inspect {empty}", 1, "no datasets here"),
    ("inspect {dataset}", 1, "is one dataset's folder, not a store; pass the folder above it"),
    ("inspect {file}", 2, "is a file, not a folder"),
    ("validate /nonexistent/store", 2, "/nonexistent/store: no such folder"),
    ("cache build {empty}", 1, "no datasets here"),
    ("cache build {dataset}", 1, "is one dataset's folder"),
    ("cache build {store} --datasets amr", 1, "no dataset 'amr' (did you mean 'arm'?)"),
    # hints that lead somewhere
    ("train --store {partial} --spec {pretrain} --out {out}/r", 1, "26 of 27 datasets are not in"),
    ("train --store {partial} --spec {pretrain} --out {out}/r", 1, "--allow-missing"),
    ("mix --spec {pretrain} --store {partial} --index-only", 1, "--allow-missing"),
    ("mix --spec {pretrain} --store {store} --index-only", 1, "none of the spec's datasets is in"),
    ("frobnicate", 2, "invalid choice: 'frobnicate'"),
]


def _argv(template: str, paths: dict[str, str]) -> list[str]:
    return template.format(**paths).split()


@pytest.mark.parametrize("template,code,fragment", CASES, ids=[c[0][:60] for c in CASES])
def test_cli_case(template, code, fragment, paths, capsys):
    rc = main(_argv(template, paths))
    err = capsys.readouterr().err
    fragment = fragment.format(**paths)
    assert rc == code, err
    assert fragment in err, err
    lines = [line for line in err.splitlines() if line.strip() and not PROGRESS.search(line)
             and not line.startswith("lola-data: warning:")]
    assert len(lines) == 1 and "Traceback" not in err, err


def test_no_case_reaches_the_unexpected_path():
    assert UNEXPECTED_EXIT not in {code for _, code, _ in CASES}


def test_an_unexpected_exception_is_one_line_and_debug_shows_the_traceback(paths, capsys, monkeypatch):
    import lola_data.store.summary as summary

    def broken(root):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(summary, "render", broken)
    assert main(["inspect", paths["store"]]) == UNEXPECTED_EXIT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unexpected ZeroDivisionError" in err and "re-run with --debug" in err
    assert main(["inspect", paths["store"], "--debug"]) == UNEXPECTED_EXIT
    assert "Traceback" in capsys.readouterr().err


def test_version_help_and_usage_errors_in_a_real_process(paths):
    def run(*argv):
        return subprocess.run([sys.executable, "-m", "lola_data.cli", *argv], capture_output=True, text=True)

    v = run("--version")
    assert v.returncode == 0 and v.stdout.startswith("lola-data 0.")
    bad = run("mix", "--spec", paths["spec"], "--store", paths["store"], "--world-size", "0")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("lola-data mix: error: argument --world-size: must be an integer >= 1, got '0' "
                          "(see lola-data mix --help)\n")
    h = run("cache", "build", "--help")
    text = " ".join(h.stdout.split())
    assert h.returncode == 0 and "16..1024 (default: 224)" in text and "JPEG quality, 1..100 (default: 90)" in text


def test_every_option_has_help():
    from lola_data.cli import build_parser
    import argparse

    def walk(p, name):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sub_name, child in a.choices.items():
                    yield from walk(child, f"{name} {sub_name}")
            elif a.help is None:
                yield f"{name} {'/'.join(a.option_strings) or a.dest}"

    assert list(walk(build_parser(), "lola-data")) == []


def test_a_teleop_script_written_as_a_plain_list_records(paths, tmp_path, capsys):
    out = tmp_path / "ep.mcap"
    rc = main(["teleop", "record", "--input", f"scripted:{paths['root']}/script_list.yaml", "--out", str(out),
               "--instruction", "push the block", "--seconds", "1"])
    assert rc == 0, capsys.readouterr().err
    # the 0.2 s script: 10 steps of the 50 Hz control loop, 4 records at 20 Hz
    assert out.stat().st_size > 0 and "recorded 10 control steps, 4 proprio records" in capsys.readouterr().out


def test_a_tfds_name_folder_is_accepted_as_source(tmp_path, capsys):
    rc = main(["convert", "oxe", str(BRIDGE), "--out", str(tmp_path / "s"), "--max-episodes", "2", "--no-cache"])
    assert rc == 0, capsys.readouterr().err
    assert (tmp_path / "s" / "bridge_dataset" / "meta" / "info.json").exists()


def test_fewer_samples_than_a_batch_say_so(paths, capsys):
    assert main(_argv(f"{MIX} --samples 5", paths)) == 0
    out, err = capsys.readouterr()
    assert "5 samples are not a whole number of this rank's batches of 12" in err
    assert "max running deviation n/a (less than one batch)" in out


def test_a_deprecated_spelling_still_works_and_says_which_to_use(paths, capsys):
    from lola_data.cli import build_parser

    args = build_parser().parse_args(_argv("train --global-batch 8 --params", paths))
    assert args.batch_size == 8
    assert "warning: --global-batch is deprecated; use --batch-size" in capsys.readouterr().err
