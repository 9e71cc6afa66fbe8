"""The planner node's view of the graph around it: one tracker, one commander (rclpy glue).

Issue 24 Sec. 4: a second graph's tracker and planner joined the first graph's topics. The
planner now

- fuses the poses of one tracker: /glory/pose and /glory/tracker/status are taken through
  `glory_common.graph.GatedInput` (the first publisher matched alone); while two publish,
  no fix is used (`PoseIntake.sources_refused`: the camera counts as lost, the planner brakes
  and holds) and the refusal is an ERROR;
- refuses to command while another node publishes on its command topic (as ``mission.py
  excite`` does): `command_reason` names them; the node holds (``Planner.output_lost``) and
  reports ERROR until they are gone;
- turns its ROS pose, tracker-status and weights messages into the planner's calls
  (`on_pose`, `on_tracker`, `on_weights`), so that the node module only wires callbacks.
"""

from __future__ import annotations

from collections.abc import Callable

from geometry_msgs.msg import PoseStamped
from glory_common.graph import GatedInput, PublisherList
from glory_msgs.msg import TrackerStatus, WeightState
import numpy as np
from rclpy.node import Node

from .messages import stamp_seconds
from .planner import Planner


class PlannerInputs:
    """Gated pose and tracker-status intake plus the command-topic check (module docstring).

    ``used``: called with True for each fix the planner used (the node counts them).
    """

    def __init__(self, node: Node, planner: Planner, used: Callable[[bool], None]) -> None:
        self.node = node
        self.planner = planner
        self.used = used
        log = node.get_logger()
        self.log = log
        resolve = node.resolve_topic_name
        self.poses = GatedInput(node, resolve('glory/pose'), '', log.error)
        self.statuses = GatedInput(node, resolve('glory/tracker/status'), '', log.error)
        self.commands = PublisherList(node, resolve('glory/motor_cmd'))
        self.own = node.get_fully_qualified_name()
        self._resets_logged = 0

    # ----------------------------------------------------------------- messages
    def on_pose(self, msg: PoseStamped, info: dict) -> None:
        pl, inputs = self.planner, self.planner.inputs
        if not self.poses.admit(info):
            return
        frame = msg.header.frame_id
        if frame not in (pl.cfg.frame_id, ''):
            self.log.warning(
                f'glory/pose in frame {frame!r} ignored (expected {pl.cfg.frame_id!r})',
                throttle_duration_sec=5.0,
            )
            return
        o, pos = msg.pose.orientation, msg.pose.position
        # a pose waits for its TrackerStatus (the position's confidence) when one will come
        inputs.tracker_status_expected = self.node.count_publishers('glory/tracker/status') > 0
        quat = (float(o.w), float(o.x), float(o.y), float(o.z))
        unpaired = inputs.pairing.unpaired_poses
        now = self.node.get_clock().now().nanoseconds * 1e-9
        self.used(pl.on_pose_message(stamp_seconds(msg), float(pos.x), float(pos.y), quat, now))
        if inputs.pairing.unpaired_poses > unpaired:
            self.log.warning(
                'glory/pose without a glory/tracker/status of the same stamp: not used (its '
                'confidence is unknown); is the status published?',
                throttle_duration_sec=5.0,
            )

    def on_tracker(self, msg: TrackerStatus, info: dict) -> None:
        if not self.statuses.admit(info):
            return
        lost = msg.state == TrackerStatus.LOST
        c, oc = float(msg.confidence), float(msg.orientation_confidence)
        now = self.node.get_clock().now().nanoseconds * 1e-9
        self.used(self.planner.on_tracker_status(stamp_seconds(msg), lost, c, oc, now))

    def on_weights(self, msg: WeightState) -> None:
        """The weights' step counts (optional feedback); a message that does not fit is
        ignored with a warning (throttled)."""
        steps = np.asarray(msg.steps, dtype=np.int64)
        if not self.planner.on_weights(stamp_seconds(msg), steps):
            self.log.warning(
                f'glory/weights stamped {stamp_seconds(msg):.3f} s with steps '
                f'{steps.tolist()} ignored: wrong size, outside the travel, or a stamp far from '
                'the commands sent (same clock? use_sim_time)',
                throttle_duration_sec=5.0,
            )

    # ----------------------------------------------------------------- per tick
    def check(self) -> str:
        """Per step: the trackers' refusal into the intake (camera lost while two publish),
        an estimate dropped for being non-finite logged as an ERROR; returns why the planner
        must not command ('' = it may)."""
        inputs = self.planner.inputs
        inputs.sources_refused = self.poses.alarm() or self.statuses.alarm()
        if inputs.estimate_resets > self._resets_logged:
            self._resets_logged = inputs.estimate_resets
            self.log.error(
                f'the estimate turned non-finite (NaN or inf; {inputs.estimate_resets} so far): '
                'dropped, holding; reset from the next two fixes'
            )
        return self.command_reason()

    def command_reason(self) -> str:
        """Why the planner must not command: other publishers on its command topic."""
        publishers = self.commands()
        others = sorted({p.node for p in publishers if p.node != self.own})
        if sum(1 for p in publishers if p.node == self.own) > 1:
            others.append(f'another {self.own}')
        if not others:
            return ''
        return (
            f'{", ".join(others)} also publish{"es" if len(others) == 1 else ""} on '
            f'{self.commands.topic}: not commanding while another node does; holding'
        )

    def values(self) -> dict[str, object]:
        """Diagnostics values of the gated inputs."""
        return {
            **self.poses.values('poses'),
            'estimate_resets': self.planner.inputs.estimate_resets,
        }
