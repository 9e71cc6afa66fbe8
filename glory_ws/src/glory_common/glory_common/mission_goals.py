"""Every goal of a recorded mission, whatever interface it came by, from what was published (pure).

A goal reaches the planner by ``/goal_pose`` or by one of its actions (``navigate_to_pose``,
``follow_waypoints``, ``follow_path``). The planner's ``PlannerStatus`` carries the goal it
drives to and ``goal_stamp``, its acceptance time (node clock, one per accepted goal; a moving
goal keeps its first; a planner that leaves it zero: each new position is a goal, matched to
no action); ``glory/planner/route`` (nav_msgs/Path, latched) the points of the goal it
accepted (every waypoint, path pose or goal), stamped with that ``goal_stamp``; each action
server publishes its goals' states on
``<action>/_action/status`` (``GoalStatusArray``: id, acceptance stamp, state) and the running
goal's feedback on ``<action>/_action/feedback``. :class:`GoalLog` takes these messages as
a bag holds them (decoded, with their log times; rosbags' or rclpy's message objects alike)
and :meth:`GoalLog.goals` gives one :class:`MissionGoal` per goal: its source, position,
verdict (accepted or rejected, with the planner's reason) and outcome (reached, canceled,
aborted, preempted, not reached), and for

- every accepted goal: the route the planner published for it (``MissionGoal.route``), and
  its position is the route's end (the goal asked for, not the brake point of a stop);
- ``follow_waypoints``: one goal per waypoint of the route, each at its position (a bag
  without the route, from an older planner: their number from the feedback's
  ``current_waypoint``, an intermediate waypoint's position NaN); an intermediate waypoint's
  outcome is ``passed`` once the planner moved on to the next (reached within the tolerance
  or left behind: the report judges that from the track and the position);
- ``follow_path`` and the last waypoint of ``follow_waypoints``: the largest cross-track to
  the route the planner reported (feedback, else its status), not to a straight line.

Used by the mission report (glory_bringup) and the fit's bag reader (glory_sim) alike, so both
see the same goals. No ROS, no numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

GOAL_TOPIC = 'goal_pose'
STATUS_TOPIC = 'glory/planner/status'
ROUTE_TOPIC = 'glory/planner/route'
ACTIONS = ('navigate_to_pose', 'follow_waypoints', 'follow_path')
TOPIC_SOURCE = 'topic /goal_pose'

# glory_msgs/PlannerStatus and action_msgs/GoalStatus constants (test_mission_goals checks them)
PHASE_REACHED, PHASE_REJECTED = 4, 6
STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED = 4, 5, 6
TERMINAL = {STATUS_SUCCEEDED: 'reached', STATUS_CANCELED: 'canceled', STATUS_ABORTED: 'aborted'}

MATCH_S = 1.0  # an action goal's acceptance stamp and the planner's goal_stamp: same goal
SLACK_NS = 500_000_000  # a status may be logged before the goal message it answers
REJECT_WINDOW_NS = 5_000_000_000  # a rejection answers a goal within this long


@dataclass(frozen=True)
class MissionGoal:
    """One goal of a mission. Times: log times [ns] (bag time), stamps [s] (node clock).

    source: ``topic /goal_pose`` or the action's name; x, y: position [m] (NaN: not
    published); verdict: ``accepted``, ``rejected`` (reason: the planner's text) or
    ``unknown`` (no planner status in the bag); outcome: ``reached``, ``canceled``,
    ``aborted``, ``preempted``, ``passed`` (an intermediate waypoint), ``not reached`` or ''
    (rejected); end_ns: when the outcome happened (None: not known); stamp_s: the planner's
    goal_stamp (NaN); sent_stamp_s: the goal message's header stamp (topic goals; NaN);
    goal_id: the action goal's UUID (hex); waypoint, waypoints: index and count within a
    FollowWaypoints goal; route_cross_track_m: largest |cross-track| to the route of a
    FollowPath or FollowWaypoints goal, as the planner published it [m]; route: the points
    (x, y) [m] of the route the planner published for the goal (every waypoint's line carries
    all of them; () without one in the bag).
    """

    source: str
    log_ns: int
    x: float = math.nan
    y: float = math.nan
    verdict: str = 'unknown'
    outcome: str = ''
    end_ns: int | None = None
    stamp_s: float = math.nan
    sent_stamp_s: float = math.nan
    goal_id: str = ''
    waypoint: int | None = None
    waypoints: int | None = None
    route_cross_track_m: float = math.nan
    reason: str = ''
    route: tuple[tuple[float, float], ...] = ()

    @property
    def label(self) -> str:
        """'navigate_to_pose', 'follow_waypoints waypoint 2/4', 'topic /goal_pose'."""
        if self.waypoint is None:
            return self.source
        return f'{self.source} waypoint {self.waypoint + 1}/{self.waypoints}'

    @property
    def has_position(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.y)

    @property
    def intermediate(self) -> bool:
        """A waypoint before the last of its FollowWaypoints goal (passed on the way)."""
        return self.waypoint is not None and self.waypoint < (self.waypoints or 0) - 1


@dataclass
class _PlannerGoal:
    """An accepted goal as the planner's statuses show it (one goal_stamp)."""

    stamp_s: float
    first_ns: int
    last_ns: int
    x: float
    y: float
    positions: list[tuple[float, float]] = field(default_factory=list)
    reached_ns: int | None = None
    cross_track: float = 0.0


@dataclass
class _ActionGoal:
    """One goal of one action server, from its status arrays and feedback."""

    action: str
    goal_id: str
    accept_s: float
    first_ns: int
    terminal: int | None = None
    terminal_ns: int | None = None
    feedback: list[tuple[int, int | None, float]] = field(default_factory=list)


def _stamp(t: object) -> float:
    return t.sec + t.nanosec * 1e-9


def _uuid(goal_id: object) -> str:
    return bytes(int(v) for v in goal_id.uuid).hex()


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=0.0, abs_tol=1e-6)


def _action_of(topic: str, part: str) -> str | None:
    """The action whose ``_action/<part>`` topic this is (any namespace), else None."""
    for action in ACTIONS:
        if topic.endswith(f'{action}/_action/{part}'):
            return action
    return None


class GoalLog:
    """The goal topics of a bag, message by message; :meth:`goals` (module doc)."""

    def __init__(self) -> None:
        self._topic_goals: list[tuple[int, float, float, float]] = []  # log, x, y, stamp
        self._statuses: list[tuple[int, int, float, float, float, str, float]] = []
        self._actions: dict[tuple[str, str], _ActionGoal] = {}
        self._routes: list[tuple[int, float, tuple[tuple[float, float], ...]]] = []

    @staticmethod
    def wanted(topic: str) -> bool:
        """True for the topics :meth:`add` reads (matched by name, any namespace)."""
        return (
            topic.endswith(GOAL_TOPIC)
            or topic.endswith(STATUS_TOPIC)
            or topic.endswith(ROUTE_TOPIC)
            or _action_of(topic, 'status') is not None
            or _action_of(topic, 'feedback') is not None
        )

    def add(self, topic: str, log_ns: int, msg: object) -> None:
        """One decoded message of a goal topic, logged at ``log_ns``; other topics ignored."""
        if topic.endswith(GOAL_TOPIC):
            p = msg.pose.position
            self._topic_goals.append((log_ns, float(p.x), float(p.y), _stamp(msg.header.stamp)))
        elif topic.endswith(STATUS_TOPIC):
            self._statuses.append(
                (
                    log_ns,
                    int(msg.phase),
                    float(msg.goal.x),
                    float(msg.goal.y),
                    _stamp(msg.goal_stamp),
                    str(msg.text),
                    float(msg.cross_track),
                )
            )
        elif topic.endswith(ROUTE_TOPIC):
            points = tuple((float(q.pose.position.x), float(q.pose.position.y)) for q in msg.poses)
            self._routes.append((log_ns, _stamp(msg.header.stamp), points))
        elif (action := _action_of(topic, 'status')) is not None:
            for st in msg.status_list:
                self._action_goal(action, st.goal_info, log_ns, int(st.status))
        elif (action := _action_of(topic, 'feedback')) is not None:
            goal = self._actions.get((action, _uuid(msg.goal_id)))
            if goal is not None:  # feedback of a goal whose status was not recorded: ignored
                fb = msg.feedback
                wp = getattr(fb, 'current_waypoint', None)
                goal.feedback.append((log_ns, None if wp is None else int(wp), fb.cross_track))

    def _action_goal(self, action: str, info: object, log_ns: int, status: int) -> None:
        key = (action, _uuid(info.goal_id))
        goal = self._actions.get(key)
        if goal is None:
            goal = self._actions[key] = _ActionGoal(action, key[1], _stamp(info.stamp), log_ns)
        if status in TERMINAL and goal.terminal is None:
            goal.terminal, goal.terminal_ns = status, log_ns

    def _planner_goals(self) -> list[_PlannerGoal]:
        """The accepted goals, one per goal_stamp, in order of acceptance."""
        goals: dict[object, _PlannerGoal] = {}
        for log_ns, phase, x, y, stamp, _text, cross in sorted(self._statuses):
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            # a planner that leaves goal_stamp zero: each new position is a new goal
            key = stamp if stamp > 0 else ('position', x, y)
            g = goals.get(key)
            if g is None:
                known = stamp if stamp > 0 else math.nan
                g = goals[key] = _PlannerGoal(known, log_ns, log_ns, x, y)
            g.last_ns, g.x, g.y = log_ns, x, y  # a moving goal: where it ended
            if not g.positions or not (
                _same(g.positions[-1][0], x) and _same(g.positions[-1][1], y)
            ):
                g.positions.append((x, y))
            g.cross_track = max(g.cross_track, abs(cross))
            if phase == PHASE_REACHED and g.reached_ns is None:
                g.reached_ns = log_ns
        return sorted(goals.values(), key=lambda g: g.first_ns)

    def _route(self, pg: _PlannerGoal) -> tuple[tuple[float, float], ...]:
        """The last route published with the goal's stamp (a moving goal's: where it ended),
        else ()."""
        same = [r for r in self._routes if r[2] and _same(r[1], pg.stamp_s)]  # NaN: none
        return max(same, key=lambda r: r[0])[2] if same else ()

    def _rejection(self, after_ns: int, before_ns: int) -> str | None:
        """The planner's first rejection text logged in [after_ns, before_ns), else None."""
        for log_ns, phase, *_xy, _stamp_s, text, _ct in sorted(self._statuses):
            if after_ns - SLACK_NS <= log_ns < before_ns and (
                phase == PHASE_REJECTED or text.startswith('goal rejected')
            ):
                return text
        return None

    def goals(self) -> tuple[MissionGoal, ...]:
        """Every goal of the bag in order of arrival (see the module doc)."""
        planner = self._planner_goals()
        actions = sorted(self._actions.values(), key=lambda a: a.first_ns)
        matched: dict[int, _ActionGoal] = {}
        for i, pg in enumerate(planner):
            free = [a for a in actions if a not in matched.values()]
            near = [a for a in free if abs(a.accept_s - pg.stamp_s) <= MATCH_S]  # NaN: none
            if near:
                matched[i] = min(near, key=lambda a: abs(a.accept_s - pg.stamp_s))
        out: list[MissionGoal] = []
        used_topic: set[int] = set()
        for i, pg in enumerate(planner):
            nxt = planner[i + 1].first_ns if i + 1 < len(planner) else None
            route = self._route(pg)
            if route:  # the goal asked for (a stop's brake point moves the status' goal)
                pg.x, pg.y = route[-1]
            if i in matched:
                out.extend(_from_action(pg, matched[i], nxt, route))
            else:
                out.append(replace(self._from_topic(pg, nxt, used_topic), route=route))
        out.extend(self._unanswered_topic_goals(used_topic))
        for a in actions:
            if a not in matched.values():
                out.append(self._unmatched_action(a))
        return tuple(sorted(out, key=lambda g: (g.log_ns, g.waypoint or 0)))

    def _from_topic(self, pg: _PlannerGoal, nxt: int | None, used: set[int]) -> MissionGoal:
        """A planner goal that no action accepted: the /goal_pose message that made it (the
        latest one at its first position before it), and a moving goal's later messages."""
        tg = self._topic_goals
        origin = None
        for j in sorted(range(len(tg)), key=lambda j: tg[j][0], reverse=True):
            log_ns, x, y, _s = tg[j]
            at = _same(x, pg.positions[0][0]) and _same(y, pg.positions[0][1])
            if j not in used and at and log_ns <= pg.first_ns + SLACK_NS:
                origin = j
                break
        log_ns, sent, source = pg.first_ns, math.nan, 'unknown'
        if origin is not None:
            used.add(origin)
            log_ns, sent, source = tg[origin][0], tg[origin][3], TOPIC_SOURCE
            for j, (t, x, y, _s) in enumerate(tg):
                moved = any(_same(x, px) and _same(y, py) for px, py in pg.positions[1:])
                if j not in used and moved and log_ns < t <= pg.last_ns:
                    used.add(j)
        outcome, end = _outcome(pg, None, nxt)
        return MissionGoal(source, log_ns, pg.x, pg.y, 'accepted', outcome, end, pg.stamp_s, sent)

    def _unanswered_topic_goals(self, used: set[int]) -> list[MissionGoal]:
        """/goal_pose messages no accepted goal came from: rejected, or no answer seen."""
        out = []
        logs = sorted(t[0] for t in self._topic_goals)
        for j, (log_ns, x, y, sent) in enumerate(self._topic_goals):
            if j in used:
                continue
            later = [t for t in logs if t > log_ns]
            before = min([log_ns + REJECT_WINDOW_NS, *later[:1]])
            text = self._rejection(log_ns, before)
            verdict = 'rejected' if text is not None else 'unknown'
            out.append(
                MissionGoal(
                    TOPIC_SOURCE, log_ns, x, y, verdict, sent_stamp_s=sent, reason=text or ''
                )
            )
        return out

    def _unmatched_action(self, a: _ActionGoal) -> MissionGoal:
        """An action goal the planner never drove: rejected (aborted at once), or no statuses."""
        base = MissionGoal(a.action, a.first_ns, goal_id=a.goal_id)
        if not self._statuses:
            outcome = TERMINAL.get(a.terminal, 'not reached') if a.terminal else 'not reached'
            return replace(base, verdict='unknown', outcome=outcome, end_ns=a.terminal_ns)
        text = self._rejection(a.first_ns, a.first_ns + REJECT_WINDOW_NS)
        return replace(base, verdict='rejected', end_ns=a.terminal_ns, reason=text or '')


def _outcome(pg: _PlannerGoal, a: _ActionGoal | None, nxt: int | None) -> tuple[str, int | None]:
    """How an accepted goal ended, and when (log time)."""
    if a is not None and a.terminal is not None:
        outcome = TERMINAL[a.terminal]
        if outcome == 'aborted' and nxt is not None and abs(a.terminal_ns - nxt) <= SLACK_NS:
            outcome = 'preempted'
        return outcome, a.terminal_ns
    if pg.reached_ns is not None:
        return 'reached', pg.reached_ns
    if nxt is not None:
        return 'preempted', nxt
    return 'not reached', None


def _from_action(
    pg: _PlannerGoal, a: _ActionGoal, nxt: int | None, route: tuple[tuple[float, float], ...]
) -> list[MissionGoal]:
    """An accepted action goal; a FollowWaypoints goal gives one goal per waypoint (of its
    ``route``, else as many as its feedback counted, their positions unknown)."""
    outcome, end = _outcome(pg, a, nxt)
    cross = math.nan
    if a.action in ('follow_path', 'follow_waypoints'):  # a route, not a straight line
        cross = max([abs(c) for _t, _w, c in a.feedback] or [pg.cross_track])
    goal = MissionGoal(
        a.action,
        a.first_ns,
        pg.x,
        pg.y,
        'accepted',
        outcome,
        end,
        pg.stamp_s,
        goal_id=a.goal_id,
        route_cross_track_m=cross,
        route=route,
    )
    indices = [w for _t, w, _c in a.feedback if w is not None]
    if a.action != 'follow_waypoints' or not (indices or route):
        return [goal]
    n = len(route) if route else max(indices) + 1
    out = []
    for k in range(n - 1):
        passed = [t for t, w, _c in a.feedback if w is not None and w > k]
        x, y = route[k] if route else (math.nan, math.nan)
        out.append(
            replace(
                goal,
                x=x,
                y=y,
                outcome='passed' if passed else 'not reached',
                end_ns=passed[0] if passed else None,
                waypoint=k,
                waypoints=n,
            )
        )
    out.append(replace(goal, waypoint=n - 1, waypoints=n))
    return out
