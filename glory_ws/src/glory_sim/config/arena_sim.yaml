# Default parameters of the arena simulator node (ROS 2 params-file format; issue 26). The
# table, with each parameter's range, is glory_sim/arena_sim_node.py PARAMS
# (`arena_sim_node.py --help` prints it); test/test_config.py keeps this file and the table in
# agreement. The robots' starts and robot files are the arena file's (config/arena.yaml, not
# a params file).
/**/glory_arena_sim:
  ros__parameters:
    arena_robots: [robot1, robot2, robot3]   # namespaces /robotK; 1..4 of robot1 .. robot9
    arena_file: ''            # '' = glory_sim/config/arena.yaml
    arena_balls_file: ''      # '' = glory_vision/config/arena_balls.yaml
    camera_file: ''           # '' = glory_vision/config/camera.yaml
    model_level: static       # static (Eq. 2) or complete (Eq. 1)
    dt: 0.01                  # s
    camera_rate: 30.0         # Hz; 0 = no images
    real_time_factor: 1.0
    lockstep: false           # true: the simulator is the clock (profile arena-lockstep)
    consumer_timeout: 5.0     # s, lockstep: longest wait for the statuses, for the commands
    startup_delay: 0.5        # s, lockstep: readers' moment to match before the first frame
    expect_tracker: false     # lockstep: wait for the tracker (every robot's status) first
    expect_planner: false     # lockstep: wait for every robot's command publisher first
    startup_timeout: 120.0    # s
    seed: 0                   # robot k is seeded seed + k - 1
    floor_max_slope: 0.0      # rad
    missed_step_prob: 0.0     # a robot file's glory_sim block sets its robot's own
    image_noise: 0.0
    image_blur: 0
    duration: 0.0             # s; 0 = never stop
    weights_rate: 100.0       # Hz
    command_queue: 100        # per robot
    command_max_age: 0.05     # s
    watchdog_timeout: 0.3     # s without commands (after some): the stop sequence, then hold
    stop_max_age: 1.0         # s
    motor_topic: glory/motor_cmd              # in each robot's namespace
    commander: glory_planner                  # /robotK/glory_planner
    stop_sequence_topic: glory/stop_sequence  # '' = none
    image_reliability: best_effort
