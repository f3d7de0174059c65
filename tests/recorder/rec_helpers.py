"""Helpers of the recorder tests: start `morphwing record`, read bags with the independent
readers (Python `mcap` + `mcap-ros2-support`, `rosbags`), turn messages into plain values, and
assemble the schema text rosbag2 Jazzy writes from the .msg files of the Jazzy wheels."""

from __future__ import annotations

import array
import dataclasses
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

SEP = "=" * 80
PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}


def plain(x):
    """A ROS message (rclpy, mcap_ros2 SimpleNamespace, rosbags dataclass) as plain values."""
    if hasattr(x, "get_fields_and_field_types"):
        return {f: plain(getattr(x, f)) for f in x.get_fields_and_field_types()}
    if isinstance(x, SimpleNamespace):
        slots = getattr(type(x), "__slots__", None)
        if slots:
            return {k: plain(getattr(x, k)) for k in slots}
        return {k: plain(v) for k, v in vars(x).items()}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x)
                if not f.name.startswith("__") and not f.name.isupper()}
    if isinstance(x, (bytes, bytearray)):
        return x[0] if len(x) == 1 else list(x)
    if isinstance(x, (list, tuple, array.array)):
        return [plain(v) for v in x]
    if type(x).__module__ == "numpy":
        return plain(x.tolist())
    if isinstance(x, float):
        return float(x)
    return x


def same(a, b) -> bool:
    """Plain values equal, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def msg_file(pkg: str, name: str) -> Path:
    """share/<pkg>/msg/<name>.msg from the first AMENT_PREFIX_PATH entry that has it."""
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
    if not prefixes:
        pytest.fail("AMENT_PREFIX_PATH is not set: source tests/setup-env.sh first")
    for p in prefixes.split(":"):
        f = Path(p) / "share" / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    pytest.fail(f"{pkg}/msg/{name}.msg not found under AMENT_PREFIX_PATH")


_FIELD_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


def _deps(text: str, pkg: str) -> list[str]:
    """Dependencies as rosbag2's parse_msg_dependencies finds them (its regex on field lines)."""
    out = set()
    for m in _FIELD_RE.finditer(text):
        ty = m.group(1)
        if ty in PRIMITIVES:
            continue
        out.add(ty if "/" in ty else f"{pkg}/{ty}")
    return sorted(out)


def rosbag2_schema(type_name: str) -> str:
    """The schema text rosbag2 Jazzy's LocalMessageDefinitionSource assembles for a type: the
    root .msg verbatim, then each dependency once, depth-first, sorted within a file, behind
    80 '=' and `MSG: pkg/Type` (rosbag2_cpp local_message_definition_source.cpp)."""
    pkg, _, name = type_name.split("/")
    seen = set()

    def rec(pkg: str, name: str) -> str:
        text = msg_file(pkg, name).read_text()
        out = text
        for d in _deps(text, pkg):
            if d in seen:
                continue
            seen.add(d)
            dp, dn = d.split("/")
            out += "\n" + SEP + "\nMSG: " + d + "\n" + rec(dp, dn)
        return out

    return rec(pkg, name)


def read_mcap(bag: Path):
    """Every message of a bag directory, decoded by mcap-ros2-support from the schemas in the
    files, in log-time order: list of (topic, log_time, publish_time, schema name, plain)."""
    import yaml
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = []
    for rel in md["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            assert reader.get_summary() is not None, f"{rel}: no summary"
            for sc, ch, msg, dec in reader.iter_decoded_messages(log_time_order=True):
                out.append((ch.topic, msg.log_time, msg.publish_time, sc.name, plain(dec)))
    out.sort(key=lambda m: m[1])
    return out


def read_rosbags(bag: Path):
    """Every message through `rosbags` (AnyReader: types it does not know from the bag's
    schemas): list of (topic, log_time, msgtype, plain)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, ts, raw in r.messages():
            out.append((conn.topic, ts, conn.msgtype, plain(r.deserialize(raw, conn.msgtype))))
    return out


class Recorder:
    """A `morphwing record` process; stderr is collected in the background."""

    def __init__(self, exe: Path, out: Path, *args, cwd=None, env=None, wrap=None):
        cmd = [str(exe), "record", "-o", str(out), "--polling-interval", "50", *map(str, args)]
        if wrap:
            cmd = wrap(cmd)
        self.p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  cwd=cwd, env=env)
        self.err: list[str] = []
        self.out = ""
        self._t = threading.Thread(target=self._pump, daemon=True)
        self._t.start()

    def _pump(self):
        for line in self.p.stderr:
            self.err.append(line)

    def stderr(self) -> str:
        return "".join(self.err)

    def wait_recording(self, topic: str, timeout: float = 20.0):
        """Waits for the recorder's `recording <topic> (...)` log line."""
        deadline = time.monotonic() + timeout
        pat = f"recording {topic} ("
        while time.monotonic() < deadline:
            if any(pat in l for l in self.err):
                return
            if self.p.poll() is not None:
                break
            time.sleep(0.02)
        pytest.fail(f"the recorder did not subscribe to {topic} within {timeout} s; stderr:\n{self.stderr()[-4000:]}")

    def stop(self, sig=signal.SIGINT, timeout: float = 120.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            self.out, _ = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.out, _ = self.p.communicate()
            pytest.fail(f"the recorder did not stop within {timeout} s after {sig!r}:\n{self.stderr()[-4000:]}")
        self._t.join(timeout=5)
        return self.p.returncode

    def kill(self):
        self.p.kill()
        self.p.wait()
        self._t.join(timeout=5)


def wait_matched(pub, timeout: float = 20.0, what: str = "the recorder's subscription"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pub.get_subscription_count() > 0:
            return
        time.sleep(0.02)
    pytest.fail(f"timed out after {timeout} s waiting for {what} on {pub.topic_name}")
