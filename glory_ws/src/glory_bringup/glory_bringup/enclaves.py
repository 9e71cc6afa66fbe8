"""SROS2 enclaves of the graph (issue 29, DDS security on the docker path). No rclpy.

Every node of a profile runs in its own enclave ``/glory/<node>`` (``/glory/planner``,
``/glory/tracker``, ...; robot K's planner of an arena ``/glory/robotK/planner``), and every
other Glory tool (``mission.py``, ``ros2``) in ``/glory/tools``. With
``ROS_SECURITY_ENABLE=true`` the runner gives each child its enclave
(``ROS_SECURITY_ENCLAVE_OVERRIDE``) unless the profile sets one; the docker entrypoint makes the
keystore and the enclaves (``ros2 security create_keystore`` / ``create_enclave``) from
:func:`enclave_names`, which it reads with ``python3 -m glory_bringup.enclaves PROFILES_YAML``.
The pip wheels' Fast DDS has no security; the image's (Jazzy's apt packages) has.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
import sys

from glory_common.arena_names import MAX_ROBOTS, robot_names

from .arena_roster import copy_name
from .command_lines import Command
from .profiles import Profile, load_profiles

ENABLE_ENV = 'ROS_SECURITY_ENABLE'
OVERRIDE_ENV = 'ROS_SECURITY_ENCLAVE_OVERRIDE'
ROOT = '/glory'
TOOLS = f'{ROOT}/tools'
# What rmw_dds_common looks for in an enclave directory (sros2 create_enclave writes them).
ENCLAVE_FILES = (
    'identity_ca.cert.pem',
    'cert.pem',
    'key.pem',
    'permissions_ca.cert.pem',
    'governance.p7s',
    'permissions.p7s',
)


def enclave_of(node: str) -> str:
    """The enclave of a profile's node: ``/glory/<node>``; robot K's copy of a per-robot node
    (``robot2.planner``, arena_roster) ``/glory/robot2/planner``."""
    return f'{ROOT}/{node.replace(".", "/")}'


def enclave_names(profiles: Iterable[Profile]) -> list[str]:
    """Every enclave the graph's processes use: one per node name of ``profiles`` (a per-robot
    node's for each of the most robots an arena runs), and tools."""
    names = set()
    for profile in profiles:
        for node in profile.nodes:
            robots = robot_names(MAX_ROBOTS) if node.per_robot else ('',)
            names |= {enclave_of(copy_name(robot, node.name)) for robot in robots}
    return sorted(names | {TOOLS})


def security_enabled(env: Mapping[str, str]) -> bool:
    return env.get(ENABLE_ENV, '').lower() == 'true'


def with_enclaves(commands: Sequence[Command], env: Mapping[str, str]) -> list[Command]:
    """``commands``, each with its node's enclave when security is enabled in ``env``."""
    if not security_enabled(env):
        return list(commands)
    return [
        c if OVERRIDE_ENV in c.env else replace(c, env={**c.env, OVERRIDE_ENV: enclave_of(c.name)})
        for c in commands
    ]


def missing_files(keystore: Path, enclaves: Iterable[str]) -> list[str]:
    """``enclave/file`` for every file an enclave lacks in ``keystore`` (empty: all there)."""
    out = []
    for enclave in enclaves:
        folder = keystore / 'enclaves' / enclave.strip('/')
        out += [f'{enclave}/{f}' for f in ENCLAVE_FILES if not (folder / f).is_file()]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m glory_bringup.enclaves PROFILES_YAML [--missing KEYSTORE]``: print the
    enclaves (one a line), or those that lack a file in KEYSTORE."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or len(args) not in (1, 3) or (len(args) == 3 and args[1] != '--missing'):
        print('usage: python -m glory_bringup.enclaves PROFILES_YAML [--missing KEYSTORE]')
        return 2
    names = enclave_names(load_profiles(args[0]).values())
    if len(args) == 3:
        missing = missing_files(Path(args[2]), names)
        names = sorted({m.rsplit('/', 1)[0] for m in missing})
    for name in names:
        print(name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
