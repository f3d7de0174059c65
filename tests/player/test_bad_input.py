"""Bad input: bags truncated at every byte (info) and at hundreds of offsets (play), garbage in a
chunk, a missing summary, an unknown compression, tlogs with junk. Never a panic; a clear error
naming the file and the byte offset; everything valid before (and after) the damage still
played, reported or converted."""

from __future__ import annotations

import collections
import json
import os
import random
import shutil
import struct
import subprocess

import pytest

from conftest import require_env
from player_helpers import (Subscriber, delivered, mcap_message_spans, play, rate_bag, read_mcap,
                            string_cdr, write_bag)

T0 = 1_700_000_000_000_000_000


def info(morphwing_bin, path):
    r = subprocess.run([str(morphwing_bin), "info", str(path), "--json"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode in (0, 1), f"exit {r.returncode}: {r.stderr[-2000:]}"
    assert "panicked" not in r.stderr, r.stderr
    return r


def expected_after_cut(spans, cut):
    """Messages a reader can get back from a file cut at `cut`: complete Message records whose
    chunk header is complete (the complete records of a torn chunk are salvaged)."""
    return sum(1 for start, end, records in spans if end <= cut and records <= cut)


def small_bag(tmp_path, n=16, chunk_size=200):
    msgs = [("/s", T0 + i * 1_000_000, string_cdr(f"m{i}")) for i in range(n)]
    write_bag(tmp_path / "small", [{"name": "/s", "type": "std_msgs/msg/String"}], msgs,
              chunk_size=chunk_size)
    return next((tmp_path / "small").glob("*.mcap"))


def test_info_never_panics_on_a_bag_cut_at_every_byte(morphwing_bin, tmp_path):
    f = small_bag(tmp_path)
    data = f.read_bytes()
    spans = mcap_message_spans(f)
    # (The bound keeps the every-byte loop short: the rosbag2 metadata record and the summary
    # make a 16-message file about 5 KB.)
    assert len(spans) == 16 and len(data) < 6000
    d = tmp_path / "cut"
    d.mkdir()
    bad_counts = []
    for cut in range(len(data) + 1):
        p = d / "small_0.mcap"
        p.write_bytes(data[:cut])
        r = info(morphwing_bin, p)
        if cut == len(data):
            assert r.returncode == 0, r.stderr
            assert json.loads(r.stdout)["message_count"] == 16
            continue
        # Damaged: reported, naming the file (and the offset where there is one).
        assert r.returncode == 1, (cut, r.stderr[-500:])
        assert "small_0.mcap" in r.stderr, (cut, r.stderr[-500:])
        if r.stdout:
            out = json.loads(r.stdout)
            want = expected_after_cut(spans, cut)
            if out["message_count"] != want:
                bad_counts.append((cut, out["message_count"], want))
            assert out["problems"], cut
        else:
            # Nothing readable (the cut is inside the header): a clear error, no output.
            assert cut < 40, (cut, r.stderr)
            assert "not an MCAP file" in r.stderr or "truncated" in r.stderr, r.stderr
    assert bad_counts == [], f"(cut, reported, readable) where info lost readable messages: {bad_counts[:20]}"


def test_play_truncated_at_hundreds_of_offsets(morphwing_bin, tmp_path, domain_id):
    rate_bag(tmp_path / "big", 1000, 2.0, chunk_size=4096)  # 2000 messages, ~25 chunks
    f = next((tmp_path / "big").glob("*.mcap"))
    data = f.read_bytes()
    spans = mcap_message_spans(f)
    assert len(spans) == 2000
    rnd = random.Random(5)
    cuts = sorted(set(rnd.randrange(0, len(data)) for _ in range(200)))
    d = tmp_path / "cut"
    d.mkdir()
    p = d / "cut_0.mcap"
    failures = []
    for cut in cuts:
        p.write_bytes(data[:cut])
        stats = tmp_path / "stats.json"
        stats.unlink(missing_ok=True)
        r = play(morphwing_bin, p, "--rate", 1e6, "--stats", stats, "--wait-acked", 0,
                 "--realtime-priority", 0, check=False, timeout=60)
        want = expected_after_cut(spans, cut)
        if r.returncode == 0:
            failures.append((cut, "exit 0 on a damaged bag"))
            continue
        if "cut_0.mcap" not in r.stderr:
            failures.append((cut, "file not named: " + r.stderr[-300:]))
        if not stats.exists():
            # Nothing could be played at all: only for a cut inside the file header.
            if want != 0 or cut > 40:
                failures.append((cut, "no playback: " + r.stderr[-300:]))
            continue
        s = json.loads(stats.read_text())
        if s["total"] != want:
            failures.append((cut, f"played {s['total']} of {want}"))
        if not any("byte" in x for x in s["damage"]):
            failures.append((cut, f"damage without an offset: {s['damage']}"))
    assert failures == [], failures[:20]


def test_truncated_bag_plays_the_exact_messages_before_the_cut(morphwing_bin, tmp_path, domain_id):
    require_env()
    rec = rate_bag(tmp_path / "b", 500, 1.0, chunk_size=2048)
    f = next((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    spans = mcap_message_spans(f)
    cut = len(data) // 2 + 7
    f.write_bytes(data[:cut])
    (tmp_path / "b" / "metadata.yaml").unlink()
    want = expected_after_cut(spans, cut)
    sub = Subscriber(tmp_path, [{"name": "/rate/chatter", "type": "std_msgs/msg/String"}],
                     expect=want, timeout=30, env=dict(os.environ))
    try:
        r = play(morphwing_bin, tmp_path / "b", "--rate", 5, "--wait-for-subscribers", 1,
                 check=False)
        res = sub.result()
    finally:
        sub.kill()
    assert r.returncode != 0
    assert f"{f.name}: truncated at byte" in r.stderr, r.stderr[-2000:]
    got = [bytes.fromhex(m[1]) for m in res["messages"]]
    assert got == [delivered(d) for _, d in rec[:want]]


def chunk_offsets(path):
    data = path.read_bytes()
    pos, out = 8, []
    while pos + 9 <= len(data):
        op = data[pos]
        (ln,) = struct.unpack_from("<Q", data, pos + 1)
        if op == 0x06:
            out.append((pos, 9 + ln))
        if op == 0x0F:
            break
        pos += 9 + ln
    return out


def play_stats(morphwing_bin, tmp_path, bag, *extra):
    stats = tmp_path / "stats.json"
    stats.unlink(missing_ok=True)
    r = play(morphwing_bin, bag, "--rate", 1e6, "--stats", stats, "--wait-acked", 0, *extra,
             check=False)
    return r, json.loads(stats.read_text()) if stats.exists() else None


def test_garbage_in_a_chunk(morphwing_bin, tmp_path, domain_id):
    rate_bag(tmp_path / "b", 1000, 1.0, chunk_size=4096)
    f = next((tmp_path / "b").glob("*.mcap"))
    full, _ = read_mcap(tmp_path / "b")
    chunks = chunk_offsets(f)
    assert len(chunks) > 5
    off, ln = chunks[3]
    data = bytearray(f.read_bytes())
    # Messages of the chunk that is damaged next (counted on the intact file).
    in_chunk = mcap_message_spans_of(data, off, ln)
    data[off + ln // 2: off + ln // 2 + 16] = bytes(random.Random(1).randrange(256) for _ in range(16))
    f.write_bytes(bytes(data))
    r, s = play_stats(morphwing_bin, tmp_path, tmp_path / "b")
    assert r.returncode != 0
    assert f"{f.name}: byte {off}" in r.stderr, r.stderr[-2000:]
    assert s["total"] == len(full) - in_chunk, (s["total"], len(full), in_chunk)
    i = info(morphwing_bin, tmp_path / "b")
    assert i.returncode == 1 and any(f"byte {off}" in p for p in json.loads(i.stdout)["problems"])


def mcap_message_spans_of(data, off, ln):
    """Number of Message records inside the (uncompressed) chunk at `off`."""
    q = off + 9 + 8 + 8 + 8 + 4
    (clen,) = struct.unpack_from("<I", data, q)
    q += 4 + clen
    (rlen,) = struct.unpack_from("<Q", data, q)
    q += 8
    n, inner = 0, q
    while inner + 9 <= q + rlen:
        (il,) = struct.unpack_from("<Q", data, inner + 1)
        if data[inner] == 0x05:
            n += 1
        inner += 9 + il
    return n


def test_garbage_in_a_zstd_chunk_of_a_rosbag2_bag(morphwing_bin, fixtures_dir, tmp_path, domain_id):
    """rosbag2 writes no chunk CRCs: the damage shows as a zstd decoding error."""
    src = fixtures_dir / "rosbag2" / "multiple_files"
    bag = tmp_path / "multiple_files"
    shutil.copytree(src, bag)
    for f in bag.iterdir():
        f.chmod(0o644)
    f = bag / "multiple_files_1.mcap"
    chunks = chunk_offsets(f)
    off, ln = chunks[0]
    data = bytearray(f.read_bytes())
    data[off + ln // 2: off + ln // 2 + 32] = b"\xff" * 32
    f.write_bytes(bytes(data))
    r, s = play_stats(morphwing_bin, tmp_path, bag)
    assert r.returncode != 0
    assert f"multiple_files_1.mcap: byte {off}" in r.stderr, r.stderr[-2000:]
    per_file = {}
    for p in sorted(src.glob("*.mcap")):
        per_file[p.name] = len(read_mcap(p)[0])
    # Everything of the other two files is played, and the rest of file 1.
    assert s["total"] >= per_file["multiple_files_0.mcap"] + per_file["multiple_files_2.mcap"]
    assert s["total"] < sum(per_file.values())


def test_missing_summary(morphwing_bin, tmp_path, domain_id):
    rate_bag(tmp_path / "b", 1000, 1.0, chunk_size=4096)
    f = next((tmp_path / "b").glob("*.mcap"))
    data = f.read_bytes()
    # Cut right after the Data End record: no summary, no footer, no closing magic.
    pos = 8
    while True:
        op = data[pos]
        (ln,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + ln
        if op == 0x0F:  # data end (0x07 is the message index after every chunk)
            break
    f.write_bytes(data[:pos])
    (tmp_path / "b" / "metadata.yaml").unlink()
    r, s = play_stats(morphwing_bin, tmp_path, tmp_path / "b")
    assert s is not None and s["total"] == 1000, (r.stderr[-2000:], s)
    i = info(morphwing_bin, tmp_path / "b")
    out = json.loads(i.stdout)
    assert out["message_count"] == 1000
    assert not out["files"][0]["indexed"] and out["needs_recovery"]


def test_unknown_compression(morphwing_bin, tmp_path, domain_id):
    rate_bag(tmp_path / "b", 1000, 1.0, chunk_size=4096, compression="zstd")
    f = next((tmp_path / "b").glob("*.mcap"))
    full, _ = read_mcap(tmp_path / "b")
    data = bytearray(f.read_bytes())
    chunks = chunk_offsets(f)
    off, _ = chunks[2]
    q = off + 9 + 8 + 8 + 8 + 4
    assert data[q + 4:q + 8] == b"zstd"
    data[q + 4:q + 8] = b"brot"
    f.write_bytes(bytes(data))
    r, s = play_stats(morphwing_bin, tmp_path, tmp_path / "b")
    assert r.returncode != 0
    assert f"{f.name}: chunk at byte {off}: unsupported compression \"brot\"" in r.stderr, r.stderr[-2000:]
    assert 0 < s["total"] < len(full)
    # Every other chunk played: the lost ones are exactly this chunk's.
    from mcap.reader import make_reader
    with open(f, "rb") as fh:
        idx = make_reader(fh).get_summary().chunk_indexes
    lost = [c for c in idx if c.chunk_start_offset == off]
    assert lost
    n_lost = sum(1 for m in full if lost[0].message_start_time <= m[1] <= lost[0].message_end_time)
    assert s["total"] == len(full) - n_lost


def test_tlog_with_junk_and_cut(morphwing_bin, fixtures_dir, tmp_path):
    require_env()
    from pymavlink import mavutil

    src = fixtures_dir / "tlog" / "uavlogviewer_vtol.tlog"
    data = src.read_bytes()
    # Record boundaries of the first records.
    offsets, pos = [], 0
    while len(offsets) < 3000:
        offsets.append(pos)
        magic, plen = data[pos + 8], data[pos + 9]
        flen = 6 + plen + 2 if magic == 0xFE else 10 + plen + 2 + (13 if data[pos + 10] & 1 else 0)
        pos += 8 + flen
    cut = offsets[2500]
    junk = bytes([0xFD, 0x09, 0x00, 0x55, 0xFE, 0x01, 0x02, 0x03]) * 5
    bad = tmp_path / "junk.tlog"
    bad.write_bytes(data[:cut] + junk + data[cut:-7])
    r = subprocess.run([str(morphwing_bin), "convert", str(bad), str(tmp_path / "bag"), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert "panicked" not in r.stderr
    assert r.returncode != 0
    assert f"junk.tlog: byte offset {cut}: {len(junk)} bytes are not a tlog record" in r.stderr, r.stderr[-2000:]
    assert "the file ends inside a record" in r.stderr
    res = json.loads(r.stdout)
    m = mavutil.mavlink_connection(str(src))
    want = collections.Counter()
    while True:
        msg = m.recv_msg()
        if msg is None:
            break
        want[msg.get_msgId()] += 1
    got = {int(k): v for k, v in res["tlog"]["msg_counts"].items()}
    # Everything but the cut-off last record.
    assert sum(want.values()) - sum(got.values()) == 1
    st = res["tlog"]["tlog"]
    assert st["records"] * 8 + st["frame_bytes"] + st["damaged_bytes"] == bad.stat().st_size
    # The bag of what was valid is complete and readable.
    i = subprocess.run([str(morphwing_bin), "info", str(tmp_path / "bag"), "--json"],
                       capture_output=True, text=True, timeout=60)
    assert i.returncode == 0, i.stderr
    assert {t["name"]: t["message_count"] for t in json.loads(i.stdout)["topics"]}["/uav/mavlink/from"] == st["records"]


def test_not_a_bag_and_missing_files(morphwing_bin, tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"hello, this is not MCAP at all" * 10)
    r = info(morphwing_bin, p)
    assert r.returncode == 1 and "x.mcap" in r.stderr
    r = play(morphwing_bin, tmp_path / "nope", check=False)
    assert r.returncode != 0 and "nope" in r.stderr
    r = play(morphwing_bin, p, check=False)
    assert r.returncode != 0 and "x.mcap" in r.stderr
