"""Keeping up: sensor_msgs/Imu at 10 kHz from another process (an rclpy publisher, reliable,
each message numbered) recorded for 5 s without losing one: every sequence number is in the bag,
in order, once; the live loads monitor evaluated every one of them (one LoadFactor each); the
recorder says it dropped nothing; its memory stays bounded."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rec_helpers import Recorder

HERE = Path(__file__).resolve().parent
RATE = 10_000
COUNT = 50_000


def frame_ids(bag: Path, topic: str) -> list[str]:
    """header.frame_id of every message on `topic`, straight from the CDR (python mcap, no
    decoding of the rest): 4-byte encapsulation, stamp (8), frame_id (u32 length incl. NUL)."""
    from mcap.reader import make_reader

    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = []
    for rel in md["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            for _, ch, msg in make_reader(fh).iter_messages(topics=[topic], log_time_order=True):
                d = msg.data
                n = int.from_bytes(d[12:16], "little")
                out.append(d[16:16 + n - 1].decode())
    return out


def vm_hwm_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return -1


def test_10khz_imu_from_another_process_is_lossless(tmp_path, morphwing_bin, domain_id):
    bag = tmp_path / "fast"
    topic = "/uav/imu/data"  # the loads input: the live monitor runs at 10 kHz too
    rec = Recorder(morphwing_bin, bag, "--topics", topic, "--no-report")
    pub = subprocess.Popen(
        [sys.executable, str(HERE / "imu_publisher.py"), topic, str(RATE), str(COUNT)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        rec.wait_recording(topic)
        line = pub.stdout.readline()
        assert line.strip() == "matched", f"publisher: {line!r} {pub.stderr.read() if pub.poll() is not None else ''}"
        sent = None
        for line in pub.stdout:
            if line.startswith("sent "):
                sent = line.split()
                break
        assert sent, f"publisher did not finish: {pub.stderr.read()}"
        count, elapsed = int(sent[1]), float(sent[2])
        rate = count / elapsed
        assert rate >= 0.9 * RATE, f"the rclpy publisher reached only {rate:.0f} Hz (machine too busy?)"
        pub.wait(timeout=30)
        time.sleep(1.0)
        hwm = vm_hwm_kib(rec.p.pid)
    finally:
        if pub.poll() is None:
            pub.kill()
    assert rec.stop() == 0, rec.stderr()[-3000:]
    ids = frame_ids(bag, topic)
    assert len(ids) == COUNT, f"{COUNT - len(ids)} of {COUNT} messages lost at {rate:.0f} Hz"
    assert ids == [f"seq={i}" for i in range(COUNT)]
    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]}
    assert counts[topic] == COUNT
    assert counts["/loads/load_factor"] == COUNT, "one LoadFactor per IMU sample"
    assert "Dropped: none" in rec.out, rec.out
    # Bounded memory: the writer queue and the buffers, not the recording, set the size.
    assert 0 < hwm < 400 * 1024, f"recorder peak RSS {hwm} KiB"
