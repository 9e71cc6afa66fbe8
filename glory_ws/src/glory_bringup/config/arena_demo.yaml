# The arena file of `make demo-arena` (demo.py --mission arena; glory_sim arena file format,
# glory_sim/arena_file.py). The three robots start on one line down the middle of the floor,
# 0.9 m apart, so that the rotation (each to the next one's start) has robot3 drive the whole
# line back against robot1 and robot2, who move up it: the three paths meet in the middle and
# the planners must let robot3 pass the other two there (docs/planner.md, the arena scheme).
# The starts of config/arena.yaml (a rectangle's corners) give the rotation a triangle's
# sides instead, which meet only at the starts: `--param arena_sim.arena_file:=''` for those.
robots:
  robot1: {x: 0.8, y: 0.2}
  robot2: {x: 0.8, y: 1.1}
  robot3: {x: 0.8, y: 2.0}
