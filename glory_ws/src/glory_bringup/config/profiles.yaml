# Graph profiles for scripts/bringup.py (data only; see glory_bringup/profiles.py).
#
# Per node: name (log prefix, target of --param NAME.key:=value), package + script (the entry
# script in <package>/scripts/), params_files ("auto" = every ROS params file in the package's
# config/, or a list relative to it), params (extra -p overrides), args (plain arguments),
# ros_args (false for a plain script), on_exit (fail | shutdown | ignore), respawn (true:
# restart it when it dies) with respawn_delay [s], respawn_backoff, respawn_max_delay [s] and
# respawn_limit (restarts in a row), respawn_reset [s] (a run this long counts as healthy) and
# respawn_standby (keep a spare process with its imports done; default true) (profiles.py).
# enabled: on | off, usually a variable (the viewer: enabled: '${viewer}', --set viewer=on).
# Placeholders: ${ns} (the --ns namespace), ${<pair>.<end>} (a linked pty pair's device paths),
# and the profile's variables (set with --set NAME=VALUE).
# node: the ROS node's name (bringup.py refuses to start a graph whose node names are on the
# domain already: one graph per robot); scheduling: one of scheduling_classes (below; default
# normal: the runner's own).
# Simulated profiles: every node but the simulator runs on the simulator's /clock
# (use_sim_time: true); its stamps are simulated time (docs/topics.md, "Time").
# commander: the one node whose motor commands the simulator / the radio bridge execute.

# Scheduling classes (glory_bringup/scheduling.py): nice is an increment to the runner's own
# niceness (a negative one needs root or CAP_SYS_NICE); policy rr or fifo with a priority is a
# real-time policy, applied where the system permits it (each node logs what it got and what
# was refused; GLORY_SCHED_REALTIME=0 turns the real-time policies off). The control path
# (simulator or radio bridge and microcontroller emulator, planner, tracker) comes before the
# viewer, the markers and the bag player or recorder; inside it the planner's 100 Hz step comes
# first (it preempts a frame being rendered or tracked), then the robot side, then the tracker.
scheduling_classes:
  command: {nice: -5, policy: rr, priority: 30}   # the planner
  robot: {nice: -5, policy: rr, priority: 25}     # simulator, radio bridge, MCU emulator
  vision: {nice: -5, policy: rr, priority: 20}    # tracker
  display: {nice: 10}                             # viewer, markers, bag player

profiles:
  sim:
    description: simulator (physics + rendered camera) + tracker + planner + markers, closed loop
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for simulator and planner (mission.py fit --out)
    nodes:
      - name: sim
        package: glory_sim
        script: sim_node.py
        node: glory_sim
        scheduling: robot
        params: {robot_file: '${robot_file}', commander: glory_planner}
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
        params: {use_sim_time: true}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        params: {robot_params: '${robot_file}', use_sim_time: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        params: {use_sim_time: true}
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  sim-lockstep:
    description: >-
      sim in lockstep: the simulator advances only when the tracker has processed each frame
      (reliable images) and the planner has sent each step's command; independent of CPU load
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for simulator and planner (mission.py fit --out)
    nodes:
      - name: sim
        package: glory_sim
        script: sim_node.py
        node: glory_sim
        scheduling: robot
        params: {robot_file: '${robot_file}', lockstep: true, expect_tracker: true, expect_planner: true,
                 image_reliability: reliable, consumer_timeout: 5.0, commander: glory_planner}
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
        params: {use_sim_time: true, image_reliability: reliable}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        params: {robot_params: '${robot_file}', use_sim_time: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        params: {use_sim_time: true}
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  sim-free:
    description: >-
      paper Sec. 6.1 (fixed weights, motors steady): simulator + tracker + markers, no planner;
      set the weights with --param sim.initial_weights:=[0.16,0.21,0.14,0.08]
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for simulator and planner (mission.py fit --out)
    nodes:
      - name: sim
        package: glory_sim
        script: sim_node.py
        node: glory_sim
        scheduling: robot
        params: {robot_file: '${robot_file}'}
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
        params: {use_sim_time: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        params: {use_sim_time: true}
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  sim-radio:
    description: >-
      sim, with the motor commands going planner -> radio bridge -> pseudo-terminal ->
      microcontroller emulator -> simulator (/glory/mcu/applied)
    pty_pairs:
      radio: [bridge, mcu]
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for simulator and planner (mission.py fit --out)
    nodes:
      - name: sim
        package: glory_sim
        script: sim_node.py
        node: glory_sim
        scheduling: robot
        # the emulator runs the stop sequence; the simulator executes what it applies
        params: {robot_file: '${robot_file}', motor_topic: glory/mcu/applied,
                 stop_sequence_topic: '', commander: mcu_emulator}
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
        params: {use_sim_time: true}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        params: {robot_params: '${robot_file}', use_sim_time: true}
      # Protocol v2 with a throwaway simulation key, made on first use (create_key).
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        node: radio_bridge
        scheduling: robot
        params: {use_sim_time: true, port: '${radio.bridge}', commander: glory_planner,
                 key_file: ~/.cache/glory/sim_radio.key, create_key: true}
      - name: mcu_emulator
        package: glory_radio
        script: mcu_emulator.py
        node: mcu_emulator
        scheduling: robot
        params: {use_sim_time: true, port: '${radio.mcu}',
                 key_file: ~/.cache/glory/sim_radio.key, create_key: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        params: {use_sim_time: true}
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  real:
    description: tracker on a camera device + planner + radio bridge on a serial port + markers
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for simulator and planner (mission.py fit --out)
      camera: '0'            # OpenCV device index or path (--set camera=/dev/video2)
      port: /dev/ttyUSB0     # serial port of the radio transmitter (--set port=/dev/ttyACM0)
    nodes:
      # A base station left running restarts its camera and display nodes (a respawned
      # node starts fresh: the tracker re-acquires the ball; the planner is not respawned).
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
        params: {source: '${camera}'}
        respawn: true
        respawn_limit: 20
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        params: {robot_params: '${robot_file}'}
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        node: radio_bridge
        scheduling: robot
        params: {port: '${port}', commander: glory_planner}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        respawn: true
        respawn_limit: 20
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        on_exit: ignore
        enabled: '${viewer}'
        respawn: true
        respawn_limit: 20

  tracker:
    description: >-
      a fresh tracker (+ markers) on whatever publishes /camera/image_raw: play a recorded
      mission into it with `ros2 bag play BAG --topics /camera/image_raw /camera/camera_info`
      (or `mission.py play`), or feed it from any camera driver; Ctrl-C stops it
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
    nodes:
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        on_exit: ignore
        enabled: '${viewer}'

  replay:
    description: >-
      a recorded bag's camera frames played into a fresh tracker (+ markers);
      bringup.py replay --set bag=PATH; the graph stops when the bag has been played
    variables:
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      bag: ''
      rate: '1.0'
    required: [bag]
    nodes:
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        node: glory_tracker
        scheduling: vision
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
      - name: player
        package: glory_bringup
        script: mission.py
        scheduling: display
        ros_args: false
        on_exit: shutdown
        args: [play, '${bag}', --rate, '${rate}', --ns, '${ns}', --wait-subscribers, '10',
               --topics, /camera/image_raw, /camera/camera_info, /glory/weights, /goal_pose]
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        on_exit: ignore
        enabled: '${viewer}'
