"""Real ROS 2 / MCAP files written by other tools (the shared fixtures, never copied here): every
one is read with the right message counts, and converting it gives one line naming what is
missing, with no traceback and nothing left in the store."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from converters.franka.read import read_episode
from converters.franka.sources import open_log
from converters.franka.topics import TopicMap
from lola_data.cli import main
from lola_data.errors import LolaDataError
from shared_fixtures import FIXTURES

CONFORMANCE = FIXTURES / "ros" / "mcap-conformance"
ROSBAG2 = FIXTURES / "ros" / "rosbag2-test-resources"
FAMILY_COUNTS = {"NoData": 0, "OneAttachment": 0, "OneMessage": 1, "OneMetadata": 0, "OneSchemalessMessage": 1,
                 "TenMessages": 10}  # the conformance suite's README
# Messages per rosbag2 folder (its metadata.yaml's message_count) and per loose storage file
# (its own statistics or table).
ROSBAG2_COUNTS = {
    "ros2bag/test/resources/empty_bag": 0,
    "rosbag2_py/test/resources/mcap/convert_a": 150,
    "rosbag2_py/test/resources/mcap/convert_b": 75,
    "rosbag2_py/test/resources/mcap/talker": 20,
    "rosbag2_py/test/resources/mcap/wbag": 6074,
    "rosbag2_py/test/resources/sqlite3/convert_a": 150,
    "rosbag2_py/test/resources/sqlite3/convert_b": 75,
    "rosbag2_py/test/resources/sqlite3/talker": 20,
    "rosbag2_py/test/resources/sqlite3/wbag": 6074,
    "rosbag2_tests/resources/mcap/bag_with_topics_and_service_events": 10,
    "rosbag2_tests/resources/mcap/cdr_test": 7,
    "rosbag2_tests/resources/mcap/wrong_rmw_test": 7,
    "rosbag2_tests/resources/sqlite3/bag_with_topics_and_service_events": 10,
    "rosbag2_tests/resources/sqlite3/cdr_test": 7,
    "rosbag2_tests/resources/sqlite3/wrong_rmw_test": 7,
    "rosbag2_transport/test/resources/mcap/rewriter_a": 150,
    "rosbag2_transport/test/resources/mcap/rewriter_b": 75,
    "rosbag2_transport/test/resources/mcap/test_bag_for_seek": 5,
    "rosbag2_transport/test/resources/sqlite3/rewriter_a": 150,
    "rosbag2_transport/test/resources/sqlite3/rewriter_b": 75,
    "rosbag2_transport/test/resources/sqlite3/test_bag_for_seek": 5,
    "ros2bag/test/resources/empty_bag/empty_bag_0.db3": 0,
    "rosbag2_cpp/test/rosbag2_cpp/bags/only_services.mcap": 12,
    "rosbag2_cpp/test/rosbag2_cpp/bags/only_topics.mcap": 7,
    "rosbag2_cpp/test/rosbag2_cpp/bags/topics_and_services.db3": 13,
    "rosbag2_cpp/test/rosbag2_cpp/bags/topics_and_services.mcap": 13,
    "rosbag2_py/test/resources/mcap/convert_a/rewriter_a_0.mcap": 150,
    "rosbag2_py/test/resources/mcap/convert_b/rewriter_b_0.mcap": 75,
    "rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_0.mcap": 1324,
    "rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_1.mcap": 1324,
    "rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_2.mcap": 529,
    "rosbag2_py/test/resources/mcap/talker/talker.mcap": 20,
    "rosbag2_py/test/resources/mcap/wbag/wbag_0.mcap": 1246,
    "rosbag2_py/test/resources/mcap/wbag/wbag_1.mcap": 1240,
    "rosbag2_py/test/resources/mcap/wbag/wbag_2.mcap": 1240,
    "rosbag2_py/test/resources/mcap/wbag/wbag_3.mcap": 1240,
    "rosbag2_py/test/resources/mcap/wbag/wbag_4.mcap": 1108,
    "rosbag2_py/test/resources/sqlite3/convert_a/rewriter_a_0.db3": 150,
    "rosbag2_py/test/resources/sqlite3/convert_b/rewriter_b_0.db3": 75,
    "rosbag2_py/test/resources/sqlite3/reindex_test_bags/multiple_files/multiple_files_0.db3": 1324,
    "rosbag2_py/test/resources/sqlite3/reindex_test_bags/multiple_files/multiple_files_1.db3": 1324,
    "rosbag2_py/test/resources/sqlite3/reindex_test_bags/multiple_files/multiple_files_2.db3": 529,
    "rosbag2_py/test/resources/sqlite3/talker/talker.db3": 20,
    "rosbag2_py/test/resources/sqlite3/wbag/wbag_0.db3": 1246,
    "rosbag2_py/test/resources/sqlite3/wbag/wbag_1.db3": 1240,
    "rosbag2_py/test/resources/sqlite3/wbag/wbag_2.db3": 1240,
    "rosbag2_py/test/resources/sqlite3/wbag/wbag_3.db3": 1240,
    "rosbag2_py/test/resources/sqlite3/wbag/wbag_4.db3": 1108,
    "rosbag2_tests/resources/mcap/bag_with_topics_and_service_events/bag_with_topics_and_service_events.mcap": 10,
    "rosbag2_tests/resources/mcap/cdr_test/cdr_test_0.mcap": 7,
    "rosbag2_tests/resources/mcap/wrong_rmw_test/wrong_rmw_test_0.mcap": 7,
    "rosbag2_tests/resources/sqlite3/bag_with_topics_and_service_events/bag_with_topics_and_service_events.db3": 10,
    "rosbag2_tests/resources/sqlite3/cdr_test/cdr_test_0.db3": 7,
    "rosbag2_tests/resources/sqlite3/wrong_rmw_test/wrong_rmw_test_0.db3": 7,
    "rosbag2_transport/test/resources/mcap/rewriter_a/rewriter_a_0.mcap": 150,
    "rosbag2_transport/test/resources/mcap/rewriter_b/rewriter_b_0.mcap": 75,
    "rosbag2_transport/test/resources/mcap/test_bag_for_seek/test_bag_for_seek_0.mcap": 5,
    "rosbag2_transport/test/resources/sqlite3/rewriter_a/rewriter_a_0.db3": 150,
    "rosbag2_transport/test/resources/sqlite3/rewriter_b/rewriter_b_0.db3": 75,
    "rosbag2_transport/test/resources/sqlite3/test_bag_for_seek/test_bag_for_seek_0.db3": 5,
}
ALL = lambda topic, msgtype: True  # noqa: E731


def _conformance_files() -> list[Path]:
    return sorted(CONFORMANCE.rglob("*.mcap"))


def test_the_fixture_sets_are_complete():
    assert len(_conformance_files()) == 416
    assert {p.parent.name for p in _conformance_files()} == set(FAMILY_COUNTS)
    on_disk = {str(p.relative_to(ROSBAG2)) for p in ROSBAG2.rglob("*") if p.suffix in (".mcap", ".db3")}
    on_disk |= {str(p.parent.relative_to(ROSBAG2)) for p in ROSBAG2.rglob("metadata.yaml")}
    assert on_disk == set(ROSBAG2_COUNTS)


def test_every_conformance_file_reads_its_count_and_fails_conversion_in_one_line():
    for path in _conformance_files():
        log = open_log(path, ALL)
        family = path.parent.name
        assert sum(t.count for t in log.topics.values()) == FAMILY_COUNTS[family], path.name
        assert not log.warnings, path.name
        statistics = "st" in path.stem.split("-")[1:]  # the variant with a Statistics record: counts checked
        assert all((t.expected is not None) == statistics for t in log.topics.values()), path.name
        if family == "OneMetadata":
            assert log.metadata == {"foo": "bar"}, path.name
        if family in ("OneMessage", "TenMessages", "OneSchemalessMessage"):
            with pytest.raises(LolaDataError):
                log.decoder(next(iter(log.topics)))(log.messages[next(iter(log.topics))][0][2])  # encoding 'a'
        with pytest.raises(LolaDataError) as exc:
            read_episode(path, TopicMap())
        msg = str(exc.value)
        assert msg.startswith(str(path)) and "missing topics for arm" in msg and "\n" not in msg


@pytest.mark.parametrize("rel", sorted(ROSBAG2_COUNTS))
def test_every_rosbag2_resource_reads_its_count_and_fails_conversion_in_one_line(rel):
    path = ROSBAG2 / rel
    log = open_log(path, ALL)
    assert sum(t.count for t in log.topics.values()) == ROSBAG2_COUNTS[rel]
    if path.is_dir():  # every topic as the metadata counts it
        assert all(t.count == t.expected for t in log.topics.values() if t.expected is not None)
    with pytest.raises(LolaDataError) as exc:
        read_episode(path, TopicMap())
    msg = str(exc.value)
    assert msg.startswith(f"{path}: missing topics for arm: one of /franka/joint_states") and "\n" not in msg


@pytest.mark.parametrize("rel", ["rosbag2_py/test/resources/sqlite3/talker", "rosbag2_py/test/resources/mcap/talker",
                                 "rosbag2_py/test/resources/sqlite3/wbag"])
def test_strings_decode_from_embedded_or_default_definitions(rel):
    """sqlite3 bags of this era embed no definitions: the default ROS 2 typestore decodes them."""
    log = open_log(ROSBAG2 / rel, lambda topic, msgtype: msgtype == "std_msgs/msg/String")
    topic = "/topic" if "talker" in rel else "AAA"
    decode = log.decoder(topic)
    texts = [decode(data).data for _, _, data in log.messages[topic]]
    assert len(texts) == log.topics[topic].expected
    assert all(t.startswith("Hello, world! ") for t in texts)
    if "talker" in rel:
        assert texts == [f"Hello, world! {i}" for i in range(10)]


def test_service_events_and_unknown_types_are_ignored_when_no_role_uses_them():
    for rel in ("rosbag2_tests/resources/mcap/bag_with_topics_and_service_events",
                "rosbag2_cpp/test/rosbag2_cpp/bags/topics_and_services.mcap"):
        log = open_log(ROSBAG2 / rel, ALL)
        assert any(t.endswith("/_service_event") for t in log.topics)
    log = open_log(ROSBAG2 / "rosbag2_tests/resources/mcap/bag_with_topics_and_service_events",
                   lambda topic, msgtype: topic == "/test_topic1")
    assert log.decoder("/test_topic1")(log.messages["/test_topic1"][0][2]).string_value is not None


def test_a_role_on_a_topic_of_the_wrong_type_is_one_line_before_decoding(tmp_path, capsys):
    (tmp_path / "map.yaml").write_text("arm: /topic\ngripper: /topic\n")
    bag = ROSBAG2 / "rosbag2_py/test/resources/sqlite3/talker"
    assert main(["convert", "franka", str(bag), "--out", str(tmp_path / "s"), "--topics", str(tmp_path / "map.yaml")]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("lola-data")]
    assert err == [f"lola-data: error: {bag}: topic /topic carries std_msgs/msg/String; the arm role takes JointState"]


def test_metadata_counts_that_the_storage_does_not_hold_are_an_error(tmp_path):
    bag = tmp_path / "talker"
    shutil.copytree(ROSBAG2 / "rosbag2_py/test/resources/mcap/talker", bag)
    meta = (bag / "metadata.yaml").read_text()
    (bag / "metadata.yaml").write_text(meta.replace("message_count: 10\n    topic_metadata:\n      name: /topic",
                                                    "message_count: 12\n    topic_metadata:\n      name: /topic"))
    with pytest.raises(LolaDataError, match="topic /topic: metadata.yaml counts 12 messages, the storage files hold 10"):
        open_log(bag, ALL)


@pytest.mark.parametrize("rel", ["rosbag2_tests/resources/mcap/bag_with_topics_and_service_events",
                                 "rosbag2_py/test/resources/sqlite3/convert_a", "rosbag2_tests/resources/sqlite3/wrong_rmw_test",
                                 "ros2bag/test/resources/empty_bag", "rosbag2_cpp/test/rosbag2_cpp/bags/only_services.mcap",
                                 "empty_dir", "rosbag2_py/test/resources/mcap"])
def test_cli_on_real_files_one_line_no_traceback_no_staging(rel, tmp_path, capsys):
    store = tmp_path / "store"
    assert main(["convert", "franka", str(ROSBAG2 / "rosbag2_tests/resources" / rel if rel == "empty_dir" else ROSBAG2 / rel),
                 "--out", str(store), "--skip-bad", "--no-cache"]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("lola-data: error")]
    assert len(err) == 1 and "Traceback" not in err[0]
    if rel == "empty_dir":
        assert err[0].endswith("empty_dir: no .mcap file or rosbag2 folder (metadata.yaml) or .db3 file here")
    assert not (store / "franka_teleop").exists() and not (store / ".staging").exists()


def test_conformance_file_on_the_cli(tmp_path, capsys):
    path = CONFORMANCE / "TenMessages" / "TenMessages-ch-chx-mx-pad-rch-rsh-st-sum.mcap"
    assert main(["convert", "franka", str(path), "--out", str(tmp_path / "s")]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("lola-data")]
    assert len(err) == 1 and err[0].startswith(f"lola-data: error: {path}: missing topics for arm")
    assert not (tmp_path / "s" / ".staging").exists()


def test_mcap_statistics_that_disagree_with_the_messages_are_an_error(tmp_path):
    """An MCAP whose Statistics record counts more than it holds (a writer's bookkeeping bug)."""
    from mcap.writer import Writer

    path = tmp_path / "lying.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        ch = w.register_channel("/a", "json", w.register_schema("A", "jsonschema", b"{}"))
        for k in range(3):
            w.add_message(ch, log_time=k, publish_time=k, data=b"{}")
        w._Writer__statistics.channel_message_counts[ch] = 5  # the writer's own record, miscounted
        w.finish()
    with pytest.raises(LolaDataError, match=r"lying.mcap: topic /a: the file's statistics count 5 messages, 3 were read"):
        open_log(path, ALL)
