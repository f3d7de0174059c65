"""A launch of a real morphwing ROS 2 node (`morphwing node wing-deploy-sim`) seen from a real
rclpy peer on the test's own ROS domain: the configuration's ros_domain, namespace, node name,
args and parameters reach the node; its readiness line gates the dependent; SIGINT stops it
cleanly and the launch exits 0."""

from __future__ import annotations

import signal

from conftest import require_env, wait_until
from launch_helpers import launch, write_config  # noqa: F401  (launch is a fixture)


def test_wing_deploy_sim_under_launch(launch, tmp_path, domain_id, rclpy_node):
    require_env()
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from morphwing_msgs.msg import LockStatus

    cfg = write_config(
        tmp_path,
        f"""\
name: ros_test
ros_domain: {domain_id}
variables:
  units: "3"
nodes:
  - name: wing_under_test
    node: wing-deploy-sim
    namespace: /launch_test
    args: [--units, "${{units}}", --model, coupled]
    parameters:
      auto_release_after: 2.0
      idle_rate_hz: 5.0
    ready_when: {{log: STOWED}}
  - name: dependent
    command: [sh, -c, "echo dependent started; sleep 600"]
    depends_on: [wing_under_test]
""",
    )
    node = rclpy_node("launch_watcher")
    locks = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(LockStatus, "/launch_test/lock_status", lambda m: locks.append(m), qos)

    # The domain comes from the configuration, not from the environment.
    l = launch(cfg, env={"ROS_DOMAIN_ID": str((domain_id + 1) % 233)})
    i_ready, _, _ = l.wait_for(r"^\[wing_under_test\] .*STOWED", 60)
    i_dep, _, _ = l.wait_for(r"^\[launch\] dependent: started", 30)
    assert i_dep > i_ready, l.text()
    wait_until(
        lambda: any(m.all_locked for m in locks),
        60,
        "every unit locked on /launch_test/lock_status (auto_release_after from the parameters)",
    )
    final = [m for m in locks if m.all_locked][-1]
    assert len(final.lock_state) == 3, f"--units from the config's variable: {final}"

    def named():
        return ("wing_under_test", "/launch_test") in node.get_node_names_and_namespaces()

    wait_until(named, 30, "the node named wing_under_test in /launch_test (-r __node, -r __ns)")

    l.signal(signal.SIGINT)
    assert l.wait(60) == 0, l.text()
    assert l.find(r"^\[launch\]   wing_under_test\s+ok: stopped with SIGINT, exited 0"), l.text()
    assert l.find(r"^\[launch\]   dependent\s+ok: stopped with SIGINT"), l.text()
    # Reverse order: the dependent is stopped before the node it depends on.
    assert l.first(r"^\[launch\] stopping dependent")[0] < l.first(r"^\[launch\] stopping wing_under_test")[0]
