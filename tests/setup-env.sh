#!/usr/bin/env bash
# Prepares everything the morphwing test suite needs, and caches it between runs:
#   - a Python venv with ROS 2 Jazzy from the PyPI wheels (rclpy on Fast DDS), colcon, pymavlink,
#     mcap + mcap-ros2-support and rosbags (tests/requirements.txt);
#   - the morphwing_msgs interface package built with colcon against that venv.
# Source it (". tests/setup-env.sh") to get the environment; running it only prepares the cache.
# Cache location: $MORPHWING_CACHE (default ~/.cache/morphwing). A changed requirements file or
# msgs/ rebuilds what depends on it.
_mw_repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_mw_cache="${MORPHWING_CACHE:-$HOME/.cache/morphwing}"
_mw_venv="$_mw_cache/venv-jazzy"
_mw_ws="$_mw_cache/msgs_ws"
if bash "$_mw_repo/tests/prepare-env.sh"; then
  # The environment the tests run in.
  export MORPHWING_VENV="$_mw_venv"
  export MORPHWING_MSGS_INSTALL="$_mw_ws/install"
  export PATH="$_mw_venv/bin:$PATH"
  export AMENT_PREFIX_PATH="$_mw_ws/install/morphwing_msgs:$_mw_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_mw_ws/install/morphwing_msgs:$_mw_venv"
  _mw_pysite="$(echo "$_mw_ws"/install/morphwing_msgs/lib/python3*/site-packages)"
  export PYTHONPATH="$_mw_pysite${PYTHONPATH:+:$PYTHONPATH}"
  export LD_LIBRARY_PATH="$_mw_ws/install/morphwing_msgs/lib:$_mw_venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
else
  echo "morphwing: the test environment could not be prepared (see above)" >&2
  false
fi
