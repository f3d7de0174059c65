"""Every morphwing_msgs type (and the standard types the stack uses) between our Rust types and a
real ROS 2 Jazzy: the CDR bytes, and both directions over DDS between separate processes, field
for field, with NaN, infinities, extreme integers, unicode strings, empty and long arrays."""

from __future__ import annotations

import json
import random
import subprocess
import time

import pytest
import yaml

from conftest import built, require_env, wait_until
from interop.msgvalues import (
    MORPHWING_TYPES,
    STANDARD_TYPES,
    VARIANTS,
    diff,
    from_plain,
    load_yaml,
    make_value,
    msg_class,
    to_plain,
)

ALL_TYPES = MORPHWING_TYPES + STANDARD_TYPES


@pytest.fixture(scope="module")
def peer():
    require_env()
    return built("morphwing_ros", example="interop_peer")


def values_for(type_name: str, seed: int = 7):
    rng = random.Random(f"{type_name}-{seed}")
    return [make_value(type_name, v, rng) for v in VARIANTS]


def rust_cdr(peer, type_name, msgs) -> list[bytes]:
    r = subprocess.run(
        [str(peer), "cdr", type_name],
        input=yaml.safe_dump([to_plain(m) for m in msgs], allow_unicode=True),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    return [bytes.fromhex(h) for h in r.stdout.split()]


@pytest.mark.parametrize("type_name", ALL_TYPES)
def test_cdr_bytes_equal_rclpy(peer, type_name):
    """Our CDR of the same values equals rclpy.serialization.serialize_message's, byte for byte
    except where Fast CDR leaves alignment padding uninitialized (there ours is zero, and rclpy
    decodes our bytes to the same message); and we decode rclpy's bytes back to the same bytes.

    rclpy returns a buffer of the typesupport's size estimate: the serialized message, then
    unwritten slack (seen here: up to 12 bytes for empty double sequences). Ours is the message
    exactly, so it must be a prefix of rclpy's buffer, padding aside."""
    from rclpy.serialization import deserialize_message, serialize_message

    cls = msg_class(type_name)
    msgs = values_for(type_name)
    ours = rust_cdr(peer, type_name, msgs)
    assert len(ours) == len(msgs)
    for m, o in zip(msgs, ours):
        theirs = serialize_message(m)
        assert len(o) <= len(theirs) <= len(o) + 64, (
            f"{type_name}: our {len(o)} bytes vs rclpy's buffer of {len(theirs)}"
        )
        differing = [i for i in range(len(o)) if o[i] != theirs[i]]
        assert all(o[i] == 0 for i in differing), (
            f"{type_name}: bytes differ at {differing[:10]} where ours are not padding zeros"
        )
        # The differing bytes are padding: rclpy decodes our bytes to the very same message.
        back = deserialize_message(o, cls)
        assert diff(type_name, m, back) == [], diff(type_name, m, back)[:5]
        # And our decoder reads rclpy's bytes (garbage padding included) to the same value.
        r = subprocess.run([str(peer), "decode", type_name], input=theirs.hex(),
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        assert bytes.fromhex(out["cdr"]) == o
        assert diff(type_name, m, from_plain(type_name, load_yaml(out["yaml"]))) == []


def test_cdr_matches_independent_rosbags_serializer(peer):
    """rosbags (an independent CDR implementation that zero-fills padding) produces exactly our
    bytes for our own types, from the .msg files."""
    import os
    import pathlib

    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    msgdir = pathlib.Path(__file__).resolve().parents[2] / "msgs" / "msg"
    add = {}
    for f in sorted(msgdir.glob("*.msg")):
        add.update(get_types_from_msg(f.read_text(), f"morphwing_msgs/msg/{f.stem}"))
    store.register(add)
    assert os.environ.get("MORPHWING_VENV")
    for type_name in MORPHWING_TYPES:
        msgs = values_for(type_name, seed=11)
        ours = rust_cdr(peer, type_name, msgs)
        for m, o in zip(msgs, ours):
            rb = store.deserialize_cdr(o, type_name)
            again = bytes(store.serialize_cdr(rb, type_name))
            # rosbags does not pad the end of the message to 4 bytes.
            assert o[: len(again)] == again and set(o[len(again):]) <= {0}, type_name


def _topic(type_name: str) -> str:
    return "/interop/" + type_name.replace("/msg/", "_").replace("/", "_").lower()


def test_rust_publishes_rclpy_receives(peer, rclpy_node, tmp_path):
    """A Rust process publishes every type; a real rclpy subscriber gets them equal, field for
    field."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = rclpy_node("interop_sub")
    expected = {t: values_for(t) for t in ALL_TYPES}
    got: dict[str, list] = {t: [] for t in ALL_TYPES}
    subs = []
    for t in ALL_TYPES:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        subs.append(node.create_subscription(msg_class(t), _topic(t),
                                             lambda m, t=t: got[t].append(m), qos))
    batch = [{"type": t, "topic": _topic(t), "values": [to_plain(m) for m in expected[t]]}
             for t in ALL_TYPES]
    f = tmp_path / "batch.yaml"
    f.write_text(yaml.safe_dump(batch, allow_unicode=True))
    p = subprocess.Popen([str(peer), "publish", str(f)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: all(len(got[t]) >= len(VARIANTS) for t in ALL_TYPES), 60,
                   "every type from the Rust publisher: "
                   + ", ".join(f"{t}={len(v)}" for t, v in got.items()))
    finally:
        p.stdin.close()
        p.wait(timeout=20)
    for t in ALL_TYPES:
        assert len(got[t]) == len(VARIANTS), t
        for a, b in zip(expected[t], got[t]):
            d = diff(t, a, b)
            assert d == [], f"{t}: {d[:5]}"


def test_rclpy_publishes_rust_receives(peer, rclpy_node, tmp_path):
    """A real rclpy node publishes every type; the Rust subscriber gets them equal, field for
    field (and re-serializes them to the bytes rclpy would send, padding aside)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    node = rclpy_node("interop_pub")
    expected = {t: values_for(t, seed=3) for t in ALL_TYPES}
    batch = [{"type": t, "topic": _topic(t), "count": len(VARIANTS)} for t in ALL_TYPES]
    f = tmp_path / "echo.yaml"
    f.write_text(yaml.safe_dump(batch))
    p = subprocess.Popen([str(peer), "echo", str(f)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "READY"
        pubs = {}
        for t in ALL_TYPES:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            pubs[t] = node.create_publisher(msg_class(t), _topic(t), qos)
        wait_until(lambda: all(pb.get_subscription_count() > 0 for pb in pubs.values()), 30,
                   "the Rust subscriptions to match")
        time.sleep(0.5)  # let the Rust side match our writers too
        for t in ALL_TYPES:
            for m in expected[t]:
                pubs[t].publish(m)
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = p.stdout.readline()
            if not line or line.strip() == "DONE":
                break
            lines.append(json.loads(line))
    finally:
        p.kill()
        p.wait()
    by_topic: dict[str, list] = {}
    for rec in lines:
        by_topic.setdefault(rec["topic"], []).append(rec)
    for t in ALL_TYPES:
        recs = by_topic.get(_topic(t), [])
        assert len(recs) == len(VARIANTS), f"{t}: got {len(recs)} of {len(VARIANTS)}"
        for m, rec in zip(expected[t], recs):
            back = from_plain(t, load_yaml(rec["yaml"]))
            d = diff(t, m, back)
            assert d == [], f"{t}: {d[:5]}"
            ours = bytes.fromhex(rec["cdr"])
            theirs = serialize_message(m)
            assert len(ours) <= len(theirs)
            assert all(ours[i] == theirs[i] or ours[i] == 0 for i in range(len(ours)))
