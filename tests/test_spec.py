"""Mixture specs: the shipped ones load; every malformed one fails with one line naming file:line: field."""

from pathlib import Path

import pytest

from lola_data.errors import SpecError
from lola_data.mixture.spec import load_spec

MIXTURES = Path(__file__).parents[1] / "mixtures"


def test_pretrain_spec_has_the_papers_27_datasets_and_numbers():
    s = load_spec(MIXTURES / "pretrain.yaml")
    w = {d.name: d.weight for d in s.datasets}
    assert len(w) == 27 and s.weighting == "fraction" and s.batch_size == 1280
    assert w["kuka"] == 14.4 and w["berkeley_fanuc_manipulation"] == 8.8 and w["agibot_world"] == 7.1
    assert round(s.total_weight, 6) == 108.6  # the paper's 108.5 plus 0.05 for each of the two "<0.1"
    text = (MIXTURES / "pretrain.yaml").read_text()
    assert "108.5" in text and "typo" in text


def test_magic_soup_plus_is_size_scaled_and_demo_loads():
    s = load_spec(MIXTURES / "oxe_magic_soup_plus.yaml")
    assert s.weighting == "size_scaled" and len(s.datasets) == 27
    assert {d.name for d in load_spec(MIXTURES / "demo.yaml").datasets} == {
        "demo_synthetic", "demo_two_cam", "demo_one_cam", "bridge_dataset", "fractal20220817_data", "agibot_world",
        "franka_teleop"}


GOOD = """name: t
sample:
  history: {frames: 25, spacing_s: 0.1}
datasets:
  - name: a
    weight: 1
  - name: b
    weight: 2
"""


@pytest.mark.parametrize("old,new,line,field,problem", [
    ("    weight: 2\n", "    wieght: 2\n", 8, "datasets[1].wieght", "did you mean 'weight'"),
    ("    weight: 2\n", "    weight: -2\n", 8, "datasets[1].weight", "must be > 0"),
    ("    weight: 2\n", "    weight: lots\n", 8, "datasets[1].weight", "must be float"),
    ("  - name: b\n    weight: 2\n", "  - weight: 2\n", 7, "datasets[1].name", "required"),
    ("  - name: b\n", "  - name: a\n", 7, "datasets[1].name", "already listed"),
    ("{frames: 25, spacing_s: 0.1}", "{frames: 0, spacing_s: 0.1}", 3, "sample.history.frames", "must be > 0"),
    ("sample:\n", "sample:\n  normalization: zscore\n", 3, "sample.normalization", "must be one of"),
    ("sample:\n", "sample:\n  resize: fill\n", 3, "sample.resize", "must be one of"),
    ("    weight: 1\n", "    weight: 1\n    views: {side: top}\n", 7, "datasets[0].views.side", "not a view slot"),
    ("    weight: 1\n", "    weight: 1\n    action_horizon: 99\n", 7, "datasets[0].action_horizon", "exceeds"),
    ("name: t\n", "name: t\nseeed: 1\n", 2, "seeed", "did you mean 'seed'"),
])
def test_each_spec_error_is_one_line_naming_file_line_and_field(tmp_path, old, new, line, field, problem):
    p = tmp_path / "bad.yaml"
    assert old in GOOD
    p.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(SpecError) as err:
        load_spec(p)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}:{line}: {field}: "), msg
    assert problem in msg


def test_invalid_yaml_and_missing_file_and_empty_list(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("datasets: [a, b\n")
    with pytest.raises(SpecError, match=r"x.yaml:2: not valid YAML"):
        load_spec(p)
    with pytest.raises(SpecError, match="cannot read"):
        load_spec(tmp_path / "none.yaml")
    p.write_text("datasets: []\n")
    with pytest.raises(SpecError, match=r"x.yaml:1: datasets: must list at least one dataset"):
        load_spec(p)


def test_fingerprint_changes_with_the_mixture_not_with_notes(tmp_path):
    a, b, c = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "c.yaml"
    a.write_text(GOOD)
    b.write_text(GOOD.replace("    weight: 1\n", "    weight: 1\n    note: hello\n"))
    c.write_text(GOOD.replace("weight: 2", "weight: 3"))
    assert load_spec(a).fingerprint == load_spec(b).fingerprint != load_spec(c).fingerprint
