# Defaults of scripts/mission.py (not a ROS params file). See docs/missions.md.
record:
  storage: mcap          # mcap | sqlite3
  compression: zstd      # zstd (lossless MCAP chunk compression, ~6 ms per frame) | none
  # Camera frames (sensor_msgs/Image, 1.44 MB each at 800x600 bgr8, 30 Hz = 43 MB/s):
  #   jpeg = sensor_msgs/CompressedImage on <topic>/compressed (4:4:4 chroma, jpeg_quality),
  #          decoded back to an Image by `mission.py play` (lossy; ~66 kB per frame at 90)
  #   raw  = the serialized Image byte for byte (bit-exact replay; ~0.37 MB per frame with zstd)
  #   png  = lossless CompressedImage (~0.4 MB, 20-40 ms of CPU per frame)
  #   skip = no frames.
  # Default jpeg 90 every 2nd frame, chosen from bench/bench_bag_images.py on a Sec. 6.2
  # mission (docs/missions.md): ~1.1 MB/s at the camera's 30 Hz, tracked centre on the
  # replayed JPEG frames within 0.70 mm of the centre on the raw frames.
  images: jpeg
  jpeg_quality: 90       # 1..100 for images: jpeg
  image_every: 2         # keep every Nth frame (2: 15 Hz of the 30 Hz camera)
  png_level: 1           # zlib level 0..9 for images: png
  max_pending_images: 32 # writer behind by this many frames: drop frames (counted), never others
  # Mission topics: type and the QoS to subscribe with before any publisher exists (so that
  # a goal published right after the recorder starts is not lost to discovery). When the
  # publishers appear, the subscription adapts to what they offer (like ros2 bag record).
  topics:
    /goal_pose: [geometry_msgs/msg/PoseStamped, reliable]
    /glory/pose: [geometry_msgs/msg/PoseStamped, reliable]
    /glory/sim/odom: [nav_msgs/msg/Odometry, reliable]
    /glory/weights: [glory_msgs/msg/WeightState, reliable]
    /glory/motor_cmd: [glory_msgs/msg/MotorCommand, reliable]
    /glory/mcu/applied: [glory_msgs/msg/MotorCommand, reliable]
    /glory/planner/status: [glory_msgs/msg/PlannerStatus, reliable]
    /glory/tracker/status: [glory_msgs/msg/TrackerStatus, reliable]
    /camera/image_raw: [sensor_msgs/msg/Image, sensor]
    /camera/camera_info: [sensor_msgs/msg/CameraInfo, sensor]
    /glory/tracker/overlay: [sensor_msgs/msg/Image, sensor]   # only when publish_overlay
    /diagnostics: [diagnostic_msgs/msg/DiagnosticArray, reliable]
