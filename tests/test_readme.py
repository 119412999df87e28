"""README.md runs as written: every Python snippet in order, and the recipe from downloaded
data to a trained checkpoint on the real Bridge sample (the shared fixtures)."""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

from lola_data.cli import main
from shared_fixtures import FIXTURES

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.M | re.S)


def test_every_python_snippet_runs_as_written(tmp_path, monkeypatch, capsys):
    snippets = _blocks("python")
    assert len(snippets) >= 2
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "readme"}
    for code in snippets:
        exec(compile(code, "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert "30 ['pick up the cube']" in out and "(3, 8)" in out and "(2, 96, 96, 3)" in out
    assert "torch.Size([4, 2, 3, 224, 224])" in out and "tensor([12, 13, 14, 15])" in out


def _recipe() -> list[str]:
    block = next(b for b in _blocks("bash") if "lola-data train" in b and "export TFDS" in b)
    return [line.split("#")[0].strip() for line in block.splitlines() if line.split("#")[0].strip()]


def _what_you_see() -> list[str]:
    """The lines of the README's "What you should see" block after the recipe."""
    shown = README.split("What you should see", 1)[1]
    return [line for line in re.search(r"```text\n(.*?)^```", shown, flags=re.M | re.S).group(1).splitlines() if line]


def test_the_recipe_runs_on_the_bridge_sample_to_a_trained_checkpoint(tmp_path, monkeypatch, capsys):
    env = {"TFDS": str(FIXTURES / "rlds"), "SPEC": str(ROOT / "mixtures" / "pretrain.yaml")}
    monkeypatch.chdir(tmp_path)
    for line in _recipe():
        if line.startswith("export "):
            name, _, value = line.removeprefix("export ").partition("=")
            assert name in env, f"the test sets {name} itself: {line}"
            monkeypatch.setenv(name, env[name])
            continue
        argv = [os.path.expandvars(a) for a in shlex.split(line)]
        assert argv[0] == "lola-data", line
        rc = main(argv[1:])
        assert rc == 0, (line, capsys.readouterr().err)
    captured = capsys.readouterr()
    out = captured.out
    for line in _what_you_see():  # the README's picture of the run is the run's, line by line
        pattern = ".*?".join(re.escape(part) for part in line.split("…"))
        assert re.search(pattern, captured.out + captured.err), line
    assert "ok  bridge_dataset: 25 episodes, 225 frames" in out
    assert re.search(r"bridge_dataset\s+13\.3\s+100\.000%\s+64\s+100\.000%", out)
    assert "trained to step 10: loss" in out
    # mix prints its fill audit, and train logs the audit of its first batches: two tables
    assert len(re.findall(r"fill audit .*\n(bridge_dataset +100% )", out)) == 2, out
    assert (tmp_path / "runs/tiny/checkpoint.pt").stat().st_size > 0 and (tmp_path / "mix.png").exists()
    # the same command resumes: nothing left to do at step 10
    train = next(line for line in _recipe() if line.startswith("lola-data train"))
    assert main([os.path.expandvars(a) for a in shlex.split(train)][1:]) == 0
    assert "is already at step 10" in capsys.readouterr().out
    # resuming with other data flags names what differs and the way out
    other = tmp_path / "other.yaml"
    other.write_text(Path(env["SPEC"]).read_text().replace("\nseed: 0", "\nseed: 1", 1))
    argv = [os.path.expandvars(a) for a in shlex.split(train)][1:]
    # another spec seed is another stream: train takes the spec's seed, as mix does
    for flag, value, problem in (("--spec", str(other), "the seed differs (--seed or the spec's seed:) (saved 0, now 1)"),
                                 ("--batch-size", "4", "the global batch differs (--batch-size)")):
        changed = argv[:argv.index(flag) + 1] + [value] + argv[argv.index(flag) + 2:]
        assert main(changed) == 1
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert problem in err and "train --fresh" in err, err


@pytest.mark.parametrize("path", sorted(set(re.findall(r"\]\(([^)#]+)", README))))
def test_readme_links_stay_inside_the_repository(path):
    assert not path.startswith(("http", "/", "..")) and (ROOT / path).exists(), path


def test_make_venv_builds_the_environment_and_runs_nothing_else():
    import shutil
    import subprocess

    if shutil.which("make") is None:
        pytest.skip("no make on this machine")
    assert "`make venv`" in README
    dry = subprocess.run(["make", "-n", "-B", "venv"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert dry.returncode == 0, dry.stderr
    assert "-m venv .venv" in dry.stdout and 'pip install -q -e ".[' in dry.stdout, dry.stdout
    assert "pytest" not in dry.stdout and "lola-data" not in dry.stdout
