"""Profile loading and command-line building (pure, no processes)."""

from dataclasses import replace
from pathlib import Path

from glory_bringup.command_lines import LaunchOptions, build_commands, format_param
from glory_bringup.profiles import (
    ProfileError,
    load_profiles,
    normalize_namespace,
    parse_overrides,
)
import pytest

SHIPPED = load_profiles()


def fake_src(tmp_path: Path) -> Path:
    """A source tree with one package: an entry script and three config files."""
    pkg = tmp_path / 'src' / 'pkg_a'
    (pkg / 'scripts').mkdir(parents=True)
    (pkg / 'config').mkdir()
    (pkg / 'package.xml').write_text('<package/>')
    (pkg / 'scripts' / 'node_a.py').write_text('print(1)\n')
    (pkg / 'config' / 'a_params.yaml').write_text('node_a:\n  ros__parameters:\n    rate: 5\n')
    (pkg / 'config' / 'b_all.yaml').write_text(
        '/**:\n  ros__parameters:\n    use_sim_time: true\n'
    )
    (pkg / 'config' / 'geometry.yaml').write_text('robot:\n  radius: 0.29\n')  # not ROS params
    return tmp_path / 'src'


def write_profiles(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'profiles.yaml'
    path.write_text(text)
    return path


def test_shipped_profiles_cover_the_issue():
    assert {'sim', 'sim-radio', 'real', 'replay', 'sim-free', 'sim-lockstep'} <= set(SHIPPED)
    for name in ('sim', 'sim-free', 'sim-radio', 'sim-lockstep'):  # all on the sim's /clock
        for node in SHIPPED[name].nodes:
            assert bool(node.params.get('use_sim_time')) == (node.name != 'sim'), (name, node)
    sim = {n.name: n for n in SHIPPED['sim'].nodes}
    assert {'sim', 'tracker', 'planner', 'markers'} <= set(sim)
    radio = SHIPPED['sim-radio']
    assert radio.pty_pairs == {'radio': ('bridge', 'mcu')}
    nodes = {n.name: n for n in radio.nodes}
    assert nodes['sim'].params['motor_topic'] == 'glory/mcu/applied'  # relative: follows --ns
    assert nodes['radio_bridge'].package == 'glory_radio'
    assert nodes['radio_bridge'].script == 'radio_bridge_node.py'
    assert nodes['mcu_emulator'].script == 'mcu_emulator.py'
    for profile in SHIPPED.values():
        for node in profile.nodes:
            assert node.package and node.package.startswith('glory_'), node


def test_sim_radio_ports_are_the_pty_paths():
    cmds = build_commands(
        SHIPPED['sim-radio'],
        LaunchOptions(),
        {'radio.bridge': '/dev/pts/7', 'radio.mcu': '/dev/pts/8'},
        check_files=False,
    )
    by = {c.name: c.argv for c in cmds}
    assert 'port:=/dev/pts/7' in by['radio_bridge']
    assert 'port:=/dev/pts/8' in by['mcu_emulator']
    assert 'motor_topic:=glory/mcu/applied' in by['sim']


def test_command_line_order_files_then_profile_params_then_overrides_then_ns(tmp_path):
    src = fake_src(tmp_path)
    path = write_profiles(
        tmp_path,
        'profiles:\n  p:\n    nodes:\n'
        '      - {name: a, package: pkg_a, script: node_a.py, params: {rate: 7, tag: x}}\n',
    )
    profile = load_profiles(path)['p']
    opts = LaunchOptions(
        namespace='robot1/',
        overrides=parse_overrides(['a.rate:=9'], profile),
        python='py',
        src_root=src,
    )
    (cmd,) = build_commands(profile, opts)
    cfg = src / 'pkg_a' / 'config'
    assert cmd.argv == (
        'py',
        str(src / 'pkg_a' / 'scripts' / 'node_a.py'),
        '--ros-args',
        '--params-file',
        str(cfg / 'a_params.yaml'),
        '--params-file',
        str(cfg / 'b_all.yaml'),
        '-p',
        'rate:=7',
        '-p',
        'tag:=x',
        '-p',
        'rate:=9',
        '-r',
        '__ns:=/robot1',
    )


def test_explicit_params_files_must_exist(tmp_path):
    src = fake_src(tmp_path)
    path = write_profiles(
        tmp_path,
        'profiles:\n  p:\n    nodes:\n'
        '      - {name: a, package: pkg_a, script: node_a.py, params_files: [nope.yaml]}\n',
    )
    with pytest.raises(ProfileError, match='params file .*nope.yaml does not exist'):
        build_commands(load_profiles(path)['p'], LaunchOptions(src_root=src))


def test_missing_script_and_unknown_package_are_named(tmp_path):
    src = fake_src(tmp_path)
    path = write_profiles(
        tmp_path,
        'profiles:\n  p:\n    nodes:\n      - {name: a, package: pkg_a, script: gone.py}\n'
        '  q:\n    nodes:\n      - {name: b, package: no_such_pkg_xyz, script: x.py}\n',
    )
    profiles = load_profiles(path)
    with pytest.raises(ProfileError, match="node 'a'.*gone.py does not exist"):
        build_commands(profiles['p'], LaunchOptions(src_root=src))
    with pytest.raises(ProfileError, match="package 'no_such_pkg_xyz' not found"):
        build_commands(profiles['q'], LaunchOptions(src_root=src))


def test_unknown_placeholder_is_an_error_that_says_how_to_set_it():
    no_defaults = replace(SHIPPED['replay'], variables={})
    with pytest.raises(ProfileError, match=r'\$\{bag\}.*--set bag=VALUE'):
        build_commands(no_defaults, LaunchOptions(), check_files=False)


def test_bad_files_and_bad_overrides(tmp_path):
    with pytest.raises(ProfileError, match='not valid YAML'):
        load_profiles(write_profiles(tmp_path, 'profiles: [\n'))
    with pytest.raises(ProfileError, match='does not exist'):
        load_profiles(tmp_path / 'missing.yaml')
    with pytest.raises(ProfileError, match='duplicate node names'):
        load_profiles(
            write_profiles(
                tmp_path,
                'profiles:\n  p:\n    nodes: [{name: a, script: x}, {name: a, script: y}]\n',
            )
        )
    with pytest.raises(ProfileError, match='on_exit'):
        load_profiles(
            write_profiles(
                tmp_path, 'profiles:\n  p:\n    nodes: [{name: a, script: x, on_exit: no}]\n'
            )
        )
    sim = SHIPPED['sim']
    with pytest.raises(ProfileError, match='NODE.KEY:=VALUE'):
        parse_overrides(['planner.rate=3'], sim)
    with pytest.raises(ProfileError, match="no node 'plan'"):
        parse_overrides(['plan.rate:=3'], sim)


def test_namespaces_and_param_formatting():
    assert normalize_namespace('') == ''
    assert normalize_namespace('robot1') == '/robot1'
    assert normalize_namespace('/a/b/') == '/a/b'
    with pytest.raises(ProfileError):
        normalize_namespace('1robot')
    assert format_param(True) == 'true'
    assert format_param([1.0, 2, 'a']) == "[1.0, 2, 'a']"
    assert format_param('') == "''"
    assert format_param(0.1) == '0.1'
    assert format_param('0') == "'0'"  # a camera index given as a string stays a string
    assert format_param('true') == "'true'"
    assert format_param('/dev/ttyUSB0') == '/dev/ttyUSB0'
    real = build_commands(SHIPPED['real'], LaunchOptions(), check_files=False)
    tracker = next(c for c in real if c.name == 'tracker')
    assert "source:='0'" in tracker.argv


def test_real_profile_respawns_the_tracker_and_markers_only():
    real = {n.name: n for n in SHIPPED['real'].nodes}
    assert real['tracker'].respawn is not None and real['markers'].respawn is not None
    assert real['planner'].respawn is None and real['radio_bridge'].respawn is None
    for name in ('sim', 'sim-radio', 'sim-lockstep', 'sim-free'):  # tests: stop on a death
        assert all(n.respawn is None for n in SHIPPED[name].nodes), name


def test_respawn_policy_parsing_and_backoff(tmp_path):
    path = write_profiles(
        tmp_path,
        'profiles:\n  p:\n    nodes:\n'
        '      - {name: a, script: a.py, respawn: true, respawn_delay: 0.5,\n'
        '         respawn_backoff: 3, respawn_max_delay: 4, respawn_limit: 7,\n'
        '         respawn_reset: 60, respawn_standby: false}\n'
        '      - {name: b, script: b.py}\n',
    )
    profile = load_profiles(path)['p']
    a, b = profile.nodes
    assert b.respawn is None
    policy = a.respawn
    assert (policy.delay, policy.backoff, policy.max_delay, policy.limit) == (0.5, 3.0, 4.0, 7)
    assert (policy.reset_after, policy.standby) == (60.0, False)
    assert [policy.delay_before(n) for n in (1, 2, 3)] == [0.5, 1.5, 4.0]
    cmds = build_commands(
        profile, LaunchOptions(respawn={'b': True, 'a': False}, python='py'), check_files=False
    )
    assert cmds[0].respawn is None and cmds[1].respawn is not None
    assert cmds[1].respawn.standby and cmds[1].respawn.reset_after == 10.0  # the defaults
    with pytest.raises(ProfileError, match="no node 'c'"):
        build_commands(profile, LaunchOptions(respawn={'c': True}), check_files=False)


@pytest.mark.parametrize(
    'node',
    [
        '{name: a, script: a.py, respawn: yes please}',
        '{name: a, script: a.py, respawn: true, respawn_delay: -1}',
        '{name: a, script: a.py, respawn: true, respawn_backoff: 0.5}',
        '{name: a, script: a.py, respawn: true, respawn_limit: 1.5}',
        '{name: a, script: a.py, respawn: true, respawn_reset: -1}',
        '{name: a, script: a.py, respawn: true, respawn_standby: maybe}',
        '{name: a, script: a.py, respawn_standby: true}',
        '{name: a, script: a.py, respawn_delay: 1.0}',
    ],
)
def test_bad_respawn_settings_are_named(tmp_path, node):
    path = write_profiles(tmp_path, f'profiles:\n  p:\n    nodes:\n      - {node}\n')
    with pytest.raises(ProfileError, match='respawn'):
        load_profiles(path)


def test_set_names_are_checked_against_the_profile(tmp_path):
    from glory_bringup.profiles import parse_variables

    replay = SHIPPED['replay']
    with pytest.raises(ProfileError, match="has no variable 'bagg'"):
        parse_variables(['bagg=x'], replay)
    with pytest.raises(ProfileError, match='needs --set bag='):
        parse_variables([], replay)
    with pytest.raises(ProfileError, match='does not exist'):
        parse_variables([f'bag={tmp_path / "none"}'], replay)
    assert parse_variables([f'bag={tmp_path}', 'rate=2'], replay) == {
        'bag': str(tmp_path),
        'rate': '2',
    }
    with pytest.raises(
        ProfileError, match=r"no variable 'camera' \(variables: robot_file, viewer\)"
    ):
        parse_variables(['camera=1'], SHIPPED['sim'])
