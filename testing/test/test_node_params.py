"""Every parameter of every node refuses a wrong type and an out-of-range value (issue 13 §3).

Generated from the nodes' own tables: for each row of each node's ``PARAMS``, the node is
built with a value of the wrong type and (where the row has a range, choices or lengths) one
outside it, and must refuse with a ParamError naming the parameter before anything starts.
That part runs in-process (hundreds of cases). A sample of the same cases then starts the real
entry scripts: exit 2, and the parameter's name on one stderr line, no traceback.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path
import subprocess
import sys

from glory_common.params import Param, ParamError
import pytest
import rclpy
from rclpy.node import Node

SRC = Path(__file__).resolve().parents[2] / 'glory_ws' / 'src'
# (package, node module, entry script) of every node in the tree.
NODES = [
    ('glory_sim', 'glory_sim.sim_node', 'sim_node.py'),
    ('glory_sim', 'glory_sim.arena_sim_node', 'arena_sim_node.py'),
    ('glory_vision', 'glory_vision.tracker_node', 'tracker_node.py'),
    ('glory_planner', 'glory_planner.planner_node', 'planner_node.py'),
    ('glory_radio', 'glory_radio.radio_bridge_node', 'radio_bridge_node.py'),
    ('glory_radio', 'glory_radio.mcu_emulator_node', 'mcu_emulator.py'),
    ('glory_bringup', 'glory_bringup.view.markers_node', 'markers_node.py'),
    ('glory_bringup', 'glory_bringup.view.viewer_node', 'viewer_node.py'),
    ('glory_bringup', 'glory_bringup.host_clock_node', 'host_clock_node.py'),
    ('glory_bringup', 'glory_bringup.peer_watch_node', 'peer_watch_node.py'),
]


def _node_class(module) -> type[Node]:
    classes = [
        c
        for _, c in inspect.getmembers(module, inspect.isclass)
        if issubclass(c, Node) and c is not Node and c.__module__ == module.__name__
    ]
    assert len(classes) == 1, f'{module.__name__}: node classes {classes}'
    return classes[0]


def _ros_literal(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        return '[' + ', '.join(_ros_literal(v) for v in value) + ']'
    return repr(value)


def wrong_type(p: Param) -> str:
    """A -p value that parses to another type than the row's."""
    kind = p.kind if p.kind != 'list' else 'list'
    return {'bool': '7', 'int': 'text', 'float': 'text', 'str': '[1, 2]', 'list': 'true'}[kind]


def out_of_range(p: Param) -> str | None:
    """A -p value of the right type outside the row's range (None: the row has none)."""
    item = p.item_kind if p.kind == 'list' else p.kind
    if p.kind == 'list' and p.lengths:
        n = max(p.lengths) + 1
        filler = {'float': 0.0, 'int': 0, 'str': 'x', 'bool': False}[item]
        return _ros_literal([filler] * n)
    bad = None
    if p.min is not None:
        bad = p.min if p.min_open else p.min - 1
    elif p.max is not None:
        bad = p.max if p.max_open else p.max + 1
    elif p.choices:
        bad = 'no_such_choice'
    if bad is None:
        return None
    if item == 'int':
        bad = int(bad) if float(bad).is_integer() else int(bad) - 1
    elif item == 'float':
        bad = float(bad)
    return _ros_literal([bad] if p.kind == 'list' else bad)


def _cases():
    for package, module_name, script in NODES:
        module = importlib.import_module(module_name)
        for p in module.PARAMS:
            yield module_name, script, package, p, 'type', wrong_type(p)
            bad = out_of_range(p)
            if bad is not None:
                yield module_name, script, package, p, 'range', bad


CASES = list(_cases())


def test_the_generated_cases_cover_every_node_and_parameter():
    names = {(m, p.name) for m, _, _, p, _, _ in CASES}
    for _, module_name, _ in NODES:
        module = importlib.import_module(module_name)
        assert len(module.PARAMS) >= 3, module_name
        for p in module.PARAMS:
            assert (module_name, p.name) in names
    # Every scalar number has a range: a rate, period or count without one could busy-loop
    # (lists are coordinates: the cores check their shape).
    unbounded = [
        f'{m}:{p.name}'
        for m, _, _, p, _, _ in CASES
        if p.kind in ('int', 'float') and p.min is None and p.max is None
    ]
    assert not unbounded, unbounded


@pytest.mark.parametrize(
    ('module_name', 'param', 'what', 'value'),
    [(m, p, w, v) for m, _, _, p, w, v in CASES],
    ids=[f'{m.split(".")[-1]}-{p.name}-{w}' for m, _, _, p, w, _ in CASES],
)
def test_node_refuses_bad_value_before_anything_starts(
    module_name, param, what, value, ros_env, monkeypatch
):
    monkeypatch.setenv('ROS_DOMAIN_ID', ros_env['ROS_DOMAIN_ID'])
    # in-process and talking to nobody: no discovery traffic. A half-built node's participant
    # left to the garbage collector was destroyed later, under the feet of discovery callbacks
    # from other such participants, and Fast DDS's destroy_participant hung (seen once in 400)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    cls = _node_class(importlib.import_module(module_name))
    rclpy.init(args=['node', '--ros-args', '-p', f'{param.name}:={value}'])
    node = None
    try:
        with pytest.raises(ParamError) as exc:
            node = cls()
        text = str(exc.value)
        assert f"'{param.name}'" in text, text
        assert '\n' not in text
        node = _half_built(exc.tb, cls)
    finally:
        if node is not None:  # now, while its context lives, not at some later collection;
            Node.destroy_node(node)  # the base's: a subclass's expects a node built whole
        rclpy.try_shutdown()


def _half_built(tb, cls: type[Node]) -> Node | None:
    """The node instance whose constructor raised (its frame's ``self``), if it got that far."""
    while tb is not None:
        obj = tb.tb_frame.f_locals.get('self')
        if isinstance(obj, cls) and getattr(obj, '_Node__node', None) is not None:
            return obj
        tb = tb.tb_next
    return None


# One wrong type and one out-of-range value per node, through the real entry script.
SAMPLE = []
for _, module_name, _ in NODES:
    rows = [c for c in CASES if c[0] == module_name]
    SAMPLE += [c for c in rows if c[4] == 'type'][:1] + [c for c in rows if c[4] == 'range'][:1]


@pytest.mark.slow
@pytest.mark.parametrize(
    ('module_name', 'script', 'package', 'param', 'what', 'value'),
    SAMPLE,
    ids=[f'{s[0].split(".")[-1]}-{s[3].name}-{s[4]}' for s in SAMPLE],
)
def test_entry_script_exits_2_with_one_line(
    module_name, script, package, param, what, value, ros_env
):
    path = SRC / package / 'scripts' / script
    proc = subprocess.run(
        [sys.executable, str(path), '--ros-args', '-p', f'{param.name}:={value}'],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert 'Traceback' not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if f"'{param.name}'" in ln]
    assert len(lines) == 1, proc.stderr


# ---------------------------------------------------------------- ros2 param set (issue 27 §2)
# nodes built whole in-process with their defaults (the radio nodes need a serial port: their
# one dynamic row, diagnostics_period, is the same helper as every node's and is covered by
# the table checks); the viewer on a free port, the simulator without its camera
LIVE = {
    'glory_sim.sim_node': ['camera_rate:=0.0'],
    'glory_vision.tracker_node': [],
    'glory_planner.planner_node': [],
    'glory_bringup.view.markers_node': [],
    'glory_bringup.view.viewer_node': ['port:=0'],
}


def test_every_dynamic_row_says_when_it_applies_and_why():
    for _, module_name, _ in NODES:
        for p in importlib.import_module(module_name).PARAMS:
            if p.dynamic:
                assert p.applies and p.description.endswith(')'), (module_name, p.name)


def _other_valid(p: Param):
    """A valid value of the row other than its default (None: none simple to give)."""
    if p.kind == 'bool':
        return not p.default
    if p.kind == 'int':
        up = p.default + 2  # odd stays odd (a blur kernel)
        return up if p.max is None or up <= p.max else p.default - 2
    if p.kind == 'float':
        hi = p.max if p.max is not None else 2.0 * p.default + 1.0
        value = p.default + 0.25 * (hi - p.default)
        return value if value != p.default else None
    return None


@pytest.mark.parametrize('module_name', sorted(LIVE))
def test_ros2_param_set_takes_a_dynamic_value_refuses_a_bad_one_and_names_the_restart(
    module_name, ros_env, monkeypatch
):
    from glory_common.params import RUNNER_NODE_ENV, validate
    from rclpy.parameter import Parameter

    monkeypatch.setenv('ROS_DOMAIN_ID', ros_env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    monkeypatch.delenv(RUNNER_NODE_ENV, raising=False)
    module = importlib.import_module(module_name)
    cls = _node_class(module)
    rclpy.init(args=['node', '--ros-args', *[a for v in LIVE[module_name] for a in ('-p', v)]])
    node = None
    try:
        node = cls()
        for p in module.PARAMS:
            before = node.get_parameter(p.name).value
            if not p.dynamic:
                (res,) = node.set_parameters([Parameter(p.name, value=before)])
                assert not res.successful, p.name
                assert res.reason.endswith(f'restart it with -p {p.name}:=VALUE'), res.reason
                continue
            bad = out_of_range(p)
            if bad is not None:
                value = yaml_value(bad)
                (res,) = node.set_parameters([Parameter(p.name, value=value)])
                with pytest.raises(ParamError) as exc:
                    validate(p, value)
                assert not res.successful and res.reason == str(exc.value), p.name
                assert node.get_parameter(p.name).value == before, p.name
            good = _other_valid(p)
            if good is not None:
                (res,) = node.set_parameters([Parameter(p.name, value=good)])
                assert res.successful, (p.name, good, res.reason)
                assert node.get_parameter(p.name).value == good
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def yaml_value(text: str):
    import yaml

    return yaml.safe_load(text)
