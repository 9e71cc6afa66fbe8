"""The simulator's parameter table agrees with config/sim.yaml and with SimConfig's fields,
and SimConfig enforces the ranges itself (not only the node)."""

from __future__ import annotations

from pathlib import Path

from glory_common.params import ParamError, dataclass_disagreements, table_disagreements
from glory_sim.sim_core import SimConfig
from glory_sim.sim_node import PARAMS
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_table_agrees_with_the_params_file():
    assert table_disagreements(PARAMS, CONFIG / 'sim.yaml', 'glory_sim') == []


def test_table_agrees_with_the_config_dataclass():
    assert dataclass_disagreements(PARAMS, SimConfig) == []


@pytest.mark.parametrize(
    ('name', 'value'),
    [
        ('dt', 0.0),
        ('dt', -0.01),
        ('camera_rate', -1.0),
        ('consumer_timeout', 0.0),
        ('real_time_factor', 0.0),
        ('weights_rate', 0.0),
        ('startup_timeout', -1.0),
        ('command_queue', 0),
        ('command_max_age', 0.0),
        ('missed_step_prob', 1.5),
        ('floor_max_slope', 0.3),
        ('image_noise', -1.0),
        ('image_blur', -1),
        ('seed', -1),
        ('duration', -1.0),
        ('model_level', 'dynamic'),
        ('initial_position', (0.0,)),
        ('initial_weights', (0.1, 0.1, 0.1)),
        ('com_offset', (0.0, 0.0)),
        ('initial_orientation', 'upside'),
        ('initial_orientation', '0 0 0 0'),
        ('dt', 'fast'),
    ],
)
def test_the_core_refuses_each_out_of_range_value(name, value):
    with pytest.raises(ParamError, match=name):
        SimConfig(**{name: value})


def test_an_integer_where_a_float_is_declared_is_accepted():
    cfg = SimConfig(real_time_factor=2, camera_rate=30, initial_position=[1, 2])
    assert cfg.real_time_factor == 2.0 and isinstance(cfg.real_time_factor, float)
    assert cfg.initial_position == (1.0, 2.0)


def _wrong_type(p):
    return {'bool': 'yes', 'int': 'three', 'float': 'fast', 'str': 3.5, 'list': 'x'}[p.kind]


def _out_of_range(p):
    if p.choices:
        return 'no_such_choice'
    if p.lengths:
        return [0.0] * (max(p.lengths) + 1)
    lo, hi = p.min, p.max
    bad = (
        (lo - 1 if not p.min_open else lo)
        if lo is not None
        else (hi + 1 if hi is not None else None)
    )
    if bad is None:
        return None
    if p.kind == 'list':
        return [bad] * (p.lengths[0] if p.lengths else 1)
    return int(bad) if p.kind == 'int' else float(bad)


@pytest.mark.parametrize(
    'row', [p for p in PARAMS if p.name in SimConfig.__dataclass_fields__], ids=lambda p: p.name
)
def test_every_core_parameter_refuses_a_wrong_type_and_an_out_of_range_value(row):
    """Issue 13 Sec. 3: the range is enforced in the core, for every row of the table."""
    with pytest.raises(ParamError, match=row.name):
        SimConfig(**{row.name: _wrong_type(row)})
    bad = _out_of_range(row)
    if bad is None:
        assert row.kind in ('bool', 'str'), f'{row.name}: a number without a range'
        return
    with pytest.raises(ParamError, match=row.name):
        SimConfig(**{row.name: bad})


def test_the_vision_ball_and_the_robot_have_one_shell_radius():
    """ball.yaml (the tracker's) and robot.yaml (the dynamics') describe the same shell."""
    from glory_sim.model.params import load_params
    from glory_vision.ball import load_ball

    assert load_ball().radius == load_params().shell_radius


# ----- the arena simulator (issue 26): its table, its params file, its config's ranges


def test_arena_table_agrees_with_its_params_file_and_config():
    from glory_sim.arena_sim import ArenaSimConfig
    from glory_sim.arena_sim_node import PARAMS as ARENA_PARAMS

    assert table_disagreements(ARENA_PARAMS, CONFIG / 'arena_sim.yaml', 'glory_arena_sim') == []
    assert dataclass_disagreements(ARENA_PARAMS, ArenaSimConfig) == []


def test_the_params_files_are_each_nodes_own_and_the_arena_file_is_none():
    """bringup's ``params_files: auto`` passes every ROS params file of config/ (a mapping
    holding ros__parameters) to each node of the package: sim.yaml and arena_sim.yaml name
    one node each, so neither sets the other's parameters; arena.yaml holds no
    ros__parameters at all (it is read by glory_sim.arena_file, not by rcl)."""
    import yaml

    def has_ros_parameters(value) -> bool:
        if not isinstance(value, dict):
            return False
        return 'ros__parameters' in value or any(map(has_ros_parameters, value.values()))

    assert list(yaml.safe_load((CONFIG / 'sim.yaml').read_text())) == ['/**/glory_sim']
    assert list(yaml.safe_load((CONFIG / 'arena_sim.yaml').read_text())) == ['/**/glory_arena_sim']
    assert not has_ros_parameters(yaml.safe_load((CONFIG / 'arena.yaml').read_text()))


def _arena_rows():
    from glory_sim.arena_sim import ArenaSimConfig
    from glory_sim.arena_sim_node import PARAMS as ARENA_PARAMS

    names = ArenaSimConfig.__dataclass_fields__
    return [p for p in ARENA_PARAMS if p.name in names and p.name != 'arena_robots']


@pytest.mark.parametrize('row', _arena_rows(), ids=lambda p: p.name)
def test_every_arena_core_parameter_refuses_a_wrong_type_and_an_out_of_range_value(row):
    from glory_sim.arena_sim import ArenaSimConfig

    with pytest.raises(ParamError, match=row.name):
        ArenaSimConfig(**{row.name: _wrong_type(row)})
    bad = _out_of_range(row)
    if bad is None:
        assert row.kind in ('bool', 'str'), f'{row.name}: a number without a range'
        return
    with pytest.raises(ParamError, match=row.name):
        ArenaSimConfig(**{row.name: bad})


@pytest.mark.parametrize(
    'value', ['robot1', [1, 2], ['robot1', 'robot1'], ['robot0'], [], ['robot1'] * 5]
)
def test_arena_robots_refuses_what_is_no_roster(value):
    from glory_sim.arena_sim import ArenaSimConfig

    with pytest.raises(ParamError, match='arena_robots'):
        ArenaSimConfig(arena_robots=value)
