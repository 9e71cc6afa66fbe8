"""State estimation from the tracked position (no ground truth): pose, COM bias, friction.

An extended Kalman filter at the step rate on the planar rolling model

    p' = v
    v' = G Rz(psi) P_h R (c_w + b) - (c / I_P) v + d                (G = M g R / I_P)

with state x = [p (2), v (2), b (3), c, d (2), psi] (11):
    p, v   ball centre position (m) and velocity (m/s) in the map frame;
    b      static centre-of-mass bias in the body frame, m (what the model does not know);
    c      rolling resistance, N m s/rad (the nominal value is only the prior);
    d      world-frame acceleration disturbance (floor slope), m/s^2;
    psi    yaw error of the orientation estimate, rad (error state, folded into R).
c_w is the body-frame COM of the weights from the commanded steps (glory_sim mass
properties), P_h takes the horizontal part of a world vector, R is the orientation estimate.

Orientation (the spokes' directions in the world): propagated by no-slip rolling from the
INCREMENTS OF THE ESTIMATED POSITION (a displacement dp rolls the ball by |dp| / R about
e_z x dp); the increments telescope, so the total rolling rotation follows the position
track and a velocity bias cannot accumulate into it (field notes, prototype). When the
tracker's stripe orientation is confident it pulls R toward the measurement.

The rolling resistance's Jacobian column is evaluated at the estimated track's velocity a
little in the past, not at the velocity state (whose error the next innovation answers: a
column from it biases the friction up with the fixes' noise; Estimator.regressor_velocity).

Measurements are stamped with the image time (one frame of latency or more): the innovation
is taken against the estimate stored for that time and the correction applied now.
Pure numpy, no ROS.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

from glory_common.params import ParamError, setting, validate_fields
from glory_common.rotations import matrix_to_rotvec, rolling_rotation, rotvec_to_matrix
import numpy as np

from .robot import RobotConstants

N_X = 11
IP, IV, IB, IC, ID, IPSI = 0, 2, 4, 7, 8, 10
_J = np.array([[0.0, -1.0], [1.0, 0.0]])  # e_z x (.) on the plane


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise and prior settings of the estimator (SI units); ranges enforced here."""

    pos_noise: float = setting(
        0.002, 'std of a tracked position', unit='m', min=0.0, min_open=True
    )
    accel_noise: float = setting(
        0.03, 'unmodelled acceleration', unit='m/s^2/sqrt(Hz)', min=0.0, min_open=True
    )
    bias_prior: float = setting(
        0.004, 'prior std of each body COM-bias component', unit='m', min=0.0, min_open=True
    )
    bias_prior_mean: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0),
        'prior mean of the body COM bias: where the estimate starts (mission.py fit)',
        unit='m',
        lengths=(3,),
        min=-0.05,
        max=0.05,
    )
    bias_walk: float = setting(2e-5, 'random walk of the COM bias', unit='m/sqrt(s)', min=0.0)
    friction_prior_rel: float = setting(
        0.5, 'prior std of the rolling resistance relative to the nominal', min=0.0
    )
    friction_walk: float = setting(
        0.02, 'random walk of the rolling resistance', unit='N m s/rad/sqrt(s)', min=0.0
    )
    disturbance_prior: float = setting(
        0.08, 'prior std of the floor disturbance (0.5 deg is ~0.06 m/s^2)', unit='m/s^2', min=0.0
    )
    floor_slope_prior: tuple[float, float] = setting(
        (0.0, 0.0),
        'floor gradient (dh/dx, dh/dy) where the floor-disturbance estimate starts '
        '(mission.py fit: the fitted constant slope)',
        lengths=(2,),
        min=-0.1,
        max=0.1,
    )
    disturbance_walk: float = setting(
        0.01,
        'random walk of the floor disturbance (slopes vary along the floor)',
        unit='m/s^2/sqrt(s)',
        min=0.0,
    )
    yaw_prior: float = setting(0.12, 'prior std of the initial heading error', unit='rad', min=0.0)
    yaw_walk: float = setting(
        0.003, 'random walk of the heading error', unit='rad/sqrt(s)', min=0.0
    )
    gate: float = setting(
        0.08,
        'innovations larger than this (plus 4 sigma) are rejected',
        unit='m',
        min=0.0,
        min_open=True,
    )
    reinit_after: int = setting(
        15, 'consecutive rejected fixes before re-initialising the position', min=1
    )
    orientation_min_confidence: float = setting(
        0.5, 'use the stripe orientation above this confidence', min=0.0, max=1.0
    )
    orientation_gain: float = setting(
        0.3, 'fraction of the orientation error corrected per fix', min=0.0, min_open=True, max=1.0
    )
    # the stripes have symmetric solutions; one far from the estimate is a wrong branch
    orientation_gate: float = setting(
        0.6,
        'a stripe orientation further off is not used',
        unit='rad',
        min=0.0,
        min_open=True,
        max=math.pi,
    )
    history: float = setting(
        1.0, 'stored estimates for delayed measurements', unit='s', min=0.0, min_open=True
    )
    # the friction's Jacobian column -(dt / I_P) v is taken at the mean velocity of the
    # estimated track over this window ending friction_regressor_lag ago, not at the velocity
    # state: the state's error is what the next fix's innovation answers, so a column from it
    # correlates the friction's gain with the innovation and biases the friction up with the
    # fixes' noise (Estimator.predict)
    friction_regressor_window: float = setting(
        0.3,
        'window of the track velocity in the friction Jacobian',
        unit='s',
        min=0.0,
        min_open=True,
    )
    friction_regressor_lag: float = setting(
        0.1, 'the window ends this long before now', unit='s', min=0.0
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        span = self.friction_regressor_window + self.friction_regressor_lag
        if span > self.history:
            raise ParamError(
                f'friction_regressor_window + friction_regressor_lag = {span:g} s is longer '
                f'than history {self.history:g} s (the stored estimates it is taken from): '
                'shorten them or lengthen history'
            )


class Estimator:
    """EKF on the planar rolling model plus the rolling-orientation integrator.

    robot: RobotConstants; config: EstimatorConfig; friction: nominal (planner) rolling
    resistance N m s/rad, the prior mean of c.
    """

    def __init__(self, robot: RobotConstants, config: EstimatorConfig, friction: float) -> None:
        self.robot = robot
        self.cfg = config
        self.friction_nominal = float(friction)
        self.G = robot.accel_gain()
        self.I = robot.inertia_contact
        self.initialised = False
        self.x = np.zeros(N_X)
        self.P = np.eye(N_X)
        self.R = np.eye(3)
        self.t = 0.0
        self.rejected = 0
        self.consecutive_rejected = 0
        self.accepted = 0
        self.orientation_used = 0
        self.orientation_rejected = 0
        self._hist: deque = deque()
        self._F = np.eye(N_X)
        # running sums of the corrections made by measurements: a stored estimate at time t,
        # believed NOW, is the stored one shifted by the corrections made since it was stored
        self._cp = np.zeros(2)
        self._cR = np.eye(3)

    # ------------------------------------------------------------------ set-up
    def reset(self, t: float, position: np.ndarray, R: np.ndarray) -> None:
        """Start at rest at ``position`` (m) with orientation ``R`` (body -> map) at time t."""
        c = self.cfg
        self.x = np.zeros(N_X)
        self.x[IP : IP + 2] = position
        self.x[IB : IB + 3] = c.bias_prior_mean
        self.x[IC] = self.friction_nominal
        # a constant floor gradient pulls the ball by -G R grad h (the moment of the tilted
        # gravity about the contact point, as glory_sim's floor_slope)
        grad = np.asarray(c.floor_slope_prior, dtype=float)
        self.x[ID : ID + 2] = -self.G * self.robot.R * grad
        sig = np.zeros(N_X)
        sig[IP : IP + 2] = c.pos_noise
        sig[IV : IV + 2] = 0.01
        sig[IB : IB + 3] = c.bias_prior
        sig[IC] = max(c.friction_prior_rel * self.friction_nominal, 1e-3)
        sig[ID : ID + 2] = c.disturbance_prior
        sig[IPSI] = c.yaw_prior
        self.P = np.diag(sig**2)
        q = np.zeros(N_X)
        q[IV : IV + 2] = c.accel_noise**2
        q[IB : IB + 3] = c.bias_walk**2
        q[IC] = c.friction_walk**2
        q[ID : ID + 2] = c.disturbance_walk**2
        q[IPSI] = c.yaw_walk**2
        self._q = q
        self.R = np.array(R, dtype=float)
        self.t = float(t)
        self._cp = np.zeros(2)
        self._cR = np.eye(3)
        self._hist.clear()
        self._hist.append(
            (self.t, self.x[IP : IP + 2].copy(), self.R.copy(), *self._corr(), np.zeros(2))
        )
        self.initialised = True
        self.consecutive_rejected = 0

    # ------------------------------------------------------------------ accessors
    @property
    def position(self) -> np.ndarray:
        return self.x[IP : IP + 2]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[IV : IV + 2]

    @property
    def bias(self) -> np.ndarray:
        return self.x[IB : IB + 3]

    @property
    def friction(self) -> float:
        return float(self.x[IC])

    @property
    def disturbance(self) -> np.ndarray:
        return self.x[ID : ID + 2]

    # ------------------------------------------------------------------ propagation
    def predict(self, dt: float, com_body_weights: np.ndarray) -> None:
        """Advance dt seconds with the weights' body-frame COM held at ``com_body_weights``."""
        x = self.x
        v = x[IV : IV + 2].copy()
        c = x[IC]
        Rh = self.R[:2, :]
        htot = Rh @ (com_body_weights + x[IB : IB + 3])
        Jh = _J @ htot
        a = self.G * (htot + x[IPSI] * Jh) - (c / self.I) * v + x[ID : ID + 2]
        dp = v * dt + 0.5 * a * dt * dt
        x[IP : IP + 2] += dp
        x[IV : IV + 2] = v + a * dt
        F = self._F
        F[0, 2] = F[1, 3] = dt
        k = 1.0 - (c / self.I) * dt
        F[2, 2] = F[3, 3] = k
        F[2:4, IB : IB + 3] = (self.G * dt) * Rh
        F[2:4, IC] = -(dt / self.I) * self.regressor_velocity(v)
        F[2, ID] = F[3, ID + 1] = dt
        F[2:4, IPSI] = (self.G * dt) * Jh
        self.P = F @ self.P @ F.T
        self.P[np.diag_indices(N_X)] += self._q * dt
        self._roll(dp)
        self.t += dt
        self._hist.append((self.t, x[IP : IP + 2].copy(), self.R.copy(), *self._corr(), a))
        while self._hist and self._hist[0][0] < self.t - self.cfg.history:
            self._hist.popleft()

    def regressor_velocity(self, v: np.ndarray) -> np.ndarray:
        """The velocity (m/s) the friction's Jacobian column is evaluated at: the estimated
        track's mean velocity over the configured window, ``v`` (the velocity state) while the
        history does not cover it.

        Why not the velocity state: its error e is what the next innovation answers
        (y ~ -e dt_fix), and the friction's gain is proportional to the column, so the
        update K_c y carries a term ~ -(v + e) e whose mean, var(e) > 0, pushes the friction
        up at every fix; at a steady cruise the friction / floor / bias split is nearly
        unobservable and nothing pulls it back (Sec. 6.2, 2 mm fixes: 0.89 for the true
        0.77; docs/planner.md). The track's mean velocity a little in the past hardly
        correlates with the newest error."""
        cfg = self.cfg
        t1 = self.t - cfg.friction_regressor_lag
        t0 = t1 - cfg.friction_regressor_window
        if not self._hist or self._hist[0][0] > t0 + 1e-9:
            return v
        return (self._at(t1)[0] - self._at(t0)[0]) / cfg.friction_regressor_window

    def _corr(self) -> tuple[np.ndarray, np.ndarray]:
        return self._cp.copy(), self._cR.copy()

    def _roll(self, dp: np.ndarray) -> None:
        if dp[0] != 0.0 or dp[1] != 0.0:
            self.R = rolling_rotation(dp, self.robot.R) @ self.R

    def _at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and orientation at time t as believed now: the stored estimate (position
        interpolated between steps) plus the measurement corrections made since."""
        h = self._hist
        if t >= h[-1][0]:
            i = j = len(h) - 1
        elif t <= h[0][0]:
            i = j = 0
        else:
            i, j = 0, len(h) - 1
            while j - i > 1:
                mid = (i + j) // 2
                if h[mid][0] <= t:
                    i = mid
                else:
                    j = mid
        t0, p0, R0, cp0, cR0, _ = h[i]
        t1, p1 = h[j][0], h[j][1]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        p = p0 + f * (p1 - p0) + (self._cp - cp0)
        return p, (self._cR @ cR0.T) @ R0

    def track_velocity(self, t_end: float, window: float) -> np.ndarray | None:
        """The velocity now (m/s) from the estimated track instead of the velocity state:
        the mean velocity of the positions over [t_end - window, t_end] (as believed now: the
        fixes' corrections included, their noise averaged), carried from the window's middle
        to now with the model's accelerations. The velocity state jumps by about 1 cm/s at
        every fix; a dead-reckoned brake from it ends with the ball still rolling at that
        error. None when the stored history does not cover the window."""
        h = self._hist
        t_end = min(t_end, self.t)
        t0 = t_end - window
        if window <= 0.0 or not h or h[0][0] > t0 + 1e-9:
            return None
        v = (self._at(t_end)[0] - self._at(t0)[0]) / window
        t_mid = t_end - 0.5 * window
        for (t_prev, *_), (t, *_, a) in zip(h, list(h)[1:], strict=False):
            if t_prev >= t_mid:
                v = v + a * (t - t_prev)
        return v

    def set_velocity(self, velocity: np.ndarray) -> None:
        """Replace the velocity state (m/s), e.g. by `track_velocity`."""
        self.x[IV : IV + 2] = velocity

    # ------------------------------------------------------------------ measurements
    def update_position(self, t_stamp: float, z: np.ndarray) -> bool:
        """Fuse a tracked centre position z (m) stamped t_stamp (s). Returns False if gated."""
        z = np.asarray(z, dtype=float)
        p_then, _ = self._at(t_stamp)
        y = z - p_then
        S = self.P[0:2, 0:2] + np.eye(2) * self.cfg.pos_noise**2
        sig = math.sqrt(max(S[0, 0], S[1, 1]))
        if math.hypot(y[0], y[1]) > self.cfg.gate + 4.0 * sig:
            self.rejected += 1
            self.consecutive_rejected += 1
            if self.consecutive_rejected >= self.cfg.reinit_after:
                # the track moved away for good (robot picked up, lost and found): restart
                self.x[IP : IP + 2] = z
                self.x[IV : IV + 2] = 0.0
                self.P[0:4, :] = 0.0
                self.P[:, 0:4] = 0.0
                self.P[0, 0] = self.P[1, 1] = self.cfg.pos_noise**2
                self.P[2, 2] = self.P[3, 3] = 0.1**2
                self._hist.clear()
                self._hist.append(
                    (self.t, self.x[IP : IP + 2].copy(), self.R.copy(), *self._corr(), np.zeros(2))
                )
                self.consecutive_rejected = 0
            return False
        self.consecutive_rejected = 0
        self.accepted += 1
        PHt = self.P[:, 0:2]
        K = PHt @ np.linalg.inv(S)
        dx = K @ y
        self.x += dx
        self.P = self.P - K @ PHt.T
        self.P = 0.5 * (self.P + self.P.T)
        # the position correction is a displacement of the ball: roll the orientation by it
        dR = rolling_rotation(dx[IP : IP + 2], self.robot.R)
        # fold the yaw error into the orientation (error-state reset)
        psi = self.x[IPSI]
        if psi != 0.0:
            dR = rotvec_to_matrix((0.0, 0.0, psi)) @ dR
            self.x[IPSI] = 0.0
        self.R = dR @ self.R
        self._cp = self._cp + dx[IP : IP + 2]
        self._cR = dR @ self._cR
        # keep the friction physical
        self.x[IC] = max(self.x[IC], 0.05 * self.friction_nominal)
        return True

    def update_orientation(self, t_stamp: float, R_meas: np.ndarray, confidence: float) -> bool:
        """Pull the orientation toward the tracker's stripe orientation when confident."""
        if confidence < self.cfg.orientation_min_confidence:
            return False
        _, R_then = self._at(t_stamp)
        err = matrix_to_rotvec(np.asarray(R_meas) @ R_then.T)
        if not np.all(np.isfinite(err)) or float(np.linalg.norm(err)) > self.cfg.orientation_gate:
            self.orientation_rejected += 1
            return False
        self.orientation_used += 1
        dR = rotvec_to_matrix(self.cfg.orientation_gain * err)
        self.R = dR @ self.R
        self._cR = dR @ self._cR
        return True
