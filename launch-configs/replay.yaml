# Replay of a flight-test bag: the player publishes the bag's topics with their recorded timing
# and the bag time on /clock (--clock); the recorder, on that clock (use_sim_time), runs the live
# loads monitor over the replayed IMU and wing topics, records the replay with the recomputed
# /loads/* topics into a new bag, and writes the report next to it (<out>/report/) when the
# player has reached the end of the bag. Other tools (morphwing monitor, rviz2, Foxglove) can
# watch the replay on the same ROS domain.
#
# Run:  morphwing launch launch-configs/replay.yaml bag:=bags/flight_test_sim_2026_01_02-03_04_05
#       (other limits: --set recorder.args+=[--limits, my_limits.yaml])
# Twin: replay.launch.xml (ros2 launch), kept equal by tests/launch/test_xml_twins.py.
name: replay
description: Replay a bag with --clock, recompute the loads live on the bag time, record them and write the report.

variables:
  bag:
    description: The bag to replay (a bag directory or an .mcap file); no default.
  rate:
    default: "1.0"
    description: Playback rate (1 = the recorded timing).
  play_delay_s:
    default: "3.0"
    description: >-
      Seconds the player waits before the first message, so that the recorder has discovered and
      subscribed to the played topics (our choice: DDS discovery on loopback takes up to a few
      seconds, and the recorder looks for new topics every 100 ms).
  bags_dir:
    default: bags
    description: Directory the replay's bag is written under.
  stamp:
    default: ${launch_stamp}
    description: Time stamp in the replay bag's name (local time YYYY_MM_DD-HH_MM_SS, as rosbag2).
  out:
    default: ${bags_dir}/replay_${stamp}
    description: The replay's bag directory (the report goes to <out>/report).

nodes:
  - name: recorder
    description: Live loads on the bag time, the replay recorded with them, the report when stopped.
    node: recorder
    args: [-o, "${out}"]
    parameters:
      use_sim_time: true
    ready_when: {log: "recording to "}
    on_exit: shutdown
    stop: {signal: SIGINT, grace_s: 60, term_grace_s: 5}

  - name: player
    description: Plays the bag once with its timing and /clock; its end stops the launch.
    command: [play, "${bag}", --clock, --rate, "${rate}", --delay, "${play_delay_s}", --disable-keyboard-controls]
    depends_on: [recorder]
    on_exit: shutdown
