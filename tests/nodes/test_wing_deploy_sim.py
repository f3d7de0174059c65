"""The wing_deploy_sim node against a real rclpy peer on its own domain: phases, lock times
against the library's, monotonic span, latched lock status for late joiners, the Trigger
service, release by topic and by timer, and parameters set at run time."""

from __future__ import annotations

import json
import math
import subprocess
import time

import pytest

from conftest import require_env, wait_until


@pytest.fixture
def sim(morphwing_bin):
    procs = []

    def start(*extra, ros=()):
        argv = [str(morphwing_bin), "node", "wing-deploy-sim", *extra]
        if ros:
            argv += ["--ros-args", *ros]
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def library_result(morphwing_bin, units=5, model="coupled"):
    r = subprocess.run([str(morphwing_bin), "sim", "deploy", "--units", str(units), "--model",
                        model, "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def latched_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_deployment_through_the_trigger_service(morphwing_bin, sim, rclpy_node):
    require_env()
    from morphwing_msgs.msg import LockStatus, UnitState, WingDeploymentState, WingSpan
    from std_srvs.srv import Trigger

    lib = library_result(morphwing_bin)
    node = rclpy_node("watcher")
    states, spans, locks = [], [], []
    node.create_subscription(WingDeploymentState, "/wing/deployment_state",
                             lambda m: states.append(m), 1000)
    node.create_subscription(WingSpan, "/wing/span", lambda m: spans.append(m), 1000)
    node.create_subscription(LockStatus, "/wing/lock_status", lambda m: locks.append(m),
                             latched_qos())
    sim("--units", "5", "--model", "coupled", ros=("-p", "rate_hz:=1000.0"))
    wait_until(lambda: states, 30, "the first deployment state")
    assert states[-1].phase == WingDeploymentState.STOWED
    wait_until(lambda: locks, 10, "the latched lock status")
    assert not locks[-1].released and locks[-1].locked_count == 0
    folded = spans[-1].semi_span

    cli = node.create_client(Trigger, "/wing/deploy")
    assert cli.wait_for_service(timeout_sec=20)
    first = cli.call(Trigger.Request(), timeout_sec=10)
    assert first.success, first.message
    wait_until(lambda: states[-1].phase == WingDeploymentState.DEPLOYED_LOCKED, 20,
               "DEPLOYED_LOCKED")
    second = cli.call(Trigger.Request(), timeout_sec=10)
    assert not second.success and "already released" in second.message

    phases = [s.phase for s in states]
    # STOWED -> DEPLOYING -> DEPLOYED_LOCKED, in that order, nothing else.
    order = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
    assert order == [WingDeploymentState.STOWED, WingDeploymentState.DEPLOYING,
                     WingDeploymentState.DEPLOYED_LOCKED], order
    deploying = [s for s in states if s.phase == WingDeploymentState.DEPLOYING]
    assert len(deploying) > 100  # 0.54 s at 1 kHz, some lost to scheduling at most

    # Lock times: the LockStatus carries the library's instants; the per-unit state flips
    # within one publish period of them (plus scheduling slack on a shared machine).
    final = locks[-1]
    assert final.released and final.all_locked and final.locked_count == 5
    for u, l_time, l_state in zip(lib["units"], final.lock_time, final.lock_state):
        assert l_state == UnitState.LOCKED
        assert math.isclose(l_time, u["lock_time_s"], rel_tol=0, abs_tol=1e-9)
    period = 1.0 / 1000.0
    for i, u in enumerate(lib["units"]):
        first_locked = next(s.time_since_release for s in states
                            if s.units and s.units[i].lock_state == UnitState.LOCKED)
        assert u["lock_time_s"] - 1e-9 <= first_locked <= u["lock_time_s"] + period + 0.02, (
            i, first_locked, u["lock_time_s"])

    # Span grows monotonically from folded to expanded.
    after = [s for s in spans if s.header.stamp.sec * 10**9 + s.header.stamp.nanosec
             >= 0]  # all
    semis = [s.semi_span for s in after]
    i0 = next(i for i, s in enumerate(semis) if s > folded + 1e-9)
    grow = semis[i0 - 1:]
    assert all(b >= a - 1e-12 for a, b in zip(grow, grow[1:])), "span shrank"
    assert math.isclose(semis[-1], lib["span_deployed_m"] / 2, rel_tol=1e-9)
    assert math.isclose(folded, lib["span_folded_m"] / 2, rel_tol=1e-9)
    assert spans[-1].extension_fraction == pytest.approx(1.0)

    # A subscriber joining after the lock gets the latched status.
    late = []
    node.create_subscription(LockStatus, "/wing/lock_status", lambda m: late.append(m),
                             latched_qos())
    wait_until(lambda: late, 10, "the latched lock status for a late subscriber")
    assert late[-1].all_locked and list(late[-1].lock_time) == list(final.lock_time)


def test_release_by_topic_and_by_timer(morphwing_bin, sim, rclpy_node):
    require_env()
    from morphwing_msgs.msg import LockStatus, WingDeploymentState
    from std_msgs.msg import Empty

    node = rclpy_node("releaser")
    states = []
    node.create_subscription(WingDeploymentState, "/wing/deployment_state",
                             lambda m: states.append(m), 100)
    pub = node.create_publisher(Empty, "/wing/release", 10)
    p = sim("--units", "3", "--model", "nonlinear")
    wait_until(lambda: pub.get_subscription_count() > 0, 30, "the node's release subscription")
    time.sleep(0.5)
    assert all(s.phase == WingDeploymentState.STOWED for s in states)
    pub.publish(Empty())
    wait_until(lambda: states and states[-1].phase == WingDeploymentState.DEPLOYED_LOCKED, 20,
               "deployment after /wing/release")
    assert states[-1].model == "nonlinear" and len(states[-1].units) == 3
    pub.publish(Empty())  # refused: logged, state unchanged
    time.sleep(0.5)
    assert states[-1].phase == WingDeploymentState.DEPLOYED_LOCKED
    p.terminate()
    p.wait(timeout=10)

    # Timer: auto_release_after as a ROS parameter.
    locks = []
    node.create_subscription(LockStatus, "/flight/wing/lock_status", lambda m: locks.append(m),
                             latched_qos())
    t0 = time.monotonic()
    sim(ros=("-r", "__ns:=/flight/wing", "-p", "auto_release_after:=1.0", "-p", "units:=2"))
    wait_until(lambda: locks and locks[-1].all_locked, 30, "the timed release")
    assert time.monotonic() - t0 >= 1.0
    assert locks[-1].unit_count == 2


def test_bad_parameters_are_refused(morphwing_bin):
    r = subprocess.run([str(morphwing_bin), "node", "wing-deploy-sim", "--ros-args", "-p",
                        "model:=origami"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "model" in r.stderr and "paper-chain" in r.stderr
    r = subprocess.run([str(morphwing_bin), "node", "wing-deploy-sim", "--ros-args", "-p",
                        "units:=0"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "units" in r.stderr
