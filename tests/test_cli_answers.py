"""The answers a new user's first hour still got wrong: each bad input is one line with the right
exit status (2 usage, 1 bad data) naming the fix, an output that cannot be written is refused
before any work, and what a command skipped, found done or changed is said, not left to find."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from lola_data.cli import main
from shared_fixtures import FIXTURES
from stream_helpers import arm_store, spec_text, write_indexed

BRIDGE = FIXTURES / "rlds" / "bridge_dataset"
MIX = "mix --spec {spec} --store {store} --index-only --samples 24"


@pytest.fixture(scope="module")
def paths(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("answers")
    store, _ = arm_store(root)
    (root / "light.yaml").write_text(spec_text([{"name": "arm", "weight": 1}], views=["primary", "wrist"],
                                               history={"frames": 2, "spacing_s": 0.1}))  # cheap to train on
    (root / "amr.yaml").write_text(spec_text([{"name": "amr", "weight": 1}], views=["primary", "wrist"]))
    half = root / "half" / "bridge_dataset" / "1.0.0"  # a download that stopped after dataset_info.json
    half.mkdir(parents=True)
    shutil.copy(BRIDGE / "1.0.0" / "dataset_info.json", half)
    old = root / "old_store"  # a LeRobot v2.1 dataset copied into a store as it was
    shutil.copytree(store / "arm", old / "arm_v21")
    info = json.loads((old / "arm_v21" / "meta" / "info.json").read_text())
    (old / "arm_v21" / "meta" / "info.json").write_text(json.dumps(info | {"codebase_version": "v2.1"}))
    return {"root": str(root), "store": str(store), "spec": str(root / "arm.yaml"), "light": str(root / "light.yaml"), "typo_spec": str(root / "amr.yaml"),
            "half": str(root / "half"), "old": str(old), "out": str(root / "out"), "rlds": str(BRIDGE.parent)}


def one_line(err: str) -> list[str]:
    """The lines a user reads, without tqdm's bars (closed before the error line)."""
    return [line for line in err.splitlines() if line.strip() and "|" not in line]


def run_case(template: str, paths: dict, capsys, **extra) -> tuple[int, str]:
    rc = main(template.format(**paths, **extra).split())
    err = capsys.readouterr().err
    lines = one_line(err)
    assert len(lines) == 1 and "Traceback" not in err, err
    return rc, lines[0]


# --- an output that cannot be written is found before any work ------------------------------------

def _chattr(flag: str, folder: Path) -> bool:
    return subprocess.run(["chattr", flag, str(folder)], capture_output=True).returncode == 0


@pytest.fixture(scope="module")
def read_only(tmp_path_factory):
    """A folder nobody can write into, root included (root ignores mode bits: it gets the immutable
    flag as well)."""
    folder = tmp_path_factory.mktemp("ro")
    folder.chmod(0o555)
    immutable = os.geteuid() == 0 and _chattr("+i", folder)
    if os.geteuid() == 0 and not immutable:
        pytest.skip("running as root without chattr +i: no folder is read-only to this process")
    yield str(folder)
    if immutable:
        _chattr("-i", folder)
    folder.chmod(0o755)


READ_ONLY = [
    (f"{MIX} --report {{ro}}/r.json", "argument --report: {ro}/r.json: cannot write into {ro}"),
    (f"{MIX} --preview {{ro}}/p.png", "argument --preview: {ro}/p.png: cannot write into {ro}"),
    ("convert oxe {rlds} --out {ro}/s --max-episodes 1", "argument --out: {ro}/s: cannot write into {ro}"),
    ("train --store {store} --spec {spec} --out {ro}/run --steps 1", "argument --out: {ro}/run: cannot write into {ro}"),
    ("train --store {store} --spec {spec} --out {ro} --steps 1", "argument --out: {ro}: cannot write into {ro}"),
]


@pytest.mark.parametrize("template,fragment", READ_ONLY, ids=[c[0][:50] for c in READ_ONLY])
def test_an_output_that_cannot_be_written_is_a_usage_line_before_any_work(template, fragment, paths, read_only,
                                                                          capsys):
    rc, line = run_case(template, paths, capsys, ro=read_only)
    assert rc == 2 and fragment.format(ro=read_only) in line, line
    assert os.listdir(read_only) == []


# --- diagnoses that name the real problem and its fix -----------------------------------------------

DIAGNOSES = [
    ("convert oxe {half} --out {out}/s", 1,
     "{half}/bridge_dataset/1.0.0: has dataset_info.json but no features.json"),
    ("convert oxe {half}/bridge_dataset --out {out}/s", 1,
     "{half}/bridge_dataset/1.0.0: has dataset_info.json but no features.json"),
    ("train --config {root}/nope.yaml --store {store} --spec {spec} --out {out}/r", 2,
     "--config: {root}/nope.yaml: no such file"),
    ("export {store} --format lerobot-v2.1 --out {out}/x", 2,
     "{store}: is a store, not a dataset; name one of its datasets: {store}/arm"),
    ("export {store}/amr --format lerobot-v2.1 --out {out}/x", 2, "no dataset 'amr' in {store} (did you mean 'arm'?)"),
    ("export --store {store} amr --format lerobot-v2.1 --out {out}/x", 2, "no dataset 'amr' in {store}"),
    ("edit {store} recompute-stats", 2, "{store}: is a store, not a dataset"),
    ("inspect {old}", 1, "codebase_version 'v2.1', expected 'v3.0'; `lola-data convert lerobot {old}/arm_v21 --out"),
    ("validate {old}", 1, "`lola-data convert lerobot {old}/arm_v21 --out NEW_STORE` converts it to v3.0"),
    ("mix --spec {typo_spec} --store {store} --index-only", 1, "did you mean 'arm' for 'amr'?"),
    ("inspect", 2, "the store is required: --store STORE (or STORE as the first argument)"),
    ("validate {store} --store {old}", 2, "two stores given: --store {old} and {store}; pass one"),
    ("cache build", 2, "the store is required"),
]


@pytest.mark.parametrize("template,code,fragment", DIAGNOSES, ids=[c[0][:50] for c in DIAGNOSES])
def test_a_bad_input_is_one_line_naming_the_problem_and_the_fix(template, code, fragment, paths, capsys):
    rc, line = run_case(template, paths, capsys)
    assert rc == code and fragment.format(**paths) in line, line


def test_every_verb_takes_the_store_as_dash_dash_store_and_as_the_positional_alias(paths, capsys):
    for verb in ("inspect", "validate", "cache build"):
        assert main([*verb.split(), paths["store"]]) == 0
        positional = capsys.readouterr().out
        assert main([*verb.split(), "--store", paths["store"]]) == 0
        assert capsys.readouterr().out == positional and "arm" in positional
    out = Path(paths["out"]) / "exported"
    assert main(["export", "--store", paths["store"], "arm", "--format", "lerobot-v2.1", "--out", str(out)]) == 0
    assert json.loads((out / "meta" / "info.json").read_text())["codebase_version"] == "v2.1"


# --- surprises made explicit -------------------------------------------------------------------------

def _split_lengths() -> dict[str, int]:
    info = json.loads((BRIDGE / "1.0.0" / "dataset_info.json").read_text())  # TFDS's own metadata
    return {s["name"]: sum(int(n) for n in s["shardLengths"]) for s in info["splits"]}


def test_convert_oxe_names_the_splits_it_leaves_and_a_second_run_says_already_complete(tmp_path, capsys):
    argv = ["convert", "oxe", str(BRIDGE.parent), "--out", str(tmp_path / "s"), "--max-episodes", "2", "--no-cache"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    others = {name: n for name, n in _split_lengths().items() if name != "train"}
    assert others, "the Bridge sample has a split besides train"
    left = ", ".join(f"{name} ({n} episodes)" for name, n in others.items())
    assert f"bridge_dataset: converting split 'train'; not converted: {left}" in out, out
    assert "2 episodes, " in out
    assert main(argv) == 0
    again = capsys.readouterr().out
    assert "already complete: the store holds every episode asked for (bridge_dataset: 2 episodes)" in again
    assert "0 episodes, 0 frames" not in again


def test_cache_build_with_nothing_to_do_says_so_and_takes_the_aliases_of_convert(tmp_path, capsys):
    write_indexed(tmp_path / "s", "bridge_dataset", [12, 9], ("primary",))
    argv = ["cache", "build", "--store", str(tmp_path / "s"), "--datasets", "bridge"]  # the OXE registry's alias
    assert main(argv) == 0
    built = capsys.readouterr().out
    assert built.startswith("ok  bridge_dataset: 21 frames, 1 cameras") and "s), resize stretch" in built, built
    assert main(argv) == 0
    fresh = capsys.readouterr().out
    assert "ok  bridge_dataset: cache already fresh, nothing to do (21 frames, 1 cameras" in fresh, fresh
    assert "resize" not in fresh


def test_the_preview_suffix_picks_its_format_and_another_suffix_is_refused_before_sampling(paths, tmp_path, capsys):
    for name, magic in (("p.jpg", b"\xff\xd8\xff"), ("p.png", b"\x89PNG\r\n\x1a\n")):  # the formats' signatures
        argv = ["mix", "--spec", paths["spec"], "--store", paths["store"], "--samples", "12", "--workers", "0",
                "--preview", str(tmp_path / name)]
        assert main(argv) == 0, capsys.readouterr().err
        assert (tmp_path / name).read_bytes().startswith(magic), name
    capsys.readouterr()
    rc, line = run_case(f"{MIX} --preview {{out}}.gif", paths, capsys)
    assert rc == 2 and "--preview" in line and ".gif: the suffix picks the format: .png, .jpg, .jpeg" in line
    assert capsys.readouterr().out == ""  # refused before any sampling


def test_ctrl_c_promises_a_resume_only_where_one_exists(paths, capsys, monkeypatch):
    import lola_data.stream.run
    import lola_data.train.trainer

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lola_data.stream.run, "run_mix", interrupted)
    monkeypatch.setattr(lola_data.train.trainer, "train", interrupted)
    assert main(MIX.format(**paths).split()) == 130
    assert capsys.readouterr().err == "lola-data: interrupted\n"  # mix writes nothing to resume from
    assert main(f"train --store {paths['store']} --spec {paths['spec']} --out {paths['out']}/r".split()) == 130
    assert capsys.readouterr().err.endswith("lola-data: interrupted; re-run the same command to resume\n")


def test_more_workers_than_cores_is_one_warning_and_runs_on_the_cores(paths, tmp_path, capsys):
    cores = len(os.sched_getaffinity(0))
    report = tmp_path / "r.json"
    argv = ["mix", "--spec", paths["spec"], "--store", paths["store"], "--samples", "24", "--workers", "1000",
            "--report", str(report)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert (f"lola-data: warning: --workers 1000 is more than the {cores} CPU cores this process may use; "
            f"running {cores}") in err
    assert "UserWarning" not in err and "worker processes in total" not in err  # torch's own warning
    assert json.loads(report.read_text())["workers"] == cores


# --- train: a resume keeps its schedule; one seed rule with mix ---------------------------------------

TINY = ("model:\n  state_dim: 6\n  action: {horizon: 8, dim: 4}\n"  # the defaults' tiny model, sized to the spec
        "global_batch: 2\nlr: 1.0e-3\nwarmup: 2\nmin_lr_ratio: 0.1\nlog_every: 1000\nckpt_every: 5\n")


def documented_lrs(steps: int, lr: float = 1e-3, warmup: int = 2, floor: float = 0.1) -> list[float]:
    """docs/training.md's schedule: linear warmup, then a cosine down to floor x lr at the last step."""
    import math

    return [lr * (s + 1) / warmup if s < warmup else
            lr * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * (s - warmup) / (steps - warmup))))
            for s in range(steps)]


def test_a_resume_to_more_steps_is_refused_because_10_plus_10_steps_are_not_a_20_step_run(paths, tmp_path, capsys):
    (tmp_path / "tiny.yaml").write_text(TINY)
    run = tmp_path / "run"

    def train(steps: int, *extra: str) -> int:
        return main(["train", "--config", str(tmp_path / "tiny.yaml"), "--store", paths["store"], "--spec",
                     paths["light"], "--out", str(run), "--steps", str(steps), *extra])

    assert train(10) == 0
    ten = json.loads((run / "train_log.json").read_text())
    capsys.readouterr()
    rc, line = run_case("train --config {cfg} --store {store} --spec {light} --out {run} --steps 20", paths, capsys,
                        cfg=tmp_path / "tiny.yaml", run=run)
    assert rc == 1 and "resuming would change the run's learning-rate schedule (steps 10 -> 20)" in line, line
    assert "pass --steps 10 to finish it" in line and "train --fresh" in line and f"--init-from {run}" in line
    assert json.loads((run / "train_log.json").read_text()) == ten  # refused before any step
    assert train(20, "--fresh") == 0
    twenty = json.loads((run / "train_log.json").read_text())
    assert ten["lrs"] == pytest.approx(documented_lrs(10)) and twenty["lrs"] == pytest.approx(documented_lrs(20))
    assert len(twenty["losses"]) == 20 and len(ten["losses"]) == 10
    # why the resume is refused: the first 10 steps of a 20-step run take other rates than a 10-step run
    assert twenty["lrs"][:10] != pytest.approx(ten["lrs"])
    # the same length resumes, and says there is nothing left
    assert train(20) == 0 and "is already at step 20" in capsys.readouterr().out


def test_mix_and_train_take_the_seed_of_the_spec_unless_one_is_given(paths, tmp_path, capsys):
    import yaml

    spec_seed = yaml.safe_load(Path(paths["light"]).read_text())["seed"]
    (tmp_path / "tiny.yaml").write_text(TINY)
    assert main(f"{MIX.replace('{spec}', '{light}')} --report {tmp_path}/mix.json".format(**paths).split()) == 0
    assert json.loads((tmp_path / "mix.json").read_text())["seed"] == spec_seed
    for extra, seed in (([], spec_seed), (["--seed", "5"], 5)):
        run = tmp_path / f"run{seed}"
        assert main(["train", "--config", str(tmp_path / "tiny.yaml"), "--store", paths["store"], "--spec",
                     paths["light"], "--out", str(run), "--steps", "1", *extra]) == 0
        assert json.loads((run / "train_log.json").read_text())["config"]["seed"] == seed
    assert f"seed {spec_seed} (the spec's, as mix takes it)" in capsys.readouterr().out


@pytest.fixture
def no_hub(tmp_path, monkeypatch):
    """An empty Hugging Face cache and a hub endpoint on a closed local port (no test leaves 127.0.0.1)."""
    import socket

    from huggingface_hub import constants

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again when the block ends: connecting is refused
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hf-cache"))
    monkeypatch.setattr(constants, "ENDPOINT", f"http://127.0.0.1:{port}")
    for name in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"):
        monkeypatch.delenv(name, raising=False)
    return port


def test_a_hub_checkpoint_that_cannot_be_had_is_one_line_naming_vlm_dir_and_the_offline_variable(
        paths, no_hub, monkeypatch, capsys):
    argv = f"train --config lola-10b --store {paths['store']} --spec {paths['spec']} --out {paths['out']}/q".split()
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert main(argv) == 1
    err = [line for line in one_line(capsys.readouterr().err) if "warning:" not in line]
    assert len(err) == 1 and "Qwen/Qwen2.5-VL-7B-Instruct: not in the local Hugging Face cache" in err[0], err
    assert "HF_HUB_OFFLINE=1 forbids downloading it; pass --vlm DIR" in err[0]
    monkeypatch.delenv("HF_HUB_OFFLINE")
    assert main(argv) == 1
    err = [line for line in one_line(capsys.readouterr().err) if "warning:" not in line]
    assert len(err) == 1 and f"127.0.0.1:{no_hub} cannot be reached (Connection refused)" in err[0], err
    assert "pass --vlm DIR" in err[0] and "offline, set HF_HUB_OFFLINE=1" in err[0]


def test_a_reader_that_leaves_early_is_not_reported_as_a_defect(paths):
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "lola_data.cli", "inspect", "--store", paths["store"]],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # `lola-data inspect STORE | true`: the pipe is gone before the table is written
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141 and err == "", err  # 128 + SIGPIPE, as a shell tool; no "unexpected"
