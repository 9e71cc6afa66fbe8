"""glory_sim.stepping without ROS: the simulator's step with its command, refusals counted and
rate-limited in the log, the onboard stop rule on silence, the diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field

from glory_sim.lockstep import CommandQueue
from glory_sim.onboard_stop import OnboardStop
from glory_sim.sim_core import SimConfig, SimCore
from glory_sim.stepping import SimStepper, StepIO


@dataclass
class Cmd:
    seq: int
    direction: tuple[int, int, int, int]


@dataclass
class Recorder:
    frames: int = 0
    clocks: int = 0
    states: int = 0
    warnings: list[str] = field(default_factory=list)

    def io(self) -> StepIO:
        def frame() -> float:
            self.frames += 1
            return 0.0

        return StepIO(
            publish_frame=frame,
            publish_clock=lambda: setattr(self, 'clocks', self.clocks + 1),
            publish_state=lambda: setattr(self, 'states', self.states + 1),
            warn=self.warnings.append,
        )


def _stepper(lockstep: bool = False, onboard: OnboardStop | None = None, wall=None):
    cfg = SimConfig(lockstep=lockstep, camera_rate=0.0)
    core = SimCore(cfg)
    rec = Recorder()
    wall = wall or [0.0]
    finished = [False]
    st = SimStepper(
        cfg,
        core,
        CommandQueue(cfg.command_queue, cfg.command_max_age),
        onboard,
        rec.io(),
        finished=lambda: finished[0],
        clock=lambda: wall[0],
    )
    return st, core, rec, finished


def test_a_command_moves_its_weight_and_each_step_publishes_the_clock():
    st, core, rec, _ = _stepper()
    before = core.snapshot().steps
    st.advance(Cmd(1, (1, 0, 0, 0)))
    st.advance(None)
    after = core.snapshot().steps
    assert after[0] == before[0] + 1 and after[1:] == before[1:]
    assert core.step_index == 2 and rec.clocks == 2 and st.refused == 0
    # the lockstep loop publishes the clock itself
    st.advance(None, clock_published=True)
    assert core.step_index == 3 and rec.clocks == 2


def test_a_bad_command_is_refused_counted_and_logged_once_a_second():
    wall = [100.0]
    st, core, rec, _ = _stepper(wall=wall)
    st.advance(Cmd(1, (1, 0, 0, 0)))
    held = core.snapshot().steps
    st.advance(Cmd(2, (-1, 0, 0, 0)))  # a reversal in one step
    for seq in range(3, 6):  # not a motor status
        st.advance(Cmd(seq, (2, 0, 0, 0)))
    assert core.snapshot().steps == held  # never applied
    assert st.refused == 4 and st.last_refusal.startswith('seq 5: ')
    refusals = [w for w in rec.warnings if w.startswith('refused motor command')]
    assert len(refusals) == 1 and 'seq 2 [-1, 0, 0, 0]' in refusals[0]  # within one second
    wall[0] += 1.5
    st.advance(Cmd(7, (2, 0, 0, 0)))
    assert len([w for w in rec.warnings if w.startswith('refused')]) == 2
    d = st.diagnostics(command_timeouts=3, tracker_timeouts=0)
    assert d.problems == ('5 commands refused',) and d.summary == '5 commands refused'
    assert d.values['commands_refused'] == 5 and d.values['command_timeouts'] == 3
    assert d.values['last_refusal'].startswith('seq 7: ')


def test_silence_runs_the_stored_stop_sequence_once_then_holds():
    onboard = OnboardStop(watchdog_timeout=0.05, stop_max_age=1.0)
    st, core, rec, _ = _stepper(onboard=onboard)
    onboard.store([0, 1, 0, 0] * 3, core.t)
    st.advance(Cmd(1, (1, 0, 0, 0)))
    start = core.snapshot().steps
    for _ in range(20):
        st.advance(None)
    end = core.snapshot().steps
    assert end[1] == start[1] + 3 and end[0] == start[0]  # the sequence ran, once
    assert onboard.counters.runs == 1 and onboard.counters.steps == 3
    assert sum('running the stop sequence' in w for w in rec.warnings) == 1
    d = st.diagnostics(0, 0)
    assert d.problems == () and d.summary == 'running'
    assert d.values['stop_sequence_runs'] == 1


def test_real_time_steps_publish_the_due_frame_and_a_finished_run_stops():
    st, core, rec, finished = _stepper()
    core.frame_due = lambda: True  # a camera at the step rate
    st.advance(None)
    assert rec.frames == 1
    st_l, core_l, rec_l, _ = _stepper(lockstep=True)
    core_l.frame_due = lambda: True
    st_l.advance(None)
    assert rec_l.frames == 0  # the lockstep loop publishes frames itself
    finished[0] = True
    n = core.step_index
    st.advance(Cmd(9, (1, 0, 0, 0)))
    assert core.step_index == n


def test_stale_commands_are_reported():
    st, core, rec, _ = _stepper()
    for _ in range(50):
        st.advance(None)
    st.queue.push(Cmd(1, (1, 0, 0, 0)), 0.001)  # stamped long before the step about to run
    st.advance(st.queue.pop(core.t))
    assert st.queue.counters.stale == 1
    assert any('1 stale' in w for w in rec.warnings)
    assert st.diagnostics(0, 0).problems == ('1 stale commands dropped',)
