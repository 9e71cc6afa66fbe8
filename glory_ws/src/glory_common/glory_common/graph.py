"""The rclpy side of "one graph per robot" (issue 24 Sec. 4): who is on the domain.

- :func:`nodes_found`: which of some fully qualified node names are on the domain, waiting
  ``window`` s for discovery (the runner's check before it starts a graph, and
  :func:`refuse_if_taken`, a node's own check before it is built);
- :func:`taken_message`: the one line that names the domain, the nodes found and the fix;
- :class:`PublisherList`: a topic's publishers as ``single_publisher.Publisher`` values for
  :class:`~glory_common.single_publisher.SinglePublisherGate`, listed again only when their
  count changes (or every ``refresh`` s), so that a message costs one graph count.

``GLORY_NAME_CHECK_S`` sets the discovery window (s; default :data:`NAME_CHECK_S`, 0 = no
check); the runner sets ``GLORY_NAMES_CHECKED=1`` for its children (it checked the whole graph
before starting it; a respawned node is the same node again).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import os
import time

from rclpy.node import Node

from glory_common.single_publisher import Publisher, SinglePublisherGate, qualify

NAME_CHECK_ENV = 'GLORY_NAME_CHECK_S'
CHECKED_ENV = 'GLORY_NAMES_CHECKED'
NAME_CHECK_S = 1.5  # s of discovery before a graph or a node starts (see docs/missions.md)
SETTLE_S = 0.5  # s without a new name, once one was found, before the others are given up
SETTLE_MAX_S = 3.0  # s after the first find at most


class NameTakenError(RuntimeError):
    """A node name of this graph is already on the domain (the message says which and why)."""


def name_check_window(env: dict[str, str] | None = None) -> float:
    """The discovery window [s] from ``GLORY_NAME_CHECK_S`` (0 when the runner checked)."""
    env = os.environ if env is None else env
    if env.get(CHECKED_ENV) == '1':
        return 0.0
    text = env.get(NAME_CHECK_ENV, '')
    try:
        return max(0.0, float(text)) if text else NAME_CHECK_S
    except ValueError:
        return NAME_CHECK_S


def domain_text(env: dict[str, str] | None = None) -> str:
    """'ROS_DOMAIN_ID 12' (or '0 (unset)')."""
    env = os.environ if env is None else env
    domain = env.get('ROS_DOMAIN_ID', '')
    return f'ROS_DOMAIN_ID {domain}' if domain else 'ROS_DOMAIN_ID 0 (unset)'


def graph_names(node: Node) -> set[str]:
    """Every node on the domain that ``node`` has discovered, fully qualified."""
    return {qualify(n, ns or '/') for n, ns in node.get_node_names_and_namespaces()}


def nodes_found(
    node: Node,
    wanted: Iterable[str],
    window: float,
    count_self: bool = False,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> list[str]:
    """Which ``wanted`` fully qualified names are on the domain within ``window`` s (sorted).

    Once one is found, the others are looked for until none was added for ``SETTLE_S`` s
    (every wanted name found ends it at once; at most ``SETTLE_MAX_S`` s after the first
    find): on a loaded machine a graph's participants are discovered one by one, seconds
    apart, and the refusal names them all. ``count_self``: ``node`` itself bears one of the
    names (a node's own check): the name counts as found only when it is there twice.
    """
    wanted = set(wanted)
    deadline = clock() + window
    first: float | None = None
    changed = 0.0
    found: set[str] = set()
    while True:
        now_found = _found(node, wanted, count_self)
        now = clock()
        if now_found != found:
            found, changed = now_found, now
            if found and first is None:
                first = now
        if first is None:
            if now >= deadline:
                return []
        elif found == wanted or now - changed >= SETTLE_S or now - first >= SETTLE_MAX_S:
            return sorted(found)
        sleep(0.05)


def _found(node: Node, wanted: set[str], count_self: bool) -> set[str]:
    pairs = node.get_node_names_and_namespaces()
    names = [qualify(n, ns or '/') for n, ns in pairs]
    if not count_self:
        return wanted & set(names)
    return {n for n in wanted if names.count(n) > 1}


def taken_message(
    found: Iterable[str],
    what: str,
    env: dict[str, str] | None = None,
    fix: str = '--ros-args -r __ns:=/NAME',
) -> str:
    """The refusal: the domain, the nodes found, what was not started and the fix (one line;
    ``fix``: how this program takes a namespace)."""
    names = ', '.join(found)
    return (
        f'{domain_text(env)} already has {names} (another graph on this domain?): {what} '
        f'started; stop that graph, or give this one its own domain (ROS_DOMAIN_ID=N) or '
        f'namespace ({fix})'
    )


def refuse_if_taken(context, name: str) -> None:
    """A node's own check, before it is built: NameTakenError if ``name`` (as the node would
    be named, with the command line's remappings) is on the domain already."""
    window = name_check_window()
    if window <= 0.0:
        return
    probe = Node(
        name,
        context=context,
        start_parameter_services=False,
        enable_rosout=False,
    )
    try:
        fqn = probe.get_fully_qualified_name()
        found = nodes_found(probe, [fqn], window, count_self=True)
    finally:
        probe.destroy_node()
    if found:
        raise NameTakenError(taken_message(found, f'node {fqn} not'))


class PublisherList:
    """The publishers of one topic (resolved name), listed again when their count changes.

    ``refresh``: s after which the list is taken again anyway (a publisher replaced by another
    keeps the count; the gate's sequence check covers the time between).
    """

    def __init__(self, node: Node, topic: str, refresh: float = 1.0, clock=time.monotonic) -> None:
        self.node = node
        self.topic = topic
        self.refresh = refresh
        self._clock = clock
        self._count = -1
        self._at = -float('inf')
        self._publishers: tuple[Publisher, ...] = ()

    def __call__(self) -> tuple[Publisher, ...]:
        count = self.node.count_publishers(self.topic)
        now = self._clock()
        if count != self._count or now - self._at > self.refresh:
            self._count = count
            self._at = now
            self._publishers = publishers_of(self.node, self.topic)
        return self._publishers


UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'  # rmw's name of an endpoint whose node is not known yet


def publishers_of(node: Node, topic: str) -> tuple[Publisher, ...]:
    """The publishers of ``topic`` in the graph (node fully qualified, endpoint GID in hex;
    a node whose name has not been discovered yet is 'a node not named yet (GID ...)')."""
    out = []
    for info in node.get_publishers_info_by_topic(topic):
        gid = bytes(info.endpoint_gid).hex()
        name = qualify(info.node_name, info.node_namespace or '/')
        if info.node_name == UNKNOWN_NODE:
            name = f'a node not named yet (GID {gid[:16]})'
        out.append(Publisher(name, gid))
    return tuple(out)


class GatedInput:
    """A subscription taken from one publisher: the gate, its publisher list and the alarm.

    The nodes' glue of :class:`~glory_common.single_publisher.SinglePublisherGate`: call
    :meth:`admit` with a message's info (the callback's second argument) before using the
    message. A refusal is logged with ``log_error`` (at most once a second, the count with it)
    and :meth:`alarm` gives its reason for ``alarm_s`` s after the last one (the node's
    /diagnostics say ERROR meanwhile). ``wanted`` may be relative to ``node``'s namespace.
    """

    def __init__(
        self,
        node: Node,
        topic: str,
        wanted: str,
        log_error: Callable[[str], None],
        alarm_s: float = 2.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.gate = SinglePublisherGate(topic, qualify(wanted, node.get_namespace()))
        self.publishers = PublisherList(node, topic, clock=clock)
        self._log = log_error
        self._alarm_s = alarm_s
        self._clock = clock
        self._refused_at = -float('inf')
        self._logged_at = -float('inf')

    def admit(self, info: dict | None) -> bool:
        """True when the message may be used (its publisher is the source, alone)."""
        seq = int((info or {}).get('publication_sequence_number', 0) or 0)
        verdict = self.gate.offer(self.publishers(), seq)
        if verdict.taken:
            return True
        now = self._clock()
        self._refused_at = now
        if now - self._logged_at >= 1.0:
            self._logged_at = now
            self._log(f'{verdict.reason} ({self.gate.refused} refused so far)')
        return False

    def alarm(self) -> str:
        """The newest refusal's reason while refusals are recent ('' otherwise)."""
        if self._clock() - self._refused_at <= self._alarm_s:
            return self.gate.last_refusal
        return ''

    def values(self, prefix: str) -> dict[str, object]:
        """Diagnostics values: the source and the messages taken and refused."""
        source = self.gate.source.node if self.gate.source is not None else ''
        return {
            f'{prefix}_source': source,
            f'{prefix}_taken': self.gate.taken,
            f'{prefix}_refused': self.gate.refused,
            f'{prefix}_last_refusal': self.gate.last_refusal,
        }
