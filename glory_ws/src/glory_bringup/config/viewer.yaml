# Default parameters of the Foxglove viewer node (ROS 2 params-file format); the table is
# glory_bringup/view/viewer_node.py PARAMS (test_config.py checks that they agree).
/**/glory_viewer:
  ros__parameters:
    host: 127.0.0.1          # loopback only; another address is an explicit, logged choice
    port: 8765
    jpeg_quality: 80
    image_rate: 15.0         # Hz, camera frames sent at most
    scene_rate: 10.0         # Hz
    overlay: false
    message_backlog: 64      # messages per client before the oldest is dropped
    remote_control: false    # goal publishing and stop from a non-loopback host
    stop_answer_wait: 30.0   # s, a client's stop call waits this long (planner: 8 s, at rest)
    diagnostics_period: 1.0  # s
    shell_radius: 0.29       # m, paper Table 1 (glory_sim robot parameters)
    spoke_length: 0.21       # m, centre to the end of the weight travel (travel_max)
    stripe_points: 72
    path_min_step: 0.005     # m
    path_max_points: 5000
    stripe_width: 0.03       # m
    camera_file: ''          # '' = glory_vision/config/camera.yaml
    draw_arena: true
    arena_robots: []         # an arena's robots ([robot1, robot2]); [] = one robot
    arena_balls_file: ''     # '' = glory_vision/config/arena_balls.yaml (the stripe colours)
