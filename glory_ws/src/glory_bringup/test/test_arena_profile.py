"""The arena profile's per-robot nodes (issue 26 phase B): expansion for 1, 3 and 4 robots,
names, namespaces and parameters, per-robot ``--param`` targets, bad robot counts and a
``${robot}`` outside a per-robot node refused in one line (pure: command lines, no processes).
"""

from pathlib import Path

from glory_bringup.bringup_cli import main
from glory_bringup.command_lines import LaunchOptions, build_commands
from glory_bringup.enclaves import enclave_names, with_enclaves
from glory_bringup.profiles import ProfileError, load_profiles, parse_overrides, parse_variables
from glory_common.params import RUNNER_NODE_ENV
import pytest

ARENA = load_profiles()['arena']


def commands(robots: str | None = None, params=(), ns: str = '', respawn=None):
    """The arena's commands as bringup.py builds them (the two shared scripts may not exist in
    this tree yet: check_files=False, as a dry run)."""
    sets = [] if robots is None else [f'robots={robots}']
    options = LaunchOptions(
        namespace=ns,
        overrides=parse_overrides(list(params), ARENA),
        variables=parse_variables(sets, ARENA),
        python='py',
        respawn=respawn or {},
    )
    return {c.name: c for c in build_commands(ARENA, options, check_files=False)}


def ros_params(argv) -> dict[str, list[str]]:
    """Every ``-p key:=value`` of an argv, in order, by key."""
    out: dict[str, list[str]] = {}
    for flag, arg in zip(argv, argv[1:], strict=False):
        if flag == '-p':
            key, _, value = arg.partition(':=')
            out.setdefault(key, []).append(value)
    return out


def remaps(argv) -> list[str]:
    return [arg for flag, arg in zip(argv, argv[1:], strict=False) if flag == '-r']


@pytest.mark.parametrize('robots', [1, 3, 4])
def test_one_planner_per_robot_in_its_namespace(robots):
    cmds = commands(str(robots))
    names = [f'robot{k}' for k in range(1, robots + 1)]
    assert list(cmds) == ['arena_sim', 'arena_tracker', *(f'{r}.planner' for r in names)]
    arena = "['" + "', '".join(names) + "']"
    for name, cmd in cmds.items():
        p = ros_params(cmd.argv)
        assert p['arena_robots'] == [arena], (name, p)  # a string array, not one string
        assert cmd.env[RUNNER_NODE_ENV] == name  # hints say --param robot2.planner.KEY:=V
    sim, tracker = cmds['arena_sim'], cmds['arena_tracker']
    assert sim.argv[1].endswith('glory_sim/scripts/arena_sim_node.py')
    assert tracker.argv[1].endswith('glory_vision/scripts/arena_tracker_node.py')
    assert (sim.node, tracker.node) == ('/glory_arena_sim', '/glory_arena_tracker')
    assert remaps(sim.argv) == [] and remaps(tracker.argv) == []  # shared: no namespace
    assert 'use_sim_time' not in ros_params(sim.argv)  # the simulator is the clock
    assert ros_params(tracker.argv)['use_sim_time'] == ['true']
    # the simulated arena's control path at one niceness, no real-time policy (profiles.yaml,
    # class shared: with SCHED_RR the tracker, lowest, starved and every robot braked)
    for cmd in (sim, tracker):
        assert (cmd.scheduling.name, cmd.scheduling.policy, cmd.scheduling.nice) == (
            'shared',
            'other',
            -5,
        )
    for robot in names:
        planner = cmds[f'{robot}.planner']
        assert planner.argv[1].endswith('glory_planner/scripts/planner_node.py')
        assert remaps(planner.argv) == [f'__ns:=/{robot}']
        assert planner.node == f'/{robot}/glory_planner'  # the commander the simulator takes
        assert ros_params(planner.argv)['use_sim_time'] == ['true']
        assert (planner.scheduling.name, planner.scheduling.policy) == ('shared', 'other')


def test_default_is_three_robots_and_the_list_shows_the_expanded_graph(capsys):
    assert [n for n in commands() if n.endswith('.planner')] == [
        'robot1.planner',
        'robot2.planner',
        'robot3.planner',
    ]
    assert main(['arena', '--dry-run', '--set', 'robots=2']) == 0
    out = capsys.readouterr().out
    assert 'planner        glory_planner/scripts/planner_node.py  (per robot' in out
    lines = [ln for ln in out.splitlines() if ln.startswith('robot')]
    assert [ln.split(':')[0] for ln in lines] == ['robot1.planner', 'robot2.planner']
    assert '__ns:=/robot2' in lines[1] and "arena_robots:=['robot1', 'robot2']" in lines[1]


def test_a_per_robot_param_reaches_that_robot_only():
    cmds = commands(
        '3',
        [
            'robot2.planner.cruise_fraction:=0.5',
            'planner.cruise_fraction:=0.7',
            'arena_sim.image_noise:=2.0',
        ],
    )
    fraction = {n: ros_params(c.argv).get('cruise_fraction') for n, c in cmds.items()}
    assert fraction == {
        'arena_sim': None,
        'arena_tracker': None,
        'robot1.planner': ['0.7'],
        'robot2.planner': ['0.5'],  # the robot's own replaces every robot's
        'robot3.planner': ['0.7'],
    }
    assert ros_params(cmds['arena_sim'].argv)['image_noise'] == ['2.0']


def test_respawn_per_robot_and_for_all():
    cmds = commands('3', respawn={'planner': True, 'robot2.planner': False})
    assert [cmds[f'robot{k}.planner'].respawn is not None for k in (1, 2, 3)] == [1, 0, 1]
    with pytest.raises(ProfileError, match=r'robot4 is not a robot of this arena.*robot3'):
        commands('3', respawn={'robot4.planner': True})


def test_ns_puts_the_arena_under_it():
    cmds = commands('2', ns='lab')
    assert remaps(cmds['arena_sim'].argv) == ['__ns:=/lab']
    assert remaps(cmds['robot2.planner'].argv) == ['__ns:=/lab/robot2']
    assert cmds['robot2.planner'].node == '/lab/robot2/glory_planner'


@pytest.mark.parametrize('bad', ['0', '5', 'x', '-1', '2.5', ''])
def test_a_robot_count_outside_1_to_4_is_one_line(bad):
    with pytest.raises(ProfileError) as err:
        commands(bad)
    text = str(err.value)
    assert f'--set robots={bad}:' in text and '1..4' in text and '\n' not in text


def test_bringup_refuses_a_bad_count_and_a_robot_beyond_the_arena(capsys):
    assert main(['arena', '--set', 'robots=5']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('bringup: --set robots=5:') and '1..4' in err and '\n' not in err
    assert main(['arena', '--dry-run', '--set', 'robots=2', '--param', 'robot3.planner.x:=1']) == 2
    assert 'robot3 is not a robot of this arena (robot1 .. robot2' in capsys.readouterr().err


@pytest.mark.parametrize(
    ('param', 'match'),
    [
        ('robot2.arena_sim.x:=1', "'arena_sim' of profile 'arena' is shared"),
        ('robot9.planner.x:=1', 'robot9 is not a robot of this arena'),
        ('robot2.plan.x:=1', "no node 'robot2.plan'.*per robot: robotK.planner"),
        ('robot2.planner:=1', 'expected NODE.KEY:=VALUE'),
    ],
)
def test_bad_per_robot_targets_are_named(param, match):
    with pytest.raises(ProfileError, match=match):
        parse_overrides([param], ARENA)


def write(tmp_path: Path, nodes: str, variables: str = '{robots: 2}') -> Path:
    path = tmp_path / 'profiles.yaml'
    path.write_text(f'profiles:\n  p:\n    variables: {variables}\n    nodes:\n{nodes}')
    return path


def test_robot_placeholder_inside_a_per_robot_node_and_refused_outside(tmp_path):
    ok = write(
        tmp_path,
        "      - {name: s, script: s.py, params: {who: '${arena_robots}'}}\n"
        '      - {name: b, script: b.py, per_robot: true,\n'
        "         params: {key_file: '~/${robot}.key', tag: 'of ${arena_robots}'}}\n",
    )
    cmds = build_commands(load_profiles(ok)['p'], LaunchOptions(python='py'), check_files=False)
    by = {c.name: ros_params(c.argv) for c in cmds}
    assert by['robot2.b']['key_file'] == ['~/robot2.key']
    assert by['robot1.b']['tag'] == ['of [robot1, robot2]']  # inside a text: the text
    assert by['s']['who'] == ["['robot1', 'robot2']"]
    bad = write(tmp_path, "      - {name: s, script: s.py, args: ['--key', '${robot}.key']}\n")
    with pytest.raises(ProfileError) as err:
        load_profiles(bad)
    text = str(err.value)
    assert "node 's': ${robot} is known in a per_robot node only" in text and '\n' not in text


@pytest.mark.parametrize(
    ('nodes', 'variables', 'match'),
    [
        ('      - {name: b, script: b.py, per_robot: true}\n', '{}', 'need the variable "robots"'),
        ('      - {name: robot2, script: b.py}\n', '{robots: 2}', "'robot2' is a robot's name"),
        ('      - {name: b, script: b.py}\n', '{robot: x}', "variable 'robot' is the runner's"),
        ('      - {name: b, script: b.py, per_robot: yes please}\n', '{robots: 2}', 'per_robot'),
    ],
)
def test_bad_arena_profiles_are_refused_when_read(tmp_path, nodes, variables, match):
    with pytest.raises(ProfileError, match=match):
        load_profiles(write(tmp_path, nodes, variables))


def test_per_robot_enclaves():
    names = enclave_names([ARENA])
    assert {f'/glory/robot{k}/planner' for k in (1, 2, 3, 4)} <= set(names)
    assert '/glory/arena_sim' in names and '/glory/robot1.planner' not in names
    secured = with_enclaves(list(commands('2').values()), {'ROS_SECURITY_ENABLE': 'true'})
    enclaves = {c.name: c.env['ROS_SECURITY_ENCLAVE_OVERRIDE'] for c in secured}
    assert enclaves['robot2.planner'] == '/glory/robot2/planner'
    assert set(enclaves.values()) <= set(names)


def test_the_lockstep_arena_is_the_arena_with_the_simulator_as_the_clock():
    """``arena-lockstep``: the same nodes as ``arena`` (one planner per robot, on_exit ignore),
    the simulator in lockstep waiting for the tracker and every planner, reliable images."""
    lock = load_profiles()['arena-lockstep']
    options = LaunchOptions(variables=parse_variables(['robots=3'], lock), python='py')
    cmds = {c.name: c for c in build_commands(lock, options, check_files=False)}
    assert list(cmds) == list(commands('3'))
    sim = ros_params(cmds['arena_sim'].argv)
    assert sim['lockstep'] == ['true'] and sim['image_reliability'] == ['reliable'], sim
    assert sim['expect_tracker'] == ['true'] and sim['expect_planner'] == ['true'], sim
    assert ros_params(cmds['arena_tracker'].argv)['image_reliability'] == ['reliable']
    for k in (1, 2, 3):
        planner = cmds[f'robot{k}.planner']
        assert planner.on_exit == 'ignore' and f'__ns:=/robot{k}' in remaps(planner.argv)
        assert ros_params(planner.argv)['use_sim_time'] == ['true']


def test_the_radio_arena_gives_each_robot_its_own_pty_key_and_commander():
    """``arena-radio``: per robot its planner, radio bridge and emulator in /robotK, the two
    linked by robot K's own pty pair (``robot_pty_pairs``: ``${radio.bridge}`` is robot K's),
    one key file (its counter file beside it) per robot; the simulator executes each robot's
    applied steps from its emulator only. Dry run: the pairs are placeholders."""
    radio = load_profiles()['arena-radio']
    assert radio.variables['robots'] == '2' and dict(radio.robot_pty_pairs) == {
        'radio': ('bridge', 'mcu')
    }
    pty = {f'robot{k}.radio.{e}': f'/dev/pts/{k}{e}' for k in (1, 2, 3) for e in ('bridge', 'mcu')}
    options = LaunchOptions(variables=parse_variables(['robots=3'], radio), python='py')
    cmds = {c.name: c for c in build_commands(radio, options, pty, check_files=False)}
    per = ('planner', 'radio_bridge', 'mcu_emulator')
    assert list(cmds) == ['arena_sim', 'arena_tracker'] + [
        f'robot{k}.{n}' for n in per for k in (1, 2, 3)
    ]
    sim = ros_params(cmds['arena_sim'].argv)
    assert sim['motor_topic'] == ['glory/mcu/applied'] and sim['commander'] == ['mcu_emulator']
    assert sim['stop_sequence_topic'] == ["''"] and sim['command_max_age'] == ['0.5'], sim
    keys = set()
    for k in (1, 2, 3):
        bridge = ros_params(cmds[f'robot{k}.radio_bridge'].argv)
        emu = ros_params(cmds[f'robot{k}.mcu_emulator'].argv)
        assert bridge['port'] == [f'/dev/pts/{k}bridge'] and emu['port'] == [f'/dev/pts/{k}mcu']
        assert bridge['key_file'] == emu['key_file'] == [f'~/.cache/glory/sim_radio_robot{k}.key']
        assert bridge['commander'] == ['glory_planner']
        for n in per:
            assert remaps(cmds[f'robot{k}.{n}'].argv) == [f'__ns:=/robot{k}']
            assert cmds[f'robot{k}.{n}'].scheduling.name == 'shared'
        keys.add(bridge['key_file'][0])
    assert len(keys) == 3


def test_robot_pty_pairs_are_per_robot_and_refused_where_they_cannot_be(tmp_path):
    ok = tmp_path / 'ok.yaml'
    ok.write_text(
        'profiles:\n  p:\n    robot_pty_pairs: {link: [a, b]}\n    variables: {robots: 2}\n'
        '    nodes:\n'
        "      - {name: x, script: x.py, per_robot: true, params: {port: '${link.a}'}}\n"
        "      - {name: y, script: y.py, per_robot: true, params: {port: '${link.b}'}}\n"
    )
    prof = load_profiles(ok)['p']
    from glory_bringup.arena_roster import robot_pty_pairs

    assert robot_pty_pairs(prof, 2) == {'robot1.link': ('a', 'b'), 'robot2.link': ('a', 'b')}
    pty = {f'robot{k}.link.{e}': f'/dev/pts/{k}{e}' for k in (1, 2) for e in 'ab'}
    cmds = {c.name: c for c in build_commands(prof, LaunchOptions(python='py'), pty, False)}
    assert ros_params(cmds['robot2.x'].argv)['port'] == ['/dev/pts/2a']
    assert ros_params(cmds['robot1.y'].argv)['port'] == ['/dev/pts/1b']
    cases = [
        (  # a shared node cannot name a robot's pair
            '    robot_pty_pairs: {link: [a, b]}\n    variables: {robots: 2}\n    nodes:\n'
            "      - {name: x, script: x.py, params: {port: '${link.a}'}}\n"
            '      - {name: y, script: y.py, per_robot: true}\n',
            'link.a',
        ),
        (
            '    robot_pty_pairs: {link: [a, b]}\n    nodes:\n      - {name: x, script: x.py}\n',
            'no per_robot node',
        ),
        (
            '    robot_pty_pairs: {link: [a]}\n    variables: {robots: 2}\n    nodes:\n'
            '      - {name: y, script: y.py, per_robot: true}\n',
            'robot_pty_pairs.link must be a list of two end names',
        ),
        (
            '    pty_pairs: {link: [a, b]}\n    robot_pty_pairs: {link: [a, b]}\n'
            '    variables: {robots: 2}\n    nodes:\n'
            '      - {name: y, script: y.py, per_robot: true}\n',
            "'link' is in pty_pairs and robot_pty_pairs",
        ),
    ]
    for k, (body, match) in enumerate(cases):
        path = tmp_path / f'bad{k}.yaml'
        path.write_text('profiles:\n  p:\n' + body)
        with pytest.raises(ProfileError, match=match) as err:
            build_commands(load_profiles(path)['p'], LaunchOptions(python='py'), {}, False)
        assert '\n' not in str(err.value)


def test_bringup_dry_run_lists_each_robots_own_pty_pair(capsys):
    assert main(['arena-radio', '--set', 'robots=2', '--dry-run']) == 0
    out = capsys.readouterr().out
    assert 'port:=<pty robot1.radio.bridge>' in out and 'port:=<pty robot2.radio.mcu>' in out
