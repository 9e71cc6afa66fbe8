# Glory planner node defaults (docs/planner.md); generated from planner_node.PARAMS,
# test_config.py checks they agree. Load with --params-file.
/**/glory_planner:
  ros__parameters:
    strategy: closed_loop                # 'closed_loop' (default) or 'paper' (Sec. 5, open loop)
    step_rate: 100.0                     # stepper step rate: one MotorCommand per step period [ste
    frame_id: map                        # the only frame goals and poses may be given in
    accept_empty_frame: true             # take a /goal_pose with an empty frame_id as being in 'ma
    arena: [0.0]                         # ball-centre area: [x_min, x_max, y_min, y_max] or a conv
    arena_margin: 0.05                   # margin inside the camera-derived arena [m]
    camera_calibration: ''               # camera YAML for the default arena; '' = glory_vision's c
    moving_goal_window: 0.5              # /goal_pose messages closer than this in time form a movi
    pose_timeout: 0.15                   # camera loss: no usable /glory/pose for this long (silent
    min_pose_confidence: 0.35            # a /glory/pose whose TrackerStatus confidence is below th
    dead_reckoning_time: 5.0             # after the camera loss the closed loop brakes the ball to
    loss_brake_decel: 0.5                # camera-loss brake: bound of the braking acceleration (ha
    loss_brake_com_max: 0.012            # camera-loss brake: bound of the horizontal COM offset [m
    loss_brake_com_z: -0.009             # camera-loss brake: vertical COM target (below the centre
    travel_margin: 20                    # steps kept free at each end of the weights' travel
    goal_tolerance: 0.01                 # REACHED inside this distance of the goal [m]
    reached_speed: 0.01                  # REACHED only below this speed [m/s]
    friction: -1.0                       # rolling resistance the planner assumes (< 0: the robot p
    initial_orientation: paper_6_1       # orientation preset at start (glory_sim presets)
    initial_quat: [0.0]                  # initial orientation (w, x, y, z) body->map; [0] = use th
    initial_steps: [0]                   # initial weight steps (4 ints); [0] = middle of the trave
    pos_noise: 0.002                     # std of a tracked position [m]
    orientation_min_confidence: 0.5      # use the stripe orientation above this confidence
    bias_prior: 0.004                    # prior std of each body COM-bias component [m]
    bias_prior_mean: [0.0, 0.0, 0.0]     # prior mean of the body COM bias: where the estimate starts [m]
    friction_prior_rel: 0.5              # prior std of the rolling resistance relative to the nominal
    floor_slope_prior: [0.0, 0.0]        # floor gradient (dh/dx, dh/dy) where the floor estimate starts
    cruise_fraction: 0.95                # closed loop: cruise speed / sustainable top speed
    adaptive_cruise: true                # closed loop: cruise from the estimated rolling resistanc
    brake_decel: 0.07                    # closed loop: planned deceleration [m/s^2]
    moment_fraction: 0.3                 # paper: fraction of the maximum moment used to accelerate
    optimum_speed: 0.15                  # paper: cruise speed ("optimum velocity") [m/s]
    corner_deviation: 0.05               # path: largest distance of a rounded corner from the path
    lateral_accel_max: 0.05              # path: bound of the centripetal acceleration [m/s^2]
    max_waypoints: 1000                  # waypoints accepted in one goal
    max_path_points: 20000               # poses accepted in one path
    stop_sequence_period: 0.2            # refresh period of the stop sequence on glory/stop_seq
    stop_lead_time: 0.3                  # the robot starts the stop sequence this long after th
    stop_cruise_time: 0.1                # the prediction assumes the planner lives on this long
    stop_candidates: 6                   # candidate run structures simulated per refresh (the c
    stop_com_depth: 0.006                # at the end the COM is this far straight below the cen
    stop_friction_margin: 0.2            # candidates are also simulated with this fraction less, more
    stop_refine_rounds: 2                # rounds of local search on the chosen sequence (each: on
    stop_settle_time: 1.0                # each candidate is simulated this long after its last
    robot_params: ''                     # robot YAML (glory_sim format); '' = glory_sim's config/r
    status_rate: 10.0                    # rate of /glory/planner/status [Hz]
    diagnostics_period: 1.0              # period of /diagnostics [s]
    sink_timeout: 1.0                    # no subscriber on glory/motor_cmd for this long: HOLDING,
    bridge_diagnostics_name: 'glory_radio: radio_bridge' # the radio bridge's /diagnostics status (
    bridge_diagnostics_timeout: 3.0      # the bridge status older than this (once seen) is stale [
    stop_answer_timeout: 8.0             # ~/stop fails if the ball is not at rest by then [s, node clock]
    stop_rest_time: 0.5                  # ~/stop: at rest after this long below reached_speed [s]
    # several robots in one arena (docs/planner.md "The planner node in an arena")
    arena_robots: []                     # several robots in one arena: the robots' names (robot1 .
    contact_gap: 0.02                    # arena: gap kept between two shells (centres at least 2R
    tracking_margin: 0.07                # arena: bound of |true - reserved| centre while a robot f
    self_deviation: 0.055                # arena: a robot farther than this from its own reservatio
    stop_margin: 0.03                    # arena: lateral spread of a stop and drift after rest [m]
    stop_reaction: 0.5                   # arena: rolled at the reserved speed before any stop brak
    stop_decel: 0.07                     # arena: deceleration every stop of the robot reaches at l
    catch_up_speed: 0.03                 # arena: a follower may roll this much faster than its res
    follow_gain: 1.5                     # arena: speed per metre behind the reservation [1/s]
    follow_lead: 0.3                     # arena: the reserved speed is asked this early (the loop
    schedule_speed_max: 0.16             # arena: the fastest a reservation rolls [m/s]
    schedule_fraction: 0.85              # arena: a reservation rolls at most this share of the cru
    schedule_accel: 0.05                 # arena: acceleration and deceleration of a reservation [m
    plan_period: 0.2                     # arena: time grid of the planning check [s]
    verify_period: 0.05                  # arena: time grid of the check of a finished plan [s]
    start_delay_step: 0.4                # arena: start delays tried in steps of (rounded to a whol
    max_start_delay: 40.0                # arena: longest start delay tried [s]
    detour_offsets: [0.5, 0.9, 1.3]      # arena: lateral offsets of the detours tried, each side o
    speed_scales: [1.0, 0.6]             # arena: reservation speeds tried, as shares of the fastes
    commit_delay: 0.6                    # arena: a new reservation moves this long after it is pub
    batch_window: 0.3                    # arena: goals announced this close in time are planned to
    publish_period: 0.1                  # arena: period of the reservation messages [s]
    peer_timeout: 0.4                    # arena: a peer silent this long is failed: an obstacle br
    pending_timeout: 3.0                 # arena: a peer waiting for its plan (PENDING: at rest) ma
    rest_speed: 0.01                     # arena: a ball slower than this for rest_time is at rest
    rest_time: 1.0                       # arena: see rest_speed [s]
    retry_period: 1.0                    # arena: a delayed goal is planned again this often [s]
    delay_timeout: 30.0                  # arena: a goal still without a contact-free route after t
