<?xml version="1.0"?>
<!--
  The twin of flight_test_sim.yaml for a full ROS 2 Jazzy install:
    ros2 launch launch-configs/flight_test_sim.launch.xml [speedup:=4.0] [bags_dir:=/data/bags]
  with `morphwing` on PATH. Same processes, same arguments, same environment (checked by
  tests/launch/test_xml_twins.py against `morphwing launch flight_test_sim.yaml dry-run json`).

  What ros2 launch does differently (see launch-configs/README.md): it starts every executable at
  once (no readiness: the nodes cope, uav-sim waits for the bridge's first message before it flies,
  but the recorder may miss the first messages of a topic it discovers late), and on shutdown it
  signals them all at once instead of in reverse order (the recorder still gets its 60 s before
  SIGTERM). Its respawn restarts after any exit (our on-failure restarts after failures only).
-->
<launch>
  <arg name="speedup" default="1.0" description="Simulation seconds per wall-clock second, for uav-sim and the wing simulation (realtime_factor) alike; 1 flies the test as flown, about 130 s."/>
  <arg name="profile" default="default" description="uav-sim flight profile (default, exceedance, gusts, commanded, or a YAML file)."/>
  <arg name="seed" default="1" description="Seed of uav-sim's sensor noise."/>
  <arg name="linger_s" default="3.0" description="Simulated seconds uav-sim keeps streaming after the landing."/>
  <arg name="sim_url" default="udpout:127.0.0.1:14550" description="uav-sim's link."/>
  <arg name="bridge_url" default="udpin:127.0.0.1:14550" description="The bridge's vehicle link."/>
  <arg name="imu_rate_hz" default="50" description="Rate the bridge requests of ATTITUDE, SCALED_IMU and HIGHRES_IMU (the bridge's default)."/>
  <arg name="units" default="5" description="Units of the morphing segment (paper Fig. 5)."/>
  <arg name="model" default="coupled" description="Wing deployment model (paper-chain, nonlinear, coupled)."/>
  <arg name="compression" default="none" description="Chunk compression of the bag (none, as rosbag2's MCAP default; zstd for a smaller bag)."/>
  <arg name="compression_level" default="1" description="zstd level of the bag's chunks (-7..22)."/>
  <arg name="bags_dir" default="bags" description="Directory the bag is written under."/>
  <arg name="stamp" default="$(eval 'time.strftime(&quot;%Y_%m_%d-%H_%M_%S&quot;)' time)" description="Time stamp in the bag's name (local time, as rosbag2)."/>
  <arg name="bag" default="$(var bags_dir)/flight_test_sim_$(var stamp)" description="The bag directory (the report goes to bag/report)."/>

  <executable name="recorder" output="screen" on_exit="shutdown" sigterm_timeout="60.0" sigkill_timeout="5.0"
    cmd="morphwing node recorder -o $(var bag) --compression $(var compression) --compression-level $(var compression_level) --ros-args -r __node:=recorder"/>

  <executable name="wing_deploy_sim" output="screen"
    cmd="morphwing node wing-deploy-sim --units $(var units) --model $(var model) --ros-args -r __node:=wing_deploy_sim -p realtime_factor:=$(var speedup)"/>

  <executable name="mavlink_bridge" output="screen" respawn="true" respawn_delay="1.0" respawn_max_retries="3"
    cmd="morphwing node mavlink-bridge --url $(var bridge_url) --rate ATTITUDE=$(var imu_rate_hz) --rate SCALED_IMU=$(var imu_rate_hz) --rate HIGHRES_IMU=$(var imu_rate_hz) --ros-args -r __node:=mavlink_bridge"/>

  <executable name="uav_sim" output="screen" on_exit="shutdown"
    cmd="morphwing node uav-sim --url $(var sim_url) --profile $(var profile) --seed $(var seed) --speedup $(var speedup) --exit-after-landing --linger $(var linger_s)"/>
</launch>
