"""glory_common.params and glory_common.node: the house pattern's table, validation, declare."""

from __future__ import annotations

import dataclasses

from glory_common.params import (
    Param,
    ParamError,
    dataclass_disagreements,
    fill_defaults,
    params_of,
    params_section,
    setting,
    table_disagreements,
    validate,
    validate_fields,
)
import pytest


def test_numbers_bool_str_and_lists():
    rate = Param('step_rate', 100.0, 'steps per second', unit='Hz', min=0.0, min_open=True)
    assert validate(rate, 50) == 50.0 and isinstance(validate(rate, 50), float)
    for bad, why in [
        (0.0, 'out of range'),
        (-1, 'out of range'),
        ('fast', 'not a number'),
        (True, 'not a number'),
        (float('nan'), 'not finite'),
    ]:
        with pytest.raises(ParamError, match=why) as exc:
            validate(rate, bad)
        text = str(exc.value)
        assert "'step_rate'" in text and '\n' not in text and '(0, inf)' in text
    n = Param('queue_depth', 8, 'steps', min=1, max=100)
    assert validate(n, 3.0) == 3
    with pytest.raises(ParamError, match='not an integer'):
        validate(n, 2.5)
    with pytest.raises(ParamError, match='out of range'):
        validate(n, 101)
    mode = Param('model_level', 'static', 'level', choices=('static', 'complete'))
    with pytest.raises(ParamError, match='not an allowed value'):
        validate(mode, 'dynamic')
    flag = Param('lockstep', False, 'lockstep')
    with pytest.raises(ParamError, match='not a bool'):
        validate(flag, 1)
    pos = Param('initial_position', [0.0, 0.0], 'x, y', unit='m', lengths=(2,))
    assert validate(pos, [1, 2]) == [1.0, 2.0]
    with pytest.raises(ParamError, match='length 3'):
        validate(pos, [1.0, 2.0, 3.0])
    with pytest.raises(ParamError, match='not a number'):
        validate(pos, [1.0, 'a'])


def test_a_default_outside_its_own_range_is_a_programming_error():
    with pytest.raises(ParamError):
        Param('x', -1.0, 'x', min=0.0)


@dataclasses.dataclass(frozen=True)
class _Cfg:
    brake_decel: float = setting(
        0.07, 'planned deceleration', unit='m/s^2', min=0.0, min_open=True
    )
    weights: tuple = setting((0.0, 0.0), 'two numbers', lengths=(2,))
    other: int = 3

    def __post_init__(self) -> None:
        validate_fields(self)


def test_config_dataclass_fields_are_the_table_and_enforce_it():
    rows = params_of(_Cfg)
    assert [r.name for r in rows] == ['brake_decel', 'weights']
    assert rows[0].unit == 'm/s^2'
    assert _Cfg(brake_decel=1).brake_decel == 1.0
    assert _Cfg(weights=[1, 2]).weights == (1.0, 2.0)
    with pytest.raises(ParamError, match="'brake_decel'"):
        _Cfg(brake_decel=-1.0)
    assert dataclass_disagreements(rows, _Cfg) == []
    assert dataclass_disagreements([Param('brake_decel', 0.5, 'x')], _Cfg)


def test_params_file_agreement(tmp_path):
    rows = [Param('a', 1.0, 'a'), Param('b', 'x', 'b')]
    good = tmp_path / 'good.yaml'
    good.write_text('/**/n:\n  ros__parameters:\n    a: 1\n    b: x\n')
    assert table_disagreements(rows, good, 'n') == []
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/n:\n  ros__parameters:\n    a: 2.0\n    c: 1\n')
    problems = '\n'.join(table_disagreements(rows, bad, 'n'))
    assert 'a:' in problems and 'b: missing' in problems and 'c: in' in problems
    # keyed by the bare name: rcl would not give it to the node under a namespace
    bare = tmp_path / 'bare.yaml'
    bare.write_text('n:\n  ros__parameters:\n    a: 1\n    b: x\n')
    (problem,) = table_disagreements(rows, bare, 'n')
    assert "not keyed '/**/n'" in problem and 'namespace' in problem
    assert params_section({'/n': {'ros__parameters': {'a': 1}}}, 'n') == {'a': 1}
    assert params_section({'n': {'ros__parameters': None}}, 'n') is None


def test_declare_on_a_real_node_validates_and_refuses_unknown_names():
    from glory_common.node import declare
    import rclpy
    from rclpy.node import Node

    rows = [Param('rate', 10.0, 'rate', min=0.0, min_open=True), Param('name', 'a', 'name')]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=['x', '--ros-args', '-p', 'rate:=5'])
    try:
        node = Node('glory_common_test', context=ctx)
        values = declare(node, rows)
        assert values == {'rate': 5.0, 'name': 'a'}
        assert node.get_parameter('rate').get_parameter_value().integer_value == 5
        result = node.set_parameters([rclpy.parameter.Parameter('rate', value=1.0)])
        assert not result[0].successful  # read-only unless the row is dynamic
        node.destroy_node()
        for argv, match in [
            (['rate:=-1.0'], "'rate'.*out of range"),
            (['rate:=fast'], "'rate'.*not a number"),
            (['ratee:=1.0'], "unknown parameter 'ratee'"),
        ]:
            args = ['x', '--ros-args'] + [a for v in argv for a in ('-p', v)]
            ctx2 = rclpy.Context()
            rclpy.init(context=ctx2, args=args)
            try:
                node = Node('glory_common_test', context=ctx2)
                with pytest.raises(ParamError, match=match):
                    declare(node, rows)
                node.destroy_node()
            finally:
                rclpy.shutdown(context=ctx2)
    finally:
        rclpy.shutdown(context=ctx)


def test_an_empty_list_default_and_override_declare_as_empty_lists():
    from glory_common.node import declare
    import rclpy
    from rclpy.node import Node

    rows = [Param('arena', [], 'polygon', item='float', unit='m')]
    for args, want in [([], []), (['-p', 'arena:=[1.0, 2.0]'], [1.0, 2.0])]:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=['x', '--ros-args', *args] if args else ['x'])
        try:
            node = Node('glory_common_empty_list', context=ctx)
            assert declare(node, rows) == {'arena': want}
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)


def test_fill_defaults_takes_a_block_only_where_the_value_is_still_the_default():
    table = [
        Param('com_offset', [0.0, 0.0, 0.0], 'COM', unit='m', lengths=(3,), min=-0.2, max=0.2),
        Param('latency', 0.0, 'camera latency', unit='s', min=0.0, max=0.5),
        Param('seed', 0, 'seed', min=0),
    ]
    values = {'com_offset': [0.0, 0.0, 0.0], 'latency': 0.0, 'seed': 7}
    block = {'com_offset': [0.001, 0, -0.002], 'latency': 0.03, 'seed': 1}
    assert fill_defaults(table, values, block, 'fitted.yaml: node') == ['com_offset', 'latency']
    assert values == {'com_offset': [0.001, 0.0, -0.002], 'latency': 0.03, 'seed': 7}
    with pytest.raises(ParamError, match=r"fitted.yaml: node: 'friction' is no parameter"):
        fill_defaults(table, dict(values), {'friction': 1.0}, 'fitted.yaml: node')
    with pytest.raises(ParamError, match=r'fitted.yaml: node: .*latency'):
        fill_defaults(table, {'latency': 0.0}, {'latency': 2.0}, 'fitted.yaml: node')


def test_the_hint_names_the_way_the_node_was_started(monkeypatch):
    from glory_common.params import RUNNER_NODE_ENV, set_hint

    rate = Param('rate', 10.0, 'publish rate', unit='Hz', min=0.0, min_open=True)
    monkeypatch.delenv(RUNNER_NODE_ENV, raising=False)
    assert set_hint('port', 'N') == '-p port:=N'
    with pytest.raises(ParamError, match=r'set it with -p rate:=VALUE$'):
        validate(rate, -1.0)
    monkeypatch.setenv(RUNNER_NODE_ENV, 'viewer')  # what bringup.py gives each node it starts
    assert set_hint('port', 'N') == '--param viewer.port:=N'
    with pytest.raises(ParamError, match=r'set it with --param viewer.rate:=VALUE$'):
        validate(rate, -1.0)


def test_make_dynamic_marks_named_rows_and_refuses_a_typo():
    from glory_common.params import make_dynamic

    rows = [Param('rate', 10.0, 'rate', min=0.0, min_open=True), Param('topic', 'a', 'topic')]
    marked = make_dynamic(rows, 'from the next period', {'rate': 'only how often'})
    assert [(p.name, p.dynamic) for p in marked] == [('rate', True), ('topic', False)]
    assert marked[0].description == 'rate (only how often)'
    assert 'dynamic, from the next period' in marked[0].help_line()
    with pytest.raises(TypeError, match='rat'):
        make_dynamic(rows, 'x', {'rat': 'typo'})
    with pytest.raises(TypeError, match='applies'):
        Param('rate', 1.0, 'rate', min=0.0, dynamic=True)


def _node_with(rows, on_change):
    from glory_common.node import declare
    import rclpy
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=['x'])
    node = Node('glory_common_dynamic', context=ctx)
    return ctx, node, declare(node, rows, on_change)


def test_ros2_param_set_on_a_dynamic_row_is_validated_by_the_same_row_and_applied(monkeypatch):
    from glory_common.params import RUNNER_NODE_ENV, make_dynamic
    import rclpy
    from rclpy.parameter import Parameter

    monkeypatch.setenv(RUNNER_NODE_ENV, 'planner')
    rows = make_dynamic(
        [
            Param('speed', 0.2, 'cruise speed', unit='m/s', min=0.0, min_open=True, max=1.0),
            Param('limit', 0.5, 'speed limit', unit='m/s', min=0.0, max=1.0),
            Param('step_rate', 100.0, 'steps per second', min=1.0, max=1000.0),
        ],
        'at the next goal',
        {'speed': 'planned per goal', 'limit': 'planned per goal'},
    )
    applied = []

    def on_change(changes):
        merged = {**values, **changes}
        if merged['speed'] > merged['limit']:  # a check across rows, as a config makes
            raise ParamError(f"parameter 'speed': {merged['speed']} is above limit")
        applied.append(dict(changes))

    ctx, node, values = _node_with(rows, on_change)
    try:
        desc = node.describe_parameter('speed')
        assert not desc.read_only and 'takes effect at the next goal' in desc.description
        fixed = node.describe_parameter('step_rate')
        assert fixed.read_only
        assert 'restart it with --param planner.step_rate:=VALUE' in fixed.description

        (ok,) = node.set_parameters([Parameter('speed', value=0.1)])
        assert ok.successful and applied == [{'speed': 0.1}] and values['speed'] == 0.1

        (bad,) = node.set_parameters([Parameter('speed', value=2.0)])
        with pytest.raises(ParamError) as exc:
            validate(rows[0], 2.0)
        assert not bad.successful and bad.reason == str(exc.value)  # the same one line
        assert node.get_parameter('speed').value == 0.1 and values['speed'] == 0.1

        (combo,) = node.set_parameters([Parameter('speed', value=0.8)])  # above the limit
        assert not combo.successful and combo.reason == "parameter 'speed': 0.8 is above limit"
        assert node.get_parameter('speed').value == 0.1 and len(applied) == 1

        (ro,) = node.set_parameters([Parameter('step_rate', value=50.0)])
        assert not ro.successful
        assert ro.reason == (
            "parameter 'step_rate' is read-only while the node runs (fixed at start); "
            'restart it with --param planner.step_rate:=VALUE'
        )
        assert node.get_parameter('step_rate').value == 100.0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_a_dynamic_row_needs_a_point_to_apply_it():
    from glory_common.node import declare
    import rclpy
    from rclpy.node import Node

    rows = [Param('rate', 1.0, 'rate', min=0.1, dynamic=True, applies='at once')]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=['x'])
    try:
        node = Node('glory_common_no_apply', context=ctx)
        with pytest.raises(TypeError, match='on_change'):
            declare(node, rows)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
