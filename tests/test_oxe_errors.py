"""Bad RLDS input: one clear line naming file and record; with --skip-bad the rest converts,
the skipped items are in the report, and the store stays valid."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import tensorflow_datasets as tfds

from converters.oxe.rlds_writer import fake_episode, load_features, serializer_features
from converters.oxe.tfrecord import read_records, write_records
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_store
from oxe_helpers import fixture_dataset, smooth_image, spec_path

NAME = "cmu_stretch"  # small: one 128x128 PNG camera


def _source(tmp_path: Path) -> tuple[Path, Path]:
    src = fixture_dataset(tmp_path / "src", NAME, episodes=6, steps=3, shards=2)
    return src, src / f"{NAME}-train.tfrecord-00000-of-00002"


def _truncate(shard: Path) -> str:
    data = shard.read_bytes()
    first = 12 + int.from_bytes(data[:8], "little") + 4
    shard.write_bytes(data[:first + 40])  # record 1 cut short
    return "record 1: truncated payload"


def _flip_crc(shard: Path) -> str:
    records = list(read_records(shard))
    write_records(shard, records)
    data = bytearray(shard.read_bytes())
    at = 12 + len(records[0]) + 4 + 12 + 100  # inside record 1's payload
    data[at] ^= 0xFF
    shard.write_bytes(bytes(data))
    return "record 1: payload CRC mismatch"


def _missing_feature(shard: Path) -> str:
    f = load_features(spec_path(NAME))
    steps = f["steps"].feature
    obs = {k: v for k, v in steps["observation"].items() if k != "state"}
    small = tfds.features.FeaturesDict({
        "episode_metadata": f["episode_metadata"],
        "steps": tfds.features.Dataset(tfds.features.FeaturesDict(
            {**{k: v for k, v in steps.items() if k != "observation"}, "observation": tfds.features.FeaturesDict(obs)}))})
    ep = fake_episode(f, 3, np.random.default_rng(1), image=smooth_image)
    for s in ep["steps"]:
        del s["observation"]["state"]
    records = list(read_records(shard))
    records[1] = serializer_features(small).serialize_example(ep)
    write_records(shard, records)
    return "record 1: does not match features.json (missing feature(s) steps/observation/state)"


def _empty_episode(shard: Path) -> str:
    f = load_features(spec_path(NAME))
    records = list(read_records(shard))
    records[1] = serializer_features(f).serialize_example(fake_episode(f, 0, np.random.default_rng(1)))
    write_records(shard, records)
    return "record 1: empty episode"


def _bad_utf8_instruction(shard: Path) -> str:
    f = load_features(spec_path(NAME))
    ep = fake_episode(f, 3, np.random.default_rng(1), image=smooth_image,
                      overrides={"steps/language_instruction": lambda t: b"pick \xff up"})
    records = list(read_records(shard))
    records[1] = serializer_features(f).serialize_example(ep)
    write_records(shard, records)
    return "record 1, step 0: instruction is not valid UTF-8"


@pytest.mark.parametrize("damage,later_lost", [(_truncate, 2), (_flip_crc, 2), (_missing_feature, 1),
                                                (_empty_episode, 1), (_bad_utf8_instruction, 1)])
def test_bad_records_fail_in_one_line_or_are_skipped_and_reported(tmp_path, capsys, damage, later_lost):
    src, shard = _source(tmp_path)
    expected = damage(shard)
    store = tmp_path / "store"
    assert main(["convert", "oxe", str(src), "--out", str(store)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("lola-data: error: ") and str(shard) in err and expected in err, err

    assert main(["convert", "oxe", str(src), "--out", str(store), "--skip-bad"]) == 0
    out = capsys.readouterr().out
    report = json.loads(Path(out.split("report: ")[1].split()[0]).read_text())
    assert len(report["skipped"]) == 1 and expected in report["skipped"][0]["error"]
    assert report["skipped"][0]["record"] == 1 and report["skipped"][0]["shard"] == str(shard)
    assert f"1 skipped ({later_lost} episodes lost)" in out and f"({later_lost} episodes lost: this record" in out
    validate_store(store)
    # shard 0 keeps record 0 (and record 2 when only record 1 was bad); shard 1 converts whole
    assert DatasetReader(store / NAME).num_episodes == 6 - later_lost


def test_a_folder_that_is_not_a_tfds_dataset(tmp_path, capsys):
    (tmp_path / "junk" / "1.0.0").mkdir(parents=True)
    (tmp_path / "junk" / "1.0.0" / "dataset_info.json").write_text("{}")
    assert main(["convert", "oxe", str(tmp_path / "junk" / "1.0.0"), "--out", str(tmp_path / "s")]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "1.0.0: has dataset_info.json but no features.json" in err
    assert main(["convert", "oxe", str(tmp_path), "--out", str(tmp_path / "s")]) == 1  # the data_dir above it
    assert "junk/1.0.0: has dataset_info.json but no features.json" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    assert main(["convert", "oxe", str(tmp_path / "other"), "--out", str(tmp_path / "s")]) == 1
    assert "neither a TFDS data_dir" in capsys.readouterr().err


def test_an_unknown_dataset_name_lists_close_matches(tmp_path, capsys):
    src, _ = _source(tmp_path)
    assert main(["convert", "oxe", str(src.parents[1]), "--out", str(tmp_path / "s"), "--datasets", "cmu_strech"]) == 1
    err = capsys.readouterr().err.strip()
    assert "unknown OXE dataset 'cmu_strech'; did you mean cmu_stretch" in err


def test_shards_follow_the_splits_filepath_template_not_a_glob(tmp_path):
    """Language Table's dummy data names shards `...-00000` ({SHARD_INDEX}, no `-of-`): the
    converter finds them through dataset_info.json, and ignores stray files a glob would catch."""
    src = fixture_dataset(tmp_path / "src", NAME, episodes=4, steps=3, shards=2,
                          template="{DATASET}-{SPLIT}.{FILEFORMAT}-{SHARD_INDEX}")
    assert sorted(p.name for p in src.glob("*.tfrecord*")) == [f"{NAME}-train.tfrecord-0000{i}" for i in range(2)]
    (src / f"{NAME}-train.tfrecord-00000-of-00002").write_bytes(b"stray")  # what a glob for -of- would read
    assert main(["convert", "oxe", str(src), "--out", str(tmp_path / "store"), "--no-cache"]) == 0
    assert DatasetReader(tmp_path / "store" / NAME).num_episodes == 4


def test_a_keep_if_field_the_episodes_lack_is_an_error_not_a_keep(tmp_path, capsys):
    src, shard = _source(tmp_path)
    over = tmp_path / "over.yaml"
    over.write_text(f"{NAME}:\n  keep_if: success\n")
    assert main(["convert", "oxe", str(src), "--out", str(tmp_path / "s"), "--registry", str(over)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(shard) in err and "record 0: episode field 'success' is missing" in err, err

