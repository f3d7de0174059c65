# A live flight test: the bridge listens for the real UAV's telemetry (its radio, or
# mavlink-router, sends to UDP 14550 on this machine) and forwards every frame to a ground station
# (QGroundControl or MAVProxy listening on UDP 14551 here) and the ground station's frames to the
# vehicle; the wing simulation runs beside the real wing on the vehicle's release (/wing/release)
# as the expected deployment; the recorder writes everything to a bag under bags/ with the live
# loads monitor, and the report next to it when stopped.
#
# Run:  morphwing launch launch-configs/flight_test_live.yaml [gcs_url:=udpout:192.168.1.20:14550]
# Stop: Ctrl-C after the landing (the bridge, the wing simulation, then the recorder stop, in
#       that order; the recorder has 60 s to close the bag and write the report).
# MAVLink 2 signing: --set mavlink_bridge.args+=[--signing-key, /path/to/key]
# Twin: flight_test_live.launch.xml (ros2 launch), kept equal by tests/launch/test_xml_twins.py.
name: flight_test_live
description: Live flight test - MAVLink bridge to the UAV with a ground-station forward, wing deployment simulation, recorder with live loads and report.

variables:
  bridge_url:
    default: udpin:0.0.0.0:14550
    description: The vehicle link (the MAVLink convention - the vehicle side sends to UDP 14550).
  gcs_url:
    default: udpout:127.0.0.1:14551
    description: >-
      Ground-station forward (QGroundControl - Comm Links, UDP, port 14551; MAVProxy -
      --master=udpin:127.0.0.1:14551). Our choice of port: 14550 is the bridge's own.
  target_system:
    default: "1"
    description: MAVLink system id of the vehicle (ArduPilot SYSID_THISMAV).
  units:
    default: "5"
    description: Units of the morphing segment (paper Fig. 5, five units).
  model:
    default: coupled
    description: Wing deployment model (paper-chain, nonlinear, coupled).
  bags_dir:
    default: bags
    description: Directory the bag is written under (relative to the working directory).
  stamp:
    default: ${launch_stamp}
    description: Time stamp in the bag's name (local time YYYY_MM_DD-HH_MM_SS, as rosbag2).
  bag:
    default: ${bags_dir}/flight_test_live_${stamp}
    description: The bag directory (the report goes to <bag>/report).

nodes:
  - name: recorder
    description: Records every topic, runs the live loads monitor, writes the report when stopped.
    node: recorder
    args: [-o, "${bag}"]
    ready_when: {log: "recording to "}
    on_exit: shutdown
    stop: {signal: SIGINT, grace_s: 60, term_grace_s: 5}

  - name: wing_deploy_sim
    description: The expected wing-tip deployment, released by the vehicle's /wing/release.
    node: wing-deploy-sim
    args: [--units, "${units}", --model, "${model}"]
    depends_on: [recorder]
    ready_when: {log: "STOWED"}

  - name: mavlink_bridge
    description: The real UAV's telemetry into ROS 2 under /uav, link health, ground-station forward.
    node: mavlink-bridge
    args: [--url, "${bridge_url}", --gcs, "${gcs_url}", --target-system, "${target_system}"]
    depends_on: [wing_deploy_sim]
    # In flight the bridge must come back: restart it after a crash, a second apart, up to 5
    # times (our choice: more than the default 3, the vehicle is in the air).
    respawn: {policy: on-failure, max_restarts: 5, delay_s: 1.0}
