"""Crash safety of the recorder: `kill -9` in the middle of a recording, then `morphwing bag
recover`: every message older than the flush interval at the kill is in the bag, in order, and
the recovered bag passes the independent readers (Python mcap with its summary, rosbags). A
full disk (a real ENOSPC on a small tmpfs in a private mount namespace) stops the recording
with a clear error naming the file and offset, and leaves a recoverable bag."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rec_helpers import Recorder, read_rosbags
from test_record_rate import frame_ids

HERE = Path(__file__).resolve().parent


def seq(fid: str) -> int:
    return int(fid.split("=")[1])


def check_independent_readers(bag: Path, topic: str, n: int):
    from mcap.reader import make_reader

    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["message_count"] == n
    for rel in md["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            s = make_reader(fh).get_summary()
            assert s is not None and s.chunk_indexes, f"{rel}: python mcap finds no summary/index"
    assert [seq(f) for f in frame_ids(bag, topic)] == list(range(n))
    got = read_rosbags(bag)
    assert len(got) == n
    assert [seq(d["header"]["frame_id"]) for t, _, _, d in got if t == topic] == list(range(n))


@pytest.mark.parametrize("seed,flush,compression", [(1, 0.5, "none"), (2, 1.0, "zstd")])
def test_kill9_then_recover_keeps_everything_older_than_the_flush_interval(
        tmp_path, morphwing_bin, domain_id, seed, flush, compression):
    rnd = random.Random(seed)
    bag = tmp_path / "crash"
    topic = "/crash/imu"
    rec = Recorder(morphwing_bin, bag, "--topics", topic, "--flush-interval", flush,
                   "--compression", compression, "--no-report")
    pub = subprocess.Popen(
        [sys.executable, str(HERE / "imu_publisher.py"), topic, "2000", "1000000"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sent_at: dict[int, int] = {}
    try:
        rec.wait_recording(topic)
        assert pub.stdout.readline().strip() == "matched"
        t_end = time.monotonic() + rnd.uniform(2.5, 4.5)
        for line in pub.stdout:
            if line.startswith("t "):
                _, i, ns = line.split()
                sent_at[int(i)] = int(ns)
            if time.monotonic() >= t_end:
                break
        os.kill(rec.p.pid, signal.SIGKILL)
        t_kill = time.time_ns()
        rec.kill()
    finally:
        pub.kill()
        pub.wait()
    assert not (bag / "metadata.yaml").exists(), "a killed recorder writes no metadata.yaml"
    r = subprocess.run([str(morphwing_bin), "bag", "recover", str(bag)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "messages" in r.stdout and "Finalized" in r.stdout, r.stdout
    ids = [seq(f) for f in frame_ids(bag, topic)]
    assert ids == list(range(len(ids))), "in order, none missing before the last one kept"
    # Everything sent more than the flush interval (plus 50 ms for delivery) before the kill.
    limit = t_kill - int(flush * 1e9) - 50_000_000
    must = max(i for i, ns in sent_at.items() if ns <= limit)
    assert len(ids) > must, f"lost messages older than the flush interval: kept {len(ids)}, needed > {must}"
    check_independent_readers(bag, topic, len(ids))


def test_disk_full_stops_with_a_clear_error_and_leaves_a_recoverable_bag(tmp_path, morphwing_bin, domain_id):
    if shutil.which("unshare") is None:
        pytest.fail("unshare (util-linux) is needed to mount a small tmpfs for the disk-full test")
    mnt = tmp_path / "small"
    mnt.mkdir()
    out = tmp_path / "copied"
    topic = "/full/imu"
    script = (
        f"mount -t tmpfs -o size=1m tmpfs {mnt} && "
        f"{morphwing_bin} record -o {mnt}/bag --topics {topic} --polling-interval 50 "
        f"--flush-interval 0.2 --chunk-size 16384 --no-report; "
        f"echo rc=$? >&2; cp -r {mnt}/bag {out}"
    )
    cmd = ["unshare", "-m", "sh", "-c", script] if os.geteuid() == 0 else ["unshare", "-rm", "sh", "-c", script]
    rec = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pub = subprocess.Popen(
        [sys.executable, str(HERE / "imu_publisher.py"), topic, "5000", "200000"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        so, se = rec.communicate(timeout=120)
    finally:
        pub.kill()
        pub.wait()
    assert "rc=0" not in se, "the recorder must fail on a full disk:\n" + se[-3000:]
    assert "disk full" in se and "bag_0.mcap" in se, se[-3000:]
    assert "recover" in se, se[-3000:]
    r = subprocess.run([str(morphwing_bin), "bag", "recover", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ids = [seq(f) for f in frame_ids(out, topic)]
    assert len(ids) > 500, f"only {len(ids)} messages before the disk filled"
    check_independent_readers(out, topic, len(ids))
