#!/usr/bin/env bash
# Creates (and caches) what the morphwing test suite needs: the ROS 2 Jazzy venv from the PyPI
# wheels (tests/requirements.txt) and the colcon build of morphwing_msgs. Called by
# tests/setup-env.sh; see there.
set -eo pipefail

_mw_repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_mw_cache="${MORPHWING_CACHE:-$HOME/.cache/morphwing}"
_mw_venv="$_mw_cache/venv-jazzy"
_mw_req="$_mw_repo/tests/requirements.txt"
_mw_stamp="$_mw_venv/.requirements.sha256"
mkdir -p "$_mw_cache"
# One preparation at a time (parallel test runs share the cache).
exec 9>"$_mw_cache/.prepare.lock"
flock 9

_mw_hash() { sha256sum "$@" | sha256sum | cut -d' ' -f1; }

_mw_want="$(_mw_hash "$_mw_req")"
if [ ! -x "$_mw_venv/bin/python" ] || [ "$(cat "$_mw_stamp" 2>/dev/null)" != "$_mw_want" ]; then
  echo "morphwing: creating the ROS 2 Jazzy venv in $_mw_venv (PyPI wheels)" >&2
  rm -rf "$_mw_venv"
  python3 -m venv "$_mw_venv"
  if ! "$_mw_venv/bin/pip" install --quiet -r "$_mw_req"; then
    echo "morphwing: ERROR: could not install the Python test dependencies from PyPI" >&2
    echo "  (tests/requirements.txt: ROS 2 Jazzy wheels, colcon, pymavlink, mcap, rosbags)." >&2
    echo "  This machine needs network access to https://pypi.org; the interop tests cannot run without it." >&2
    rm -rf "$_mw_venv"
    exit 1
  fi
  # The wheels' CMake exports name their build prefix /opt/python/cp311-cp311; point them at this
  # interpreter's include directory and this venv's site-packages (see
  # ../shared/reference/ros2-interop.md), so that colcon can build interface packages.
  "$_mw_venv/bin/python" - "$_mw_venv" <<'PY'
import pathlib, sys, sysconfig
venv = pathlib.Path(sys.argv[1])
inc = sysconfig.get_paths()["include"]
site = next(venv.glob("lib/python3*/site-packages"))
n = 0
for f in venv.glob("share/**/*.cmake"):
    t = f.read_text(errors="surrogateescape")
    if "/opt/python/cp311-cp311" not in t:
        continue
    t = t.replace("/opt/python/cp311-cp311/include/python3.11", inc)
    t = t.replace("/opt/python/cp311-cp311/lib/python3.11/site-packages", str(site))
    f.write_text(t, errors="surrogateescape")
    n += 1
print(f"morphwing: rewrote the build prefix in {n} CMake files", file=sys.stderr)
PY
  echo "$_mw_want" > "$_mw_stamp"
fi

# Build morphwing_msgs with colcon (about 10 s), again whenever msgs/ changes.
_mw_ws="$_mw_cache/msgs_ws"
_mw_msgs_want="$(_mw_hash "$_mw_stamp" "$_mw_repo"/msgs/package.xml "$_mw_repo"/msgs/CMakeLists.txt "$_mw_repo"/msgs/msg/*.msg "$_mw_repo"/msgs/srv/*.srv)"
if [ "$(cat "$_mw_ws/.msgs.sha256" 2>/dev/null)" != "$_mw_msgs_want" ]; then
  echo "morphwing: building morphwing_msgs with colcon in $_mw_ws" >&2
  rm -rf "$_mw_ws"
  mkdir -p "$_mw_ws/src"
  # colcon needs the package in a workspace of its own: copy only the ROS package files.
  mkdir -p "$_mw_ws/src/morphwing_msgs"
  cp -r "$_mw_repo/msgs/package.xml" "$_mw_repo/msgs/CMakeLists.txt" "$_mw_repo/msgs/msg" "$_mw_repo/msgs/srv" "$_mw_ws/src/morphwing_msgs/"
  if ! (cd "$_mw_ws" && \
        PATH="$_mw_venv/bin:$PATH" AMENT_PREFIX_PATH="$_mw_venv" CMAKE_PREFIX_PATH="$_mw_venv" \
        "$_mw_venv/bin/colcon" build --event-handlers console_cohesion- --cmake-args \
          -DPython3_EXECUTABLE="$_mw_venv/bin/python" -DBUILD_TESTING=OFF > "$_mw_ws/build.log" 2>&1); then
    echo "morphwing: ERROR: colcon build of msgs/ failed; last lines of $_mw_ws/build.log:" >&2
    tail -n 40 "$_mw_ws/build.log" >&2
    exit 1
  fi
  echo "$_mw_msgs_want" > "$_mw_ws/.msgs.sha256"
fi


# tmux, for the monitor's screen tests (Debian package; installed when missing and we may).
if ! command -v tmux >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "morphwing: installing tmux (Debian package) for the monitor's screen tests" >&2
    (apt-get install -y -qq tmux >/dev/null 2>&1 || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq tmux >/dev/null 2>&1; }) \
      || echo "morphwing: WARNING: could not install tmux; the monitor's screen tests will fail" >&2
  else
    echo "morphwing: WARNING: tmux is missing (Debian package tmux); the monitor's screen tests will fail" >&2
  fi
fi
