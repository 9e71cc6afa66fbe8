# Default parameters of the markers node (ROS 2 params-file format); the table is
# glory_bringup/view/markers_node.py PARAMS (test_config.py checks that they agree).
/**/glory_markers:
  ros__parameters:
    frame_id: map
    rate: 10.0              # Hz
    shell_radius: 0.29      # m, paper Table 1 (glory_sim robot parameters)
    spoke_length: 0.21      # m, centre to the end of the weight travel (travel_max)
    stripe_points: 72
    path_min_step: 0.005    # m
    path_max_points: 5000
    stripe_width: 0.03      # m, shared ball convention
    camera_file: ''         # '' = glory_vision/config/camera.yaml
    draw_arena: true
