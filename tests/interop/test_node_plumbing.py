"""The node plumbing seen from a real ROS 2 Jazzy peer: the Rust node in rclpy's graph with its
namespace and topic types, `--ros-args` remaps and parameters as rclpy sees them, and the
rcl_interfaces parameter services driving the node's behaviour."""

from __future__ import annotations

import subprocess
import time

import pytest

from conftest import built, require_env, wait_until


@pytest.fixture(scope="module")
def peer():
    require_env()
    return built("morphwing_ros", example="interop_peer")


class Running:
    def __init__(self, argv):
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.first = self.p.stdout.readline()

    def stop(self):
        self.p.terminate()
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()


@pytest.fixture
def run_peer(peer):
    procs = []

    def start(*ros_args):
        argv = [str(peer), "node"]
        if ros_args:
            argv += ["--ros-args", *ros_args]
        r = Running(argv)
        procs.append(r)
        assert r.first.startswith("NODE"), (r.first, r.p.stderr.read() if r.p.poll() else "")
        return r

    yield start
    for r in procs:
        r.stop()


def test_node_in_graph_with_namespace_and_topic_types(run_peer, rclpy_node):
    node = rclpy_node("observer")
    r = run_peer("-r", "__ns:=/flight", "-r", "__node:=peer2")
    assert r.first.split()[1] == "/flight/peer2"
    wait_until(lambda: ("peer2", "/flight") in node.get_node_names_and_namespaces(), 20,
               "the Rust node /flight/peer2 in rclpy's graph")
    topics = wait_until(
        lambda: dict(node.get_topic_names_and_types()).get("/flight/chatter"), 20,
        "/flight/chatter in the topic list")
    assert topics == ["std_msgs/msg/String"]
    pubs = node.get_publishers_info_by_topic("/flight/chatter")
    assert [(p.node_name, p.node_namespace) for p in pubs] == [("peer2", "/flight")]
    # Its parameter services are there under the remapped name.
    services = dict(node.get_service_names_and_types())
    assert services.get("/flight/peer2/set_parameters") == ["rcl_interfaces/srv/SetParameters"]


def test_remap_and_parameters_from_the_command_line(run_peer, rclpy_node, tmp_path):
    from std_msgs.msg import String

    node = rclpy_node("listener")
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    label: from_file\n    rate_hz: 50.0\n")
    got = []
    node.create_subscription(String, "/remapped/words", lambda m: got.append(m.data), 10)
    run_peer("-r", "chatter:=/remapped/words", "--params-file", str(params),
             "-p", "label:=from_cli")
    wait_until(lambda: len(got) >= 10, 20, "messages on the remapped topic")
    assert all(m.startswith("from_cli ") for m in got), got[:3]  # -p wins over the file
    # rate 50 Hz from the file, counted over 2 s (a stall of this process's executor delays
    # callbacks, it does not drop them: the count only moves to the next window).
    t0 = time.monotonic()
    n0 = len(got)
    time.sleep(2.0)
    rate = (len(got) - n0) / (time.monotonic() - t0)
    assert 30 < rate < 70, rate
    assert "/chatter" not in dict(node.get_topic_names_and_types())


def test_bad_ros_args_are_refused_with_a_clear_error(peer):
    r = subprocess.run([str(peer), "node", "--ros-args", "--frobnicate"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode != 0
    assert "--frobnicate" in r.stderr
    r = subprocess.run([str(peer), "node", "--ros-args", "-p", "rate_hz:=fast"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode != 0
    assert "rate_hz" in r.stderr and "double" in r.stderr


def test_rclpy_parameter_client_changes_behaviour(run_peer, rclpy_node):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from std_msgs.msg import String

    node = rclpy_node("tuner")
    got = []
    node.create_subscription(String, "/chatter", lambda m: got.append(m.data), 10)
    r = run_peer("-p", "rate_hz:=5.0")

    lst = node.create_client(ListParameters, "/peer/list_parameters")
    assert lst.wait_for_service(timeout_sec=20)
    names = lst.call(ListParameters.Request(), timeout_sec=10).result.names
    assert {"rate_hz", "label", "use_sim_time"} <= set(names)

    get = node.create_client(GetParameters, "/peer/get_parameters")
    assert get.wait_for_service(timeout_sec=20)
    vals = get.call(GetParameters.Request(names=["rate_hz", "label"]), timeout_sec=10).values
    assert vals[0].type == ParameterType.PARAMETER_DOUBLE and vals[0].double_value == 5.0
    assert vals[1].string_value == "hello"

    wait_until(lambda: len(got) >= 3, 20, "the first messages")
    assert got[-1].startswith("hello ")

    setc = node.create_client(SetParameters, "/peer/set_parameters")
    assert setc.wait_for_service(timeout_sec=20)

    def set_param(name, value: ParameterValue):
        req = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
        return setc.call(req, timeout_sec=10).results[0]

    res = set_param("label", ParameterValue(type=ParameterType.PARAMETER_STRING,
                                            string_value="tuned"))
    assert res.successful, res.reason
    wait_until(lambda: got and got[-1].startswith("tuned "), 10, "the new label in the messages")

    # The rate follows the parameter: 5 Hz, then 40 Hz.
    n0, t0 = len(got), time.monotonic()
    time.sleep(1.0)
    slow = (len(got) - n0) / (time.monotonic() - t0)
    res = set_param("rate_hz", ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                              double_value=40.0))
    assert res.successful, res.reason
    time.sleep(0.3)
    n0, t0 = len(got), time.monotonic()
    time.sleep(1.0)
    fast = (len(got) - n0) / (time.monotonic() - t0)
    assert 3 <= slow <= 7, slow
    assert 28 <= fast <= 52, fast

    # Wrong type and invalid values are refused with a reason, and change nothing.
    res = set_param("rate_hz", ParameterValue(type=ParameterType.PARAMETER_STRING,
                                              string_value="fast"))
    assert not res.successful and "rate_hz" in res.reason
    res = set_param("rate_hz", ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                              double_value=-1.0))
    assert not res.successful and "> 0" in res.reason
    vals = get.call(GetParameters.Request(names=["rate_hz"]), timeout_sec=10).values
    assert vals[0].double_value == 40.0
    r.stop()


def test_use_sim_time_follows_clock(run_peer, rclpy_node):
    """With use_sim_time the node's clock is the rosgraph_msgs/Clock published on /clock."""
    from builtin_interfaces.msg import Time
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    node = rclpy_node("clock_source")
    got = []
    node.create_subscription(String, "/chatter", lambda m: got.append(m.data), 10)
    clock = node.create_publisher(Clock, "/clock",
                                  QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    run_peer("-p", "use_sim_time:=true", "-p", "rate_hz:=20.0")
    sim_ns = 1_234_500_000_000

    def stamped():
        clock.publish(Clock(clock=Time(sec=sim_ns // 10**9, nanosec=sim_ns % 10**9)))
        return got and int(got[-1].rsplit("t=", 1)[1]) == sim_ns

    wait_until(stamped, 20, "the node's clock to read the /clock time", interval=0.05)


def test_sigint_and_sigterm_stop_the_node_cleanly(run_peer):
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        r = run_peer()
        r.p.send_signal(sig)
        assert r.p.wait(timeout=10) == 0
