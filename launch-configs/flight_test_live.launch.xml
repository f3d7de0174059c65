<?xml version="1.0"?>
<!--
  The twin of flight_test_live.yaml for a full ROS 2 Jazzy install:
    ros2 launch launch-configs/flight_test_live.launch.xml [gcs_url:=udpout:192.168.1.20:14550]
  with `morphwing` on PATH. Same processes, same arguments (checked by
  tests/launch/test_xml_twins.py). ros2 launch starts them at once and stops them at once (see
  launch-configs/README.md); MAVLink signing: add the signing key option to the bridge's cmd.
-->
<launch>
  <arg name="bridge_url" default="udpin:0.0.0.0:14550" description="The vehicle link (the vehicle side sends to UDP 14550)."/>
  <arg name="gcs_url" default="udpout:127.0.0.1:14551" description="Ground-station forward (QGroundControl or MAVProxy on UDP 14551)."/>
  <arg name="target_system" default="1" description="MAVLink system id of the vehicle."/>
  <arg name="units" default="5" description="Units of the morphing segment (paper Fig. 5)."/>
  <arg name="model" default="coupled" description="Wing deployment model (paper-chain, nonlinear, coupled)."/>
  <arg name="bags_dir" default="bags" description="Directory the bag is written under."/>
  <arg name="stamp" default="$(eval 'time.strftime(&quot;%Y_%m_%d-%H_%M_%S&quot;)' time)" description="Time stamp in the bag's name (local time, as rosbag2)."/>
  <arg name="bag" default="$(var bags_dir)/flight_test_live_$(var stamp)" description="The bag directory (the report goes to bag/report)."/>

  <executable name="recorder" output="screen" on_exit="shutdown" sigterm_timeout="60.0" sigkill_timeout="5.0"
    cmd="morphwing node recorder -o $(var bag) --ros-args -r __node:=recorder"/>

  <executable name="wing_deploy_sim" output="screen"
    cmd="morphwing node wing-deploy-sim --units $(var units) --model $(var model) --ros-args -r __node:=wing_deploy_sim"/>

  <executable name="mavlink_bridge" output="screen" respawn="true" respawn_delay="1.0" respawn_max_retries="5"
    cmd="morphwing node mavlink-bridge --url $(var bridge_url) --gcs $(var gcs_url) --target-system $(var target_system) --ros-args -r __node:=mavlink_bridge"/>
</launch>
