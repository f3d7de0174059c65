"""Bags written by morphwing_bag, read by independent tools (Python `mcap` + `mcap-ros2-support`,
`rosbags`), with real ROS 2 Jazzy messages serialized by rclpy; bags written by the independent
writers read by ours; metadata.yaml, the rosbag2 record and the schema texts checked against
rosbag2's conventions and the Jazzy .msg files."""

from __future__ import annotations

import json
import os
import random
from pathlib import Path

import pytest
import yaml
from bag_helpers import FIXTURES, SEP, plain, read_bag, run
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import BatteryState, Imu, NavSatFix, NavSatStatus  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from morphwing_msgs.msg import LoadFactor, WingSpan  # noqa: E402

T0 = 1_760_000_000_000_000_000


def venv_share() -> Path:
    v = os.environ.get("MORPHWING_VENV")
    assert v, "MORPHWING_VENV is not set: source tests/setup-env.sh first"
    return Path(v) / "share"


def msg_file(pkg: str, name: str) -> Path:
    """share/<pkg>/msg/<name>.msg from the first AMENT_PREFIX_PATH entry that has it (the venv's
    Jazzy wheels, the colcon-built morphwing_msgs)."""
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
    assert prefixes, "AMENT_PREFIX_PATH is not set: source tests/setup-env.sh first"
    for p in prefixes.split(":"):
        f = Path(p) / "share" / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    raise AssertionError(f"{pkg}/msg/{name}.msg not found under AMENT_PREFIX_PATH")


def qos(rel: str, dur: str, depth: int = 10) -> dict:
    inf = {"sec": 9223372036, "nsec": 854775807}
    return {
        "history": "keep_last",
        "depth": depth,
        "reliability": rel,
        "durability": dur,
        "deadline": inf,
        "lifespan": inf,
        "liveliness": "automatic",
        "liveliness_lease_duration": inf,
        "avoid_ros_namespace_conventions": False,
    }


TOPICS = {
    "/imu/data": ("sensor_msgs/msg/Imu", qos("best_effort", "volatile", 5)),
    "/chatter": ("std_msgs/msg/String", qos("reliable", "volatile")),
    "/cmd_vel": ("geometry_msgs/msg/TwistStamped", qos("reliable", "volatile")),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", qos("reliable", "transient_local", 1)),
    "/fix": ("sensor_msgs/msg/NavSatFix", qos("best_effort", "volatile", 5)),
    "/battery": ("sensor_msgs/msg/BatteryState", qos("reliable", "volatile")),
    "/wing/span": ("morphwing_msgs/msg/WingSpan", qos("reliable", "volatile")),
    "/loads/load_factor": ("morphwing_msgs/msg/LoadFactor", qos("reliable", "transient_local", 1)),
}


def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_messages(seed: int = 1):
    """(topic, log_time, publish_time, rclpy message), in log-time order."""
    rnd = random.Random(seed)
    out = []
    t = T0
    for i in range(240):
        t += rnd.randint(1_000_000, 5_000_000)
        k = i % 14
        if k < 6:
            m = Imu()
            m.header.stamp = stamp(t - 2_000_000)
            m.header.frame_id = "imu_link"
            m.orientation.w = rnd.uniform(-1, 1)
            m.orientation.x = rnd.uniform(-1, 1)
            m.angular_velocity.z = rnd.uniform(-3, 3)
            m.linear_acceleration.x = rnd.uniform(-20, 20)
            m.linear_acceleration.z = -3.71
            m.orientation_covariance = [rnd.random() for _ in range(9)]
            topic = "/imu/data"
        elif k < 8:
            m = String(data=f"message {i}: déploiement ✓ " + "x" * rnd.randint(0, 40))
            topic = "/chatter"
        elif k == 8:
            m = TwistStamped()
            m.header.stamp = stamp(t)
            m.header.frame_id = "base_link"
            m.twist.linear.x = rnd.uniform(0, 40)
            m.twist.angular.z = rnd.uniform(-1, 1)
            topic = "/cmd_vel"
        elif k == 9:
            m = DiagnosticArray()
            m.header.stamp = stamp(t)
            m.status = [
                DiagnosticStatus(
                    level=bytes([j % 3]),
                    name=f"wing/unit{j}",
                    message="locked" if j % 2 else "deploying",
                    hardware_id=f"sarrus-{j}",
                    values=[KeyValue(key="angle_rad", value=f"{rnd.uniform(0, 1.6):.4f}")],
                )
                for j in range(rnd.randint(0, 4))
            ]
            topic = "/diagnostics"
        elif k == 10:
            m = NavSatFix()
            m.header.stamp = stamp(t)
            m.header.frame_id = "gps"
            m.status.status = NavSatStatus.STATUS_FIX
            m.status.service = NavSatStatus.SERVICE_GPS
            m.latitude = rnd.uniform(-90, 90)
            m.longitude = rnd.uniform(-180, 180)
            m.altitude = rnd.uniform(-5000, 20000)
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            topic = "/fix"
        elif k == 12:
            m = WingSpan()
            m.header.stamp = stamp(t)
            m.header.frame_id = "wing_root_rib"
            m.rib_spacing = [rnd.uniform(0.01, 0.05) for _ in range(rnd.randint(1, 8))]
            m.morphing_segment_length = sum(m.rib_spacing)
            m.semi_span = 0.6 + m.morphing_segment_length
            m.extension_fraction = rnd.random()
            topic = "/wing/span"
        elif k == 13:
            m = LoadFactor()
            m.header.stamp = stamp(t)
            m.n_z = rnd.uniform(-1, 4)
            m.n_z_raw = m.n_z + rnd.uniform(-0.1, 0.1)
            m.limit_positive = 3.8
            m.status = rnd.randint(0, 3)
            m.wing_locked = bool(rnd.getrandbits(1))
            topic = "/loads/load_factor"
        else:
            m = BatteryState()
            m.header.stamp = stamp(t)
            m.voltage = rnd.uniform(10, 12.6)
            m.cell_voltage = [rnd.uniform(3.3, 4.2) for _ in range(3)]
            m.location = "fuselage"
            m.serial_number = "B-01"
            m.present = True
            topic = "/battery"
        out.append((topic, t, t - 1_000_000, m))
    return out


def write_bag(tmp: Path, name: str, options: dict, msgs) -> Path:
    spec = {
        "options": options,
        "topics": [
            {"name": n, "type": ty, "schema": "ament", "offered_qos_profiles": [q]} for n, (ty, q) in TOPICS.items()
        ],
        "messages": [
            {"topic": tp, "log_time": lt, "publish_time": pt, "data_hex": serialize_message(m).hex()}
            for tp, lt, pt, m in msgs
        ],
    }
    sp = tmp / f"{name}.json"
    sp.write_text(json.dumps(spec))
    out = tmp / name
    run("write", "--spec", sp, "--out", out)
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bags")
    msgs = make_messages()
    plain_bag = write_bag(tmp, "flight", {"custom_data": {"vehicle": "glider-2"}}, msgs)
    split_bag = write_bag(tmp, "split", {"compression": "zstd", "chunk_size": 4096, "max_bag_size": 16384}, msgs)
    lz4_bag = write_bag(tmp, "lz4", {"compression": "lz4", "chunk_size": 2048}, msgs)
    return {"msgs": msgs, "plain": plain_bag, "split": split_bag, "lz4": lz4_bag}


def expected(msgs):
    """The values as sent on the wire (float32 fields rounded as rclpy serializes them)."""
    return [(tp, lt, pt, plain(deserialize_message(serialize_message(m), type(m)))) for tp, lt, pt, m in msgs]


def mcap_files(bag: Path):
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return [bag / p for p in md["relative_file_paths"]]


@pytest.mark.parametrize("which", ["plain", "split", "lz4"])
def test_python_mcap_decodes_every_message(bags, which):
    files = mcap_files(bags[which])
    if which == "split":
        assert len(files) >= 3, files
    got = []
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            header = reader.get_header()
            assert header.profile == "ros2"
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None, f"{f}: no summary"
            assert summary.chunk_indexes, f"{f}: no chunk indexes"
            for ch in summary.channels.values():
                assert ch.message_encoding == "cdr"
                sc = summary.schemas[ch.schema_id]
                assert sc.encoding == "ros2msg"
                assert sc.name == TOPICS[ch.topic][0]
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
                got.append((channel.topic, message.log_time, message.publish_time, plain(decoded)))
    got.sort(key=lambda x: x[1])
    assert [(a, b, c, _norm(d)) for a, b, c, d in got] == [(a, b, c, _norm(d)) for a, b, c, d in expected(bags["msgs"])]


@pytest.mark.parametrize("which", ["plain", "split"])
def test_rosbags_reads_every_message(bags, which):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    with Reader(bags[which]) as r:
        assert r.message_count == len(bags["msgs"])
        for conn in r.connections:
            q = conn.ext.offered_qos_profiles[0]
            assert q.reliability.name.lower() == TOPICS[conn.topic][1]["reliability"]
            assert q.durability.name.lower() == TOPICS[conn.topic][1]["durability"]
            assert q.depth == TOPICS[conn.topic][1]["depth"]
    # AnyReader takes the types it does not know (morphwing_msgs) from the bag's schemas.
    got = []
    with AnyReader([bags[which]], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, t, raw in r.messages():
            got.append((conn.topic, t, plain(r.deserialize(raw, conn.msgtype))))
    got.sort(key=lambda x: x[1])
    exp = [(tp, lt, p) for tp, lt, _, p in expected(bags["msgs"])]
    assert [(a, b) for a, b, _ in got] == [(a, b) for a, b, _ in exp]
    for (tp, _, g), (_, _, e) in zip(got, exp):
        assert _norm(g) == _norm(e), tp


def _norm(x):
    # rosbags decodes `byte` (DiagnosticStatus.level) as int, rclpy holds bytes of length 1.
    if isinstance(x, dict):
        return {k: _norm(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_norm(v) for v in x]
    if isinstance(x, bytes) and len(x) == 1:
        return x[0]
    return x


def test_metadata_yaml_fields(bags):
    msgs = bags["msgs"]
    for which in ["plain", "split"]:
        bag = bags[which]
        text = (bag / "metadata.yaml").read_text()
        md = yaml.safe_load(text)["rosbag2_bagfile_information"]
        assert md["version"] == 9
        assert md["storage_identifier"] == "mcap"
        assert md["message_count"] == len(msgs)
        t0, t1 = msgs[0][1], msgs[-1][1]
        assert md["starting_time"]["nanoseconds_since_epoch"] == t0
        assert md["duration"]["nanoseconds"] == t1 - t0
        assert md["ros_distro"] == (os.environ.get("ROS_DISTRO") or "jazzy")
        assert md["compression_format"] == "" and md["compression_mode"] == ""
        names = [f"{bag.name}_{i}.mcap" for i in range(len(md["relative_file_paths"]))]
        assert md["relative_file_paths"] == names
        assert [f["path"] for f in md["files"]] == names
        assert sum(f["message_count"] for f in md["files"]) == len(msgs)
        counts = {}
        for tp, *_ in msgs:
            counts[tp] = counts.get(tp, 0) + 1
        got = {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]}
        assert got == counts
        for t in md["topics_with_message_count"]:
            tm = t["topic_metadata"]
            ty, q = TOPICS[tm["name"]]
            assert tm["type"] == ty
            assert tm["serialization_format"] == "cdr"
            assert tm["offered_qos_profiles"] == [q], "v9: a YAML sequence with string enums"
            assert tm["type_description_hash"].startswith("RIHS01_"), tm
        # Per-file times.
        for f in md["files"]:
            assert f["duration"]["nanoseconds"] >= 0
    md = yaml.safe_load((bags["plain"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["custom_data"] == {"vehicle": "glider-2"}


def test_type_hashes_are_the_jazzy_ones(bags):
    md = yaml.safe_load((bags["plain"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for t in md["topics_with_message_count"]:
        ty = t["topic_metadata"]["type"]
        pkg, _, name = ty.split("/")
        desc = json.loads(msg_file(pkg, name).with_suffix(".json").read_text())
        want = next(h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == ty)
        assert t["topic_metadata"]["type_description_hash"] == want


def test_rosbag2_record_and_channel_metadata(bags):
    bag = bags["plain"]
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / "flight_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(records) >= 2, "written at open and at close"
        first = yaml.safe_load(records[0].metadata["serialized_metadata"])
        assert first["message_count"] == 0 and first["topics_with_message_count"] == []
        last = yaml.safe_load(records[-1].metadata["serialized_metadata"])
        assert last == md
        for ch in reader.get_summary().channels.values():
            q = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert q == [TOPICS[ch.topic][1]]
            assert ch.metadata["offered_qos_profiles"].startswith("- history: keep_last\n  depth: ")
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")


def test_schema_texts_equal_the_jazzy_msg_files(bags):
    with open(bags["plain"] / "flight_0.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    seen_deps = set()
    for sc in summary.schemas.values():
        text = sc.data.decode()
        parts = text.split("\n" + SEP + "\n")
        pkg, _, name = sc.name.split("/")
        assert parts[0] == msg_file(pkg, name).read_text(), sc.name
        for p in parts[1:]:
            head, _, body = p.partition("\n")
            assert head.startswith("MSG: "), head
            dpkg, dname = head[5:].split("/")
            assert body == msg_file(dpkg, dname).read_text(), head
            seen_deps.add(head[5:])
        if sc.name == "sensor_msgs/msg/Imu":
            deps = [p.partition("\n")[0][5:] for p in parts[1:]]
            # rosbag2 order: depth-first, sorted within a file.
            assert deps == ["geometry_msgs/Quaternion", "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert "diagnostic_msgs/DiagnosticStatus" in seen_deps and "diagnostic_msgs/KeyValue" in seen_deps


def test_our_reader_reads_independent_writers(tmp_path):
    """Bags from the Python mcap writer (zstd, lz4, unchunked) and the rosbags writer."""
    from mcap.writer import CompressionType, Writer
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as RbWriter
    from rosbags.typesys import Stores, get_typestore

    # Serialize once: rclpy leaves CDR padding bytes uninitialized, so two serializations of the
    # same message can differ in their padding.
    msgs = [(tp, lt, pt, serialize_message(m)) for tp, lt, pt, m in make_messages(seed=3)[:60]]
    for comp, chunk in [(CompressionType.ZSTD, 1024), (CompressionType.LZ4, 1024), (CompressionType.NONE, 0)]:
        p = tmp_path / f"py_{comp.name}.mcap"
        with open(p, "wb") as fh:
            w = Writer(fh, compression=comp, chunk_size=chunk or 1024, use_chunking=bool(chunk))
            w.start(profile="ros2", library="python-mcap")
            ids = {}
            for n, (ty, q) in TOPICS.items():
                pkg, _, nm = ty.split("/")
                sid = w.register_schema(ty, "ros2msg", msg_file(pkg, nm).read_bytes())
                ids[n] = w.register_channel(n, "cdr", sid, {"offered_qos_profiles": yaml.safe_dump([q])})
            for tp, lt, pt, m in msgs:
                w.add_message(ids[tp], log_time=lt, publish_time=pt, data=m, sequence=0)
            w.finish()
        got, errs, rc = read_bag(p)
        assert rc == 0 and not errs, errs
        assert [(g["topic"], g["log_time"], bytes.fromhex(g["data"])) for g in got] == [(tp, lt, m) for tp, lt, _, m in msgs], comp
    store = get_typestore(Stores.ROS2_JAZZY)
    rb = tmp_path / "rosbags_bag"
    msgs = [m for m in msgs if not m[0].startswith(("/wing", "/loads"))]  # types in rosbags' Jazzy store
    with RbWriter(rb, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {n: w.add_connection(n, ty, typestore=store) for n, (ty, _) in TOPICS.items() if not n.startswith(("/wing", "/loads"))}
        for tp, lt, _, m in msgs:
            w.write(conns[tp], lt, m)
    got, errs, rc = read_bag(rb)
    assert rc == 0 and not errs, errs
    assert [(g["topic"], g["log_time"], bytes.fromhex(g["data"])) for g in got] == [(tp, lt, m) for tp, lt, _, m in msgs]
    info = json.loads(run("info", rb, "--json").stdout)
    assert info["message_count"] == len(msgs)


def test_info_json_on_fixtures():
    for name in ["talker", "cdr_test", "bag_with_topics_and_service_events"]:
        d = FIXTURES / "rosbag2" / name
        assert d.is_dir(), f"fixture {d} missing"
        md = yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        info = json.loads(run("info", d, "--json").stdout)
        service = sum(
            t["message_count"] for t in md["topics_with_message_count"] if t["topic_metadata"]["name"].endswith("/_service_event")
        )
        assert info["message_count"] == md["message_count"] - service
        assert info["start_time_ns"] == md["starting_time"]["nanoseconds_since_epoch"]
        assert info["end_time_ns"] - info["start_time_ns"] == md["duration"]["nanoseconds"]
        text = run("info", d).stdout
        assert text.startswith("\nFiles:             ")
        assert "Storage id:        mcap\n" in text


def test_schema_assembly_matches_morphwing_msgs():
    """Our AMENT_PREFIX_PATH assembly (what rosbag2 does) and the texts compiled into
    morphwing_msgs agree for every type we record."""
    types = [ty for ty, _ in TOPICS.values()] + ["builtin_interfaces/msg/Time", "rosgraph_msgs/msg/Clock"]
    out = json.loads(run("schema", *types).stdout)
    for ty in types:
        assert out[ty]["ament"] is not None, f"{ty}: no .msg found under AMENT_PREFIX_PATH"
        assert out[ty]["morphwing_msgs"] == out[ty]["ament"], ty
    assert json.loads(run("schema", "nope_msgs/msg/Nope").stdout)["nope_msgs/msg/Nope"] == {"ament": None, "morphwing_msgs": None}
