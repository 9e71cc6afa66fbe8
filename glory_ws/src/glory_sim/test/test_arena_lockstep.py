"""The arena's lockstep scheduler without ROS: `glory_sim.lockstep.Lockstep` with one member per
robot of a real `ArenaSim`, the planners played by threads that answer each /clock with a
command (as the planner node does on use_sim_time). It waits for every robot's command and for
every robot's tracker status of each frame; a robot whose planner is gone times out once,
is counted, holds its motors (its stop sequence runs) and is not waited for again, while the
others advance step for step; it rejoins when it sends again."""

from __future__ import annotations

from dataclasses import dataclass
import queue
import threading
import time

from glory_sim.arena_file import ArenaFile, ArenaStart
from glory_sim.arena_sim import ArenaIO, ArenaSim, ArenaSimConfig
from glory_sim.lockstep import Lockstep, LockstepIO, LockstepMember
import pytest

pytestmark = pytest.mark.slow  # threads and real waits (about 2 s in all)

ROBOTS = ('robot1', 'robot2', 'robot3')
ARENA = ArenaFile(
    'test',
    (
        ArenaStart('robot1', 0.2, 0.4),
        ArenaStart('robot2', 1.4, 0.4),
        ArenaStart('robot3', 0.8, 1.8),
    ),
)
MOVE = (0, 1, 0, 0)  # one step of motor 2 a step: the weights count the commands executed


@dataclass
class Cmd:
    seq: int
    direction: tuple[int, int, int, int]
    stamp: float = 0.0  # the /clock it answers [s]


class Planners:
    """One thread per robot: each /clock t > 0 (its inbox) answered by a command stamped t
    after ``delay`` s; a robot in ``gone`` answers nothing (its planner killed)."""

    def __init__(self, sim: ArenaSim, delay: dict[str, float] | None = None) -> None:
        self.sim = sim
        self.delay = delay or {}
        self.gone: set[str] = set()
        self.inbox = {n: queue.Queue() for n in sim.names}
        self.sent = {n: 0 for n in sim.names}
        self.threads = [threading.Thread(target=self._run, args=(n,), daemon=True) for n in ROBOTS]
        for th in self.threads:
            th.start()

    def clock(self) -> None:
        for n in self.sim.names:
            self.inbox[n].put(self.sim.t)

    def _run(self, name: str) -> None:
        while True:
            t = self.inbox[name].get()
            if t is None:
                return
            if name in self.gone or t == 0.0:  # a planner's timer first fires at dt
                continue
            delay = self.delay.get(name, 0.0)
            time.sleep(delay(t) if callable(delay) else delay)
            self.sim.robot(name).queue.push(Cmd(self.sent[name], MOVE, t), t)
            self.sent[name] += 1

    def close(self) -> None:
        for n in self.sim.names:
            self.inbox[n].put(None)


def _arena(camera_rate: float = 0.0, timeout: float = 0.3) -> tuple[ArenaSim, list[str]]:
    warnings: list[str] = []
    config = ArenaSimConfig(
        arena_robots=ROBOTS,
        camera_rate=camera_rate,
        lockstep=True,
        consumer_timeout=timeout,
        startup_delay=0.0,
    )
    io = ArenaIO(
        publish_frame=lambda img, t: None,
        publish_clock=lambda t: None,
        publish_state=lambda r: None,
        on_contact=lambda c: None,
        warn=warnings.append,
    )
    return ArenaSim(config, io, arena=ARENA), warnings


def _loop(sim: ArenaSim, planners: Planners, steps: list, tracker=None) -> Lockstep:
    def advance(cmds) -> None:
        late = [c.stamp for c in cmds if c is not None and abs(c.stamp - sim.t) > 1e-9]
        assert not late, f'step at t = {sim.t:.3f} s took commands of {late}'
        steps.append((sim.t, tuple(c is not None for c in cmds), time.monotonic()))
        sim.advance(cmds)

    io = LockstepIO(
        image_subscribers=lambda: 1 if tracker else 0,
        tracker_publishers=lambda n: 1 if tracker else 0,
        command_publishers=lambda n: 1,
        publish_frame=(lambda: tracker(sim.publish_frame())) if tracker else sim.publish_frame,
        publish_clock=planners.clock,
        advance=advance,
        warn=sim.io.warn,
        info=lambda text: None,
    )
    members = [LockstepMember(r.name, r.queue) for r in sim.robots]
    return Lockstep(sim.config, sim, members, io)


def _first_full(steps: list) -> int:
    """The first step that had every robot's command."""
    return next(k for k, (_, got, _) in enumerate(steps) if all(got))


def _run(loop: Lockstep, until) -> None:
    th = threading.Thread(target=loop.run, args=(lambda: not until(),), daemon=True)
    th.start()
    th.join(60.0)
    assert not th.is_alive(), 'the loop did not end'


def test_every_step_waits_for_every_robot_even_the_slowest():
    sim, _ = _arena()
    planners = Planners(sim, delay={'robot3': 0.01})  # robot3's planner is the slow one
    steps: list = []
    loop = _loop(sim, planners, steps)
    _run(loop, lambda: len(steps) >= 40)
    planners.close()
    # no command at t = 0 (a planner's timer first fires one period later), then every one
    first = _first_full(steps)
    assert first == 1 and all(got == (True, True, True) for _, got, _ in steps[first:]), steps
    assert loop.counters.command_timeouts == 0
    wall = steps[-1][2] - steps[first][2]
    assert wall >= (39 - first) * 0.01, f'{wall:.3f} s: stepped without waiting for robot3'
    for k, name in enumerate(ROBOTS):  # every command taken executed once, on its own robot
        taken = sum(got[k] for _, got, _ in steps)
        assert sim.robot(name).core.model.steps[1] - 433 == taken, name


def test_a_gone_robot_times_out_once_and_the_others_advance():
    sim, warnings = _arena(timeout=0.3)
    planners = Planners(sim)
    steps: list = []
    loop = _loop(sim, planners, steps)

    def until() -> bool:
        if len(steps) == 20:
            planners.gone.add('robot2')  # killed after its 20th command
        return len(steps) >= 120

    _run(loop, until)
    planners.close()
    first = _first_full(steps)
    assert [got for _, got, _ in steps[first:20]] == [(True, True, True)] * (20 - first)
    after = [got for _, got, _ in steps[21:]]
    assert all(g == (True, False, True) for g in after), after
    member = {m.name: m for m in loop.members}
    assert member['robot2'].command_timeouts == 1 and member['robot2'].absent
    assert member['robot1'].command_timeouts == 0 and member['robot3'].command_timeouts == 0
    assert loop.counters.command_timeouts == 1
    # one timeout of wall time (one deadline), then the others step at their own pace
    gaps = [b[2] - a[2] for a, b in zip(steps, steps[1:], strict=False)]
    assert max(gaps) >= 0.3, sorted(gaps)[-3:]
    assert any('robot2: no motor command' in w for w in warnings), warnings
    # robot2 took its commands of the first 20 steps (then the stop sequence it has none
    # of: it holds); the others every step's from their first on
    assert sim.robot('robot2').core.model.steps[1] - 433 == sum(g[1] for _, g, _ in steps)
    assert sum(g[1] for _, g, _ in steps) == 20 - first
    assert sim.robot('robot1').core.model.steps[1] - 433 == len(steps) - first
    by_name = {s.name: s for s in sim.statuses(loop)}
    st = by_name['glory_arena_sim: robot2']
    assert st.level == 'WARN' and st.values['command_timeouts'] == 1, st
    assert 'no command within 0.3 s' in st.message
    assert by_name['glory_arena_sim: robot1'].level == 'OK'


def test_a_robot_that_sends_again_is_waited_for_again():
    sim, _ = _arena(timeout=0.2)
    planners = Planners(sim)
    steps: list = []
    loop = _loop(sim, planners, steps)

    def until() -> bool:
        if len(steps) == 5:
            planners.gone.add('robot1')
        if len(steps) == 30:
            planners.gone.discard('robot1')  # its next clock is answered
        return len(steps) >= 60

    _run(loop, until)
    planners.close()
    member = loop.member('robot1')
    assert not member.absent and member.command_timeouts == 1
    tail = [got for _, got, _ in steps[-20:]]
    assert all(g == (True, True, True) for g in tail), tail


def test_each_frame_waits_for_every_robot_s_tracker_status():
    """A frame every third step (camera 33.3 Hz at dt 0.01): the tracker answers robot1 and
    robot3 at once and robot2 after 50 ms; no step after a frame runs before all three."""
    sim, _ = _arena(camera_rate=100.0 / 3.0, timeout=2.0)
    planners = Planners(sim)
    steps: list = []
    seen: list[tuple[float, float]] = []  # (frame stamp, wall time all three were seen)
    loop: Lockstep | None = None

    def tracker(stamp: float) -> float:
        def answer() -> None:
            for m in loop.members:
                if m.name == 'robot2':
                    time.sleep(0.05)
                m.tracker.seen(stamp)
            seen.append((stamp, time.monotonic()))

        threading.Thread(target=answer, daemon=True).start()
        return stamp

    loop = _loop(sim, planners, steps, tracker)
    _run(loop, lambda: len(steps) >= 12)
    planners.close()
    assert loop.counters.tracker_timeouts == 0
    frames = [t for t, _ in seen]
    assert frames[:4] == pytest.approx([0.0, 0.03, 0.06, 0.09])
    for stamp, when in seen:  # the step of each frame ran after all of its statuses
        step = next(s for s in steps if abs(s[0] - stamp) < 1e-9)
        assert step[2] >= when, (stamp, step[2], when)


def test_a_late_answer_is_stale_never_executed_at_a_later_step():
    """robot2 answers the clock of t = 0.1 s after 0.5 s (the timeout is 0.2 s): that step
    times out, the late command and those of the clocks it missed are dropped as stale
    (counted), and from its next timely answer on every step takes its own step's commands
    (each command's stamp checked against its step in advance)."""
    sim, _ = _arena(timeout=0.2)
    planners = Planners(sim, delay={'robot2': lambda t: 0.5 if abs(t - 0.1) < 1e-9 else 0.0})
    steps: list = []
    loop = _loop(sim, planners, steps)
    back: list[int] = []  # the step count when robot2 was waited for again

    def until() -> bool:
        if (
            not back
            and loop.member('robot2').command_timeouts
            and not loop.member('robot2').absent
        ):
            back.append(len(steps))
        return bool(back) and len(steps) >= back[0] + 30

    _run(loop, until)
    planners.close()
    r2 = loop.member('robot2')
    assert r2.command_timeouts == 1 and not r2.absent
    assert sim.robot('robot2').queue.counters.stale >= 1
    assert all(got == (True, True, True) for _, got, _ in steps[-20:])


def test_a_tracker_that_stops_answering_times_out_once_and_rejoins_when_it_answers():
    """A frame every step (camera 100 Hz at dt 0.01); the tracker answers the first 10 frames,
    then nothing (killed): one timeout for all three robots, then the frames run without
    waiting for it (one timeout of wall time, not one per frame; a late status of an older
    frame does not bring it back), and once it answers again it is waited for again."""
    sim, warnings = _arena(camera_rate=100.0, timeout=0.3)
    planners = Planners(sim)
    steps: list = []
    loop: Lockstep | None = None
    state = {'frames': 0, 'dead': False}

    stamps: list[float] = []

    def tracker(stamp: float) -> float:
        state['frames'] += 1
        stamps.append(stamp)
        if state['frames'] <= 10 or not state['dead']:
            for m in loop.members:
                m.tracker.seen(stamp)
        elif state['frames'] == 14:  # a status older than the frame it missed (the 11th)
            loop.members[2].tracker.seen(stamps[10] - 0.005)
        return stamp

    def until() -> bool:
        if len(steps) == 10:
            state['dead'] = True
        if len(steps) == 60:
            state['dead'] = False  # it answers the frames from here on
        return len(steps) >= 90

    loop = _loop(sim, planners, steps, tracker)
    _run(loop, until)
    planners.close()
    assert loop.counters.tracker_timeouts == 1, loop.counters
    assert all(not m.tracker.absent for m in loop.members)
    # one timeout of wall time between two steps, no other step waited for the tracker
    gaps = sorted(b[2] - a[2] for a, b in zip(steps, steps[1:], strict=False))
    assert gaps[-1] >= 0.3 and gaps[-2] < 0.3, gaps[-3:]
    assert any('no tracker status (robot1, robot2, robot3)' in w for w in warnings), warnings
    assert any('until it sends again' in w for w in warnings), warnings
