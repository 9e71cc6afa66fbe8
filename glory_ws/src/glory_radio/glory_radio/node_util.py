"""What only the radio nodes share: the protocol parameter rows, their /diagnostics name.

The rest of the house pattern (declare, diagnostics, --help, main) is ``glory_common.node``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from glory_common.params import Param, ParamError, make_dynamic, set_hint
from rclpy.node import Node

DEFAULT_KEY_FILE = '~/.config/glory/radio.key'

# Both ends must agree on these (docs/radio_protocol.md).
PROTOCOL_PARAMS = [
    Param(
        'protocol',
        'v2',
        "link protocol: 'v2' (authenticated, the default) or 'v1' (UNAUTHENTICATED, only for "
        'firmware that cannot be updated); same on both ends',
        choices=('v2', 'v1'),
    ),
    Param(
        'key_file',
        DEFAULT_KEY_FILE,
        'v2: file with the 128-bit link key, 32 hex digits on one line (mode 0600); the key '
        'is never logged',
    ),
    Param(
        'create_key',
        False,
        'v2: create key_file with a random key if it does not exist (simulation only; a real '
        "robot's key is provisioned)",
    ),
    Param(
        'allow_insecure_key_file',
        False,
        'v2: accept a key_file that others may read or write, a symlink, or one in a directory '
        'others may write (refused otherwise; logged as a warning when used)',
    ),
]
PROFILE_PARAMS = [
    Param(
        'crc',
        'crc16',
        "v1 frame CRC: 'crc16' (CRC-16/CCITT-FALSE) or 'crc32'; same on both ends",
        choices=('crc16', 'crc32'),
    ),
    Param(
        'history',
        0,
        'v1: frames repeat the previous status (0 or 1); same on both ends',
        min=0,
        max=1,
    ),
]


def key_paths(key_file: str, state_file: str, suffix: str) -> tuple[Path, Path]:
    """The key file and a state file next to it (``key_file + suffix`` when ``state_file`` is
    empty), both with ``~`` expanded."""
    key = Path(key_file).expanduser()
    state = Path(state_file).expanduser() if state_file else key.with_name(key.name + suffix)
    return key, state


# Port retry and diagnostics rows, the same on both nodes; the diagnostics period changes with
# ``ros2 param set`` (the link's rows stay read-only: both ends must agree on them).
PORT_PARAMS = make_dynamic(
    [
        Param(
            'reconnect_min',
            0.5,
            'first retry delay when the port is missing or lost',
            unit='s',
            min=0.01,
            max=60.0,
        ),
        Param(
            'reconnect_max',
            5.0,
            'retry delay cap; delays double up to it',
            unit='s',
            min=0.01,
            max=600.0,
        ),
        Param('diagnostics_period', 1.0, 'period of /diagnostics', unit='s', min=0.05, max=60.0),
    ],
    'from the next period',
    {'diagnostics_period': 'only how often /diagnostics is published'},
)


def check_port_params(p: dict[str, Any]) -> None:
    """ParamError when the retry delays are not ordered."""
    if p['reconnect_min'] > p['reconnect_max']:
        raise ParamError(
            f"parameter 'reconnect_min': {p['reconnect_min']} is above reconnect_max "
            f'{p["reconnect_max"]}; set {set_hint("reconnect_min")} below it'
        )


def load_link_key(node: Node, p: dict[str, Any], state_suffix: str, state_param: str):
    """The node's link key (created first with ``create_key``) and its state file's path.

    Raises KeyFileError (one line, never the key) for a missing, malformed or unsafe key file
    (``allow_insecure_key_file`` accepts an unsafe one, with a warning).
    """
    from glory_radio.keys import ensure_key_file, key_file_problem, load_key_file

    key_file, state = key_paths(p['key_file'], p[state_param], state_suffix)
    if p['create_key']:
        ensure_key_file(key_file)
    insecure = p['allow_insecure_key_file']
    key = load_key_file(key_file, insecure_ok=insecure)
    if insecure and (problem := key_file_problem(key_file)):
        node.get_logger().warning(
            f"key_file '{key_file}' {problem}; accepted because allow_insecure_key_file is set"
        )
    return key, state


def status_name(node: Node, base: str) -> str:
    """The /diagnostics status name of a radio node: ``base`` ('glory_radio: radio_bridge'),
    and in a namespace (an arena's /robotK) ``base: robotK``, as the arena's simulator and
    planners name theirs, so that each robot's bridge and emulator can be told apart."""
    ns = node.get_namespace().strip('/')
    return f'{base}: {ns}' if ns else base
