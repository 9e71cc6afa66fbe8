#!/usr/bin/env bash
# Entry point of the Glory image: source ROS 2 Jazzy and the workspace, put the mounted camera
# calibration in place, and run one of the commands below (docker/README.md).
#
# The paths are environment variables so that the same script runs outside the image (tests).
set -euo pipefail

ROS_SETUP=${ROS_SETUP:-/opt/ros/jazzy/setup.bash}
WS_INSTALL=${WS_INSTALL:-/ws/install}
PYTHON=${PYTHON:-python3}
GLORY_CAMERA_YAML=${GLORY_CAMERA_YAML:-/config/camera.yaml}
GLORY_CAMERA=${GLORY_CAMERA:-/dev/video0}
GLORY_RADIO_PORT=${GLORY_RADIO_PORT:-/dev/ttyUSB0}
ROS_SECURITY_KEYSTORE=${ROS_SECURITY_KEYSTORE:-/keystore}

usage() {
  cat <<USAGE
usage: docker run [docker options] glory COMMAND [ARGS...]

commands:
  base-station [ARGS]  the real robot's base station: tracker on \$GLORY_CAMERA ($GLORY_CAMERA),
                       planner, radio bridge on \$GLORY_RADIO_PORT ($GLORY_RADIO_PORT)
                       (bringup.py real; ARGS go to bringup.py, e.g. --param planner.strategy:=paper)
  sim [ARGS]           the simulated graph: simulator + rendered camera + tracker + planner
  sim-radio [ARGS]     sim through radio bridge -> pseudo-terminal -> microcontroller emulator
  bringup ARGS         bringup.py with any profile (bringup --list)
  mission ARGS         mission.py: goal X Y | record OUT | play BAG | info BAG | report BAG
  calibrate ARGS       calibrate.py: camera intrinsics and pose (calibrate --help)
  detect ARGS          detect.py: find the ball in images
  help                 this text
anything else is executed as a command (bash, ros2 topic echo /glory/pose, ...).

The calibration file \$GLORY_CAMERA_YAML ($GLORY_CAMERA_YAML), if present, replaces the
default camera.yaml of glory_vision for every node (mount it with -v HOST.yaml:$GLORY_CAMERA_YAML:ro).
DDS security (SROS2) is on by default: ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce,
the keystore \$ROS_SECURITY_KEYSTORE ($ROS_SECURITY_KEYSTORE) made on first use (mount a volume
there to keep it); every node runs in its enclave /glory/<node>, other commands in /glory/tools.
USAGE
}

# ROS setup scripts read unset variables: source them without -u.
set +u
# shellcheck source=/dev/null
source "$ROS_SETUP"
# shellcheck source=/dev/null
if [ -f "$WS_INSTALL/setup.bash" ]; then
  source "$WS_INSTALL/setup.bash"
else  # colcon without colcon-bash writes only setup.sh
  source "$WS_INSTALL/setup.sh"
fi
set -u

share_of() {  # share directory of a package of the workspace
  echo "$WS_INSTALL/$1/share/$1"
}
script_of() {  # installed entry script of a package
  echo "$WS_INSTALL/$1/lib/$1/$2"
}

install_calibration() {
  local target
  target="$(share_of glory_vision)/config/camera.yaml"
  if [ -f "$GLORY_CAMERA_YAML" ]; then
    if ! "$PYTHON" -c 'import sys; from glory_vision.camera import load_camera; load_camera(sys.argv[1])' \
        "$GLORY_CAMERA_YAML"; then
      echo "entrypoint: $GLORY_CAMERA_YAML is not a valid camera calibration (see above)" >&2
      exit 2
    fi
    if [ ! "$GLORY_CAMERA_YAML" -ef "$target" ]; then
      ln -sf "$GLORY_CAMERA_YAML" "$target"
    fi
    echo "entrypoint: camera calibration $GLORY_CAMERA_YAML" >&2
  else
    echo "entrypoint: no $GLORY_CAMERA_YAML mounted; using the default $target" >&2
  fi
}

ensure_keystore() {  # SROS2: the keystore and an enclave for every node (glory_bringup.enclaves)
  if [ "${ROS_SECURITY_ENABLE:-false}" != true ]; then
    echo "entrypoint: warning: DDS security is off (ROS_SECURITY_ENABLE=${ROS_SECURITY_ENABLE:-unset}); anyone who reaches the graph's DDS ports can join it" >&2
    return 0
  fi
  export ROS_SECURITY_KEYSTORE ROS_SECURITY_STRATEGY=${ROS_SECURITY_STRATEGY:-Enforce}
  export ROS_SECURITY_ENCLAVE_OVERRIDE=${ROS_SECURITY_ENCLAVE_OVERRIDE:-/glory/tools}
  local profiles missing enclave
  profiles="$(share_of glory_bringup)/config/profiles.yaml"
  missing=$("$PYTHON" -m glory_bringup.enclaves "$profiles" --missing "$ROS_SECURITY_KEYSTORE")
  if [ -n "$missing" ]; then
    if ! ros2 security --help > /dev/null 2>&1; then
      echo "entrypoint: ROS_SECURITY_ENABLE=true but the keystore $ROS_SECURITY_KEYSTORE lacks enclaves ($(echo $missing)) and \`ros2 security\` (ros-jazzy-sros2) is not installed; give a keystore or -e ROS_SECURITY_ENABLE=false" >&2
      exit 2
    fi
    if [ ! -d "$ROS_SECURITY_KEYSTORE/enclaves" ]; then
      ros2 security create_keystore "$ROS_SECURITY_KEYSTORE" > /dev/null
    fi
    for enclave in $missing; do
      ros2 security create_enclave "$ROS_SECURITY_KEYSTORE" "$enclave" > /dev/null
    done
    missing=$("$PYTHON" -m glory_bringup.enclaves "$profiles" --missing "$ROS_SECURITY_KEYSTORE")
    if [ -n "$missing" ]; then
      echo "entrypoint: could not make the enclaves $(echo $missing) in $ROS_SECURITY_KEYSTORE" >&2
      exit 2
    fi
  fi
  echo "entrypoint: DDS security $ROS_SECURITY_STRATEGY with the keystore $ROS_SECURITY_KEYSTORE" >&2
}

dds_profile() {  # the graph's DDS profile for a command that does not apply it itself (ros2 ...)
  local exports
  exports=$("$PYTHON" -c 'import os, shlex
from glory_common.dds import ENV, RANGE_ENV, apply_dds_profile
env = dict(os.environ)
apply_dds_profile(env)
print(" ".join(f"export {k}={shlex.quote(env[k])}" for k in (ENV, RANGE_ENV) if k in env))')
  eval "$exports"
  unset ROS_LOCALHOST_ONLY
}

bringup() {
  exec "$PYTHON" "$(script_of glory_bringup bringup.py)" \
    --profiles "$(share_of glory_bringup)/config/profiles.yaml" "$@"
}

cmd=${1:-help}
[ $# -gt 0 ] && shift
case "$cmd" in
  help | -h | --help | calibrate) ;;  # calibrate may be about to write a new file
  *) install_calibration ;;
esac
case "$cmd" in
  help | -h | --help | calibrate | detect) ;;  # no DDS
  *) ensure_keystore ;;
esac
case "$cmd" in
  base-station)
    for dev in "$GLORY_CAMERA" "$GLORY_RADIO_PORT"; do
      if [[ "$dev" == /dev/* && ! -e "$dev" ]]; then
        echo "entrypoint: warning: $dev does not exist in the container; pass it with --device $dev" >&2
      fi
    done
    bringup real --set "camera=$GLORY_CAMERA" --set "port=$GLORY_RADIO_PORT" "$@"
    ;;
  sim | sim-radio)
    bringup "$cmd" "$@"
    ;;
  bringup)
    bringup "$@"
    ;;
  mission)
    exec "$PYTHON" "$(script_of glory_bringup mission.py)" "$@"
    ;;
  calibrate)
    exec "$PYTHON" "$(script_of glory_vision calibrate.py)" "$@"
    ;;
  detect)
    exec "$PYTHON" "$(script_of glory_vision detect.py)" "$@"
    ;;
  help | -h | --help)
    usage
    ;;
  *)
    dds_profile  # loopback only, as the graph (docs/real_robot.md section 7)
    exec "$cmd" "$@"
    ;;
esac
