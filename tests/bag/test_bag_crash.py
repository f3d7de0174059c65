"""Crash safety: `kill -9` of a recording writer at random instants, then recovery; a full disk.

The writer (`bagtool stream`) writes std_msgs/String messages `seq=<n>` at a known rate with
log_time = the wall-clock time it was handed the message. After SIGKILL at wall time T, every
message older than the flush interval (log_time <= T - flush_interval) must be on disk, in order,
and after `bagtool recover` the bag must pass the independent readers (Python mcap with its
summary, rosbags) with the same messages."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import time

import pytest
import yaml
from bag_helpers import bagtool, read_bag, run
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def seqs(msgs):
    out = []
    for m in msgs:
        d = bytes.fromhex(m["data"])
        n = int.from_bytes(d[4:8], "little")
        s = d[8 : 8 + n - 1].decode()
        out.append(int(s.split("=")[1].rstrip("x")))
    return out


def start_stream(out, rate, duration, flush, extra=()):
    p = subprocess.Popen(
        [str(bagtool()), "stream", "--out", str(out), "--rate", str(rate), "--duration", str(duration), "--flush-interval", str(flush), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = p.stdout.readline()
    assert line.startswith("started"), f"bagtool stream did not start: {line!r} {p.stderr.read() if p.poll() is not None else ''}"
    return p


def check_independent_readers(bag, n):
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["message_count"] == n
    got = []
    for rel in md["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            assert reader.get_summary() is not None and reader.get_summary().chunk_indexes
            for _, ch, msg, dec in reader.iter_decoded_messages(log_time_order=True):
                got.append(int(dec.data.split("=")[1].rstrip("x")))
    assert got == list(range(n)), "python mcap: every recovered message, in order"
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:
        assert r.message_count == n
        cnt = sum(1 for _ in r.messages())
    assert cnt == n, "rosbags"


@pytest.mark.parametrize(
    "seed,rate,flush,compression",
    [(1, 1000, 0.5, "none"), (2, 2000, 1.0, "zstd"), (3, 500, 0.25, "none"), (4, 1000, 1.0, "lz4")],
)
def test_kill9_then_recover(tmp_path, seed, rate, flush, compression):
    rnd = random.Random(seed)
    bag = tmp_path / "crash"
    p = start_stream(bag, rate, 60, flush, ["--compression", compression])
    time.sleep(rnd.uniform(1.2, 3.5))
    os.kill(p.pid, signal.SIGKILL)
    t_kill = time.time_ns()
    p.wait()
    assert not (bag / "metadata.yaml").exists()
    # Our reader streams what is on disk, then reports the unterminated file.
    msgs, errs, rc = read_bag(bag)
    assert rc == 2 and errs, "the missing summary/footer is reported"
    assert all("crash_0.mcap" in e["error"] for e in errs), errs
    s = seqs(msgs)
    assert s == list(range(len(s))), "in order, no gaps"
    assert s, "something was flushed"
    last_log = msgs[-1]["log_time"]
    # Everything older than the flush interval is there: the newest message on disk is at most
    # flush_interval (+ one message period) older than the kill.
    lag = (t_kill - last_log) / 1e9
    assert lag <= flush + 1.0 / rate + 0.005, f"lost {lag:.3f} s of data with a {flush} s flush interval"
    rep = json.loads(run("recover", bag).stdout)
    assert rep["files"][0]["action"] in ("Finalized", "Rewritten")
    assert rep["messages"] == len(s)
    again, errs2, rc2 = read_bag(bag)
    assert rc2 == 0 and not errs2
    assert seqs(again) == s
    check_independent_readers(bag, len(s))
    # Recovering again changes nothing.
    rep2 = json.loads(run("recover", bag).stdout)
    assert [f["action"] for f in rep2["files"]] == ["Intact"]


def test_kill9_during_split_recording(tmp_path):
    bag = tmp_path / "splitcrash"
    p = start_stream(bag, 2000, 60, 0.5, ["--payload", "200", "--max-bag-size", "200000", "--chunk-size", "20000"])
    time.sleep(2.5)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    files = sorted(x.name for x in bag.glob("*.mcap"))
    assert len(files) >= 3, files
    # metadata.yaml written at each split lists the finished files.
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(md["relative_file_paths"]) == len(files)
    msgs, errs, rc = read_bag(bag)
    s = seqs(msgs)
    assert s == list(range(len(s)))
    info = json.loads(run("info", bag, "--json").stdout)
    assert info["needs_recovery"] and info["message_count"] == len(s)
    assert any("metadata.yaml" in p and "stale" in p for p in info["problems"]), info["problems"]
    run("recover", bag)
    check_independent_readers(bag, len(s))


def test_disk_full_leaves_a_recoverable_bag(tmp_path):
    """A real ENOSPC: the writer runs on a 512 KiB tmpfs in a private mount namespace."""
    if shutil.which("unshare") is None:
        pytest.fail("unshare (util-linux) is needed to mount a small tmpfs for the disk-full test")
    mnt = tmp_path / "small"
    mnt.mkdir()
    out = tmp_path / "copied"
    script = (
        f"mount -t tmpfs -o size=512k tmpfs {mnt} && "
        f"{bagtool()} stream --out {mnt}/bag --rate 5000 --duration 20 --flush-interval 0.2 --payload 300 --chunk-size 16384; "
        f"echo rc=$? >&2; cp -r {mnt}/bag {out}"
    )
    cmd = ["unshare", "-m", "sh", "-c", script] if os.geteuid() == 0 else ["unshare", "-rm", "sh", "-c", script]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert "rc=0" not in r.stderr, "the writer must fail on a full disk"
    assert "disk full" in r.stderr and "bag_0.mcap" in r.stderr, r.stderr[-2000:]
    assert "recoverable" in r.stderr
    msgs, errs, rc = read_bag(out)
    s = seqs(msgs)
    assert len(s) > 100 and s == list(range(len(s)))
    rep = json.loads(run("recover", out).stdout)
    assert rep["messages"] == len(s)
    check_independent_readers(out, len(s))


def test_truncated_at_many_offsets_recovers_for_the_independent_readers(tmp_path):
    """A zstd bag cut at 40 random offsets: our reader yields exactly the messages of the complete
    chunks before the cut, and after `recover` Python mcap and rosbags read the same."""
    src = tmp_path / "src"
    r = subprocess.run(
        [str(bagtool()), "stream", "--out", str(src), "--rate", "4000", "--duration", "1.5", "--flush-interval", "0.05",
         "--compression", "zstd", "--chunk-size", "4000", "--payload", "50"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    data = (src / "src_0.mcap").read_bytes()
    with open(src / "src_0.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    first_chunk = min(c.chunk_start_offset for c in summary.chunk_indexes)
    all_msgs, _, _ = read_bag(src)
    rnd = random.Random(5)
    cuts = sorted(rnd.sample(range(first_chunk, ends[-1] + 40), 40))
    total_seq = seqs(all_msgs)
    assert total_seq == list(range(len(total_seq)))
    for cut in cuts:
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / "src_0.mcap").write_bytes(data[:cut])
        msgs, errs, rc = read_bag(bag)
        assert rc == 2 and errs
        s = seqs(msgs)
        assert s == list(range(len(s))), cut
        complete = sum(1 for e in ends if e <= cut)
        rep = json.loads(run("recover", bag).stdout)
        assert rep["files"][0]["action"] == "Finalized"
        with open(bag / "src_0.mcap", "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            assert len(reader.get_summary().chunk_indexes) == complete, cut
            got = [int(d.data.split("=")[1].rstrip("x")) for _, _, _, d in reader.iter_decoded_messages(log_time_order=True)]
        assert got == s, cut
        check_independent_readers(bag, len(s))
        shutil.rmtree(bag)
