"""A real recording: rclpy publishers of several types (standard ones, morphwing_msgs ones, and
nav_msgs/Odometry, which the recorder does not know at compile time, so its schema must come
from the .msg files under AMENT_PREFIX_PATH), one of them appearing in the middle of the
recording, recorded by `morphwing record`, then read back by the independent readers:

- Python `mcap` + `mcap-ros2-support` decodes every message, from the schemas in the file, to
  the values sent;
- `rosbags` opens the bag directory and reads (and deserializes) every message;
- metadata.yaml (v9) and the last `rosbag2` metadata record carry the right counts, times,
  topics and Jazzy-format offered QoS; channel metadata has the publishers' QoS and type hash;
- the schema texts equal the .msg files of the Jazzy wheels, assembled as rosbag2 does;
- log_time is the receive time and publish_time the publisher's source time;
- the live /loads/* the recorder wrote into the bag (and published: an rclpy subscriber gets
  the same events) equal the events of the report made from the bag at the end, and the
  report files are there."""

from __future__ import annotations

import json
import math
import time

import pytest
import yaml
from rec_helpers import Recorder, plain, read_mcap, read_rosbags, rosbag2_schema, same, wait_matched

G0 = 9.80665


@pytest.fixture
def recording(tmp_path, morphwing_bin, rclpy_node, domain_id):
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from std_msgs.msg import String

    from morphwing_msgs.msg import LockStatus, OverloadEvent

    bag = tmp_path / "flight"
    rec = Recorder(morphwing_bin, bag)
    node = rclpy_node("test_publisher")
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    p_str = node.create_publisher(String, "/chatter", reliable)
    p_imu = node.create_publisher(Imu, "/uav/imu/data", best_effort)
    p_odom = node.create_publisher(Odometry, "/odom", reliable)
    p_lock = node.create_publisher(LockStatus, "/wing/lock_status", latched)
    events_rx = []
    node.create_subscription(
        OverloadEvent, "/loads/events",
        lambda m: events_rx.append(m),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    for t in ["/chatter", "/uav/imu/data", "/odom", "/wing/lock_status"]:
        rec.wait_recording(t)
    for p in [p_str, p_imu, p_odom]:
        wait_matched(p)

    t0 = time.time_ns()
    sent = {"/chatter": [], "/uav/imu/data": [], "/odom": [], "/wing/lock_status": [], "/late/topic": []}

    def stamp(ns):
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    lock = LockStatus()
    lock.header.stamp = stamp(t0)
    lock.header.frame_id = "wing_root"
    lock.unit_count = 5
    lock.locked_count = 5
    lock.released = True
    lock.all_locked = True
    lock.lock_state = [1, 1, 1, 1, 1]
    lock.lock_time = [0.12, 0.13, 0.15, 0.16, 0.18]
    lock.lock_kinetic_energy = [0.01, 0.012, 0.011, 0.009, 0.008]
    lock.snap_fit_energy = [0.005] * 5
    p_lock.publish(lock)
    sent["/wing/lock_status"].append(lock)

    # A load profile: 1 g, a pull-up to +2.8 g (LIMIT_EXCEEDED), a push-over to -0.5 g.
    def n_of(i):
        if 100 <= i < 140:
            return 1.0 + 1.8 * math.sin(math.pi * (i - 100) / 40)
        if 200 <= i < 230:
            return 1.0 - 1.5 * math.sin(math.pi * (i - 200) / 30)
        return 1.0 + 0.01 * math.sin(i)

    for i in range(300):
        s = String(data=f"seq={i} äöü ✓")
        p_str.publish(s)
        sent["/chatter"].append(s)
        m = Imu()
        m.header.stamp = stamp(t0 + i * 10_000_000)
        m.header.frame_id = "base_link"
        m.orientation.w = 1.0
        m.angular_velocity.x = 0.01 * i
        m.linear_acceleration.x = 0.5
        m.linear_acceleration.z = n_of(i) * G0
        m.orientation_covariance = [float(k) for k in range(9)]
        p_imu.publish(m)
        sent["/uav/imu/data"].append(m)
        if i % 3 == 0:
            o = Odometry()
            o.header.stamp = stamp(t0 + i * 10_000_000)
            o.header.frame_id = "odom"
            o.child_frame_id = "base_link"
            o.pose.pose.position.x = float(i)
            o.twist.twist.linear.x = 2.5
            o.pose.covariance = [0.1 * k for k in range(36)]
            p_odom.publish(o)
            sent["/odom"].append(o)
        time.sleep(0.004)
    # A topic that appears mid-recording.
    p_late = node.create_publisher(String, "/late/topic", reliable)
    rec.wait_recording("/late/topic")
    wait_matched(p_late)
    for i in range(20):
        s = String(data=f"late {i}")
        p_late.publish(s)
        sent["/late/topic"].append(s)
        time.sleep(0.005)
    time.sleep(0.5)
    t_end = time.time_ns()
    rc = rec.stop()
    assert rc == 0, rec.stderr()[-4000:]
    return {"bag": bag, "sent": sent, "t0": t0, "t_end": t_end, "rec": rec, "events_rx": events_rx}


def test_python_mcap_decodes_every_message_to_the_values_sent(recording):
    msgs = read_mcap(recording["bag"])
    by_topic = {}
    for topic, log_time, pub_time, schema, dec in msgs:
        by_topic.setdefault(topic, []).append((log_time, pub_time, schema, dec))
    for topic, sent in recording["sent"].items():
        got = by_topic.get(topic, [])
        assert len(got) == len(sent), f"{topic}: {len(got)} recorded, {len(sent)} sent"
        for (lt, pt, schema, dec), s in zip(got, sent):
            want = plain(s)
            assert same(dec, want), f"{topic}: {dec} != {want}"
    schemas = {t: got[0][2] for t, got in by_topic.items()}
    assert schemas["/odom"] == "nav_msgs/msg/Odometry"
    assert schemas["/uav/imu/data"] == "sensor_msgs/msg/Imu"


def test_log_time_is_receive_time_and_publish_time_the_source_time(recording):
    msgs = read_mcap(recording["bag"])
    t0, t_end = recording["t0"], recording["t_end"]
    for topic, lt, pt, _, _ in msgs:
        if topic.startswith("/loads/"):
            continue
        assert t0 - 2_000_000_000 <= pt <= lt <= t_end, (topic, pt, lt)
        assert lt - pt < 1_000_000_000, f"{topic}: received {lt - pt} ns after it was sent"
    chatter = [m for m in msgs if m[0] == "/chatter"]
    assert [m[1] for m in chatter] == sorted(m[1] for m in chatter)


def test_rosbags_reads_every_message(recording):
    bag = recording["bag"]
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    got = read_rosbags(bag)
    assert len(got) == md["message_count"]
    odom = [d for t, _, ty, d in got if t == "/odom"]
    assert [o["pose"]["pose"]["position"]["x"] for o in odom] == [float(i) for i in range(0, 300, 3)]
    lf = [d for t, _, ty, d in got if t == "/loads/load_factor"]
    assert len(lf) == 300


def test_metadata_yaml_and_rosbag2_record(recording):
    from mcap.reader import make_reader

    bag = recording["bag"]
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["version"] == 9 and md["storage_identifier"] == "mcap"
    assert md["relative_file_paths"] == ["flight_0.mcap"]
    msgs = read_mcap(bag)
    assert md["message_count"] == len(msgs)
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]}
    for topic, sent in recording["sent"].items():
        assert counts[topic] == len(sent), topic
    assert counts["/loads/load_factor"] == 300
    lts = [m[1] for m in msgs]
    assert md["starting_time"]["nanoseconds_since_epoch"] == min(lts)
    assert md["duration"]["nanoseconds"] == max(lts) - min(lts)
    assert md["files"][0]["message_count"] == len(msgs)
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in md["topics_with_message_count"]}
    # Version 9 (Jazzy) writes offered_qos_profiles in metadata.yaml as a YAML list (string
    # enums); only the MCAP channel metadata (below) keeps it as a serialized YAML string.
    imu_qos = topics["/uav/imu/data"]["offered_qos_profiles"]
    assert isinstance(imu_qos, list), imu_qos
    assert len(imu_qos) == 1 and imu_qos[0]["reliability"] == "best_effort"
    assert imu_qos[0]["history"] == "unknown" and imu_qos[0]["durability"] == "volatile"
    lock_qos = topics["/wing/lock_status"]["offered_qos_profiles"]
    assert lock_qos[0]["durability"] == "transient_local" and lock_qos[0]["reliability"] == "reliable"
    # Fast DDS announces the REP-2011 type hash; it equals the one in the Jazzy wheel's .json.
    from rec_helpers import msg_file

    desc = json.loads(msg_file("nav_msgs", "Odometry").with_suffix(".json").read_text())
    want = next(h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == "nav_msgs/msg/Odometry")
    assert topics["/odom"]["type_description_hash"] == want
    with open(bag / "flight_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        recs = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(recs) >= 2
        assert yaml.safe_load(recs[-1].metadata["serialized_metadata"]) == md
        chans = {c.topic: c for c in reader.get_summary().channels.values()}
        assert yaml.safe_load(chans["/odom"].metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        assert chans["/odom"].metadata["topic_type_hash"] == want


def test_schema_texts_equal_the_jazzy_msg_files(recording):
    from mcap.reader import make_reader

    with open(recording["bag"] / "flight_0.mcap", "rb") as fh:
        schemas = {s.name: s for s in make_reader(fh).get_summary().schemas.values()}
    for ty in ["nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu", "std_msgs/msg/String",
               "morphwing_msgs/msg/LockStatus", "morphwing_msgs/msg/LoadFactor", "morphwing_msgs/msg/OverloadEvent"]:
        s = schemas[ty]
        assert s.encoding == "ros2msg", ty
        assert s.data.decode() == rosbag2_schema(ty), ty


def test_live_loads_equal_the_report_and_were_published(recording):
    bag = recording["bag"]
    msgs = read_mcap(bag)
    lf = [d for t, _, _, _, d in msgs if t == "/loads/load_factor"]
    imu = [plain(m) for m in recording["sent"]["/uav/imu/data"]]
    assert [round(x["n_z"], 12) for x in lf] == [round(m["linear_acceleration"]["z"] / G0, 12) for m in imu]
    assert [x["header"] for x in lf] == [m["header"] for m in imu]
    assert all(x["wing_locked"] for x in lf), "lock status (all locked) applied to every sample"
    live = [d for t, _, _, _, d in msgs if t == "/loads/events"]
    closed = [e for e in live if not e["in_progress"]]
    report = json.loads((bag / "report" / "report.json").read_text())
    kinds = {1: "WARNING", 2: "LIMIT_EXCEEDED", 3: "ULTIMATE_EXCEEDED", 4: "CRITICAL"}
    # The profile gives two episodes: the +2.8 g pull-up is beyond the +2.25 g warning level and
    # the +2.5 g limit; the push-over to -0.5 g stays within the -0.9 g warning level.
    assert len(closed) == len(report["events"]) == 2, (closed, report["events"])
    t0 = report["t0_ns"]
    ns = lambda t: t["sec"] * 10**9 + t["nanosec"]  # noqa: E731
    closed.sort(key=lambda e: (ns(e["start"]), e["kind"]))
    rep_events = sorted(report["events"], key=lambda r: (r["start_s"], list(kinds.values()).index(r["kind"])))
    for e, r in zip(closed, rep_events):
        assert kinds[e["kind"]] == r["kind"]
        assert e["peak_n_z"] == r["peak_n_z"]
        assert ns(e["start"]) == t0 + round(r["start_s"] * 1e9)
        assert ns(e["end"]) == t0 + round(r["end_s"] * 1e9)
        assert e["description"] == r["description"]
    lim = [e for e in closed if e["kind"] == 2]
    assert len(lim) == 1 and abs(lim[0]["peak_n_z"] - 2.8) < 0.01
    # What DDS subscribers got is what the bag holds.
    rx = [plain(m) for m in recording["events_rx"]]
    assert same(rx, live)
    assert report["samples"] == 300
    assert abs(report["n_max"] - 2.8) < 0.01 and abs(report["n_min"] + 0.5) < 0.01
    assert report["deployment"]["all_locked"] is True
    assert [u["lock_time_s"] for u in report["deployment"]["units"]] == [0.12, 0.13, 0.15, 0.16, 0.18]
    for f in ["report.md", "load_factor.svg", "vn_diagram.svg"]:
        assert (bag / "report" / f).stat().st_size > 500, f
    out = recording["rec"].out
    assert "Bag: " in out and "n_z max +2.8" in out and "report.md" in out, out
