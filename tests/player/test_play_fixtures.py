"""`morphwing play` on the bags rosbag2 itself wrote (../shared/fixtures/rosbag2: metadata v4 to
v8, with and without metadata.yaml, split into three files, zstd, integer QoS enums, service
events, a single .mcap file) and on bags morphwing wrote: an rclpy subscriber in another process
receives every message, in order, with the recorded bytes."""

from __future__ import annotations

import collections
import shutil

import pytest

from conftest import require_env
from player_helpers import (FIXTURE_BAGS, Subscriber, delivered, build_test_msgs, info_json, play, rate_bag,
                            read_mcap, sub_topics, write_bag, qos_yaml, string_cdr)


@pytest.fixture(scope="module")
def test_msgs_env(fixtures_dir):
    require_env()
    return build_test_msgs(fixtures_dir)


def expected_per_topic(bag):
    msgs, _ = read_mcap(bag)
    per = collections.defaultdict(list)
    for topic, _, data in msgs:
        per[topic].append(delivered(data))
    return per


def play_and_receive(morphwing_bin, tmp_path, bag, env, rate=1.0, extra=()):
    info = info_json(morphwing_bin, bag)
    want = expected_per_topic(bag)
    topics = [t for t in sub_topics(info) if want.get(t["name"])]
    assert topics, "nothing to subscribe to"
    total = sum(len(want[t["name"]]) for t in topics)
    sub = Subscriber(tmp_path, topics, expect=total, timeout=90, idle_exit=8, env=env)
    try:
        r = play(morphwing_bin, bag, "--rate", rate, "--wait-for-subscribers", len(topics),
                 *extra, env=env, timeout=120)
        res = sub.result()
    finally:
        sub.kill()
    got = collections.defaultdict(list)
    for topic, hexdata, *_ in res["messages"]:
        got[topic].append(bytes.fromhex(hexdata))
    for t in topics:
        n = t["name"]
        assert got[n] == want[n], f"{bag}: {n}: got {len(got[n])} of {len(want[n])} messages, or other bytes"
    return r, info


@pytest.mark.parametrize("name", FIXTURE_BAGS)
def test_rosbag2_fixture_bags_play_every_message_byte_exact(morphwing_bin, fixtures_dir, tmp_path,
                                                           domain_id, test_msgs_env, name):
    bag = fixtures_dir / "rosbag2" / name
    rate = {"talker": 3.0, "multiple_files": 3.0}.get(name, 1.0)
    r, info = play_and_receive(morphwing_bin, tmp_path, bag, test_msgs_env, rate=rate)
    # Every played topic is announced with its type; the summary line counts them all.
    total = sum(len(v) for v in expected_per_topic(bag).values())
    assert f"played {total} messages" in r.stderr, r.stderr[-2000:]


def test_single_mcap_file(morphwing_bin, fixtures_dir, tmp_path, domain_id, test_msgs_env):
    play_and_receive(morphwing_bin, tmp_path, fixtures_dir / "rosbag2" / "talker" / "talker.mcap",
                     test_msgs_env, rate=3.0)


def test_bag_without_metadata_yaml(morphwing_bin, fixtures_dir, tmp_path, domain_id, test_msgs_env):
    bag = tmp_path / "cdr_test"
    bag.mkdir()
    shutil.copy(fixtures_dir / "rosbag2" / "cdr_test" / "cdr_test_0.mcap", bag)
    play_and_receive(morphwing_bin, tmp_path, bag, test_msgs_env)


def test_our_bag_zstd_split_latched(morphwing_bin, tmp_path, domain_id):
    """A bag written by morphwing_bag: zstd chunks, split into files, a best-effort topic, a
    latched one (received by a transient-local subscriber), a reliable one."""
    require_env()
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    t0 = 1_700_000_000_000_000_000
    msgs = []
    for i in range(600):
        imu = Imu()
        imu.header.stamp.sec = i
        imu.linear_acceleration.z = 9.80665 + i * 1e-3
        msgs.append(("/uav/imu/data", t0 + i * 5_000_000, serialize_message(imu)))
    for i in range(30):
        msgs.append(("/uav/link", t0 + i * 100_000_000 + 1, string_cdr(f"link {i}")))
    msgs.append(("/uav/state", t0 + 2, string_cdr("armed")))
    msgs.sort(key=lambda m: m[1])
    bag = tmp_path / "ours"
    write_bag(bag, [
        {"name": "/uav/imu/data", "type": "sensor_msgs/msg/Imu", "qos": qos_yaml("best_effort")},
        {"name": "/uav/link", "type": "std_msgs/msg/String"},
        {"name": "/uav/state", "type": "std_msgs/msg/String",
         "qos": qos_yaml("reliable", "transient_local", 1)},
    ], msgs, compression="zstd", max_bag_size=20000)
    assert len(list(bag.glob("*.mcap"))) >= 2
    info = info_json(morphwing_bin, bag)
    q = {t["name"]: t["playback_qos"] for t in info["topics"]}
    assert q["/uav/imu/data"]["reliability"] == "best_effort"
    assert q["/uav/state"]["durability"] == "transient_local"
    import os
    play_and_receive(morphwing_bin, tmp_path, bag, dict(os.environ), rate=2.0)


def test_two_bags_are_merged_by_log_time(morphwing_bin, tmp_path, domain_id):
    require_env()
    import os

    a = rate_bag(tmp_path / "a", 100, 1.0, topic="/a")
    b = rate_bag(tmp_path / "b", 50, 1.0, topic="/b", start_ns=1_700_000_000_000_000_000 + 3_000_000)
    sub = Subscriber(tmp_path, [{"name": "/a", "type": "std_msgs/msg/String"},
                                {"name": "/b", "type": "std_msgs/msg/String"}],
                     expect=len(a) + len(b), env=dict(os.environ))
    try:
        play(morphwing_bin, tmp_path / "a", tmp_path / "b", "--wait-for-subscribers", 2)
        res = sub.result()
    finally:
        sub.kill()
    # In the order the subscriber's DDS received them.
    got = [(m[0], bytes.fromhex(m[1])) for m in sorted(res["messages"], key=lambda m: m[2])]
    want = sorted([(t, "/a", delivered(d)) for t, d in a] + [(t, "/b", delivered(d)) for t, d in b])
    assert got == [(tp, d) for _, tp, d in want]
