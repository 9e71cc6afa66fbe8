#!/usr/bin/env bash
# Run the workspace's ROS-free tests with the Python library versions of the image's
# distribution (Ubuntu 24.04 "noble", which ros:jazzy-ros-base is built on), installed from
# PyPI into a throwaway venv: the apt packages python3-numpy, python3-opencv, python3-yaml,
# python3-matplotlib, python3-serial are older than requirements.txt's pins, and code that
# only runs with the newer ones breaks in the container.
#
#   docker/check_distro_versions.sh [PYTEST_ARGS...]     (default: glory_ws/src, not slow)
#
# Tests that need ROS (rclpy, messages, the multi-process harness) cannot be collected in
# that venv and are reported as not run; any test that FAILS is an incompatibility.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
python=${PYTHON:-python3.11}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Ubuntu 24.04 versions (packages.ubuntu.com, noble / noble-updates) and PyPI equivalents.
distro_pins=(
  'numpy==1.26.4'                      # python3-numpy 1:1.26.4
  'numba==0.59.0'                      # python3-numba 0.59.0
  'opencv-python-headless==4.6.0.66'   # python3-opencv 4.6.0
  'PyYAML==6.0.1'                      # python3-yaml 6.0.1
  'matplotlib==3.6.3'                  # python3-matplotlib 3.6.3
  'pyserial==3.5'                      # python3-serial 3.5
)
# What the image installs with pip (docker/Dockerfile), and the test tools, from requirements.
mapfile -t extra < <(grep -E '^(rosbags|cobs|crc|mcap|pytest|pytest-timeout|hypothesis)==' \
  "$root/requirements.txt")
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet --disable-pip-version-check --no-warn-script-location "${distro_pins[@]}" "${extra[@]}"
pkgs=$(find "$root/glory_ws/src" -mindepth 1 -maxdepth 1 -type d -name 'glory_*' | paste -sd:)
args=("$@")
[ ${#args[@]} -gt 0 ] || args=(-m 'not slow' "$root/glory_ws/src")

set +e
PYTHONPATH="$pkgs" "$work/venv/bin/python" -m pytest -q -rfE --noconftest -p no:cacheprovider \
  --rootdir "$root" -c /dev/null --continue-on-collection-errors "${args[@]}" > "$work/out.txt" 2>&1
set -e
failed=$(grep -E '^FAILED ' "$work/out.txt" || true)
not_run=$(grep -cE '^ERROR ' "$work/out.txt" || true)
tail -1 "$work/out.txt"
echo "check-distro: $not_run test files/tests not run here (they need ROS)"
if [ -n "$failed" ]; then
  grep -E '^E  .*(Error|error)' "$work/out.txt" | sort | uniq -c | sort -rn | head -10
  echo "$failed"
  echo 'check-distro: tests fail with the distribution versions of numpy/OpenCV/...' >&2
  exit 1
fi
echo 'check-distro: no failure with the distribution versions'
