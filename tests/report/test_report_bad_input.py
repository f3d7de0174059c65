"""Bad input to `morphwing report`: bags truncated at many offsets, garbage in a chunk, a
missing summary, an unknown compression, a tlog with junk between records and one cut short.
Each time: a clear error naming the file and the byte offset, exit status 1, never a panic, and
the report of everything valid before (and after) the damage is still printed: its sample count
and load-factor extremes are those of exactly the messages the damage left intact."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest
from report_helpers import G0, T0, report, write_imu_mcap, n_profile

COUNT = 3000


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    d = tmp_path_factory.mktemp("clean")
    ns = [T0 + i * 10_000_000 for i in range(COUNT)]
    n = n_profile(COUNT, peak=2.7, trough=-1.2)
    out = {}
    for comp in ["none", "zstd"]:
        p = d / f"imu_{comp}.mcap"
        write_imu_mcap(p, ns, n, compression=comp, chunk_size=8192)
        out[comp] = p
    return {"paths": out, "n": n, "ns": ns}


def tlog_record_ends(data: bytes) -> list[int]:
    """End offsets of the records of a clean tlog: 8-byte big-endian time, then a MAVLink 1
    (0xFE, 6 + len + 2 bytes) or 2 (0xFD, 10 + len + 2, + 13 when signed) frame."""
    ends, i = [], 0
    while i + 8 < len(data):
        j = i + 8
        if data[j] == 0xFE:
            n = 6 + data[j + 1] + 2
        elif data[j] == 0xFD:
            n = 10 + data[j + 1] + 2 + (13 if data[j + 2] & 1 else 0)
        else:
            raise AssertionError(f"fixture not a clean tlog at byte {i}")
        i = j + n
        ends.append(i)
    return ends


def chunks(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        s = make_reader(fh).get_summary()
    return sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset), s


def assert_prefix_report(obj, n_all, what):
    k = obj["samples"]
    assert 0 <= k <= len(n_all), what
    if k:
        assert obj["n_max"] == pytest.approx(max(n_all[:k]), abs=1e-12), what
        assert obj["n_min"] == pytest.approx(min(n_all[:k]), abs=1e-12), what


def test_clean_files_have_no_problems(clean, morphwing_bin):
    for comp, p in clean["paths"].items():
        obj, err, rc = report(morphwing_bin, p)
        assert rc == 0, err
        assert obj["samples"] == COUNT and obj["source"]["problems"] == []
        assert obj["n_max"] == pytest.approx(max(clean["n"]), abs=1e-12)
        assert obj["n_min"] == pytest.approx(min(clean["n"]), abs=1e-12)


@pytest.mark.parametrize("comp", ["none", "zstd"])
def test_truncated_at_many_offsets(clean, morphwing_bin, tmp_path, comp):
    src = clean["paths"][comp]
    data = src.read_bytes()
    idx, summary = chunks(src)
    rnd = random.Random(7 if comp == "none" else 8)
    cuts = sorted(set([1, 8, 30] + rnd.sample(range(9, len(data) - 1), 37)))
    for cut in cuts:
        p = tmp_path / f"cut_{cut}.mcap"
        p.write_bytes(data[:cut])
        obj, err, rc = report(morphwing_bin, p)
        assert "panicked" not in err, err
        assert rc == 1, f"cut at {cut}: exit {rc}\n{err}"
        assert str(p) in err and "byte" in err, f"cut at {cut}: {err}"
        if obj is None:
            # Nothing readable at all (cut inside the header): the error says so.
            assert cut < idx[0].chunk_start_offset, f"cut at {cut}: no report\n{err}"
            continue
        # Every message of the chunks wholly before the cut is reported (the complete records
        # of the torn chunk may be too), and nothing else: a prefix of the flight.
        full_end = max((c.message_end_time for c in idx if c.chunk_start_offset + c.chunk_length <= cut), default=None)
        n_full = 0 if full_end is None else sum(1 for t in clean["ns"] if t <= full_end)
        assert obj["samples"] >= n_full, f"cut at {cut}: {obj['samples']} < {n_full}"
        assert_prefix_report(obj, clean["n"], f"cut at {cut}")
        assert obj["source"]["problems"], f"cut at {cut}"


def test_garbage_in_a_chunk(clean, morphwing_bin, tmp_path):
    src = clean["paths"]["none"]
    data = bytearray(src.read_bytes())
    idx, _ = chunks(src)
    c = idx[len(idx) // 2]
    mid = c.chunk_start_offset + c.chunk_length // 2
    data[mid:mid + 64] = bytes(random.Random(3).randrange(256) for _ in range(64))
    p = tmp_path / "garbage.mcap"
    p.write_bytes(bytes(data))
    obj, err, rc = report(morphwing_bin, p)
    assert rc == 1 and "panicked" not in err, err
    assert str(p) in err and f"byte {c.chunk_start_offset}" in err, err
    lost = [i for i, t in enumerate(clean["ns"]) if c.message_start_time <= t <= c.message_end_time]
    kept = [v for i, v in enumerate(clean["n"]) if i not in set(lost)]
    assert obj["samples"] == COUNT - len(lost)
    assert obj["n_max"] == pytest.approx(max(kept), abs=1e-12)
    assert obj["n_min"] == pytest.approx(min(kept), abs=1e-12)


def test_missing_summary(clean, morphwing_bin, tmp_path):
    src = clean["paths"]["zstd"]
    _, s = chunks(src)
    data = src.read_bytes()
    # Cut at the summary: summary, summary offsets and footer gone (footer: opcode, length,
    # summary_start u64, summary_offset_start u64, crc u32; then the 8-byte magic).
    import struct

    summary_start = struct.unpack("<Q", data[-8 - 4 - 8 - 8:-8 - 4 - 8])[0]
    assert 0 < summary_start < len(data)
    p = tmp_path / "nosummary.mcap"
    p.write_bytes(data[:summary_start])
    obj, err, rc = report(morphwing_bin, p)
    assert rc == 1 and "panicked" not in err, err
    assert str(p) in err and "byte" in err, err
    assert obj["samples"] == COUNT, "every message is still there"
    assert obj["n_max"] == pytest.approx(max(clean["n"]), abs=1e-12)


def test_unknown_compression(clean, morphwing_bin, tmp_path):
    src = clean["paths"]["zstd"]
    data = bytearray(src.read_bytes())
    idx, _ = chunks(src)
    c = idx[2]
    # Chunk record: opcode, length u64, start u64, end u64, uncompressed size u64, crc u32,
    # compression string (u32 length + bytes), records length u64, records.
    at = c.chunk_start_offset + 1 + 8 + 8 + 8 + 8 + 4
    assert data[at:at + 4] == b"\x04\x00\x00\x00" and data[at + 4:at + 8] == b"zstd"
    data[at + 4:at + 8] = b"zsxd"
    p = tmp_path / "unknown_compression.mcap"
    p.write_bytes(bytes(data))
    obj, err, rc = report(morphwing_bin, p)
    assert rc == 1 and "panicked" not in err, err
    assert "zsxd" in err and f"byte {c.chunk_start_offset}" in err and str(p) in err, err
    lost = [i for i, t in enumerate(clean["ns"]) if c.message_start_time <= t <= c.message_end_time]
    assert obj["samples"] == COUNT - len(lost)


def test_tlog_with_junk_between_records_and_cut_short(fixtures_dir, morphwing_bin, tmp_path):
    src = fixtures_dir / "tlog" / "uavlogviewer_vtol.tlog"
    base, err, rc = report(morphwing_bin, src)
    assert rc == 0, err
    data = src.read_bytes()
    bounds = tlog_record_ends(data)
    cut_points = [bounds[len(bounds) // 4], bounds[len(bounds) // 2]]
    junk = b"\x00\x11junk-between-records\x22" * 3
    out = bytearray()
    prev = 0
    offsets = []
    for cp in cut_points:
        out += data[prev:cp]
        offsets.append(len(out))
        out += junk
        prev = cp
    out += data[prev:]
    p = tmp_path / "junk.tlog"
    p.write_bytes(bytes(out))
    obj, err, rc = report(morphwing_bin, p)
    assert rc == 1 and "panicked" not in err, err
    for off in offsets:
        assert f"byte offset {off}" in err, f"junk at {off} not named:\n{err}"
    assert str(p) in err
    assert obj["samples"] == base["samples"], "no record lost to the junk"
    assert obj["n_max"] == base["n_max"] and obj["n_min"] == base["n_min"]
    assert obj["link"]["parse_errors"] >= len(offsets)
    # Cut short in the middle of a record.
    q = tmp_path / "short.tlog"
    q.write_bytes(data[: bounds[len(bounds) // 2] + 5])
    obj, err, rc = report(morphwing_bin, q)
    assert rc == 1 and "panicked" not in err and str(q) in err and "byte offset" in err, err
    assert 0 < obj["samples"] < base["samples"]
