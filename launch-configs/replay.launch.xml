<?xml version="1.0"?>
<!--
  The twin of replay.yaml for a full ROS 2 Jazzy install:
    ros2 launch launch-configs/replay.launch.xml bag:=bags/flight_test_sim_2026_01_02-03_04_05
  with `morphwing` on PATH. Same processes, same arguments (checked by
  tests/launch/test_xml_twins.py). ros2 launch starts them at once and stops them at once (see
  launch-configs/README.md); the player's delay gives the recorder the time to subscribe.
-->
<launch>
  <arg name="bag" description="The bag to replay (a bag directory or an .mcap file); no default."/>
  <arg name="rate" default="1.0" description="Playback rate (1 = the recorded timing)."/>
  <arg name="play_delay_s" default="3.0" description="Seconds the player waits before the first message (the recorder subscribes meanwhile)."/>
  <arg name="bags_dir" default="bags" description="Directory the replay's bag is written under."/>
  <arg name="stamp" default="$(eval 'time.strftime(&quot;%Y_%m_%d-%H_%M_%S&quot;)' time)" description="Time stamp in the replay bag's name (local time, as rosbag2)."/>
  <arg name="out" default="$(var bags_dir)/replay_$(var stamp)" description="The replay's bag directory (the report goes to out/report)."/>

  <executable name="recorder" output="screen" on_exit="shutdown" sigterm_timeout="60.0" sigkill_timeout="5.0"
    cmd="morphwing node recorder -o $(var out) --ros-args -r __node:=recorder -p use_sim_time:=true"/>

  <executable name="player" output="screen" on_exit="shutdown"
    cmd="morphwing play $(var bag) --clock --rate $(var rate) --delay $(var play_delay_s) --disable-keyboard-controls --ros-args -r __node:=player"/>
</launch>
