# Default parameters of the simulator node (ROS 2 params-file format). The table, with each
# parameter's range, is glory_sim/sim_node.py PARAMS (`sim_node.py --help` prints it);
# test/test_config.py keeps this file and the table in agreement.
/**/glory_sim:
  ros__parameters:
    robot_file: ''            # '' = glory_sim/config/robot.yaml (Table 1)
    scenario_file: ''         # a scenario YAML overrides the initial state and disturbances
    camera_file: ''           # '' = glory_vision/config/camera.yaml
    ball_file: ''             # '' = glory_vision/config/ball.yaml
    model_level: static       # static (Eq. 2) or complete (Eq. 1)
    dt: 0.01                  # s, as in the paper (Sec. 6)
    camera_rate: 30.0         # Hz; 0 = no images
    lockstep: false           # true: advance as fast as the consumers allow
    consumer_timeout: 2.0     # s
    real_time_factor: 1.0
    motor_topic: glory/motor_cmd
    commander: ''             # the node whose commands are executed ('' = the first matched)
    initial_position: [0.0, 0.0]
    initial_orientation: paper_6_1
    initial_weights: [0.0, 0.0, 0.0, 0.0]   # m; all 0 = every weight mid-travel
    seed: 0
    com_offset: [0.0, 0.0, 0.0]
    floor_max_slope: 0.0      # rad, bound of the seeded floor field
    floor_slope: [0.0, 0.0]   # constant floor gradient dh/dx, dh/dy (mission.py fit)
    missed_step_prob: 0.0
    camera_latency: 0.0       # s: frames published and stamped this long after capture
    image_noise: 0.0
    image_blur: 0
    duration: 0.0
    weights_rate: 100.0
    command_queue: 100        # commands held for later steps; beyond, the oldest is dropped
    command_max_age: 0.05     # s; a command stamped this long before its step is dropped
    startup_delay: 0.5        # s, lockstep: readers' moment to match before the first frame
    image_reliability: best_effort   # reliable: no frame lost in lockstep (tracker must subscribe reliable)
    expect_tracker: false     # lockstep: wait for a tracker (image reader + status writer) first
    expect_planner: false     # lockstep: wait for a motor command publisher first
    startup_timeout: 60.0     # s
    watchdog_timeout: 0.3     # s without commands (after some): run the stop sequence, then hold
    stop_max_age: 1.0         # s; an older stop sequence does not run (the robot holds)
    stop_sequence_topic: glory/stop_sequence   # '' = none (radio path: the MCU runs it)
