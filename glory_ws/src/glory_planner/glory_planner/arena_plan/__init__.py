"""Several robots in one arena: prioritised planning in space and time (docs/planner.md,
"Several robots"). Pure: no ROS.

    bounds.py       ArenaPlanConfig (the proof's margins, the protocol's times), SeparationBounds
                    (2R + gap, the required separation, the stop capsule length L(v))
    schedule.py     TimeLaw, Schedule: a route and its time law (the closed loop follows it)
    reservation.py  Reservation, ReservationState: what a planner publishes about itself
    separation.py   segment distance, stop capsules, invariant (I) between two reservations
    space_time.py   plan_robot: one robot's earliest contact-free plan around the others
    batch.py        plan_batch: the goals waiting together, in priority order
    peers.py        PeerBook: what one planner knows of the others; failures, stop sets
    member.py       ArenaMember: one robot's protocol around its Planner
    verdicts.py     ArenaVerdict, ArenaEvent: a goal's verdicts with their reasons; resolve_robot
"""
