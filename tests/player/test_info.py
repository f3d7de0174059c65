"""`morphwing info` on every fixture bag, a single .mcap, a bag without metadata.yaml, and a
recovered bag: counts, types, times and compression equal what the Python mcap reader finds."""

from __future__ import annotations

import collections
import json
import shutil
import subprocess

import pytest

from conftest import built
from player_helpers import FIXTURE_BAGS, mcap_files, rate_bag, read_mcap


def info(morphwing_bin, bag, *extra):
    r = subprocess.run([str(morphwing_bin), "info", str(bag), *extra], capture_output=True,
                       text=True, timeout=120)
    assert "panicked" not in r.stderr, r.stderr
    return r


def service_event(name, type_name):
    return name.endswith("/_service_event") and "/srv/" in type_name and type_name.endswith("_Event")


def check_against_mcap(out: dict, bag):
    msgs, types = read_mcap(bag)
    counts = collections.Counter(m[0] for m in msgs)
    got = {t["name"]: t for t in out["topics"]}
    for topic, n in counts.items():
        if service_event(topic, types[topic]):
            s = {x["name"]: x for x in out["services"]}[topic.removesuffix("/_service_event")]
            assert s["event_count"] == n and s["type"] == types[topic].removesuffix("_Event")
            continue
        assert got[topic]["message_count"] == n, topic
        assert got[topic]["type"] == types[topic]
        assert got[topic]["serialization_format"] == "cdr"
    topics_msgs = [m for m in msgs if not service_event(m[0], types[m[0]])]
    assert out["message_count"] == len(topics_msgs)
    assert out["start_time_ns"] == msgs[0][1] and out["end_time_ns"] == msgs[-1][1]
    assert out["duration_ns"] == msgs[-1][1] - msgs[0][1]
    files = mcap_files(bag)
    assert [f["path"] for f in out["files"]] == [f.name for f in files] or len(files) == 1
    assert out["bag_size"] >= sum(f.stat().st_size for f in files)


@pytest.mark.parametrize("name", FIXTURE_BAGS)
def test_info_on_rosbag2_fixtures(morphwing_bin, fixtures_dir, name):
    bag = fixtures_dir / "rosbag2" / name
    r = info(morphwing_bin, bag, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    check_against_mcap(out, bag)
    assert out["problems"] == []
    t = info(morphwing_bin, bag)
    assert t.returncode == 0
    text = t.stdout
    for f in out["files"]:
        assert f["path"] in text
    assert f"Messages:          {out['message_count']}\n" in text
    for tp in out["topics"]:
        assert (f"Topic: {tp['name']} | Type: {tp['type']} | Count: {tp['message_count']} | "
                "Serialization Format: cdr") in text
    if name in ("talker", "multiple_files"):
        assert "Chunk compression: zstd" in text
    if name == "talker":
        q = {x["name"]: x["playback_qos"] for x in out["topics"]}
        # Foxy integer enums: durability 1 = transient local; the Foxy infinity normalized.
        assert q["/rosout"]["durability"] == "transient_local"
        assert q["/topic"]["durability"] == "volatile"
        assert out["ros_distro"] == "unknown" or out["ros_distro"]
    if name == "bag_with_topics_and_service_events":
        assert "Service:           2" in text


def test_info_single_mcap_and_without_metadata(morphwing_bin, fixtures_dir, tmp_path):
    f = fixtures_dir / "rosbag2" / "talker" / "talker.mcap"
    r = info(morphwing_bin, f, "--json")
    assert r.returncode == 0, r.stderr
    check_against_mcap(json.loads(r.stdout), f)
    bag = tmp_path / "cdr_test"
    bag.mkdir()
    shutil.copy(fixtures_dir / "rosbag2" / "cdr_test" / "cdr_test_0.mcap", bag)
    r = info(morphwing_bin, bag, "--json")
    assert r.returncode == 0, r.stderr
    check_against_mcap(json.loads(r.stdout), bag)


def test_info_on_crashed_and_recovered_bag(morphwing_bin, tmp_path):
    rate_bag(tmp_path / "b", 1000, 2.0, chunk_size=4096)
    f = next((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    full, _ = read_mcap(tmp_path / "b")
    # A crash: no summary, no footer, no metadata.yaml, a torn last record.
    cut = len(data) * 2 // 3 + 5
    f.write_bytes(data[:cut])
    (tmp_path / "b" / "metadata.yaml").unlink()
    r = info(morphwing_bin, tmp_path / "b", "--json")
    assert r.returncode != 0, "a crashed bag is reported as damaged"
    out = json.loads(r.stdout)
    assert out["needs_recovery"] and out["problems"]
    assert any(f.name in p and "byte" in p for p in out["problems"]), out["problems"]
    n_crashed = out["message_count"]
    assert 0.6 * len(full) < n_crashed < len(full)
    assert f"{f.name}" in r.stderr and "problem" in r.stderr
    tool = built("morphwing_bag", example="bagtool")
    rr = subprocess.run([str(tool), "recover", str(tmp_path / "b")], capture_output=True,
                        text=True, timeout=120)
    assert rr.returncode == 0, rr.stderr
    r = info(morphwing_bin, tmp_path / "b", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["problems"] == [] and not out["needs_recovery"]
    assert out["message_count"] == n_crashed
    msgs, _ = read_mcap(tmp_path / "b")
    assert len(msgs) == n_crashed
