"""The live views of the graph: one scene, drawn for RViz and for Foxglove.

- :mod:`.markers` (the drawn ball's geometry) and :mod:`.scene` (the one scene description,
  no rclpy), fed by :mod:`.scene_ros` (the shared subscriptions and parameter rows);
- ``markers_node``: the scene as /glory/markers (visualization_msgs/MarkerArray) for RViz;
- ``viewer_node``: the scene, the camera and the plotted topics over the Foxglove WebSocket
  protocol, wired to pure parts: :mod:`.foxglove_scene` (the scene as Foxglove messages),
  :mod:`.camera_feed` (which frames are sent, as what JPEG), :mod:`.client_goal` (the goals a
  client may publish), :mod:`.passthrough` (topics passed through as CDR) and
  :mod:`.foxglove_server` (the server, its callbacks, the stop service); its parameter
  table, the dynamic rows and when each applies: :mod:`.viewer_params`; its rclpy side per
  robot (goal publishers, stop services, passthroughs): :mod:`.viewer_robots`;
- an arena's view (``arena_robots``): :mod:`.arena_scene` (every robot's scene, each in its
  stripe colour, entities ``robotK/...``) and :mod:`.arena_goals` (a client's goal per robot
  on ``/robotK/goal_pose``);
- :mod:`.layout`: the Foxglove layout of config/foxglove_layout.json (an arena robot's:
  config/foxglove_layout_robotK.json).

The camera overlay is glory_vision's (:mod:`glory_vision.overlay`), shared with the tracker's
debug image and the mission video.
"""
