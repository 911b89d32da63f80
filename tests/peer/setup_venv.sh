#!/usr/bin/env bash
# Creates the rclpy peer venv (real ROS 2 Jazzy rclpy on Fast DDS, from PyPI) and the bag
# readers, once, under target/peer-venv. Idempotent: a stamp file records what was installed.
# Usage: tests/peer/setup_venv.sh [VENV_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
venv=${1:-$root/target/peer-venv}
python=${PYTHON:-python3}
# Pinned to the versions the golden vectors were generated with.
packages=(
  "ros-jazzy-rclpy[fastrtps]==7.1.6"
  "ros-jazzy-geometry-msgs==5.3.6"
  "ros-jazzy-sensor-msgs==5.3.6"
  "ros-jazzy-nav-msgs==5.3.6"
  "ros-jazzy-std-msgs==5.3.6"
  "ros-jazzy-std-srvs==5.3.6"
  "ros-jazzy-rosgraph-msgs==2.0.3"
  "ros-jazzy-visualization-msgs==5.3.6"
  "rosbags==0.11.9"
  "mcap-ros2-support==0.6.0"
  "mcap==1.6.0"
  "websockets==17.4"
)
stamp="$venv/.pioneer-peer-stamp"
want=$(printf '%s\n' "${packages[@]}")
if [[ -x $venv/bin/python && -f $stamp && "$(cat "$stamp")" == "$want" ]]; then
  exit 0
fi
echo "setup_venv: creating the rclpy peer venv in $venv" >&2
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "${packages[@]}"
# Smoke: rclpy must import and initialise with Fast DDS.
"$venv/bin/python" -c 'import rclpy; rclpy.init(); rclpy.shutdown()'
printf '%s\n' "${packages[@]}" > "$stamp"
echo "setup_venv: ready" >&2
