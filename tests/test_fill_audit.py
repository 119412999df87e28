"""The fill audit: what each dataset really filled, in the mix report; --strict refuses gaps; NaN
in state or actions never reaches a batch."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lola_data.cache import build_store_cache
from lola_data.cli import main
from stream_helpers import spec_text, write_indexed


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("audit") / "store"
    write_indexed(root, "arm", [30, 12], ("primary", "secondary", "wrist"), fps=10)
    write_indexed(root, "duo", [20], ("primary", "wrist"), fps=5)
    build_store_cache(root, progress=False)
    return root


def _mix(tmp_path, store, datasets, *extra, **sample):
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(datasets, **sample))
    report = tmp_path / "report.json"
    code = main(["mix", "--spec", str(spec), "--store", str(store), "--samples", "240", "--report", str(report),
                 *extra])
    return code, (json.loads(report.read_text()) if report.exists() else None)


def test_the_report_counts_filled_slots_real_history_and_distinct_frames(tmp_path, store, capsys):
    code, report = _mix(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "duo", "weight": 1}],
                        history={"frames": 25, "spacing": {"frames": 1}})
    assert code == 0
    fill = {r["dataset"]: r for r in report["fill"]}
    assert fill["arm"]["views_filled"] == {"primary": 1.0, "secondary": 1.0, "wrist": 1.0}
    assert fill["duo"]["views_filled"] == {"primary": 1.0, "secondary": 0.0, "wrist": 1.0}
    assert fill["arm"]["samples"] + fill["duo"]["samples"] == 240
    # duo's one 20-frame episode: a 25-frame history at anchor t has min(t + 1, 25) real frames,
    # all distinct (consecutive frames); 20 anchors, each visited equally often over whole passes.
    real = np.mean([min(t + 1, 25) / 25 for t in range(20)])
    assert fill["duo"]["history_real_fraction"] == pytest.approx(real, abs=0.02)
    assert fill["duo"]["history_distinct_mean"] == pytest.approx(np.mean([t + 1 for t in range(20)]), abs=0.5)
    assert fill["duo"]["state_dims"] == 3 and fill["duo"]["action_dims"] == 2 and fill["duo"]["non_finite"] == 0
    assert "fill audit" in capsys.readouterr().out


def test_strict_refuses_an_empty_slot_unless_the_spec_declares_it(tmp_path, store, capsys):
    code, _ = _mix(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "duo", "weight": 1}], "--strict")
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert code == 1 and err.startswith("lola-data: error: --strict: dataset 'duo': view slot(s) secondary empty")
    declared = [{"name": "arm", "weight": 1}, {"name": "duo", "weight": 1, "views": {"secondary": None}}]
    assert _mix(tmp_path, store, declared, "--strict")[0] == 0


def test_nan_in_state_is_masked_counted_and_refused_by_strict(tmp_path, capsys):
    store = tmp_path / "store"
    write_indexed(store, "arm", [10], ("primary",), fps=10)
    path = next((store / "arm" / "data").glob("*/*.parquet"))
    table = pq.read_table(path)  # an edit after conversion: the writer itself refuses NaN
    state = np.stack(table.column("observation.state").to_numpy(zero_copy_only=False)).astype(np.float32)
    state[4, 1] = np.nan
    i = table.schema.get_field_index("observation.state")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.FixedSizeListArray.from_arrays(
        pa.array(state.ravel(), pa.float32()), 3)), path)
    assert main(["cache", "build", str(store)]) == 0
    assert "1 NaN/inf values in observation.state" in capsys.readouterr().err
    code, report = _mix(tmp_path, store, [{"name": "arm", "weight": 1}], "--dump-index", str(tmp_path / "i.parquet"),
                        views=["primary"])
    assert code == 0 and report["fill"][0]["non_finite"] == 24  # frame 4 is anchored 24 times in 240 samples
    assert _mix(tmp_path, store, [{"name": "arm", "weight": 1}], "--strict", views=["primary"])[0] == 1
    assert "NaN/inf values in state or actions were masked" in capsys.readouterr().err


def test_a_masked_nan_is_zero_and_unmasked_nowhere(tmp_path):
    from lola_data.stream.assemble import _mask_non_finite

    values = np.array([1.0, np.nan, np.inf, 2.0], np.float32)
    mask = np.ones(4, bool)
    assert _mask_non_finite(values, mask) == 2
    assert values.tolist() == [1.0, 0.0, 0.0, 2.0] and mask.tolist() == [True, False, False, True]
