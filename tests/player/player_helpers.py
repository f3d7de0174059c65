"""Helpers of the player tests: bags written by morphwing_bag (bagtool) from CDR made by rclpy,
an independent MCAP reading of what a bag holds (Python mcap), an rclpy subscriber in a process
of its own (ros_sub.py), and `test_msgs` built with colcon from the fixture bags' own schemas
(the Jazzy wheels do not ship test_msgs)."""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import re
import shutil
import struct
import subprocess
import sys
import threading
import time

import pytest

from conftest import REPO, built

HERE = pathlib.Path(__file__).resolve().parent
FIXTURE_BAGS = ["talker", "cdr_test", "bag_with_topics_and_service_events", "multiple_files"]


# ---- bags ---------------------------------------------------------------------------------------

def qos_yaml(reliability="reliable", durability="volatile", depth=0, history="keep_last"):
    inf = {"sec": 9223372036, "nsec": 854775807}
    return [
        {
            "history": history,
            "depth": depth,
            "reliability": reliability,
            "durability": durability,
            "deadline": inf,
            "lifespan": inf,
            "liveliness": "automatic",
            "liveliness_lease_duration": inf,
            "avoid_ros_namespace_conventions": False,
        }
    ]


def string_cdr(text: str) -> bytes:
    """std_msgs/String serialized by rclpy."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    return serialize_message(String(data=text))


def delivered(data: bytes) -> bytes:
    """What a DDS subscriber's raw take returns for the serialized message `data`: the very same
    bytes, then zeros up to a multiple of 4. Every RTPS writer (RustDDS like Fast DDS) aligns the
    DATA submessage to 4 bytes with zeros after the payload, and rmw_fastrtps hands a raw
    (rclpy raw=True) subscriber the whole payload, alignment included: a 14-byte message published
    by rclpy itself arrives as 16 bytes at an rclpy raw subscriber (Fast DDS ignores the
    encapsulation options' padding count too). The recorded bytes must arrive unchanged, followed
    only by that alignment."""
    return bytes(data) + b"\0" * (-len(data) % 4)


def write_bag(out: pathlib.Path, topics: list[dict], messages: list[tuple], **options) -> dict:
    """Writes a bag with morphwing_bag (bagtool): topics [{name, type, qos}], messages
    [(topic, log_time_ns, data_bytes)]."""
    spec = {
        "options": options,
        "topics": [
            {
                "name": t["name"],
                "type": t["type"],
                "schema": t.get("schema", "ament"),
                "offered_qos_profiles": t.get("qos", qos_yaml()),
            }
            for t in topics
        ],
        "messages": [
            {"topic": tp, "log_time": int(lt), "publish_time": int(lt), "data_hex": d.hex()}
            for tp, lt, d in messages
        ],
    }
    p = out.parent / (out.name + ".spec.json")
    p.write_text(json.dumps(spec))
    tool = built("morphwing_bag", example="bagtool")
    r = subprocess.run([str(tool), "write", "--spec", str(p), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def rate_bag(out: pathlib.Path, hz: float, seconds: float, topic="/rate/chatter", jitter=None,
             start_ns=1_700_000_000_000_000_000, **options):
    """A bag of std_msgs/String at `hz` for `seconds` (log times optionally jittered by the
    list `jitter` of ns offsets); returns the (log_time, data) list."""
    n = int(round(hz * seconds))
    period = 1e9 / hz
    msgs = []
    for i in range(n):
        t = start_ns + int(round(i * period)) + (jitter[i] if jitter else 0)
        msgs.append((topic, t, string_cdr(f"msg {i}")))
    write_bag(out, [{"name": topic, "type": "std_msgs/msg/String"}], msgs, **options)
    return [(t, d) for _, t, d in msgs]


def mcap_files(bag: pathlib.Path) -> list[pathlib.Path]:
    if bag.is_file():
        return [bag]
    return sorted(bag.glob("*.mcap"))


def read_mcap(bag: pathlib.Path):
    """Every message of a bag as the Python mcap reader sees it: [(topic, log_time, bytes)] in
    log-time order across the files, and {topic: type}."""
    from mcap.reader import make_reader

    out, types = [], {}
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            r = make_reader(fh)
            for schema, channel, message in r.iter_messages(log_time_order=True):
                types[channel.topic] = schema.name if schema else ""
                out.append((channel.topic, message.log_time, bytes(message.data)))
    out.sort(key=lambda m: m[1])
    return out, types


# ---- the player ---------------------------------------------------------------------------------

def info_json(morphwing_bin, bag) -> dict:
    r = subprocess.run([str(morphwing_bin), "info", str(bag), "--json"], capture_output=True,
                       text=True, timeout=120)
    assert r.stdout, r.stderr
    return json.loads(r.stdout)


def play(morphwing_bin, *args, timeout=120, check=True, env=None):
    """Runs `morphwing play` to its end; returns the CompletedProcess."""
    cmd = [str(morphwing_bin), "play", *map(str, args), "--disable-keyboard-controls"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                       stdin=subprocess.DEVNULL)
    assert "panicked" not in r.stderr, r.stderr
    if check:
        assert r.returncode == 0, f"{cmd}:\n{r.stderr[-4000:]}"
    return r


def start_play(morphwing_bin, *args, env=None):
    cmd = [str(morphwing_bin), "play", *map(str, args), "--disable-keyboard-controls"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, stdin=subprocess.DEVNULL)


def topic_qos_from_info(info: dict) -> dict:
    """{topic: (reliability, durability)} of the player's publishers, from `morphwing info`."""
    out = {}
    for t in info["topics"]:
        q = t["playback_qos"]
        out[t["name"]] = (q["reliability"], q["durability"])
    for s in info.get("services", []):
        out[s["name"] + "/_service_event"] = None
    return out


# ---- the subscriber -----------------------------------------------------------------------------

class Subscriber:
    """ros_sub.py in a process of its own."""

    def __init__(self, tmp: pathlib.Path, topics: list[dict], expect=None, timeout=60.0,
                 idle_exit=3.0, env=None, use_sim_time=False, clock_samples=False, name="sub"):
        self.spec = tmp / f"{name}.spec.json"
        self.out = tmp / f"{name}.out.json"
        self.spec.write_text(json.dumps({
            "topics": topics, "expect": expect, "timeout": timeout, "idle_exit": idle_exit,
            "use_sim_time": use_sim_time, "clock_samples": clock_samples,
            "node_name": f"player_test_{name}",
        }))
        self.proc = subprocess.Popen([sys.executable, str(HERE / "ros_sub.py"), str(self.spec),
                                      str(self.out)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline()
        if "READY" not in line:
            self.proc.kill()
            pytest.fail(f"subscriber did not start: {line} {self.proc.stderr.read()[-3000:]}")

    def result(self, timeout=120.0) -> dict:
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            pytest.fail("the subscriber did not finish")
        assert self.proc.returncode == 0, self.proc.stderr.read()[-3000:]
        return json.loads(self.out.read_text())

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()


def sub_topics(info: dict, names=None, depth=5000):
    """Subscriber topic specs matching the player's publisher QoS, from `morphwing info`."""
    out = []
    for t in info["topics"]:
        if names is not None and t["name"] not in names:
            continue
        q = t["playback_qos"]
        out.append({"name": t["name"], "type": t["type"], "reliability": q["reliability"],
                    "durability": q["durability"], "depth": depth})
    for s in info.get("services", []):
        name = s["name"] + "/_service_event"
        if names is not None and name not in names:
            continue
        out.append({"name": name, "type": s["type"] + "_Event", "reliability": "reliable",
                    "durability": "volatile", "depth": depth})
    return out


# ---- test_msgs from the fixture schemas ---------------------------------------------------------

def _split_schema(text: str):
    """Root text and {pkg/Type: text} of a ros2msg schema (mcap-ros2-support's split rule)."""
    parts = re.split(r"^={3,}\s*$", text, flags=re.M)
    root, deps = parts[0], {}
    for p in parts[1:]:
        p = p.lstrip("\n")
        m = re.match(r"MSG: (\S+)\n", p)
        if m:
            deps[m.group(1).replace("/msg/", "/")] = p[m.end():]
    return root, deps


def build_test_msgs(fixtures_dir: pathlib.Path) -> dict:
    """Builds `test_msgs` (the messages and the service the fixture bags use) with colcon from
    the schemas recorded in the fixture bags; cached by content. Returns the environment for
    processes that import it."""
    from mcap.reader import make_reader

    msgs, srvs = {}, {}
    for bag in FIXTURE_BAGS:
        for f in mcap_files(fixtures_dir / "rosbag2" / bag):
            with open(f, "rb") as fh:
                s = make_reader(fh).get_summary()
            for sc in s.schemas.values():
                pkg, kind, name = sc.name.split("/")
                if pkg != "test_msgs":
                    continue
                text = sc.data.decode()
                if kind == "srv":
                    srvs[name.removesuffix("_Event")] = text
                    continue
                root, deps = _split_schema(text)
                msgs[name] = root
                for dn, dt in deps.items():
                    dpkg, dname = dn.split("/")
                    if dpkg == "test_msgs":
                        msgs.setdefault(dname, dt)
    key = hashlib.sha256(json.dumps([msgs, srvs], sort_keys=True).encode()).hexdigest()[:16]
    cache = pathlib.Path(os.environ.get("MORPHWING_CACHE", pathlib.Path.home() / ".cache" / "morphwing"))
    ws = cache / f"player_test_msgs_{key}"
    install = ws / "install" / "test_msgs"
    lock = open(cache / ".player_test_msgs.lock", "a+")
    import fcntl

    fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
    try:
        if not (ws / ".done").exists():
            shutil.rmtree(ws, ignore_errors=True)
            src = ws / "src" / "test_msgs"
            (src / "msg").mkdir(parents=True)
            (src / "srv").mkdir(parents=True)
            for n, t in msgs.items():
                (src / "msg" / f"{n}.msg").write_text(t)
            for n, t in srvs.items():
                (src / "srv" / f"{n}.srv").write_text(t)
            files = " ".join([f'"msg/{n}.msg"' for n in sorted(msgs)] + [f'"srv/{n}.srv"' for n in sorted(srvs)])
            (src / "CMakeLists.txt").write_text(
                "cmake_minimum_required(VERSION 3.10)\nproject(test_msgs)\n"
                "find_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n"
                f"rosidl_generate_interfaces(${{PROJECT_NAME}} {files})\n"
                "ament_export_dependencies(rosidl_default_runtime)\nament_package()\n")
            (src / "package.xml").write_text(
                '<?xml version="1.0"?>\n<package format="3"><name>test_msgs</name><version>0.0.0</version>'
                "<description>test_msgs rebuilt from the schemas in rosbag2's test bags</description>"
                '<maintainer email="t@example.com">t</maintainer><license>Apache-2.0</license>'
                "<buildtool_depend>ament_cmake</buildtool_depend>"
                "<buildtool_depend>rosidl_default_generators</buildtool_depend>"
                "<exec_depend>rosidl_default_runtime</exec_depend>"
                "<member_of_group>rosidl_interface_packages</member_of_group>"
                "<export><build_type>ament_cmake</build_type></export></package>\n")
            venv = os.environ["MORPHWING_VENV"]
            env = dict(os.environ, AMENT_PREFIX_PATH=venv, CMAKE_PREFIX_PATH=venv)
            r = subprocess.run(
                [f"{venv}/bin/colcon", "build", "--event-handlers", "console_cohesion-",
                 "--cmake-args", f"-DPython3_EXECUTABLE={venv}/bin/python", "-DBUILD_TESTING=OFF"],
                cwd=ws, capture_output=True, text=True, env=env, timeout=900)
            if r.returncode != 0:
                pytest.fail(f"colcon build of test_msgs failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
            (ws / ".done").write_text("ok")
    finally:
        lock.close()
    site = next(install.glob("lib/python3*/site-packages"))
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{site}:{env.get('PYTHONPATH', '')}"
    env["LD_LIBRARY_PATH"] = f"{install / 'lib'}:{env.get('LD_LIBRARY_PATH', '')}"
    env["AMENT_PREFIX_PATH"] = f"{install}:{env.get('AMENT_PREFIX_PATH', '')}"
    return env


# ---- MCAP structure (independent of the reader under test) --------------------------------------

def mcap_message_spans(path: pathlib.Path):
    """For an uncompressed MCAP file: [(record_start, record_end, chunk_records_start)] of each
    Message record, in file order (records inside chunks included)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n"
    spans = []
    pos = 8
    while pos + 9 <= len(data):
        op = data[pos]
        (ln,) = struct.unpack_from("<Q", data, pos + 1)
        body = pos + 9
        if op == 0x05:
            spans.append((pos, body + ln, pos))
        elif op == 0x06:  # chunk
            q = body + 8 + 8 + 8 + 4
            (clen,) = struct.unpack_from("<I", data, q)
            comp = data[q + 4:q + 4 + clen]
            assert comp == b"", "only uncompressed chunks"
            q += 4 + clen
            (rlen,) = struct.unpack_from("<Q", data, q)
            q += 8
            inner = q
            while inner + 9 <= q + rlen:
                iop = data[inner]
                (il,) = struct.unpack_from("<Q", data, inner + 1)
                if iop == 0x05:
                    spans.append((inner, inner + 9 + il, q))
                inner += 9 + il
        elif op == 0x0F:  # footer
            break
        pos = body + ln
    return spans


class Collector:
    """An in-process rclpy subscription recording (data, DDS reception time, monotonic time)."""

    def __init__(self, node, topic, reliability="reliable", durability="volatile"):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable"
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if durability == "transient_local" else DurabilityPolicy.VOLATILE)
        self.lock = threading.Lock()
        self.got = []
        self.sub = node.create_subscription(String, topic, self._cb, qos, raw=True)

    def _cb(self, msg, info):
        with self.lock:
            self.got.append((bytes(msg), info["received_timestamp"], time.monotonic()))

    def data(self):
        with self.lock:
            return [g[0] for g in self.got]

    def times(self):
        with self.lock:
            return [g[2] for g in self.got]

    def reception_times(self):
        """DDS reception times (rmw received_timestamp, system clock) [ns]."""
        with self.lock:
            return [g[1] for g in self.got]

    def __len__(self):
        with self.lock:
            return len(self.got)



def wait_for(pred, timeout, what, interval=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


__all__ = [n for n in dir() if not n.startswith("_")] + ["REPO"]


_PROBE = r"""
import json, os, sys, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    rt = True
except OSError:
    rt = False
n = int(sys.argv[1])
late = []
t = time.perf_counter() + 0.01
for _ in range(n):
    t += 1e-3
    d = t - time.perf_counter() - 5e-4
    if d > 0:
        time.sleep(d)
    while time.perf_counter() < t:
        pass
    late.append(time.perf_counter() - t)
late.sort()
print(json.dumps({"realtime": rt, "p99_s": late[int(0.99 * (n - 1))], "max_s": late[-1]}))
"""


def machine_timing_probe(seconds: float = 3.0) -> dict:
    """What this machine lets any thread do at 1 kHz, without DDS or the player: a process of
    its own wakes at 1 ms deadlines as the player does (SCHED_FIFO 10 when permitted, sleep, then
    spin the last 0.5 ms) and measures how late it runs. {"realtime", "p99_s", "max_s"}. On a
    shared VM whose host preempts the vCPU this is milliseconds, whatever the player does."""
    r = subprocess.run([sys.executable, "-c", _PROBE, str(int(seconds * 1000))],
                       capture_output=True, text=True, timeout=seconds + 30)
    return json.loads(r.stdout)
