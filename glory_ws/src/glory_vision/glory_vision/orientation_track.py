"""One ball's stripe orientation from frame to frame (no ROS imports).

The state the stripe fit (:func:`glory_vision.orientation.fit_stripes`) needs between frames:
the estimate R (body -> map), its confidence, whether the stripes' 8-fold symmetry is resolved,
and a prior given from outside (the planner's model orientation). Per frame:

- the reference for the fit is the prior when one came since the last frame, else the last
  estimate carried along with the track's rolling (no slip: ``rolling_rotation(v dt, R)``);
- a confident fit becomes the estimate; resolved when a prior was used, or kept resolved by
  continuity (lost when the fit is more than 40 deg from its reference);
- no confident fit: the estimate is carried with the rolling (refined by the weak fit when
  there is one), its confidence decaying by 0.8 per frame.

The one-ball :class:`glory_vision.tracker.Tracker` keeps one; the
:class:`glory_vision.arena_tracker.ArenaTracker` one per robot (each robot's stripes, issue 26).
Angles in rad, lengths in m, velocities in m/s.
"""

from __future__ import annotations

import math
from typing import Any

from glory_common.rotations import rolling_rotation, rotation_angle
import numpy as np

from .orientation import OrientationEstimate, StripeOptions, fit_stripes, symmetry_group

__all__ = ['OrientationTrack', 'checked_rotation']

_LOST_CONTINUITY_RAD = math.radians(40.0)  # a fit this far from its reference: unresolved


def checked_rotation(rotation: Any) -> np.ndarray:
    """``rotation`` as a (3, 3) rotation matrix; ValueError when it is not a finite one."""
    R = np.asarray(rotation, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(R)) or np.max(np.abs(R.T @ R - np.eye(3))) > 1e-3:
        raise ValueError('orientation prior must be a finite rotation matrix')
    return R


class OrientationTrack:
    """The stripe orientation of one ball (module docstring).

    Args:
        ball: ``glory_vision.ball.BallAppearance`` (its stripe normals and half angle, radius).
    """

    def __init__(self, ball: Any) -> None:
        self.ball = ball
        self.group = symmetry_group(ball.stripe_normals)
        self.rotation: np.ndarray | None = None  # body -> map
        self.confidence = 0.0
        self.resolved = False
        self.prior: np.ndarray | None = None

    def set_prior(self, rotation: Any) -> None:
        """The ball's orientation from outside (body -> map): the next fit is snapped to the
        symmetric solution nearest it. ValueError when not a finite rotation matrix."""
        self.prior = checked_rotation(rotation)

    def forget(self) -> None:
        """No estimate (the ball lost, or another ball taken); a pending prior stays."""
        self.rotation, self.confidence, self.resolved = None, 0.0, False

    @property
    def orientation(self) -> np.ndarray | None:
        """The estimate when it has any confidence, else None."""
        return self.rotation if self.confidence > 0 else None

    @property
    def is_resolved(self) -> bool:
        """An estimate whose stripe symmetry is resolved."""
        return bool(self.resolved and self.orientation is not None)

    def reference(self, velocity: np.ndarray, dt: float) -> np.ndarray | None:
        """The fit's reference this frame: the prior, else the estimate rolled on ``dt`` s
        at ``velocity`` (m/s), else None."""
        if self.prior is not None:
            return self.prior
        if self.rotation is None:
            return None
        if dt > 0:
            return rolling_rotation(velocity * dt, self.ball.radius) @ self.rotation
        return self.rotation

    def update(
        self,
        stripe_vectors: np.ndarray | None,
        velocity: np.ndarray,
        dt: float,
        view: np.ndarray,
        options: StripeOptions,
    ) -> OrientationEstimate | None:
        """One frame: ``stripe_vectors`` (N, 3) unit vectors (map) from the centre to the
        stripe points seen (None: no detection, or the fit disabled), the track's
        ``velocity`` (m/s) and ``dt`` (s) since the last frame, ``view`` the vector from the
        ball to the camera (m). Returns this frame's fit (None without one)."""
        ref = self.reference(velocity, dt)
        prior_used = self.prior is not None
        self.prior = None
        est: OrientationEstimate | None = None
        if options.enabled and stripe_vectors is not None:
            est = fit_stripes(
                stripe_vectors,
                self.ball.stripe_normals,
                self.ball.stripe_half_angle,
                options,
                reference=ref,
                group=self.group,
                view=view,
            )
        if est is not None and est.confidence >= options.min_confidence:
            self.rotation = est.rotation
            self.confidence = est.confidence
            self.resolved = prior_used or (self.resolved and ref is not None)
            if ref is not None and rotation_angle(est.rotation, ref) > _LOST_CONTINUITY_RAD:
                self.resolved = prior_used
        elif ref is not None:
            # No confident stripes this frame: carry the orientation along with the rolling
            # (refined by the weak stripe fit when there is one, which started from it).
            self.rotation = est.rotation if est is not None else ref
            self.confidence = max(self.confidence * 0.8, 0.3 if prior_used else 0.0)
            self.resolved = self.resolved or prior_used
        else:
            self.confidence = 0.0
        return est
