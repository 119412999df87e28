"""`demo --out DIR` replaces an earlier demo's output and nothing else."""

from __future__ import annotations

from lola_data.cli import main
from lola_data.demo import MARKER, _fresh_output


def test_demo_refuses_a_folder_that_is_not_an_earlier_demo_and_a_file(tmp_path, capsys):
    keep = tmp_path / "thesis"
    keep.mkdir()
    (keep / "chapter1.tex").write_text("precious")
    assert main(["demo", "--out", str(keep)]) == 1
    assert "not empty and is not an earlier demo's output" in capsys.readouterr().err
    assert (keep / "chapter1.tex").read_text() == "precious"
    afile = tmp_path / "afile.txt"
    afile.write_text("x")
    assert main(["demo", "--out", str(afile)]) == 2  # a usage error, caught by the argument check
    assert "is a file, not a folder" in capsys.readouterr().err


def test_demo_replaces_only_its_own_earlier_output(tmp_path):
    out = tmp_path / "demo"
    _fresh_output(out)
    (out / "store").mkdir()
    _fresh_output(out)
    assert (out / MARKER).exists() and not (out / "store").exists()
