"""The tracker node's parameter table agrees with config/tracker.yaml and the core dataclasses."""

from __future__ import annotations

from pathlib import Path

from glory_common.params import ParamError, dataclass_disagreements, table_disagreements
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
