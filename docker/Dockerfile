# Glory base station / simulator image: ROS 2 Jazzy (Ubuntu 24.04) from the official image,
# the workspace's dependencies from the distribution's packages, glory_ws built with colcon.
#
#   docker build -f docker/Dockerfile -t glory .          (from the repository root)
#   docker run --rm -it --network host --ipc host glory sim
#
# See docker/README.md for the base-station run line (camera, radio, calibration file).
# docker/test_docker_deps.py checks that the package lists below cover every
# dependency declared in glory_ws/src/*/package.xml, and that the pip pins match
# requirements.txt.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1

# ROS packages (package.xml keys, rosdep-mapped) and system Python packages. Distribution
# packages follow the ROS snapshot of the base image, so they are not pinned one by one.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        ros-jazzy-ament-cmake \
        ros-jazzy-rosidl-default-generators \
        ros-jazzy-rosidl-default-runtime \
        ros-jazzy-rclpy \
        ros-jazzy-std-msgs \
        ros-jazzy-std-srvs \
        ros-jazzy-test-msgs \
        ros-jazzy-geometry-msgs \
        ros-jazzy-nav-msgs \
        ros-jazzy-action-msgs \
        ros-jazzy-sensor-msgs \
        ros-jazzy-visualization-msgs \
        ros-jazzy-rosgraph-msgs \
        ros-jazzy-diagnostic-msgs \
        ros-jazzy-rcl-interfaces \
        ros-jazzy-builtin-interfaces \
        ros-jazzy-ament-index-python \
        ros-jazzy-sros2 \
        python3-numpy \
        python3-numba \
        python3-opencv \
        python3-serial \
        python3-yaml \
        python3-matplotlib \
        python3-pytest \
        python3-hypothesis \
        python3-apsw \
        python3-lz4 \
        python3-ruamel.yaml \
        python3-zstandard \
        python3-pip \
        python3-setuptools \
        socat \
        v4l-utils \
    && rm -rf /var/lib/apt/lists/*

# Python libraries that Ubuntu 24.04 does not package, pinned as in requirements.txt (their
# other dependencies come from apt above; backports.zstd is rosbags' on Python < 3.14).
# --break-system-packages: PEP 668 guards the system interpreter; the image is single-purpose.
RUN python3 -m pip install --no-cache-dir --break-system-packages \
        rosbags==0.11.9 \
        backports.zstd==1.8.1 \
        cobs==1.2.2 \
        crc==8.0.0 \
        mcap==1.6.0 \
        foxglove-sdk==0.30.3 \
        av==18.1.1 \
        numba==0.68.1 \
        llvmlite==0.50.0

WORKDIR /ws
COPY glory_ws/src /ws/src

# Cross-check against rosdep's own database, then build and drop the build tree.
RUN rosdep update --rosdistro jazzy \
    && rosdep check --from-paths src --ignore-src --rosdistro jazzy \
    && . /opt/ros/jazzy/setup.bash \
    && colcon build --base-paths src --build-base /tmp/build --install-base /ws/install \
        --cmake-args -DBUILD_TESTING=OFF \
    && rm -rf /tmp/build /ws/log

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod 0755 /entrypoint.sh

# The calibration file is mounted here (docker/README.md); the entrypoint puts it in place.
# The SROS2 keystore lives in /keystore (a volume: made on first use, kept across runs); DDS
# security is enforced unless the run says ROS_SECURITY_ENABLE=false (docker/README.md).
VOLUME ["/config", "/keystore"]
ENV GLORY_CAMERA_YAML=/config/camera.yaml \
    GLORY_CAMERA=/dev/video0 \
    GLORY_RADIO_PORT=/dev/ttyUSB0 \
    ROS_SECURITY_KEYSTORE=/keystore \
    ROS_SECURITY_ENABLE=true \
    ROS_SECURITY_STRATEGY=Enforce

ENTRYPOINT ["/entrypoint.sh"]
CMD ["--help"]
