"""The planner's inputs: tracked poses (paired with their TrackerStatus), the stripe
orientation and the weight feedback (no ROS).

`PoseIntake` gates each fix by its confidence, feeds the estimator, and knows whether the
camera counts as lost (`silent`) and why (`loss_reason`); its first usable fix initialises
the estimate (the injected ``first_fix`` then starts a goal that waited for it). An estimate
that turns non-finite (issue 24 Sec. 4: NaN for over 60 s after a second graph joined) is
dropped at once (the planner holds, as without a camera; ``estimate_resets`` counts it) and
started again from the next two usable fixes: position from the newer, velocity from the two,
orientation the last finite one. While ``sources_refused`` says why (two trackers publish),
no fix is used and the camera counts as lost.
`WeightFeedback` keeps the commands sent (stamped) and turns a /glory/weights message into
the step counts to use now.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
import math

from glory_common.rotations import quat_wxyz_to_matrix
import numpy as np

from .estimator import Estimator
from .pairing import StampPairing
from .robot import RobotConstants

Quat = tuple[float, float, float, float]
#: m: a fix further from the map origin is not a position (bad input, never used)
MAX_FIX_M = 1000.0
#: s: the two fixes an estimate is reset from are at least this far apart (image stamps)
RESET_BASELINE_S = 0.05


class PoseIntake:
    """Poses and tracker statuses into the estimator (module docstring).

    Poses wait for the TrackerStatus of their image (its confidence) once statuses are
    expected: ``tracker_status_expected`` is set by the node when glory/tracker/status has a
    publisher; ``tracker_status_seen`` once any came."""

    def __init__(
        self,
        est: Estimator,
        R0: np.ndarray,
        min_confidence: float,
        pose_timeout: float,
        first_fix: Callable[[float], None],
    ) -> None:
        self.est = est
        self.R0 = R0  # the configured start orientation, body -> map
        self.min_confidence = min_confidence
        self.pose_timeout = pose_timeout
        self.first_fix = first_fix
        self.pairing = StampPairing()
        self.tracker_status_expected = False
        self.tracker_status_seen = False
        self.tracker_lost = False  # a LOST status since the last usable fix
        self.poses_low_confidence = 0
        self.low_confidence: float | None = None  # since the last usable fix
        self.last_pose_time = -math.inf  # s, node clock of the last usable fix
        self.pose_ever = False
        self.sources_refused = ''  # why no fix is used now (set by the node: two trackers)
        self.estimate_resets = 0  # estimates dropped because they turned non-finite
        self.resetting: tuple[float, np.ndarray] | None = None  # (stamp, fix) of a reset
        self.reset_R: np.ndarray = R0  # the orientation a reset starts from

    def estimate_finite(self) -> bool:
        """False when the estimate has turned non-finite: then it is dropped (once, counted)
        and the next two usable fixes start it again (module docstring)."""
        est = self.est
        if not est.initialised:
            return self.resetting is None
        if np.isfinite(est.x).all() and np.isfinite(est.P).all():
            if np.isfinite(est.R).all():
                self.reset_R = est.R.copy()
            return True
        est.initialised = False
        self.estimate_resets += 1
        self.resetting = (math.nan, np.full(2, math.nan))
        return False

    def silent(self, now: float) -> bool:
        """The camera counts as lost: no usable fix yet, a LOST status since the last one, or
        none for more than ``pose_timeout``."""
        return (
            not self.pose_ever
            or not self.estimate_finite()
            or bool(self.sources_refused)
            or self.tracker_lost
            or now - self.last_pose_time > self.pose_timeout
        )

    def on_pose(
        self,
        stamp: float,
        x: float,
        y: float,
        quat: Quat | None,
        orientation_confidence: float,
        now: float,
        confidence: float = 1.0,
    ) -> bool:
        """A tracked centre position (m) stamped with the image time and its confidence
        (0..1, the TrackerStatus's). False if unusable: not finite, further than MAX_FIX_M,
        refused sources, or a low-confidence fix (below min_pose_confidence: counted, not
        used; only such fixes are a camera loss)."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(stamp)):
            return False
        if abs(x) > MAX_FIX_M or abs(y) > MAX_FIX_M or self.sources_refused:
            return False
        if not confidence >= self.min_confidence:  # NaN too
            self.poses_low_confidence += 1
            self.low_confidence = confidence if math.isfinite(confidence) else 0.0
            return False
        self.last_pose_time = now
        self.tracker_lost = False
        self.low_confidence = None
        z = np.array([x, y], dtype=float)
        usable_quat = (
            quat is not None and all(math.isfinite(c) for c in quat) and math.hypot(*quat) > 0.5
        )
        if not self.estimate_finite() or self.resetting is not None:
            return self._reset_from(stamp, z, now)
        if not self.est.initialised:
            # the start orientation is the configured one: a stripe fit may be a symmetric
            # branch until the tracker has our prior; later fixes are gated against it
            self.est.reset(now, z, self.R0)
            self.pose_ever = True
            self.first_fix(now)
            return True
        ok = self.est.update_position(min(stamp, self.est.t), z)
        if ok and usable_quat:
            self.on_orientation(stamp, quat, orientation_confidence)
        return ok

    def _reset_from(self, stamp: float, z: np.ndarray, now: float) -> bool:
        """A usable fix while the estimate is being reset: the first is kept; one at least
        RESET_BASELINE_S later starts the estimate (position, velocity from the two)."""
        t0, z0 = self.resetting if self.resetting is not None else (math.nan, z)
        if not (t0 < stamp <= t0 + 1.0):  # the first (or one out of order, or old): keep it
            self.resetting = (stamp, z)
            return True
        if stamp - t0 < RESET_BASELINE_S:  # too close to the first for a velocity: wait
            return True
        self.resetting = None
        v = (z - z0) / (stamp - t0)
        self.est.reset(now, z + v * max(0.0, now - stamp), self.reset_R)  # carried to now
        self.est.set_velocity(v)
        return True

    def on_pose_message(self, stamp: float, x: float, y: float, quat: Quat, now: float) -> bool:
        """A /glory/pose (centre m, stripe orientation w, x, y, z). While TrackerStatus
        messages are expected it waits for the one of the same image stamp (its confidence
        gates the position, `on_pose`); without any, it is used at once (orientation unused:
        its confidence is unknown). True when used now."""
        if not (self.tracker_status_expected or self.tracker_status_seen):
            return self.on_pose(stamp, x, y, quat, 0.0, now)
        pair = self.pairing.add_pose(stamp, (x, y, quat))
        return pair is not None and self._use_pair(pair, now)

    def on_tracker_status(
        self,
        stamp: float,
        lost: bool,
        confidence: float,
        orientation_confidence: float,
        now: float,
    ) -> bool:
        """A TrackerStatus: LOST starts the camera-loss brake at once; the confidences
        (0..1, non-finite taken as 0) go with the pose of the same stamp. True when that pose
        was waiting and is now used."""
        self.tracker_status_seen = True
        if lost:
            self.tracker_lost = True
        c = confidence if math.isfinite(confidence) else 0.0
        oc = orientation_confidence if math.isfinite(orientation_confidence) else 0.0
        pair = self.pairing.add_status(stamp, (c, oc))
        return pair is not None and self._use_pair(pair, now)

    def _use_pair(self, pair: tuple, now: float) -> bool:
        stamp, (x, y, quat), (conf, orientation_conf) = pair
        return self.on_pose(stamp, x, y, quat, orientation_conf, now, confidence=conf)

    def on_orientation(self, stamp: float, quat: Quat, confidence: float) -> bool:
        """The tracker's stripe orientation (w, x, y, z) body -> map of the image at ``stamp``
        with its confidence (0..1). Used when confident and close to the estimate."""
        if not self.est.initialised or not math.isfinite(confidence):
            return False
        if not all(math.isfinite(c) for c in quat) or math.hypot(*quat) < 0.5:
            return False
        return self.est.update_orientation(
            min(stamp, self.est.t), quat_wxyz_to_matrix(quat), confidence
        )

    def loss_reason(self) -> str:
        """Why the camera counts as lost (the HOLDING text's start)."""
        if self.sources_refused:
            return self.sources_refused
        if self.resetting is not None:
            return 'the estimate turned non-finite: reset from the next fixes'
        if self.tracker_lost:
            return 'tracker reports LOST'
        if self.low_confidence is not None:
            return (
                f'only low-confidence fixes ({self.low_confidence:.2f} < min_pose_confidence '
                f'{self.min_confidence:g})'
                + (f' for more than {self.pose_timeout:g} s' if self.pose_ever else '')
            )
        if not self.pose_ever:
            return 'no pose received yet'
        return f'pose stream silent for more than {self.pose_timeout:g} s'


class WeightFeedback:
    """The commands sent (the last 5 s, stamped) and the weight messages used or ignored."""

    def __init__(self, robot: RobotConstants, step_rate: float) -> None:
        self.robot = robot
        self.commands: deque = deque(maxlen=int(5 * step_rate))  # (stamp s, direction (4,))
        self.used = 0
        self.ignored = 0

    def record(self, now: float, direction: np.ndarray) -> None:
        """A status sent at ``now`` (s). A ``now`` before the last one (the clock went back:
        a simulator restarted) forgets the commands of the old time first, so that they stay
        in time order (:meth:`steps_now` reads them from the newest)."""
        if self.commands and now < self.commands[-1][0]:
            self.commands.clear()
        self.commands.append((now, direction.astype(np.int64)))

    def steps_now(self, stamp: float, steps: np.ndarray | list[int]) -> np.ndarray | None:
        """The step counts to use now for a message of ``steps`` at ``stamp``: the commands
        stamped at or after it added on top (they were not applied yet). None (nothing
        changes) for a message that does not fit: wrong size, outside the travel, or a stamp
        outside the span of the commands sent (another clock: check use_sim_time)."""
        rb = self.robot
        s = np.asarray(steps, dtype=np.int64).reshape(-1)
        if s.shape != (4,) or not math.isfinite(stamp):
            return None
        if np.any(s < rb.step_min) or np.any(s > rb.step_max):
            return None
        if self.commands:
            t_first, t_last = self.commands[0][0], self.commands[-1][0]
            if stamp < t_first - 1.0 or stamp > t_last + 1.0:
                self.ignored += 1
                return None
        pending = np.zeros(4, dtype=np.int64)
        for t, d in reversed(self.commands):  # in time order (record): the newest first
            if t < stamp - 1e-9:
                break
            pending += d
        self.used += 1
        return np.clip(s + pending, rb.step_min, rb.step_max)
