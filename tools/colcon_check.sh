#!/usr/bin/env bash
# Build every package of glory_ws with colcon (from PyPI) into a throwaway install space.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv"
export PATH="$venv/bin:$PATH"
cd "$work"
if ! colcon --log-base "$work/log" build --base-paths "$root/glory_ws/src" \
    --build-base "$work/build" --install-base "$work/install" \
    --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$venv/bin/python" \
    > "$work/colcon.out" 2>&1; then
  tail -40 "$work/colcon.out"
  echo 'colcon-check: colcon build of glory_ws failed' >&2
  exit 1
fi
n=$(ls "$work/install" | grep -c '^glory_' || true)
for p in glory_msgs glory_common glory_vision glory_sim glory_planner glory_radio glory_bag glory_bringup glory_cli; do
  test -f "$work/install/$p/share/$p/package.xml" || { echo "colcon-check: $p not installed" >&2; exit 1; }
done
# glory_cli must never install a `ros2` (ros2cli owns it on a real install).
if find "$work/install" -name ros2 -type f | grep -q .; then
  echo 'colcon-check: a ros2 executable was installed; ros2cli owns that name' >&2; exit 1
fi
echo "colcon-check: $n packages built and installed with colcon"
# The docker image's entry point against this real install tree (docker/check_install.sh).
bash "$root/docker/check_install.sh" "$work/install"
