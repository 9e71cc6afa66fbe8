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
# per_robot: true (an arena, issue 26 phase B; glory_bringup/arena_roster.py): the node runs
# once per robot robot1 .. robotN (N: the profile variable robots, --set robots=N, 1..4) as
# robotK.<name> (its log prefix and --param robotK.<name>.key:=value target; --param
# <name>.key:=value reaches every robot's) under -r __ns:=/robotK; ${robot} is robotK inside
# it only; ${arena_robots} ([robot1, robot2, ...]) in every node of the profile.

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
  # The simulated arenas (arena, arena-radio): every node of the control path at one niceness,
  # no real-time policy. There the simulator, the tracker and per robot a planner (and a
  # bridge and an emulator) fill the cores; under the policies above the tracker, lowest of
  # them, starved (arena-radio, 2 robots: its pose stream silent 1500 times in 5 min; arena,
  # 3 robots: 7-80 camera holds per robot in 20 s), every robot braking for a lost camera;
  # under one niceness each gets its share (0 holds). docs/missions.md, "Scheduling".
  shared: {nice: -5}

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

  # Several robots in one arena (issue 26 phase B; docs/missions.md, "Arena"): one simulator
  # of every ball with one overhead camera, one tracker of every ball, and one planner per
  # robot in /robotK (the simulator executes robot K's commands from /robotK/glory_planner
  # only). Starting positions and per-robot physics: glory_sim/config/arena.yaml. The control
  # path in class shared (above: under the real-time classes the tracker starved).
  arena:
    description: >-
      N robots in one arena (--set robots=N, 1..4, default 3): arena simulator + arena
      tracker (shared) + one planner per robot under /robotK
    variables:
      robots: '3'            # how many robots: robot1 .. robotN (--set robots=2)
      viewer: 'off'          # Foxglove live view of every robot (ws://127.0.0.1:8765): --set viewer=on
      markers: 'off'         # /robotK/glory/markers for RViz, one node per robot: --set markers=on
    nodes:
      - name: arena_sim
        package: glory_sim
        script: arena_sim_node.py
        node: glory_arena_sim
        scheduling: shared
        params: {arena_robots: '${arena_robots}'}
      - name: arena_tracker
        package: glory_vision
        script: arena_tracker_node.py
        node: glory_arena_tracker
        scheduling: shared
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: shared
        per_robot: true
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        # one robot's planner lost: that robot stops by itself (its stop sequence, run by the
        # simulator as the robot), the others go on around it (issue 26): the graph stays up
        on_exit: ignore
      # One markers node per robot: its relative topics resolve in /robotK (glory/pose,
      # goal_pose, ...; the camera's field of view comes from the calibration file, no topic).
      # Off by default: N more processes, each woken by its robot's 100 Hz weights and odometry.
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        per_robot: true
        params: {use_sim_time: true}
        enabled: '${markers}'
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  # The arena with a radio per robot (issue 26: `sim-radio` for N robots): per robot K its
  # planner, its radio bridge and its microcontroller emulator under /robotK, linked by a
  # pseudo-terminal of its own (robot_pty_pairs: robotK.radio), with its own throwaway
  # simulation key (~/.cache/glory/sim_radio_robotK.key, made on first use) and so its own
  # freshness counter (key_file + '.counter'); the arena simulator executes robot K's steps as
  # its emulator applied them (/robotK/glory/mcu/applied, from /robotK/mcu_emulator only) and
  # the emulators run the stop sequences. Real time: 2 robots by default (the machine's CPU,
  # docs/missions.md "Arena"), the control path in scheduling class shared (above).
  arena-radio:
    description: >-
      N robots in one arena (--set robots=N, 1..4, default 2), each robot's commands going its
      planner -> its radio bridge -> its pseudo-terminal -> its microcontroller emulator ->
      the arena simulator (/robotK/glory/mcu/applied); one key and counter file per robot
    robot_pty_pairs:
      radio: [bridge, mcu]
    variables:
      robots: '2'            # how many robots: robot1 .. robotN (--set robots=3)
      viewer: 'off'          # Foxglove live view of every robot (ws://127.0.0.1:8765): --set viewer=on
      markers: 'off'         # /robotK/glory/markers for RViz, one node per robot: --set markers=on
    nodes:
      - name: arena_sim
        package: glory_sim
        script: arena_sim_node.py
        node: glory_arena_sim
        scheduling: shared
        # each emulator runs its robot's stop sequence; the simulator executes what it applies.
        # An applied step is what the robot did: executed even when it comes late (up to
        # 0.5 s), not dropped as stale after 0.05 s; a dropped one made the next step look
        # like a reversal to the simulator (refused), which the emulator had never applied.
        params: {arena_robots: '${arena_robots}', motor_topic: glory/mcu/applied,
                 stop_sequence_topic: '', commander: mcu_emulator, command_max_age: 0.5}
      - name: arena_tracker
        package: glory_vision
        script: arena_tracker_node.py
        node: glory_arena_tracker
        scheduling: shared
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: shared
        per_robot: true
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        on_exit: ignore
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        node: radio_bridge
        scheduling: shared
        per_robot: true
        params: {use_sim_time: true, port: '${radio.bridge}', commander: glory_planner,
                 key_file: '~/.cache/glory/sim_radio_${robot}.key', create_key: true}
      - name: mcu_emulator
        package: glory_radio
        script: mcu_emulator.py
        node: mcu_emulator
        scheduling: shared
        per_robot: true
        params: {use_sim_time: true, port: '${radio.mcu}',
                 key_file: '~/.cache/glory/sim_radio_${robot}.key', create_key: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        per_robot: true
        params: {use_sim_time: true}
        enabled: '${markers}'
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

  # Several real robots in one arena (issue 26: `real` for N robots): the base station's
  # camera read by the arena tracker, and per robot K its planner and its radio bridge under
  # /robotK, on its own serial port (${ports}/robotK: a udev symlink per transmitter, see
  # docs/missions.md, "Arena") with its own key (~/.config/glory/radio_robotK.key) and so its
  # own freshness counter (key_file + '.counter'). A robot's planner lost: its bridge sends
  # nothing more, the robot's own stop sequence stops it, the others go on (the graph stays
  # up); a bridge that cannot start (no key) or dies ends the graph: every robot's frames
  # stop, every robot stops by its own stop sequence.
  arena-real:
    description: >-
      N real robots (--set robots=N, 1..4, default 3): arena tracker on the camera, per robot
      a planner and a radio bridge on its own port (${ports}/robotK) with its own key
    variables:
      robots: '3'            # how many robots: robot1 .. robotN (--set robots=2)
      camera: '0'            # OpenCV device index or path (--set camera=/dev/video2)
      ports: /dev/glory      # robot K's transmitter is ${ports}/robotK (--set ports=/dev/radios)
      viewer: 'off'          # Foxglove live view of every robot (ws://127.0.0.1:8765): --set viewer=on
      markers: 'off'         # /robotK/glory/markers for RViz, one node per robot: --set markers=on
    nodes:
      - name: arena_tracker
        package: glory_vision
        script: arena_tracker_node.py
        node: glory_arena_tracker
        scheduling: vision
        params: {arena_robots: '${arena_robots}', source: '${camera}'}
        respawn: true
        respawn_limit: 20
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        per_robot: true
        params: {arena_robots: '${arena_robots}'}
        on_exit: ignore
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        node: radio_bridge
        scheduling: robot
        per_robot: true
        params: {port: '${ports}/${robot}', commander: glory_planner,
                 key_file: '~/.config/glory/radio_${robot}.key'}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        per_robot: true
        enabled: '${markers}'
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {arena_robots: '${arena_robots}'}
        on_exit: ignore
        enabled: '${viewer}'

  # The arena in lockstep (issue 26): the arena simulator is the clock; before each step it
  # waits for the arena tracker's status of every robot for the frame it published and for
  # every robot's command (glory_sim/lockstep.py), so that a run does not depend on the CPU
  # it gets (3 robots in real time need 1.7 of this machine's 2 cores). A robot whose
  # command does not come within consumer_timeout holds its motors (its stop sequence runs)
  # and is not waited for until it sends again: a killed planner costs one timeout.
  arena-lockstep:
    description: >-
      arena in lockstep (--set robots=N, 1..4, default 3): the arena simulator advances only
      when the arena tracker has processed each frame (reliable images) and every robot's
      planner has sent each step's command; independent of CPU load
    variables:
      robots: '3'            # how many robots: robot1 .. robotN (--set robots=2)
      viewer: 'off'          # Foxglove live view of every robot (ws://127.0.0.1:8765): --set viewer=on
      markers: 'off'         # /robotK/glory/markers for RViz, one node per robot: --set markers=on
    nodes:
      - name: arena_sim
        package: glory_sim
        script: arena_sim_node.py
        node: glory_arena_sim
        scheduling: robot
        params: {arena_robots: '${arena_robots}', lockstep: true, expect_tracker: true,
                 expect_planner: true, image_reliability: reliable, consumer_timeout: 3.0}
      - name: arena_tracker
        package: glory_vision
        script: arena_tracker_node.py
        node: glory_arena_tracker
        scheduling: vision
        params: {arena_robots: '${arena_robots}', use_sim_time: true,
                 image_reliability: reliable}
      - name: planner
        package: glory_planner
        script: planner_node.py
        node: glory_planner
        scheduling: command
        per_robot: true
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        on_exit: ignore
      - name: markers
        package: glory_bringup
        script: markers_node.py
        node: glory_markers
        scheduling: display
        per_robot: true
        params: {use_sim_time: true}
        enabled: '${markers}'
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        node: glory_viewer
        scheduling: display
        params: {arena_robots: '${arena_robots}', use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'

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

  # A base station of two hosts (issue 24 Sec. 3; docs/real_robot.md, "Two hosts"): each
  # profile runs the nodes of one host, listens on loopback and the dedicated link only
  # (link: GLORY_DDS_INTERFACES and ROS_STATIC_PEERS for every node), and its peer_watch node
  # names the other host's nodes that are not on the graph. Only poses, statuses and commands
  # cross the link; the camera frames stay with the tracker unless a node of the other host
  # subscribes them (the viewer's camera panel).
  real-camera-host:
    description: >-
      the camera host of two: the tracker on the camera device; run real-base-host on the
      other; --set link=IFACE --set peer=BASE_ADDRESS
    link: {host: camera, interface: '${link}', peers: ['${peer}']}
    variables:
      link: ''               # this host's interface on the dedicated link (--set link=enp3s0)
      peer: ''               # the base host's address on the link (--set peer=10.42.0.2)
      camera: '0'            # OpenCV device index or path (--set camera=/dev/video2)
    nodes:
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        params: {source: '${camera}'}
        respawn: true
        respawn_limit: 20
      - name: peer_watch
        package: glory_bringup
        script: peer_watch_node.py
        params_files: []
        params: {peer_host: base, expected: [glory_planner, radio_bridge]}
        on_exit: ignore

  real-base-host:
    description: >-
      the base host of two: planner + radio bridge on a serial port + markers (+ viewer); the
      tracker runs on real-camera-host; --set link=IFACE --set peer=CAMERA_ADDRESS
    link: {host: base, interface: '${link}', peers: ['${peer}']}
    variables:
      link: ''               # this host's interface on the dedicated link
      peer: ''               # the camera host's address on the link
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for the planner (mission.py fit --out)
      port: /dev/ttyUSB0     # serial port of the radio transmitter
    nodes:
      - name: planner
        package: glory_planner
        script: planner_node.py
        params: {robot_params: '${robot_file}'}
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        params: {port: '${port}'}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        respawn: true
        respawn_limit: 20
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        on_exit: ignore
        enabled: '${viewer}'
        respawn: true
        respawn_limit: 20
      - name: peer_watch
        package: glory_bringup
        script: peer_watch_node.py
        params_files: []
        params: {peer_host: camera, expected: [glory_tracker]}
        on_exit: ignore

  # The same split in simulation, with the radio path (sim-radio): the camera host holds the
  # world (the simulator: ball and rendered camera), the tracker and the robot's
  # microcontroller (the emulator, on the radio pseudo-terminal the base host made: start
  # sim-base-host first, then sim-camera-host --set radio=<the pty pair's mcu end it prints>).
  # The base host keeps its own clock (host_clock, in step with the simulator's /clock over
  # the link, running on by itself while the link is cut), which its nodes take as /clock.
  sim-base-host:
    description: >-
      the base host of a simulated two-host base station: planner, radio bridge (a pty pair:
      the radio), markers (+ viewer), its own clock; the world runs on sim-camera-host
    link: {host: base, interface: '${link}', peers: ['${peer}']}
    pty_pairs:
      radio: [bridge, mcu]
    variables:
      link: ''               # this host's interface on the dedicated link
      peer: ''               # the camera host's address on the link
      viewer: 'off'          # Foxglove live view (ws://127.0.0.1:8765): --set viewer=on
      robot_file: ''         # robot YAML for the planner (mission.py fit --out)
    nodes:
      - name: host_clock
        package: glory_bringup
        script: host_clock_node.py
        params_files: []
      - name: planner
        package: glory_planner
        script: planner_node.py
        args: [--ros-args, -r, '/clock:=/glory/host_clock']
        params: {robot_params: '${robot_file}', use_sim_time: true}
      - name: radio_bridge
        package: glory_radio
        script: radio_bridge_node.py
        args: [--ros-args, -r, '/clock:=/glory/host_clock']
        params: {use_sim_time: true, port: '${radio.bridge}',
                 key_file: ~/.cache/glory/sim_radio.key, create_key: true}
      - name: markers
        package: glory_bringup
        script: markers_node.py
        args: [--ros-args, -r, '/clock:=/glory/host_clock']
        params: {use_sim_time: true}
      - name: viewer
        package: glory_bringup
        script: viewer_node.py
        args: [--ros-args, -r, '/clock:=/glory/host_clock']
        params: {use_sim_time: true}
        on_exit: ignore
        enabled: '${viewer}'
      - name: peer_watch
        package: glory_bringup
        script: peer_watch_node.py
        params_files: []
        params: {peer_host: camera, expected: [glory_sim, glory_tracker, mcu_emulator]}
        on_exit: ignore

  sim-camera-host:
    description: >-
      the camera host of a simulated two-host base station: the simulator (world and camera),
      the tracker, the robot's microcontroller emulator on the radio pty of sim-base-host
      (--set radio=/dev/pts/N, the key the base host made)
    link: {host: camera, interface: '${link}', peers: ['${peer}']}
    variables:
      link: ''               # this host's interface on the dedicated link
      peer: ''               # the base host's address on the link
      radio: ''              # the radio pty's mcu end, printed by sim-base-host
      robot_file: ''         # robot YAML for the simulator (mission.py fit --out)
    required: [radio]
    nodes:
      - name: sim
        package: glory_sim
        script: sim_node.py
        params: {robot_file: '${robot_file}', motor_topic: glory/mcu/applied,
                 stop_sequence_topic: ''}  # the emulator runs the stop sequence
      - name: tracker
        package: glory_vision
        script: tracker_node.py
        params: {use_sim_time: true}
      - name: mcu_emulator
        package: glory_radio
        script: mcu_emulator.py
        params: {use_sim_time: true, port: '${radio}',
                 key_file: ~/.cache/glory/sim_radio.key, create_key: false}
      - name: peer_watch
        package: glory_bringup
        script: peer_watch_node.py
        params_files: []
        params: {peer_host: base, expected: [glory_planner, radio_bridge, glory_host_clock]}
        on_exit: ignore
