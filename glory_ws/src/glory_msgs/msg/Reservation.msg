# One robot's reservation in a shared arena (several robots; docs/planner.md "Several
# robots", docs/topics.md): where its centre will be at every time. Every planner publishes
# its own on `glory/reservation` (relative: /robotK/glory/reservation) every publish_period
# (0.1 s) and on every change, and subscribes to every other robot's. The Python twin is
# glory_planner.arena_plan.reservation.Reservation (state constants tested equal).
uint8 HOLDING=0     # at rest at the single sample, no goal driven: reserved for ever
uint8 PENDING=1     # a goal waits for its plan; at rest at the single sample until planned
uint8 FOLLOWING=2   # following the samples (at the first until t_start)
uint8 BRAKING=3     # off its samples: braking inside the stop capsule of the samples at brake_time

# stamp: when published (node clock); frame_id: map
std_msgs/Header header
# the robot's namespace name (robot1, robot2, ...)
string robot
uint8 state
# when its current goal was requested (older goals go first); zero: idle (never yields)
builtin_interfaces/Time priority
# increments with every new plan (or moved hold) of this robot
uint32 plan_id
# the reserved centre [m, map] and speed along the path [m/s], one sample every dt [s] from
# t0; before t0 the first sample, after the last sample the last one, at rest
builtin_interfaces/Time t0
float64 dt
float64[] x
float64[] y
float32[] speed
# the goal [m, map]; NaN without one
geometry_msgs/Point goal
# FOLLOWING: the motion begins; PENDING: the goal began to wait (a batch is planned
# batch_window after the latest); zero otherwise
builtin_interfaces/Time t_start
# BRAKING: since when; zero otherwise
builtin_interfaces/Time brake_time
# the fastest its reservations roll [m/s] (a peer plans a waiting robot in a batch with it)
float64 speed_max
# its estimate at stamp: centre [m] and velocity [m/s], map
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
