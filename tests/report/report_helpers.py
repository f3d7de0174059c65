"""Helpers of the report tests: run `morphwing report`, and write bags with an independent
writer (Python `mcap-ros2-support`, which serializes from the schema text) so that the report
is tested on files morphwing did not write."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "recorder"))

from rec_helpers import rosbag2_schema  # noqa: E402

G0 = 9.80665
T0 = 1_760_000_000_000_000_000
IMU_TOPIC = "/uav/imu/data"


def report(exe: Path, path: Path, *args) -> tuple[dict | None, str, int]:
    """`morphwing report PATH --json ...`: (the JSON object or None, stderr, exit status)."""
    r = subprocess.run([str(exe), "report", str(path), "--json", *map(str, args)],
                       capture_output=True, text=True, timeout=600)
    obj = json.loads(r.stdout) if r.stdout.strip() else None
    return obj, r.stderr, r.returncode


def imu_dict(ns: int, n: float) -> dict:
    z = [0.0] * 9
    return {
        "header": {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "base_link"},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        "orientation_covariance": z,
        "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
        "angular_velocity_covariance": z,
        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": n * G0},
        "linear_acceleration_covariance": z,
    }


def n_profile(count: int, peak: float = 2.5, trough: float = -1.0) -> list[float]:
    """1 g with a pull-up to `peak` and a push-over to `trough` (half sines), as a flight test."""
    out = []
    for i in range(count):
        x = i / count
        n = 1.0
        if 0.3 <= x < 0.4:
            n = 1.0 + (peak - 1.0) * math.sin(math.pi * (x - 0.3) / 0.1)
        elif 0.6 <= x < 0.7:
            n = 1.0 + (trough - 1.0) * math.sin(math.pi * (x - 0.6) / 0.1)
        else:
            n = 1.0 + 0.05 * math.sin(37.0 * x)
        out.append(n)
    return out


def write_imu_mcap(path: Path, ns: list[int], n: list[float], compression: str = "none",
                   chunk_size: int = 8192) -> None:
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    comp = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=comp)
        sch = w.register_msgdef("sensor_msgs/msg/Imu", rosbag2_schema("sensor_msgs/msg/Imu"))
        for t, v in zip(ns, n):
            w.write_message(IMU_TOPIC, sch, imu_dict(t, v), log_time=t, publish_time=t)
        w.finish()
