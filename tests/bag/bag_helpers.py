"""Shared helpers for the bag interop tests: build and run the `bagtool` example of
crates/bag (release), and turn ROS messages from any reader into plain Python values."""

from __future__ import annotations

import array
import dataclasses
import json
import os
import subprocess
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO.parent / "shared" / "fixtures"
SEP = "=" * 80


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


_built: Path | None = None


def bagtool() -> Path:
    """The bagtool example, built with the workspace (conftest.built); fails clearly if it can't."""
    from conftest import built

    return built("morphwing_bag", example="bagtool")


def run(*args, check=True, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run([str(bagtool()), *map(str, args)], capture_output=True, text=True, **kw)
    if check and r.returncode != 0:
        raise AssertionError(f"bagtool {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


def read_bag(path) -> tuple[list[dict], list[dict], int]:
    """Messages and errors as our reader streams them, and the exit status."""
    r = run("read", path, check=False)
    msgs, errs = [], []
    for line in r.stdout.splitlines():
        d = json.loads(line)
        (errs if "error" in d else msgs).append(d)
    return msgs, errs, r.returncode


def plain(x):
    """A ROS message (rclpy, mcap_ros2 SimpleNamespace, rosbags dataclass) as plain values."""
    if hasattr(x, "get_fields_and_field_types"):
        return {f: plain(getattr(x, f)) for f in x.get_fields_and_field_types()}
    if isinstance(x, SimpleNamespace):
        # mcap_ros2 decodes into SimpleNamespace subclasses with __slots__ (one per field).
        slots = getattr(type(x), "__slots__", None)
        if slots:
            return {k: plain(getattr(x, k)) for k in slots}
        return {k: plain(v) for k, v in vars(x).items()}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        # rosbags: fields, plus the constants (upper case) and __msgtype__.
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x) if not f.name.startswith("__") and not f.name.isupper()}
    if isinstance(x, (bytes, bytearray)):
        # rclpy holds a `byte` field as bytes of length 1; the decoders give an int.
        return x[0] if len(x) == 1 else list(x)
    if isinstance(x, (list, tuple, array.array)):
        return [plain(v) for v in x]
    if type(x).__module__ == "numpy":
        if hasattr(x, "tolist"):
            return plain(x.tolist())
    if isinstance(x, float):
        return float(x)
    return x
