"""glory_sim.arena_sim: N robots in one arena without ROS: each ball moves only by its own
commands (exactly as a one-robot SimCore would), one image with every ball at its projected
centre in its own colour, contact from the truth at < 2R (both held, reported once), the
onboard stop rule per robot, the statuses."""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
from glory_common.arena_names import robot_topic
from glory_common.params import ParamError
from glory_sim.arena_file import ArenaFile, ArenaStart
from glory_sim.arena_sim import ArenaIO, ArenaSim, ArenaSimConfig, robot_sim_config
from glory_sim.sim_core import SimCore
from glory_vision.arena_balls import chroma, hue_deg, hue_distance_deg, load_arena_balls
from glory_vision.camera import load_camera
import numpy as np
import pytest

R = 0.29


@dataclass
class Cmd:
    seq: int
    direction: tuple[int, int, int, int]


class Recorder:
    """The ROS side, recorded."""

    def __init__(self) -> None:
        self.frames: list[tuple[np.ndarray, float]] = []
        self.clock: list[float] = []
        self.states: list[tuple[str, float]] = []
        self.contacts = []
        self.warnings: list[str] = []

    def io(self) -> ArenaIO:
        return ArenaIO(
            publish_frame=lambda img, t: self.frames.append((img, t)),
            publish_clock=self.clock.append,
            publish_state=lambda r: self.states.append((r.name, r.core.t)),
            on_contact=self.contacts.append,
            warn=self.warnings.append,
        )


def _arena(*starts: tuple[str, float, float]) -> ArenaFile:
    return ArenaFile('test', tuple(ArenaStart(n, x, y) for n, x, y in starts))


THREE = _arena(('robot1', 0.2, 0.4), ('robot2', 1.4, 0.4), ('robot3', 0.8, 1.8))


def _sim(arena: ArenaFile = THREE, **options) -> tuple[ArenaSim, Recorder]:
    rec = Recorder()
    names = tuple(r.name for r in arena.robots)
    options.setdefault('camera_rate', 0.0)
    sim = ArenaSim(ArenaSimConfig(arena_robots=names, **options), rec.io(), arena=arena)
    return sim, rec


def _push(sim: ArenaSim, name: str, direction, n: int) -> None:
    for k in range(n):
        sim.robot(name).queue.push(Cmd(k, tuple(direction)), 0.0)


def test_each_ball_moves_only_by_its_own_commands_as_a_one_robot_simulator():
    sim, rec = _sim()
    _push(sim, 'robot2', (0, 1, 0, 0), 100)
    for _ in range(300):
        sim.tick()
    assert sim.t == pytest.approx(3.0) and rec.clock[-1] == pytest.approx(3.0)
    for name, (x, y) in (('robot1', (0.2, 0.4)), ('robot3', (0.8, 1.8))):
        r = sim.robot(name)
        assert r.centre == pytest.approx((x, y), abs=1e-12), name
        assert r.core.model.steps == (433, 433, 433, 433)
    r2 = sim.robot('robot2')
    moved = math.dist(r2.centre, (1.4, 0.4))
    assert moved > 0.1, moved
    assert r2.core.model.steps == (433, 533, 433, 433)
    # step for step what one SimCore of the same options does with the same commands
    lone = SimCore(robot_sim_config(sim.config, 1, THREE.robots[1]))
    assert lone.model.position == (1.4, 0.4)  # its start, as the arena placed robot2
    for k in range(300):
        if k < 100:
            lone.apply((0, 1, 0, 0))
        lone.step()
    assert r2.centre == pytest.approx(lone.model.position, abs=1e-12)
    # each robot's state published at weights_rate (100 Hz: every step), each its own
    assert sum(1 for n, _ in rec.states if n == 'robot1') == 300
    assert rec.frames == [] and rec.contacts == []


def test_robots_are_seeded_apart_and_take_their_robot_files_block(tmp_path):
    robot = tmp_path / 'fitted.yaml'
    robot.write_text('glory_sim:\n  com_offset: [0.0, 0.004, 0.0]\n  missed_step_prob: 0.2\n')
    arena = ArenaFile(
        'test',
        (ArenaStart('robot1', 0.2, 0.4), ArenaStart('robot2', 1.4, 0.4, robot_file=str(robot))),
    )
    sim, _ = _sim(arena, seed=7)
    c1, c2 = sim.robot('robot1').config, sim.robot('robot2').config
    assert (c1.seed, c2.seed) == (7, 8)
    assert c1.com_offset == (0.0, 0.0, 0.0) and c2.com_offset == (0.0, 0.004, 0.0)
    assert c2.missed_step_prob == 0.2 and c1.missed_step_prob == 0.0
    for _ in range(200):
        sim.tick()
    # the offset COM rolls robot2 by itself; robot1 stays
    assert math.dist(sim.robot('robot2').centre, (1.4, 0.4)) > 0.01
    assert sim.robot('robot1').centre == pytest.approx((0.2, 0.4), abs=1e-12)
    # a key of the block that is no simulator parameter is refused, naming robot and file
    robot.write_text('glory_sim:\n  com_ofset: [0.0, 0.004, 0.0]\n')
    with pytest.raises(ParamError) as err:
        _sim(arena)
    assert str(err.value).startswith('robot2: ') and "'com_ofset'" in str(err.value)
    assert str(robot) in str(err.value)


def test_the_yaw_turns_the_start_orientation_and_so_the_roll():
    arena = ArenaFile(
        'test',
        (ArenaStart('robot1', 0.2, 0.4), ArenaStart('robot2', 1.4, 0.4, yaw=math.pi / 2)),
    )
    sim, _ = _sim(arena)
    _push(sim, 'robot1', (0, 0, 1, -1), 100)
    _push(sim, 'robot2', (0, 0, 1, -1), 100)
    for _ in range(300):
        sim.tick()
    d1 = np.subtract(sim.robot('robot1').centre, (0.2, 0.4))
    d2 = np.subtract(sim.robot('robot2').centre, (1.4, 0.4))
    assert np.linalg.norm(d1) > 0.1
    # turned by 90 deg about z: the same roll, turned
    assert d2 == pytest.approx([-d1[1], d1[0]], abs=1e-9)


def test_one_image_holds_every_ball_at_its_projected_centre_in_its_own_colour():
    sim, rec = _sim(camera_rate=30.0)
    for _ in range(5):  # frames at t = 0 and t = 0.04 (the first step at or after 1/30 s)
        sim.tick()
    assert [t for _, t in rec.frames] == pytest.approx([0.0, 0.04])
    img = rec.frames[-1][0]
    cam = load_camera()
    balls = load_arena_balls()
    coloured = (chroma(img.astype(np.float64)) > 50).astype(np.uint8)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(coloured)
    blobs = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] > 500]
    assert len(blobs) == 3, [stats[k, cv2.CC_STAT_AREA] for k in range(1, n)]
    hues = hue_deg(img.astype(np.float64))
    for r in sim.robots:
        e = cam.sphere_ellipse(np.array([*r.centre, R]), R)
        centre = np.asarray(e.center)  # the silhouette's centre (not the projected centre)
        k = min(blobs, key=lambda b: np.linalg.norm(centroids[b] - centre))
        assert np.linalg.norm(centroids[k] - centre) < 1.5, (r.name, centroids[k], centre)
        mine = labels == k
        own = hue_distance_deg(hues[mine], hue_deg(balls.appearance(r.name).stripe_bgr)) < 25
        assert own.sum() > 100, (r.name, own.sum())
        for other in sim.robots:
            if other is not r:
                h = hue_deg(balls.appearance(other.name).stripe_bgr)
                assert (hue_distance_deg(hues[mine], h) < 15).sum() < 0.2 * own.sum()


def test_contact_from_the_truth_below_2r_holds_both_and_is_reported_once():
    sim, rec = _sim(_arena(('robot1', 0.5, 1.0), ('robot2', 1.3, 1.0), ('robot3', 0.5, 2.2)))
    r1, r2 = sim.robot('robot1'), sim.robot('robot2')
    sim.tick()
    # robot2 placed 0.59 m from robot1 (>= 2R = 0.58 m): no contact
    s = r2.core.model.state
    r2.core.model.set_state(replace(s, position=(1.09, 1.0)))
    sim.tick()
    assert rec.contacts == [] and r1.held is None
    # then 0.575 m: a contact, found from the truth at the step it happens
    s = r2.core.model.state
    r2.core.model.set_state(replace(s, position=(1.075, 1.0)))
    sim.tick()
    (c,) = rec.contacts
    assert (c.a, c.b) == ('robot1', 'robot2') and c.t == pytest.approx(sim.t)
    assert c.distance == pytest.approx(0.575, abs=1e-6)
    assert r1.held == c and r2.held == c and sim.robot('robot3').held is None
    # held: commands are dropped (counted), the balls stay where they were, at rest
    _push(sim, 'robot1', (0, 0, 1, -1), 50)
    _push(sim, 'robot3', (0, 0, 1, -1), 50)
    where = r1.centre
    for _ in range(100):
        sim.tick()
    assert r1.centre == where and r1.held_commands == 50
    assert r1.core.model.steps == (433, 433, 433, 433)
    assert r1.core.model.omega == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert sim.robot('robot3').core.model.steps != (433, 433, 433, 433)  # the others run on
    assert len(rec.contacts) == 1, 'a lasting contact is one event'
    by_name = {st.name: st for st in sim.statuses()}
    contact = by_name[f'glory_arena_sim: contact robot1-robot2 at {c.t:.3f} s']
    assert contact.level == 'ERROR' and '0.575 m apart' in contact.message
    assert by_name['glory_arena_sim: robot1'].level == 'ERROR'
    assert 'in contact with robot2' in by_name['glory_arena_sim: robot1'].message
    assert by_name['glory_arena_sim: robot1'].values['held_commands'] == 50
    assert by_name['glory_arena_sim: robot3'].level == 'OK'
    arena = by_name['glory_arena_sim: arena']
    assert arena.level == 'ERROR' and arena.values['contacts'] == 1
    assert (
        arena.values['closest_m'] == '0.5750' and arena.values['closest_pair'] == 'robot1 robot2'
    )


def test_the_closest_approach_is_reported_without_contact():
    sim, _ = _sim()
    sim.tick()
    arena = {st.name: st for st in sim.statuses()}['glory_arena_sim: arena']
    assert arena.level == 'OK' and arena.values['closest_pair'] == 'robot1 robot2'
    assert float(arena.values['closest_m']) == pytest.approx(1.2)
    assert 'no contact; closest approach 1.200 m (robot1-robot2' in arena.message


def test_a_robot_whose_commands_stop_runs_its_stop_sequence_then_holds():
    sim, rec = _sim()
    r1, r2 = sim.robot('robot1'), sim.robot('robot2')
    assert r1.onboard.store([0, 1, 0, 0] * 7, sim.t) == ''  # 7 steps
    _push(sim, 'robot1', (0, 1, 0, 0), 10)
    _push(sim, 'robot2', (0, 1, 0, 0), 10)
    for _ in range(100):
        sim.tick()
    assert r1.onboard.counters.runs == 1 and r1.onboard.counters.steps == 7
    assert r1.core.model.steps == (433, 450, 433, 433)  # 10 commanded + 7 of the sequence
    assert r2.onboard.counters.holds == 1 and r2.core.model.steps == (433, 443, 433, 433)
    assert any(
        'robot1: no motor command for 0.3 s: running the stop sequence' in w for w in rec.warnings
    ), rec.warnings
    assert r1.onboard.counters.runs == 1  # once


def test_refused_commands_are_the_robots_own_problem():
    sim, _ = _sim()
    sim.robot('robot3').queue.push(Cmd(0, (0, 1, 0, 0)), 0.0)
    sim.robot('robot3').queue.push(Cmd(1, (0, -1, 0, 0)), 0.0)  # a reversal: refused
    sim.tick()
    sim.tick()
    st = {s.name: s for s in sim.statuses()}
    assert st['glory_arena_sim: robot3'].level == 'WARN'
    assert st['glory_arena_sim: robot3'].values['commands_refused'] == 1
    assert st['glory_arena_sim: robot1'].level == 'OK'


def test_one_robot_is_an_arena_without_contacts_and_the_duration_ends_it():
    sim, rec = _sim(_arena(('robot1', 0.2, 0.4)), duration=0.05)
    for _ in range(10):
        sim.tick()
    assert sim.t == pytest.approx(0.05) and len(rec.clock) == 5
    assert sim.monitor is None
    assert 'none yet' in {s.name: s for s in sim.statuses()}['glory_arena_sim: arena'].message


@pytest.mark.parametrize(
    ('value', 'words'),
    [
        ([], 'has 0 robots'),
        (['robot1', 'robot2', 'robot3', 'robot4', 'robot5'], 'has 5 robots'),
        (['robot1', 'robotX'], "'robotX' is no robot name"),
        (['robot1', 'robot1'], "'robot1' given twice"),
    ],
)
def test_bad_arena_robots_are_one_line(value, words):
    with pytest.raises(ParamError) as err:
        ArenaSimConfig(arena_robots=value)
    assert words in str(err.value) and str(err.value).startswith('arena_robots')


def test_a_robot_without_an_appearance_or_a_start_is_refused():
    arena = _arena(('robot1', 0.2, 0.4), ('robot5', 1.4, 0.4))
    with pytest.raises(ParamError, match="arena_robots: 'robot5': no such robot"):
        _sim(arena)
    with pytest.raises(ParamError, match='no start for robot3'):
        ArenaSim(
            ArenaSimConfig(arena_robots=('robot1', 'robot3')),
            Recorder().io(),
            THREE.__class__('test', THREE.robots[:2]),
        )


def test_robot_names_are_absolute_in_each_namespace():
    assert robot_topic('robot2', 'glory/sim/odom') == '/robot2/glory/sim/odom'
    assert robot_topic('robot1', 'glory_planner') == '/robot1/glory_planner'
