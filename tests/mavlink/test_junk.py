"""A valid pymavlink stream interleaved with each kind of junk: every valid frame arrives,
each kind is counted; sequence gaps injected with known counts across the 255 -> 0 wrap."""

from __future__ import annotations

import random

from mwtool import mav, run


def frames_of(n, sysid=1, compid=1, start_seq=0):
    """n pymavlink frames (as separate byte strings), sequence numbers from start_seq."""
    m, buf, m2 = mav(sysid=sysid, compid=compid)
    m.seq = start_seq
    out = []
    for i in range(n):
        before = len(buf.data)
        if i % 3 == 0:
            m.attitude_send(i, 0.1, 0.2, 0.3, 0, 0, 0, force_mavlink1=(i % 6 == 0))
        elif i % 3 == 1:
            m.vfr_hud_send(20.0, 21.0, 90, 50, 100.0, 1.0)
        else:
            m.heartbeat_send(1, 3, 1, 10, 4)
        out.append(bytes(buf.data[before:]))
    return out


def test_every_valid_frame_survives_and_each_junk_kind_is_counted(tmp_path):
    good = frames_of(60)
    rnd = random.Random(7)
    stream = bytearray()
    kinds = {"junk": 0, "crc": 0, "truncated": 0, "bad_length": 0, "unknown": 0, "incompat": 0}
    for i, g in enumerate(good):
        stream += g
        k = i % 6
        if k == 0:   # random bytes without start markers
            stream += bytes(rnd.choice([b for b in range(256) if b not in (0xFD, 0xFE)]) for _ in range(7))
            kinds["junk"] += 1
        elif k == 1:  # bad checksum: a copy of a frame with a flipped payload byte
            b = bytearray(good[(i + 1) % len(good)])
            b[len(b) // 2] ^= 0x10
            stream += b
            kinds["crc"] += 1
        elif k == 2:  # truncated frame
            stream += good[(i + 2) % len(good)][:9]
            kinds["truncated"] += 1
        elif k == 3:  # unknown message id (MAVLink 2, msgid 0xEA60 = 60000)
            b = bytearray(good[1])  # a v2 VFR_HUD
            b[7:10] = bytes([0x60, 0xEA, 0x00])
            stream += b
            kinds["unknown"] += 1
        elif k == 4:  # bad incompat flags
            stream += bytes([0xFD, 0x05, 0x04, 0x00, 0x00])
            kinds["incompat"] += 1
        else:  # wrong length with a correct checksum: HEARTBEAT in MAVLink 1 with 4 bytes
            from pymavlink.dialects.v20.ardupilotmega import x25crc
            body = bytes([4, 0, 1, 1, 0, 1, 2, 3, 4])
            crc = x25crc(body)
            crc.accumulate(bytes([50]))
            stream += bytes([0xFE]) + body + crc.crc.to_bytes(2, "little")
            kinds["bad_length"] += 1
    f = tmp_path / "junk.bin"
    f.write_bytes(bytes(stream))
    lines, _ = run("parse", f)
    frames = [bytes.fromhex(l["hex"]) for l in lines if l["event"] == "frame" and l["check"] == "Verified"]
    assert frames == good
    stats = lines[-1]["stats"]
    assert stats["crc_errors"] == kinds["crc"]
    assert stats["truncated"] == kinds["truncated"]
    assert stats["bad_length"] == kinds["bad_length"]
    assert stats["unknown_msgid"] == kinds["unknown"]
    assert stats["bad_incompat_flags"] == kinds["incompat"]
    assert stats["junk_runs"] == kinds["junk"] + kinds["incompat"]
    total = sum(stats[k] for k in ("frame_bytes", "unknown_bytes", "junk_bytes", "crc_error_bytes",
                                   "truncated_bytes", "bad_length_bytes"))
    assert total == len(stream) == stats["bytes_fed"]
    errors = [l for l in lines if l["event"] == "error"]
    assert all("byte offset" in e["text"] for e in errors)


def test_sequence_gaps_across_the_wrap_are_counted_exactly(tmp_path):
    # 300 frames from 1/1 starting at seq 200 (wraps at 255 -> 0), dropping known ones.
    frames = frames_of(300, start_seq=200)
    drop = {10, 11, 12, 54, 55, 56, 57, 100, 250}  # indices; 55 is seq 255, 56 is seq 0
    # A second system with a gap of 3 right at the wrap.
    other = frames_of(20, sysid=2, compid=1, start_seq=250)
    drop_other = {5, 6, 7}  # seq 255, 0, 1
    stream = b"".join(f for i, f in enumerate(frames) if i not in drop)
    stream += b"".join(f for i, f in enumerate(other) if i not in drop_other)
    f = tmp_path / "seq.bin"
    f.write_bytes(stream)
    (res,), _ = run("link-status", f)
    peers = {(p["sysid"], p["compid"]): p for p in res["link"]["peers"]}
    assert peers[(1, 1)]["frames_lost"] == len(drop)
    assert peers[(1, 1)]["frames_received"] == 300 - len(drop)
    assert peers[(2, 1)]["frames_lost"] == 3
    assert res["link"]["frames_lost"] == len(drop) + 3
    lf = peers[(1, 1)]["loss_fraction"]
    assert abs(lf - len(drop) / 300) < 1e-12

    # Reordered and duplicated frames are not losses.
    frames = frames_of(10, start_seq=254)
    order = [0, 1, 3, 2, 4, 4, 5, 6, 7, 8, 9]  # 2 late (seq 0, across the wrap), 4 twice
    f.write_bytes(b"".join(frames[i] for i in order))
    (res,), _ = run("link-status", f)
    p = res["peers"][0]
    assert (p["lost"], p["reordered"], p["duplicates"]) == (0, 1, 1)
