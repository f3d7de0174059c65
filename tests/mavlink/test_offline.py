"""Offline tlog conversion: the live bridge's processing on the tlog's frames and times; the
vehicle and link report; mavlink/from back to a byte-exact tlog through CDR."""

from __future__ import annotations

import collections

from mwtool import run

TLOG = "tlog/uavlogviewer_vtol.tlog"


def expected_loss(seqs, times, window=32, late_limit_s=1.0):
    """The documented rule (crates/mavlink-link/src/stats.rs), re-implemented: MAVProxy's
    (seq - (last + 1)) mod 256, except that frames up to `window` behind the newest and received
    within `late_limit_s` of it are late: they take back their loss if they had been counted lost,
    else they are duplicates. Later than that (after an outage) a backward jump is a gap."""
    last, last_t, lost, missing = None, None, 0, set()
    for s, t in zip(seqs, times):
        if last is None:
            last, last_t = s, t
            continue
        stale = t - last_t > late_limit_s
        last_t = t
        w = 0 if stale else window
        behind = (last - s) % 256
        if behind == 0 and not stale:
            continue
        if behind <= w:
            if s in missing:
                missing.discard(s)
                lost -= 1
            continue
        gap = (s - last - 1) % 256
        lost += gap
        missing = {m for m in missing if (s - m) % 256 <= 63}
        missing |= {(s - k) % 256 for k in range(1, min(gap, 63) + 1)}
        last = s
    return lost


def mavproxy_loss(seqs):
    """MAVProxy's count: every jump, (seq - (last + 1)) mod 256."""
    return sum((b - a - 1) % 256 for a, b in zip(seqs, seqs[1:]))


def test_tlog_conversion_report_and_round_trip(fixtures_dir, tmp_path):
    path = fixtures_dir / TLOG
    out = tmp_path / "back.tlog"
    lines, _ = run("tlog-convert", path, "--roundtrip", out, "--print", "state")
    res = lines[-1]
    s = res["summary"]

    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    counts, seqs, times, modes, first, lastt = collections.Counter(), [], [], [], None, None
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        counts[msg.get_msgId()] += 1
        seqs.append(msg.get_seq())
        times.append(msg._timestamp)
        if msg.get_type() == "HEARTBEAT":
            modes.append(mavutil.mode_string_v10(msg))
            hb = msg
        first = first if first is not None else msg._timestamp
        lastt = msg._timestamp
    assert {int(k): v for k, v in s["msg_counts"].items()} == dict(counts)
    # The vehicle, as pymavlink sees its last HEARTBEAT.
    v = s["vehicle"]
    assert (v["vehicle_type"], v["autopilot"], v["sysid"]) == (hb.type, hb.autopilot, 1)
    assert v["mode"] == modes[-1] == "QLAND"
    # Every HEARTBEAT's mode name equals pymavlink's mode_string_v10.
    states = [l["msg"]["mode"] for l in lines if l.get("topic") == "state"]
    assert states == modes
    # Stamps are the tlog times.
    assert abs(s["first_ns"] / 1e9 - first) < 1e-6 and abs(s["last_ns"] / 1e9 - lastt) < 1e-6
    # Link statistics.
    link = s["link"]
    assert link["frames_received"] == sum(counts.values())
    assert link["crc_errors"] == 0 and link["parse_errors"] == 0 and link["heartbeats"] == 199
    assert link["frames_lost"] == expected_loss(seqs, times)
    # This log has no reordering: the count is MAVProxy's (two outages included, after which
    # the sequence restarts behind the last number seen).
    assert link["frames_lost"] == mavproxy_loss(seqs)
    # The same topics as the live bridge, with the expected counts.
    per = res["per_topic"]
    assert per["mavlink/from"] == sum(counts.values())
    assert per["imu/data"] == counts[30] and per["airdata"] == counts[74]
    assert per["global_position/global"] == counts[33] and per["state"] == counts[0]
    duration = lastt - first
    assert abs(per["link"] - int(duration)) <= 1 and per["/diagnostics"] == per["link"]
    # mavlink/from -> CDR -> back -> tlog: byte-exact.
    assert out.read_bytes() == path.read_bytes()
