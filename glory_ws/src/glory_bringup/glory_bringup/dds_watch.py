"""What the graph runner says about DDS: where each node listens, and who listens beyond it.

At start the runner logs the scope of the graph (``glory_common.dds.DdsScope.describe``);
while it runs, :class:`ListenWatch` looks at the UDP sockets of every node process (and its
children: ``glory_common.listening``) and warns, once per node and address, about a socket
bound beyond the node's scope: 0.0.0.0, or an interface the scope does not name. A node that
runs another DDS profile (the user's ``FASTRTPS_DEFAULT_PROFILES_FILE``, ``GLORY_DDS_PROFILE=0``,
a script that never applies the profile) is measured against loopback. No rclpy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
import threading

from glory_common.dds import ENV, DdsScope, DdsScopeError, dds_scope, is_glory_profile
from glory_common.listening import BoundSocket, beyond, udp_sockets_of


@dataclass(frozen=True)
class NodeScope:
    """A node's scope: None for a node that does not run the Glory profile (its profile)."""

    scope: DdsScope | None
    profile: str = ''

    @property
    def allowed(self) -> DdsScope:
        return self.scope or DdsScope()

    def why(self) -> str:
        if self.scope is not None:
            return f'its scope: {self.scope.describe()}'
        where = f'{ENV}={self.profile}' if self.profile else 'Fast DDS defaults'
        return f"it does not run the graph's DDS profile ({where})"


def node_scope(env: Mapping[str, str]) -> NodeScope:
    """The scope a node started with ``env`` listens in; DdsScopeError for a bad one."""
    scope = dds_scope(env)
    own = env.get(ENV, '') if scope is None and not is_glory_profile(env.get(ENV)) else ''
    return NodeScope(scope, own)


def graph_scope_line(scopes: Mapping[str, NodeScope]) -> str:
    """The runner's log line: the graph's scope, and the nodes that run another one."""
    lines = {}
    for name, ns in scopes.items():
        text = ns.scope.describe() if ns.scope else ns.why()
        lines.setdefault(text, []).append(name)
    if len(lines) == 1:
        return next(iter(lines))
    return '; '.join(f'{", ".join(names)}: {text}' for text, names in lines.items())


class ListenWatch:
    """Warns about node processes that listen beyond their scope (see the module doc)."""

    def __init__(
        self,
        scopes: Mapping[str, NodeScope],
        warn: Callable[[str], None],
        sockets: Callable[[list[int]], Mapping[int, list[BoundSocket]]] = udp_sockets_of,
    ) -> None:
        self.scopes = dict(scopes)
        self.warn = warn
        self._sockets = sockets
        self._told: set[tuple[str, str]] = set()
        self.warnings: list[str] = []

    def check(self, nodes: Iterable[tuple[str, int]]) -> list[str]:
        """One look at the (node name, pid) pairs; returns (and emits) the new warnings."""
        new = []
        nodes = list(nodes)
        bound = self._sockets([pid for _, pid in nodes])
        for name, pid in nodes:
            ns = self.scopes.get(name, NodeScope(DdsScope()))
            extra = beyond(bound.get(pid, []), ns.allowed.allows)
            fresh = [s for s in extra if (name, s.address) not in self._told]
            if not fresh:
                continue
            self._told.update((name, s.address) for s in fresh)
            shown = ', '.join(str(s) for s in fresh[:4]) + (' ...' if len(fresh) > 4 else '')
            text = (
                f"warning: {name} (pid {pid}) listens on {shown}, beyond the graph's "
                f"interfaces: {ns.why()}; start it with the graph's profile "
                f'(unset {ENV}, GLORY_DDS_PROFILE) or firewall it'
            )
            new.append(text)
            self.warn(text)
        self.warnings.extend(new)
        return new

    def run(
        self,
        nodes: Callable[[], Iterable[tuple[str, int]]],
        stop: threading.Event,
        period: float,
        settle: float = 30.0,
        later: float = 10.0,
    ) -> None:
        """Check every ``period`` s for the first ``settle`` s (nodes start, participants
        open their sockets), then every ``later`` s, until ``stop`` is set (a look at ten
        nodes costs about 10 ms of CPU)."""
        looks = 0
        while not stop.wait(period if looks * period < settle else later):
            looks += 1
            try:
                self.check(list(nodes()))
            except (OSError, DdsScopeError):  # a process that just ended; checked next time
                continue
