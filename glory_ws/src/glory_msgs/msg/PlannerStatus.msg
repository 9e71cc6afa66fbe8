# Planner phase (paper Fig. 5: accelerate, cruise, decelerate) and progress.
uint8 IDLE=0
uint8 ACCELERATING=1
uint8 CRUISING=2
uint8 DECELERATING=3
uint8 REACHED=4
uint8 HOLDING=5
uint8 REJECTED=6

std_msgs/Header header
uint8 phase
# Current goal in the map frame [m]; NaN when there is none.
geometry_msgs/Point goal
# Straight-line distance from the tracked position to the goal [m].
float64 distance_remaining
# Speed of the ball's centre over the floor [m/s].
float64 speed
# Signed distance from the straight start-goal line [m], left positive.
float64 cross_track
# Name of the active strategy ("paper" or "closed_loop").
string strategy
# Human-readable reason for the phase (rejections, holds).
string text
# When the current goal was accepted (node clock; zero when there is no goal). Mission clocks
# start here, not at the first status a watcher happens to receive.
builtin_interfaces/Time goal_stamp
# header.stamp of the last /goal_pose the planner answered, accepted or rejected (zero before
# the first): a tool that stamps its goal knows which status is the verdict on it, also when
# the same goal is rejected twice in a row.
builtin_interfaces/Time request_stamp
