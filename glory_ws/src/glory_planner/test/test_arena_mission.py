"""Several robots in-process (mission_arena): glory_sim's models, the camera model, the
planners and their members exchanging reservations with latency; contact from the truth."""

from glory_planner.arena_plan.bounds import ArenaPlanConfig, SeparationBounds
from glory_planner.arena_plan.verdicts import ArenaVerdict, UnknownRobotError
from glory_planner.mission import WorldSpec
from glory_planner.mission_arena import (
    ArenaMission,
    ArenaRobotSpec,
    ArenaSpec,
    PlannerLost,
    RobotGoal,
    run_arena,
    verdicts,
)
from glory_sim.model import load_params
import pytest

BOUNDS = SeparationBounds(load_params().shell_radius, ArenaPlanConfig())


def test_a_goal_for_a_robot_that_does_not_exist_is_refused():
    spec = ArenaSpec(
        robots=(ArenaRobotSpec('robot1', (0.0, 0.0)), ArenaRobotSpec('robot2', (1.5, 0.0)))
    )
    mission = ArenaMission(spec)
    with pytest.raises(
        UnknownRobotError, match=r"no robot 'robot3' in this arena \(robots: robot1, robot2\)"
    ):
        mission.send_goal('robot3', 1.0, 1.0, 0.0)
    with pytest.raises(UnknownRobotError, match="'robot9'"):
        ArenaMission(
            spec.__class__(robots=spec.robots, events=(RobotGoal(1.0, 'robot9', 0.0, 0.0),))
        )


@pytest.mark.slow
def test_two_robots_swap_places_without_contact():
    spec = ArenaSpec(
        robots=(
            ArenaRobotSpec('robot1', (-0.2, 0.5), (1.8, 0.5), seed=1),
            ArenaRobotSpec('robot2', (1.8, 0.5), (-0.2, 0.5), seed=2),
        ),
        duration=60.0,
    )
    r = run_arena(spec)
    assert r.contacts == ()
    assert r.closest.distance >= BOUNDS.keep, r.closest
    for name in ('robot1', 'robot2'):
        rr = r.robot(name)
        assert rr.reached and rr.final_error < 0.02, (name, rr.final_error)
        assert rr.tracking_error_max < BOUNDS.config.tracking_margin
        assert len(verdicts(r, name, ArenaVerdict.PLANNED)) == 1
        assert rr.invalid_commands == 0
    # one of them detours: a straight swap would meet in the middle
    paths = [verdicts(r, n, ArenaVerdict.PLANNED)[0].text for n in ('robot1', 'robot2')]
    assert sum('straight' not in p for p in paths) >= 1, paths


@pytest.mark.slow
def test_a_robot_whose_planner_dies_stops_and_the_others_finish_around_it():
    """robot2 rolls along the top row (planned first); robot1 must cross that row, robot3
    crosses robot1's line lower down. robot2's planner dies in the middle of the row: it runs
    its stop sequence and rests inside its stop capsule; robot1 re-plans around it (an
    obstacle at rest) and both others reach their goals, without contact."""
    disturbed = WorldSpec(com_offset=(0.002, -0.001, 0.001), missed_step_prob=0.01)
    spec = ArenaSpec(
        robots=(
            ArenaRobotSpec('robot1', (0.8, 3.1), seed=1),
            ArenaRobotSpec('robot2', (-0.4, 2.0), (2.0, 2.0), world=disturbed, seed=2),
            ArenaRobotSpec('robot3', (1.9, 0.3), seed=3),
        ),
        duration=100.0,
        events=(
            RobotGoal(2.0, 'robot1', 0.8, -0.4),
            RobotGoal(2.0, 'robot3', -0.3, 0.3),
            PlannerLost(10.0, 'robot2'),
        ),
    )
    r = run_arena(spec)
    assert r.contacts == () and r.closest.distance >= BOUNDS.keep, r.closest
    d = r.robot('robot2').death
    assert d is not None and d.speed_dead > 0.1 and d.rest_time <= 5.0
    assert d.rest_distance <= float(BOUNDS.stop_length(d.speed_dead))
    rest = r.robot('robot2').final_xy
    assert abs(rest[0] - 0.8) < 0.5  # it died in the middle of the row
    for name in ('robot1', 'robot3'):
        rr = r.robot(name)
        assert rr.reached, (name, rr.final_error, rr.events)
        failed = verdicts(r, name, ArenaVerdict.PEER_FAILED)
        assert failed and failed[0].text.startswith('robot2 silent for more than 0.4 s')
    plans = verdicts(r, 'robot1', ArenaVerdict.PLANNED)
    assert len(plans) >= 2 and 'straight' not in plans[-1].text  # around the ball at rest
