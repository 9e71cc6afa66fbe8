"""``glory_peer_watch`` node: says by name which nodes of the other host are on the graph.

Every ``period`` s it lists the node names on the graph and feeds them to
glory_bringup.peer_watch: a WARN for the other host's ``expected`` nodes still missing
``grace`` s after the start (again every ``remind`` s), an INFO when they join, a WARN when
one leaves; ``/diagnostics`` (``glory_bringup: peer_watch``) lists the missing ones. Runs on
the wall clock. A profile of one host of two runs it (``sim-camera-host``, ``real-base-host``...).
"""

from __future__ import annotations

from collections.abc import Sequence
import time

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param
from rclpy.node import Node

from .peer_watch import PeerChange, PeerWatch

DESCRIPTION = "glory_peer_watch: which of the other host's nodes are on the graph, by name"

PARAMS: list[Param] = [
    Param('peer_host', 'other', 'name of the other host (for the log)'),
    Param('expected', [''], 'node names the other host runs', item='str'),
    Param('grace', 5.0, 'a node not seen this long is missing', unit='s', min=0.5, max=600.0),
    Param('remind', 30.0, 'repeat the missing list this often', unit='s', min=1.0, max=3600.0),
    Param('period', 1.0, 'how often the graph is looked at', unit='s', min=0.1, max=60.0),
]


class PeerWatchNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_peer_watch')
        values = declare(self, PARAMS)
        expected = [n for n in values['expected'] if n]
        self.watch = PeerWatch(
            expected, values['peer_host'], values['grace'], values['remind'], time.monotonic()
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(values['period'], self.look)
        self.get_logger().info(
            f'expecting from the {values["peer_host"]} host: {", ".join(expected) or "nothing"}'
        )

    def look(self) -> None:
        names = [name for name, _ns in self.get_node_names_and_namespaces()]
        for event in self.watch.update(names, time.monotonic()):
            # one call site per severity (rclpy refuses a site that changes it)
            if event.change is PeerChange.JOINED:
                self.get_logger().info(event.text())
            else:
                self.get_logger().warning(event.text())
        missing = self.watch.missing
        st = diag_status(
            'glory_bringup: peer_watch',
            'peer_watch',
            DiagLevel.WARN if missing else DiagLevel.OK,
            f'missing: {", ".join(missing)}' if missing else 'every expected node is there',
            {'host': self.watch.host, 'missing': ' '.join(missing)},
        )
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PeerWatchNode, DESCRIPTION, PARAMS, args)
