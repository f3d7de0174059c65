# The whole simulated flight test on one machine (paper section 5): the simulated UAV flies the
# default profile (take-off, release of the wing tips in a ~0 g push-over, the 30 deg elliptical
# route, the +2.5 g pull-up and the -1 g push-over, landing) as a MAVLink vehicle; the bridge
# turns its telemetry into ROS 2 topics and its release into /wing/release; the wing simulation
# deploys the tips on that release; the recorder writes everything to a bag under bags/, with
# the live loads monitor, and the report next to it (<bag>/report/) when it stops.
#
# Run:  morphwing launch launch-configs/flight_test_sim.yaml      (see launch-configs/README.md)
# Twin: flight_test_sim.launch.xml (ros2 launch), kept equal by tests/launch/test_xml_twins.py.
#
# The launch ends by itself: uav-sim exits after the landing (--exit-after-landing), which stops
# the others in reverse start order (bridge, wing simulation, then the recorder, which gets
# 60 s to close the bag and write the report).
name: flight_test_sim
description: Simulated flight test - uav-sim, MAVLink bridge, wing deployment simulation, recorder with live loads and report.

variables:
  speedup:
    default: "1.0"
    description: >-
      Simulation seconds per wall-clock second, for uav-sim and the wing simulation
      (realtime_factor) alike; 1 flies the test as flown, about 130 s (our choice: real time,
      so that bag times are real durations).
  profile:
    default: default
    description: uav-sim flight profile (default, exceedance, gusts, commanded, or a YAML file).
  seed:
    default: "1"
    description: Seed of uav-sim's sensor noise (the flight is deterministic for a seed).
  linger_s:
    default: "3.0"
    description: Simulated seconds uav-sim keeps streaming after the landing (so that the recorder sees the disarm); uav-sim's own default.
  sim_url:
    default: udpout:127.0.0.1:14550
    description: uav-sim's link - it sends to the bridge as a vehicle's telemetry radio would.
  bridge_url:
    default: udpin:127.0.0.1:14550
    description: The bridge's vehicle link (loopback; the live configuration listens on 0.0.0.0).
  imu_rate_hz:
    default: "50"
    description: >-
      Rate the bridge requests of ATTITUDE, SCALED_IMU and HIGHRES_IMU (the bridge's own
      default, 50 Hz: a 20 ms spacing resolves the load peaks; a telemetry radio may carry less).
  units:
    default: "5"
    description: Units of the morphing segment (paper Fig. 5, five units).
  model:
    default: coupled
    description: Wing deployment model (paper-chain, nonlinear, coupled).
  compression:
    default: none
    description: Chunk compression of the bag (none, as rosbag2's MCAP default; zstd for a smaller bag).
  compression_level:
    default: "1"
    description: zstd level of the bag's chunks (-7..22; 1 is the writer's default, as mcap's).
  bags_dir:
    default: bags
    description: Directory the bag is written under (relative to the working directory).
  stamp:
    default: ${launch_stamp}
    description: Time stamp in the bag's name (local time YYYY_MM_DD-HH_MM_SS, as rosbag2).
  bag:
    default: ${bags_dir}/flight_test_sim_${stamp}
    description: The bag directory (the report goes to <bag>/report).

nodes:
  - name: recorder
    description: Records every topic, runs the live loads monitor, writes the report when stopped.
    node: recorder
    args: [-o, "${bag}", --compression, "${compression}", --compression-level, "${compression_level}"]
    ready_when: {log: "recording to "}
    # Its end (a full disk, a crash) ends the flight test: nothing would be recorded.
    on_exit: shutdown
    # Closing the bag and writing the report over it takes a few seconds for a 2-minute flight;
    # 60 s leaves room on a slow disk (our choice; ROS 2 launch's default is 5 s).
    stop: {signal: SIGINT, grace_s: 60, term_grace_s: 5}

  - name: wing_deploy_sim
    description: The wing-tip deployment, released by /wing/release from the bridge.
    node: wing-deploy-sim
    args: [--units, "${units}", --model, "${model}"]
    parameters:
      realtime_factor: ${speedup}
    depends_on: [recorder]
    ready_when: {log: "STOWED"}

  - name: mavlink_bridge
    description: Vehicle telemetry into ROS 2 under /uav, link health, the release as /wing/release.
    node: mavlink-bridge
    args: [--url, "${bridge_url}", --rate, "ATTITUDE=${imu_rate_hz}", --rate, "SCALED_IMU=${imu_rate_hz}", --rate, "HIGHRES_IMU=${imu_rate_hz}"]
    depends_on: [wing_deploy_sim]
    ready_when: {log: "topics under"}
    respawn: {policy: on-failure, max_restarts: 3, delay_s: 1.0}

  - name: uav_sim
    description: The simulated UAV; it waits for the bridge, flies the profile, exits after the landing.
    node: uav-sim
    args:
      - --url
      - "${sim_url}"
      - --profile
      - "${profile}"
      - --seed
      - "${seed}"
      - --speedup
      - "${speedup}"
      - --exit-after-landing
      - --linger
      - "${linger_s}"
    # Fly only once the recorder records the bridge's topics, so the bag has the whole flight.
    depends_on:
      - mavlink_bridge
      - {node: recorder, ready_when: {log: "recording /uav/imu/data "}}
    on_exit: shutdown
