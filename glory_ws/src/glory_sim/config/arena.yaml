# The arena file (issue 26): where each robot starts and which physics it has. Not a ROS
# params file (no ros__parameters: bringup's `params_files: auto` passes it to no node); read
# by glory_sim.arena_file.load_arena_file() for the arena simulator (`arena_file`). The first
# N robots are the arena of N robots (arena_robots: [robot1, ..., robotN]).
#
# Per robot: x, y: the start centre (m, map); yaw (rad, optional): a turn about the map's z
# axis of the initial orientation; robot_file, scenario_file: its own robot parameters and
# disturbances (relative to this file; '' = glory_sim config/robot.yaml, no scenario). Checked
# at load: every start inside the arena (the floor the camera sees less R + 0.05 m, the
# planner's default arena) and every two >= 0.8 m apart (the reserved capsules' separation).
#
# The defaults: the corners of a 1.2 m x 1.6 m rectangle around the middle of the floor, where
# the whole ball is in the image (x -0.27 .. 1.87, y -0.34 .. 2.74 m, docs/camera.md).
robots:
  robot1: {x: 0.2, y: 0.4}
  robot2: {x: 1.4, y: 0.4, robot_file: '', scenario_file: ''}
  robot3: {x: 1.4, y: 2.0}
  robot4: {x: 0.2, y: 2.0}
