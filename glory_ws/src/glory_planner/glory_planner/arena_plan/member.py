"""One robot's side of the arena scheme, wrapped around its `Planner` (pure; no ROS).

`ArenaMember` turns a goal into a reservation and keeps the protocol of docs/planner.md
("Several robots"):

- `request_goal`: the planner's own checks first (frame, finite, arena: the same refusals
  as for one robot), then the goal waits (PENDING, announced at once) for ``batch_window``
  so that goals sent together are planned together (batch.plan_batch, the same plan in every
  planner); planned, the planner follows the route on its time law (the closed loop's
  schedule hook) from ``t_start`` = publication + ``commit_delay``; not plannable, it is
  rejected (another robot's goal there) or delayed and tried again every ``retry_period``
  (a robot at rest there, no contact-free route yet), rejected after ``delay_timeout``;
- `tick` (every step or at a lower rate): judges the peers (peers.PeerBook), checks its own
  reservation against every peer's (invariant (I): a violation before the start, or in the
  first ``commit_delay`` after it, is a re-plan; the robots are then still at rest at their
  starts) and against the stop sets of failed peers (a conflict brakes), brakes when its own
  estimate leaves the reservation by ``self_deviation``, when its camera or its motor output
  is lost; after a brake, at rest, it plans again; returns its message to publish;
- `stop`: the goal dropped (~/stop, an action's cancel), braking to rest first if rolling;
- `on_reservation` / `on_peer_pose`: the peers' messages and tracked centres.

Events (`ArenaEvent`) record every verdict with its reason for the status text and the log.
"""

from __future__ import annotations

from dataclasses import replace
import enum
import math
import time

import numpy as np

from ..goals import Accepted, GoalRequest
from ..outcomes import GoalError, Phase
from ..path import Route, build_route
from ..planner import Planner
from .batch import plan_batch
from .bounds import ArenaPlanConfig, SeparationBounds
from .peers import PeerBook, PeerHealth
from .reservation import Reservation, ReservationState
from .schedule import Schedule
from .separation import capsules, pair_margin, segment_distance
from .space_time import Blocked, BlockReason, Planned, PlanRequest
from .verdicts import ArenaEvent, ArenaVerdict, EventLog, resolve_robot

SAMPLE_PERIOD = 0.1  # s between the samples of a published reservation


class MemberMode(enum.Enum):
    """What the member does (its reservation's state follows)."""

    IDLE = 'idle'  # HOLDING where it rests, no goal
    PENDING = 'pending'  # a goal waits for its plan
    FOLLOWING = 'following'  # the planner follows the reserved route
    BRAKING = 'braking'  # stopping off its reservation; plans again at rest


class ArenaMember:
    """One robot's coordination around its planner (module docstring)."""

    def __init__(
        self, name: str, roster: tuple[str, ...], planner: Planner, config: ArenaPlanConfig
    ) -> None:
        self.name = resolve_robot(name, roster)
        self.roster = roster
        self.planner = planner
        self.cfg = config
        self.bounds = SeparationBounds(planner.params.shell_radius, config)
        self.peers = PeerBook(name, roster, self.bounds)
        self.mode = MemberMode.IDLE
        self.goal: tuple[float, float] | None = None
        self.priority = -math.inf  # s, when the current goal was requested
        self.requested_at = math.nan  # s
        self.pending_since = math.nan  # s
        self.schedule: Schedule | None = None
        self.res: Reservation | None = None  # own current plan (FOLLOWING, BRAKING)
        self.plan_id = 0
        self.rest_xy: np.ndarray | None = None  # where it rests (IDLE, PENDING)
        self.brake_time = math.nan
        self.rest_since: float | None = None
        self._rest_anchor = np.zeros(2)  # m, where the rest test began
        self.next_attempt = math.inf
        self.next_publish = -math.inf
        self.dirty = True
        self.events = EventLog()  # the newest verdicts (bounded)
        self.delay_text = ''
        self.counters = {
            'plans': 0,
            'replans': 0,
            'brakes': 0,
            'late_conflicts': 0,
            'plan_cpu_ms': 0,  # CPU time of the batch planning
        }
        self._margins: dict = {}

    # ------------------------------------------------------------------ inputs
    def request_goal(self, x: float, y: float, frame_id: str, now: float) -> ArenaEvent:
        """A goal for this robot (/robotK/goal_pose): refused with the planner's reason, or
        PENDING until planned with the others (module docstring)."""
        check = self.planner.goals.check(GoalRequest.pose(x, y, frame_id, from_topic=True))
        if not isinstance(check, Accepted):
            return self._event(now, ArenaVerdict.REJECTED, check.reason, check.error)
        self.goal = (float(x), float(y))
        self.priority = self.requested_at = now
        others = ', '.join(r for r in self.roster if r != self.name)
        text = f'goal ({x:.3f}, {y:.3f}) m accepted: planning with {others}'
        if self.mode is MemberMode.FOLLOWING and self._moving(now):
            self._brake(now, 'a new goal: braking to rest first, then planning')
        elif self.mode is not MemberMode.BRAKING:
            self._wait(now)
        return self._event(now, ArenaVerdict.PENDING, text)

    def stop(self, now: float, why: str) -> ArenaEvent | None:
        """Drop the goal (~/stop, an action's cancel): brake to rest if the robot rolls (IDLE
        at rest), else hold where it is at once. None: no goal and idle, nothing to stop."""
        if self.goal is None and self.mode is MemberMode.IDLE:
            return None
        self.goal = None
        self.priority = -math.inf
        if self.mode is MemberMode.FOLLOWING and self._moving(now):
            self._brake(now, why)  # IDLE once at rest (_watch_braking, no goal)
        elif self.mode is not MemberMode.BRAKING:
            self.mode, self.schedule, self.res = MemberMode.IDLE, None, None
            self.dirty = True
            if self.planner.est.initialised:
                self._hold_here(now)
        then = 'braking to rest, then holding' if self.mode is MemberMode.BRAKING else 'holding'
        return self._event(now, ArenaVerdict.CANCELED, f'{why}: goal dropped, {then}')

    def on_reservation(self, res: Reservation, now: float) -> bool:
        """A peer's reservation message arrives (False: ignored, PeerBook.on_reservation)."""
        if res.robot == self.name:
            return False
        return self.peers.on_reservation(res, now)

    def on_peer_pose(self, robot: str, stamp: float, x: float, y: float) -> bool:
        """A peer's tracked centre (m) at ``stamp`` (s)."""
        if robot == self.name:
            return False
        return self.peers.on_pose(robot, stamp, x, y)

    # ------------------------------------------------------------------ per tick
    def tick(self, now: float) -> Reservation | None:
        """Judge the peers, keep the protocol, plan when due; the message to publish now
        (None: nothing due)."""
        for robot in self.peers.update(now):
            view = self.peers.peers[robot]
            self._event(now, ArenaVerdict.PEER_FAILED, f'{robot} {view.failure}: an obstacle')
        self._track_rest(now)
        if self.mode is MemberMode.FOLLOWING:
            self._watch_following(now)
        elif self.mode is MemberMode.BRAKING:
            self._watch_braking(now)
        if self.mode is MemberMode.PENDING and now >= self.next_attempt - 1e-9 and self._announced:
            self._plan(now)
        return self._publish(now)

    @property
    def _announced(self) -> bool:
        """My PENDING state is out (or cannot be yet: no pose): planning, which may take a
        while on a real clock, starts only once the peers know I wait (pending_timeout)."""
        return not self.dirty or (self.rest_xy is None and not self.planner.est.initialised)

    def _track_rest(self, now: float) -> None:
        """Idle or waiting, the robot holds its rest point actively (a hold goal: a ball whose
        COM is off the centre rolls away on held weights); pushed more than 1 cm from it, it
        holds where it is: a new hold for the peers."""
        est = self.planner.est
        if not est.initialised or self.mode not in (MemberMode.IDLE, MemberMode.PENDING):
            return
        if self.rest_xy is None or math.hypot(*(est.position - self.rest_xy)) > 0.02:
            self._hold_here(now)

    def _hold_here(self, now: float) -> None:
        """Hold the present position (a goal of zero length: the closed loop holds it)."""
        pl = self.planner
        self.rest_xy = pl.est.position.copy()
        pl.start_goal(GoalRequest.pose(self.rest_xy[0], self.rest_xy[1], pl.cfg.frame_id), now)
        self.plan_id += 1
        self.dirty = True

    def _moving(self, now: float) -> bool:
        sp = math.hypot(*self.planner.est.velocity) if self.planner.est.initialised else 0.0
        return sp > self.cfg.rest_speed or (
            self.schedule is not None and now >= self.schedule.t_start
        )

    def _watch_following(self, now: float) -> None:
        pl = self.planner
        started = now >= self.schedule.t_start
        if pl.inputs.silent(now):
            self._brake(now, f'camera lost ({pl.inputs.loss_reason()})')
            return
        if pl.output_lost:
            self._brake(now, f'motor output lost ({pl.output_lost})')
            return
        xy, _, _ = self.res.states(np.array([now]))
        off = math.hypot(*(pl.est.position - xy[0]))
        if started and off > self.cfg.self_deviation:
            self._brake(now, f'{off:.3f} m off its reservation')
            return
        hit = self._stop_set_conflict(now)
        if hit:
            self._brake(now, f'{hit} failed and its stop capsule crosses my reservation')
            return
        peer = self._peer_conflict(now)
        if peer:
            if not started:
                self.counters['replans'] += 1
                self._event(now, ArenaVerdict.REPLANNED, f'reservation meets {peer}: re-planning')
                self._wait(now, keep_priority=True, at_once=True)
            else:
                if now > self.schedule.t_start + self.cfg.commit_delay:
                    self.counters['late_conflicts'] += 1
                self._brake(now, f'reservation meets {peer} after the start')
            return
        if pl.phase is Phase.REACHED:
            end = self.schedule.route.end
            self._event(now, ArenaVerdict.REACHED, f'goal ({end[0]:.3f}, {end[1]:.3f}) reached')
            self.goal = None
            self.priority = -math.inf
            self.rest_xy = np.array(end, dtype=float)
            self.mode, self.schedule, self.res = MemberMode.IDLE, None, None
            self.dirty = True

    def _watch_braking(self, now: float) -> None:
        """At rest (the stop ended, fixes coming, the estimate still for rest_time): plan
        again (PENDING) or hold (IDLE)."""
        pl = self.planner
        if pl.inputs.silent(now) or not (pl.phases.stopped or not pl.running):
            self.rest_since = None
            return
        p = pl.est.position.copy()
        if self.rest_since is None or math.hypot(*(p - self._rest_anchor)) > max(
            self.cfg.rest_speed * self.cfg.rest_time, 0.005
        ):
            self.rest_since, self._rest_anchor = now, p  # the velocity state is too noisy
            return
        if now - self.rest_since < self.cfg.rest_time:
            return
        self.res = self.schedule = None
        if self.goal is not None:
            self._wait(now, keep_priority=True, at_once=True)
        else:
            self.mode = MemberMode.IDLE
            self._hold_here(now)

    # ------------------------------------------------------------------ state changes
    def _wait(self, now: float, keep_priority: bool = False, at_once: bool = False) -> None:
        """PENDING at the present position (the planner holds it)."""
        pl = self.planner
        self.mode = MemberMode.PENDING
        self.schedule, self.res = None, None
        self.pending_since = now
        if pl.est.initialised:
            self._hold_here(now)
        self.next_attempt = now if at_once else now + self.cfg.batch_window
        if not keep_priority:
            self.priority = now
        self.delay_text = ''
        self.dirty = True

    def _brake(self, now: float, why: str) -> None:
        """Off the reservation: brake to rest (the planner's stop), BRAKING for the peers."""
        self.planner.stop(now)
        self.counters['brakes'] += 1
        self.mode = MemberMode.BRAKING
        self.brake_time = now
        self.rest_since = None
        self.dirty = True
        self._event(now, ArenaVerdict.BRAKED, f'braking: {why}')

    def _reject(self, now: float, text: str, error: GoalError) -> None:
        self.goal = None
        self.priority = -math.inf
        self.mode = MemberMode.IDLE
        self.dirty = True
        self._event(now, ArenaVerdict.REJECTED, text, error)
        if self.planner.est.initialised:
            self._hold_here(now)

    def _event(
        self, now: float, verdict: ArenaVerdict, text: str, error: GoalError = GoalError.NONE
    ) -> ArenaEvent:
        ev = ArenaEvent(now, self.name, verdict, text, error)
        self.events.append(ev)
        return ev

    # ------------------------------------------------------------------ planning
    def build_route(self, points: np.ndarray) -> Route:
        """The route this robot's planner follows through ``points`` (N, 2) m (as its goal
        intake builds one)."""
        pl = self.planner
        cfg = pl.cfg
        return build_route(
            np.asarray(points, dtype=float),
            cfg.paths,
            cfg.closed_loop.brake_decel,
            cfg.closed_loop.cruise_speed_max,
            robot=pl.robot,
            step_rate=cfg.step_rate,
            friction=pl.friction,
            allow_point=True,
        )

    def speed_max(self) -> float:
        """The fastest this robot's reservations roll, m/s."""
        cap = self.planner.strategy.cruise_speed_cap()
        return min(self.cfg.schedule_speed_max, self.cfg.schedule_fraction * cap)

    def _plan_time(self, batch: list[PlanRequest], now: float) -> float:
        """The batch's planning time (s): the same in every planner of the batch (the
        latest announcement + batch_window, then every retry_period), or now if that is
        too old to start on."""
        base = max(r.t_plan for r in batch) + self.cfg.batch_window
        n = math.floor((now - base) / self.cfg.retry_period + 1e-9)
        t = base + n * self.cfg.retry_period
        return t if now - t <= 0.5 * self.cfg.commit_delay else now

    def _plan(self, now: float) -> None:
        pl = self.planner
        rolling = self.peers.moving_obstacles()
        if rolling or not pl.est.initialised or pl.inputs.silent(now):
            why = f'{", ".join(rolling)} not at rest yet' if rolling else 'no pose yet'
            self._delay(now, f'waiting: {why}', Blocked(BlockReason.NO_ROUTE, why))
            return
        if self.rest_xy is None:
            self.rest_xy = pl.est.position.copy()
        mine = PlanRequest(
            self.name,
            (float(self.rest_xy[0]), float(self.rest_xy[1])),
            self.goal,
            self.speed_max(),
            self.pending_since,
            self.priority,
        )
        batch = [mine, *self.peers.pending()]
        base = max(r.t_plan for r in batch) + self.cfg.batch_window
        if now < base - 1e-9:  # a peer announced later: plan when its window ends too
            self.next_attempt = base
            return
        t_plan = self._plan_time(batch, now)
        batch = [replace(r, t_plan=t_plan) for r in batch]
        cpu = time.process_time()
        bp = plan_batch(
            batch,
            self.peers.committed(now),
            self.bounds,
            pl.arena,
            self.build_route,
            SAMPLE_PERIOD,
        )
        self.counters['plan_cpu_ms'] += round(1000.0 * (time.process_time() - cpu))
        out = bp.outcomes[self.name]
        if isinstance(out, Planned):
            self._follow(now, t_plan, out, len(batch))
        elif out.reason is BlockReason.GOAL_RESERVED:
            self._reject(now, f'goal rejected: {out.text}', GoalError.GOAL_TAKEN)
        else:
            self._delay(now, out.text, out)

    def _delay(self, now: float, text: str, why: Blocked) -> None:
        if now - self.requested_at > self.cfg.delay_timeout:
            self._reject(
                now,
                f'goal rejected: no contact-free route within {self.cfg.delay_timeout:g} s '
                f'({text})',
                GoalError.NO_CONTACT_FREE_ROUTE,
            )
            return
        if text != self.delay_text:
            self._event(now, ArenaVerdict.DELAYED, f'goal delayed: {text}')
            self.delay_text = text
        self.next_attempt = now + self.cfg.retry_period

    def _follow(self, now: float, t_plan: float, plan: Planned, n_batch: int) -> None:
        pl = self.planner
        end = plan.schedule.route.end
        res = pl.start_goal(GoalRequest.pose(end[0], end[1], pl.cfg.frame_id), now, plan.schedule)
        if not res.accepted:
            self._reject(now, f'goal rejected by the planner: {res.reason}', res.error)
            return
        self.plan_id += 1
        self.counters['plans'] += 1
        self.schedule = plan.schedule
        self.res = Reservation.from_schedule(
            self.name,
            plan.schedule,
            t_plan,
            SAMPLE_PERIOD,
            priority=self.priority,
            plan_id=self.plan_id,
            speed_max=self.speed_max(),
        )
        self.mode = MemberMode.FOLLOWING
        self.dirty = True
        self._event(
            now,
            ArenaVerdict.PLANNED,
            f'planned ({plan.path}, start in {plan.schedule.t_start - now:.1f} s after a '
            f'{plan.start_delay:.1f} s delay, {plan.speed:.3f} m/s, arrival at '
            f'{plan.arrival:.1f} s; batch of {n_batch})',
        )

    # ------------------------------------------------------------------ checks
    def _peer_conflict(self, now: float) -> str:
        """The first OK peer whose reservation violates (I) with mine from now ('' none).

        A peer still PENDING counts from just before my start on: planned in my batch it
        has published its own plan by then (commit_delay >> the latency); if it has not (it
        found none), my plan may not count on it leaving, and I must not start."""
        lead = 2.0 * self.cfg.publish_period
        for view in self.peers.peers.values():
            if view.res is None or view.health is not PeerHealth.OK:
                continue
            if view.res.state is ReservationState.PENDING and now < self.schedule.t_start - lead:
                continue
            key = (self.plan_id, view.robot, view.res.plan_id, view.res.state)
            m = self._margins.get(key)
            if m is None:
                m = pair_margin(self.res, view.res, self.bounds, now, self.cfg.plan_period)
                self._margins = {k: v for k, v in self._margins.items() if k[0] == self.plan_id}
                self._margins[key] = m
            if not m.holds and m.time >= now - self.cfg.plan_period:
                return view.robot
        return ''

    def _stop_set_conflict(self, now: float) -> str:
        """The failed peer whose stop set my future stop capsules come too close to."""
        sets = self.peers.stop_sets()
        if not sets:
            return ''
        P = self.cfg.plan_period
        times = now + P * np.arange(int(max(self.res.t_end - now, 0.0) / P) + 2)
        p, q, _ = capsules(self.res, times, self.bounds)
        for robot, sp, sq in sets:
            at_rest = len(sp) == 1 and np.allclose(sp, sq)
            need = self.bounds.resting_separation if at_rest else self.bounds.separation
            gap = segment_distance(p[:, None], q[:, None], sp[None], sq[None])
            if np.any(gap < need):
                return robot
        return ''

    # ------------------------------------------------------------------ output
    def message(self, now: float) -> Reservation:
        """My reservation as published now."""
        pl = self.planner
        est = pl.est
        pos = tuple(float(c) for c in est.position) if est.initialised else (math.nan,) * 2
        vel = tuple(float(c) for c in est.velocity) if est.initialised else (0.0, 0.0)
        rest = self.rest_xy if self.rest_xy is not None else np.asarray(pos)
        if self.mode is MemberMode.FOLLOWING:
            msg = replace(self.res, stamp=now)
        elif self.mode is MemberMode.BRAKING and self.res is not None:
            msg = replace(
                self.res, state=ReservationState.BRAKING, stamp=now, brake_time=self.brake_time
            )
        elif self.mode is MemberMode.BRAKING:
            msg = Reservation.hold(
                self.name, rest, now, state=ReservationState.BRAKING, brake_time=self.brake_time
            )
        elif self.mode is MemberMode.PENDING:
            msg = Reservation.hold(
                self.name,
                rest,
                now,
                state=ReservationState.PENDING,
                priority=self.priority,
                plan_id=self.plan_id,
                goal=self.goal,
                speed_max=self.speed_max(),
                t_start=self.pending_since,
            )
        else:
            msg = Reservation.hold(self.name, rest, now, plan_id=self.plan_id)
        return replace(msg, position=pos, velocity=vel)

    def _publish(self, now: float) -> Reservation | None:
        # due a quarter period early: a tick's jitter on a real clock must not stretch the
        # gap between two messages to the next tick (the peers' silence test)
        if not (self.dirty or now >= self.next_publish - 0.25 * self.cfg.publish_period):
            return None
        if self.rest_xy is None and not self.planner.est.initialised:
            return None  # nothing to say before the first pose
        self.dirty = False
        self.next_publish = now + self.cfg.publish_period
        return self.message(now)

    @property
    def status_text(self) -> str:
        """The newest verdict's text (the PlannerStatus text in the graph)."""
        last = self.events.last
        return last.text if last is not None else 'no goal yet'
