"""The tracker nodes' parameter tables agree with their config files (config/tracker.yaml,
config/arena_tracker.yaml) and with the core's dataclasses; the arena's robots are checked in
one line."""

from __future__ import annotations

from pathlib import Path

from glory_common.params import (
    ParamError,
    dataclass_disagreements,
    params_section,
    table_disagreements,
    validate,
)
from glory_vision import arena_tracker_params
from glory_vision.arena_balls import load_arena_balls
from glory_vision.arena_tracker import ArenaTrackerOptions
from glory_vision.arena_tracker_params import UNUSED_DETECT, arena_options_from_values
from glory_vision.ball import BallConfigError
from glory_vision.detect import DetectOptions
from glory_vision.orientation import StripeOptions
from glory_vision.tracker import TrackerConfigError, TrackerOptions
from glory_vision.tracker_params import (
    NODE_NAME,
    PARAMS,
    load_tracker_options,
    options_from_values,
)
import pytest
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _rows(prefix: str):
    n = len(prefix) + 1
    return [
        type(p)(**{**p.__dict__, 'name': p.name[n:]})
        for p in PARAMS
        if p.name.startswith(prefix + '.')
    ]


def test_table_agrees_with_tracker_yaml():
    assert table_disagreements(PARAMS, CONFIG / 'tracker.yaml', NODE_NAME) == []


def test_table_agrees_with_the_config_dataclasses():
    assert dataclass_disagreements(PARAMS, TrackerOptions) == []
    assert dataclass_disagreements(_rows('detect'), DetectOptions) == []
    assert dataclass_disagreements(_rows('stripes'), StripeOptions) == []
    # every field of the sub-configs has its row (nothing configurable only in code)
    assert {p.name for p in _rows('detect')} == set(DetectOptions.__dataclass_fields__)
    assert {p.name for p in _rows('stripes')} == set(StripeOptions.__dataclass_fields__)


def test_the_shipped_file_loads_to_the_defaults():
    assert load_tracker_options() == TrackerOptions()
    assert load_tracker_options(CONFIG / 'tracker.yaml') == TrackerOptions()


def test_every_numeric_row_has_a_range():
    for p in PARAMS:
        if p.kind in ('int', 'float') or p.item_kind in ('int', 'float'):
            assert p.min is not None or p.max is not None, p.name


@pytest.mark.parametrize(
    ('name', 'value'),
    [
        ('meas_sigma', 0.0),
        ('accel_sigma', -1.0),
        ('max_dt', 0.0),
        ('max_coast_frames', -1),
        ('detect.min_coverage', 1.5),
        ('detect.coarse_factor', 0),
        ('detect.blue_hue', [95, 200]),
        ('detect.max_residual_px', 0.0),
        ('stripes.max_incidence_deg', 90.0),
        ('stripes.min_confidence', -0.1),
    ],
)
def test_the_core_refuses_out_of_range_values(name, value):
    """The range is enforced by the library's config, not only by the node."""
    with pytest.raises(TrackerConfigError, match=name.split('.')[-1]):
        options_from_values({name: value})


def test_an_unknown_name_is_refused():
    with pytest.raises(TrackerConfigError, match='detect.min_coverag'):
        options_from_values({'detect.min_coverag': 0.5})


def test_the_dataclasses_refuse_bad_values_directly():
    with pytest.raises(ParamError, match='min_coverage'):
        DetectOptions(min_coverage=2.0)
    with pytest.raises(ParamError, match='max_points'):
        StripeOptions(max_points=2)
    with pytest.raises(TrackerConfigError, match='gate_chi2'):
        TrackerOptions(gate_chi2=0.0)


# ---------------------------------------------------------------- the arena tracker (issue 26)

ARENA_PARAMS = arena_tracker_params.PARAMS
ARENA_NODE = arena_tracker_params.NODE_NAME
ROWS = {p.name: p for p in ARENA_PARAMS}


def test_table_agrees_with_arena_tracker_yaml():
    assert table_disagreements(ARENA_PARAMS, CONFIG / 'arena_tracker.yaml', ARENA_NODE) == []


def test_every_option_has_its_row_with_the_arena_default():
    """Nothing configurable only in code; the defaults are the arena's, not the one-ball's."""
    arena = ArenaTrackerOptions()
    for name in ArenaTrackerOptions.__dataclass_fields__:
        if name != 'tracker':
            assert ROWS[name].default == getattr(arena, name), name
    for name in TrackerOptions.__dataclass_fields__:
        if name not in ('detect', 'stripes'):
            assert ROWS[name].default == getattr(arena.tracker, name), name
    for name in DetectOptions.__dataclass_fields__:
        key = f'detect.{name}'
        if name in UNUSED_DETECT:
            assert key not in ROWS
            continue
        want = getattr(arena.tracker.detect, name)
        assert validate(ROWS[key], ROWS[key].default) == validate(ROWS[key], want), key
    assert ROWS['detect.blue_hue'].default == [0, 179]  # the one-ball tracker's: [95, 135]
    assert ROWS['detect.max_candidates'].default == 12
    for name in StripeOptions.__dataclass_fields__:  # each robot's orientation, issue 26
        assert ROWS[f'stripes.{name}'].default == getattr(arena.tracker.stripes, name), name


def test_the_shipped_file_gives_the_default_options():
    values = yaml.safe_load((CONFIG / 'arena_tracker.yaml').read_text())
    values = params_section(values, ARENA_NODE)
    assert arena_options_from_values(values) == ArenaTrackerOptions()
    assert arena_options_from_values({}) == ArenaTrackerOptions()


def test_every_numeric_arena_row_has_a_range():
    for p in ARENA_PARAMS:
        if p.kind in ('int', 'float') or p.item_kind in ('int', 'float'):
            assert p.min is not None or p.max is not None, p.name


def test_values_reach_their_option():
    opt = arena_options_from_values(
        {'min_stripe_pixels': 40, 'gate_chi2': 9.0, 'detect.max_candidates': 6}
    )
    assert opt.min_stripe_pixels == 40
    assert opt.tracker.gate_chi2 == 9.0
    assert opt.tracker.detect.max_candidates == 6
    assert arena_options_from_values({'stripes.enabled': False}).tracker.stripes.enabled is False
    assert opt.tracker.detect.blue_hue == (0, 179)  # the others keep the arena's


@pytest.mark.parametrize(
    ('name', 'value'),
    [
        ('min_stripe_pixels', 0),
        ('max_hue_error_deg', 200.0),
        ('full_search_period', 0),
        ('gate_chi2', 0.0),
        ('detect.min_coverage', 1.5),
        ('detect.blue_hue', [95, 200]),
        ('stripes.min_confidence', 1.5),
    ],
)
def test_the_arena_core_refuses_out_of_range_values(name, value):
    with pytest.raises(TrackerConfigError, match=name.split('.')[-1]):
        arena_options_from_values({name: value})


def test_an_unknown_or_unused_name_is_refused():
    with pytest.raises(TrackerConfigError, match='min_stripe_pixel'):
        arena_options_from_values({'min_stripe_pixel': 30})
    with pytest.raises(TrackerConfigError, match='stripes.min_confidenc'):
        arena_options_from_values({'stripes.min_confidenc': 0.5})
    with pytest.raises(TrackerConfigError, match='detect.stripeless_confidence'):
        arena_options_from_values({'detect.stripeless_confidence': 0.1})


def test_arena_robots_row_and_names():
    row = ROWS['arena_robots']
    assert validate(row, ['robot1', 'robot3']) == ['robot1', 'robot3']
    with pytest.raises(ParamError, match="'arena_robots'.*length 0.*tracker_node.py"):
        validate(row, [])
    with pytest.raises(ParamError, match='length 5'):
        validate(row, [f'robot{k}' for k in range(1, 6)])
    arena = load_arena_balls()
    assert arena.select(['robot2', 'robot1']).names == ('robot2', 'robot1')
    for bad, words in (
        (['robot1', 'Robot2'], "'Robot2' is no robot name"),
        (['robot0'], "'robot0' is no robot name"),
        (['robot10'], 'robot1 .. robot9'),
        (['robot2', 'robot2'], "'robot2' given twice"),
    ):
        with pytest.raises(BallConfigError, match=words):
            arena.select(bad)


def test_the_robots_are_selected_from_the_appearances_file():
    arena = load_arena_balls()
    two = arena.select(['robot3', 'robot1'])
    assert two.names == ('robot3', 'robot1')
    assert two.appearances == (arena.appearance('robot3'), arena.appearance('robot1'))
    with pytest.raises(BallConfigError, match=r"arena_robots: \['robot5'\] not in the arena"):
        arena.select(['robot1', 'robot5'])
    with pytest.raises(BallConfigError, match='given twice') as exc:
        arena.select(['robot1', 'robot1'])
    assert '\n' not in str(exc.value)
