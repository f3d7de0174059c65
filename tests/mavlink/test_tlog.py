"""tlog reading against pymavlink on ArduPilot's SITL QuadPlane log, byte-exact round trip,
and damaged tlogs."""

from __future__ import annotations

import collections

import pytest

from mwtool import run

TLOG = "tlog/uavlogviewer_vtol.tlog"


def pymavlink_counts(path):
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    counts = collections.Counter()
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        counts[msg.get_msgId()] += 1
    return counts


def test_fixture_counts_equal_pymavlink_and_every_byte_is_accounted(fixtures_dir):
    path = fixtures_dir / TLOG
    want = pymavlink_counts(path)
    (res,), _ = run("tlog-count", path)
    got = {int(k): v for k, v in res["counts"].items()}
    assert got == dict(want)
    assert sum(got.values()) == 23894
    s = res["stats"]
    assert s["records"] * 8 + s["frame_bytes"] == res["file_size"] == path.stat().st_size
    assert res["errors"] == [] and s["damaged"] == 0


def test_round_trip_is_byte_exact(fixtures_dir, tmp_path):
    path = fixtures_dir / TLOG
    out = tmp_path / "copy.tlog"
    (res,), _ = run("tlog-copy", path, out)
    assert res == {"records": 23894, "errors": 0}
    assert out.read_bytes() == path.read_bytes()


def test_junk_between_records_reported_with_file_and_offset(fixtures_dir, tmp_path):
    data = (fixtures_dir / TLOG).read_bytes()
    # Record boundaries of the first records (8-byte stamp + frame): parse as pymavlink does.
    offsets = []
    pos = 0
    while len(offsets) < 2000:
        offsets.append(pos)
        magic = data[pos + 8]
        plen = data[pos + 9]
        if magic == 0xFE:
            flen = 6 + plen + 2
        else:
            flen = 10 + plen + 2 + (13 if data[pos + 10] & 1 else 0)
        pos += 8 + flen
    cut = offsets[1000]
    junk = bytes([0xFD, 0x09, 0x00, 0x55, 0xFE, 0x01, 0x02, 0x03]) * 3
    damaged = data[:cut] + junk + data[cut:]
    bad = tmp_path / "damaged.tlog"
    bad.write_bytes(damaged)
    (res,), _ = run("tlog-count", bad)
    assert len(res["errors"]) == 1
    err = res["errors"][0]
    assert "damaged.tlog" in err and f"byte offset {cut}:" in err and f"{len(junk)} bytes" in err
    clean = pymavlink_counts(fixtures_dir / TLOG)
    got = {int(k): v for k, v in res["counts"].items()}
    assert got == dict(clean), "a valid record before or after the junk was lost"
    s = res["stats"]
    assert s["records"] * 8 + s["frame_bytes"] + s["damaged_bytes"] == len(damaged)

    # Cut off in the middle of the last record: everything before it is kept.
    cut_file = tmp_path / "cut.tlog"
    cut_file.write_bytes(data[: len(data) - 5])
    (res,), _ = run("tlog-count", cut_file)
    assert len(res["errors"]) == 1 and "ends inside a record" in res["errors"][0]
    assert sum(int(v) for v in res["counts"].values()) == 23893
