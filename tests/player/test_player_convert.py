"""`morphwing convert` on ArduPilot's SITL QuadPlane telemetry log (../shared/fixtures/tlog):
every frame accounted for, frame counts per message id equal pymavlink's, the bag read back with
the Python MCAP readers (mcap-ros2-support, rosbags), load-factor extremes equal to what the
pymavlink-decoded SCALED_IMU / RAW_IMU give, and tlog -> bag -> tlog byte-exact."""

from __future__ import annotations

import collections
import json
import subprocess

import pytest

from conftest import require_env

TLOG = "tlog/uavlogviewer_vtol.tlog"
G0 = 9.80665


def convert(morphwing_bin, src, dst, *extra, check=True):
    r = subprocess.run([str(morphwing_bin), "convert", str(src), str(dst), "--json", *map(str, extra)],
                       capture_output=True, text=True, timeout=600)
    assert "panicked" not in r.stderr, r.stderr
    if check:
        assert r.returncode == 0, r.stderr[-3000:]
    return r


def pymavlink_messages(path):
    require_env()
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        out.append(msg)
    return out


def expected_n_z(msgs):
    """n_z samples as the bridge's conversion makes them (crates/mavlink-link convert.rs), from
    pymavlink's decoding: /uav/imu/data at each ATTITUDE (until an ATTITUDE_QUATERNION is seen),
    carrying the latest body acceleration: SCALED_IMU once seen, RAW_IMU before that (ArduPilot
    sends milli-g), n_z = -zacc_FRD / g0."""
    acc, have_scaled, have_quat, out = None, False, False, []
    autopilot = None
    for m in msgs:
        t = m.get_type()
        if m.get_srcSystem() != 1:
            continue
        if t == "HEARTBEAT" and m.get_srcComponent() == 1:
            autopilot = m.autopilot
        elif t == "SCALED_IMU":
            have_scaled = True
            acc = -m.zacc / 1000.0
        elif t == "RAW_IMU" and not have_scaled and autopilot == 3:
            acc = -m.zacc / 1000.0
        elif t == "ATTITUDE_QUATERNION":
            have_quat = True
            if acc is not None:
                out.append((m._timestamp, acc))
        elif t == "ATTITUDE" and not have_quat and acc is not None:
            out.append((m._timestamp, acc))
    return out


@pytest.fixture(scope="module")
def converted(morphwing_bin, fixtures_dir, tmp_path_factory):
    src = fixtures_dir / TLOG
    out = tmp_path_factory.mktemp("convert") / "vtol_bag"
    r = convert(morphwing_bin, src, out)
    return src, out, json.loads(r.stdout)


def test_every_frame_accounted_for_and_counts_equal_pymavlink(converted):
    src, bag, res = converted
    msgs = pymavlink_messages(src)
    want = collections.Counter(m.get_msgId() for m in msgs)
    s = res["tlog"]
    assert {int(k): v for k, v in s["msg_counts"].items()} == dict(want)
    st = s["tlog"]
    assert st["records"] * 8 + st["frame_bytes"] + st["damaged_bytes"] == src.stat().st_size
    assert st["damaged"] == 0 and s["damage"] == []
    assert res["topics"]["/uav/mavlink/from"] == sum(want.values())


def test_bag_topics_read_back_with_python_mcap(converted):
    require_env()
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    src, bag, res = converted
    msgs = pymavlink_messages(src)
    counts = collections.Counter()
    frames = []
    stamps_ok = True
    files = sorted(bag.glob("*.mcap"))
    assert files and (bag / "metadata.yaml").exists()
    for f in files:
        with open(f, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, message, ros in r.iter_decoded_messages(log_time_order=True):
                counts[channel.topic] += 1
                if channel.topic == "/uav/mavlink/from":
                    frames.append((message.log_time, ros.msgid, bytes(ros.data)))
                    stamp = ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec
                    stamps_ok &= stamp == message.log_time == message.publish_time
    assert stamps_ok, "the frames are stamped with the tlog times"
    assert dict(counts) == res["topics"]
    for t in ["/uav/imu/data", "/uav/mavlink/from", "/uav/link", "/diagnostics", "/uav/state",
              "/uav/global_position/global", "/uav/airdata", "/loads/load_factor"]:
        assert counts[t] > 0, t
    # The frames in tlog order, with pymavlink's message ids and times.
    assert [f[1] for f in frames] == [m.get_msgId() for m in msgs]
    assert all(abs(f[0] / 1e9 - m._timestamp) < 1e-6 for f, m in zip(frames, msgs))
    # /uav/link once per second of tlog time.
    duration = msgs[-1]._timestamp - msgs[0]._timestamp
    assert abs(counts["/uav/link"] - int(duration)) <= 1


def test_bag_reads_with_rosbags(converted):
    require_env()
    from rosbags.highlevel import AnyReader

    _, bag, res = converted
    with AnyReader([bag]) as r:
        n = collections.Counter(c.topic for c, _, _ in r.messages())
        lf = [c for c in r.connections if c.topic == "/loads/load_factor"]
        assert lf and lf[0].msgtype == "morphwing_msgs/msg/LoadFactor"
        first = next(r.messages(connections=lf))
        m = r.deserialize(first[2], lf[0].msgtype)
        assert m.limit_positive == pytest.approx(2.5) and m.limit_negative == pytest.approx(-1.0)
    assert dict(n) == res["topics"]


def test_load_factor_extremes_equal_pymavlink(converted):
    require_env()
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    src, bag, _ = converted
    want = expected_n_z(pymavlink_messages(src))
    got = []
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, ch, msg, ros in r.iter_decoded_messages(topics=["/loads/load_factor"],
                                                           log_time_order=True):
                got.append((msg.log_time / 1e9, ros.n_z_raw, ros.n_z))
    assert len(got) == len(want), (len(got), len(want))
    g = [x[1] for x in got]
    w = [x[1] for x in want]
    assert max(g) == pytest.approx(max(w), abs=1e-9) and min(g) == pytest.approx(min(w), abs=1e-9)
    assert g == pytest.approx(w, abs=1e-9)
    assert all(abs(a[0] - b[0]) < 1e-6 for a, b in zip(got, want))
    print(f"n_z_raw extremes: {min(g):.4f} g .. {max(g):.4f} g over {len(g)} samples")


def test_round_trip_to_tlog_is_byte_exact(morphwing_bin, converted, tmp_path):
    src, bag, _ = converted
    back = tmp_path / "back.tlog"
    r = convert(morphwing_bin, bag, back)
    res = json.loads(r.stdout)
    assert back.read_bytes() == src.read_bytes()
    assert res["records"] == sum(res["msg_counts"].values())
    # A second conversion to an existing file is refused, --force overwrites.
    r = convert(morphwing_bin, bag, back, check=False)
    assert r.returncode != 0 and "exists" in r.stderr
    convert(morphwing_bin, bag, back, "--force")
    # A single .mcap file works as well.
    mcap = sorted(bag.glob("*.mcap"))[0]
    back2 = tmp_path / "back2.tlog"
    convert(morphwing_bin, mcap, back2)
    assert back2.read_bytes() == src.read_bytes()


def test_info_on_the_converted_bag(morphwing_bin, converted):
    _, bag, res = converted
    r = subprocess.run([str(morphwing_bin), "info", str(bag), "--json"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert {t["name"]: t["message_count"] for t in info["topics"]} == res["topics"]
    q = {t["name"]: t["playback_qos"] for t in info["topics"]}
    assert q["/uav/state"]["durability"] == "transient_local"
    assert q["/uav/imu/data"]["reliability"] == "best_effort"
    assert q["/loads/events"]["durability"] == "transient_local" if "/loads/events" in q else True
