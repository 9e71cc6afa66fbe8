# Appearances of the balls of an arena (issue 26): every robot's ball is the one-robot ball
# (config/ball.yaml: radius, the two stripes, the blue shell the detector finds); only the
# stripe colour tells the robots apart (its hue). Loaded by
# glory_vision.arena_balls.load_arena_balls(); a robot sets only shell_bgr and stripe_bgr.
# Every two stripe hues must be >= 40 deg apart and >= 40 deg from the shell's (checked).
# How to paint the real shells: docs/camera.md, "Several balls: one appearance per robot".
ball: ball.yaml               # the shared ball file, relative to this one
robots:
  robot1:
    stripe_bgr: [30, 30, 210]   # red (the one-robot ball's), hue 0 deg
  robot2:
    stripe_bgr: [20, 200, 230]  # yellow, hue 52 deg
  robot3:
    stripe_bgr: [40, 170, 30]   # green, hue 124 deg
  robot4:
    stripe_bgr: [200, 40, 200]  # magenta, hue 300 deg
