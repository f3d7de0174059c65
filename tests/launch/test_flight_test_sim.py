"""The shipped flight_test_sim.yaml run end to end by `morphwing launch`, at 10x (speedup:=10.0,
about 15 s of flight), on the test's own ROS domain, UDP port and bag directory: the nodes start in
order, uav-sim flies the default profile and exits after the landing, which stops the others in
reverse order; the recorder closes the bag and writes the report; the launch exits 0. The bag is
read with the independent Python `mcap` + `mcap-ros2-support` reader: the IMU load factor reaches
+2.5 g and -1 g, the wing was released once and every unit locked.

This checks the configuration against the nodes' real options and behaviour; the integrator's
main-job test runs it in real time."""

from __future__ import annotations

import json
import socket

from conftest import require_env
from launch_helpers import CONFIGS, launch  # noqa: F401  (launch is a fixture)

G0 = 9.80665


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_flight_test_sim_end_to_end(launch, tmp_path, domain_id):
    require_env()
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    port = free_udp_port()
    l = launch(
        CONFIGS / "flight_test_sim.yaml",
        "speedup:=10.0",
        f"bags_dir:={tmp_path}",
        "stamp:=e2e",
        f"sim_url:=udpout:127.0.0.1:{port}",
        f"bridge_url:=udpin:127.0.0.1:{port}",
    )
    rc = l.wait(240)
    text = l.text()
    assert rc == 0, text[-8000:]

    # Start order and readiness, then the stop in reverse order after uav-sim's landing.
    starts = [l.first(rf"^\[launch\] {n}: started")[0] for n in ("recorder", "wing_deploy_sim", "mavlink_bridge", "uav_sim")]
    assert starts == sorted(starts), text[-8000:]
    assert l.first(r"^\[recorder\] .*recording /uav/imu/data ")[0] < starts[3], "uav-sim flew before the recorder recorded the IMU"
    assert l.find(r"^\[launch\] stopping: uav_sim ended \(on_exit: shutdown\)"), text[-8000:]
    stops = [l.first(rf"^\[launch\] stopping {n}: SIGINT")[0] for n in ("mavlink_bridge", "wing_deploy_sim", "recorder")]
    assert stops == sorted(stops), text[-8000:]
    for n in ("recorder", "wing_deploy_sim", "mavlink_bridge", "uav_sim"):
        assert l.find(rf"^\[launch\]   {n}\s+ok: "), text[-8000:]

    bag = tmp_path / "flight_test_sim_e2e"
    assert (bag / "metadata.yaml").is_file(), f"no closed bag in {bag}:\n{text[-4000:]}"
    report = bag / "report"
    assert report.is_dir() and any(report.iterdir()), f"no report in {report}:\n{text[-4000:]}"
    js = [p for p in report.iterdir() if p.suffix == ".json"]
    assert js, f"no JSON report in {report}"
    json.loads(js[0].read_text())

    nz, releases, locks = [], 0, []
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _schema, channel, _msg, m in reader.iter_decoded_messages(
                topics=["/uav/imu/data", "/wing/release", "/wing/lock_status"]
            ):
                if channel.topic == "/uav/imu/data":
                    nz.append(m.linear_acceleration.z / G0)
                elif channel.topic == "/wing/release":
                    releases += 1
                else:
                    locks.append(m)
    assert nz, "no /uav/imu/data in the bag"
    assert abs(max(nz) - 2.5) < 0.05, f"peak n_z {max(nz):.3f} g, expected +2.5 g"
    assert abs(min(nz) + 1.0) < 0.05, f"lowest n_z {min(nz):.3f} g, expected -1 g"
    assert releases == 1, f"{releases} /wing/release messages, expected one"
    assert locks and locks[-1].all_locked and len(locks[-1].lock_state) == 5, locks[-1:]
