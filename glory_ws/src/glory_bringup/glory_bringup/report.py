"""Mission report from a bag: the paper's Fig. 6/7 layout (matplotlib, Agg). No rclpy.

Fig. 6/7 of the paper have three parts: distance of the centre from the start point vs time
(top left), absolute velocity vs time (bottom left), and the path in the xy plane (right). We
add the weight positions along the spokes and the motor activity (status -1/0/1 per spoke).

Time axis: every series is placed by its bag (log) time, mapped to the simulator's clock
through the odometry/pose header stamps when those exist (so a lockstep run that is faster or
slower than real time is plotted in simulated seconds), with t = 0 at the goal (or the first
sample when there is no goal). The time panels share one axis (`time_span`).

Figures (the same names in the title, in ``mission.py report`` and in the demo's console):
``final_error_m`` is the last sample of the track (ground truth, else the tracker) from the
goal; ``mission_time_s`` runs from the goal to the track's first sample within the tolerance;
``planner_reached_s`` from the goal to the planner's first REACHED status for it. Each goal's
own metrics (a bag of several goals, the waypoints of a FollowWaypoints goal): goal_metrics.py;
the series read: mission_data.py. An arena bag holds each robot's topics under ``/robotK``:
``load_mission(bag, robot='robot2')`` reads robot 2's (``mission.py report --robot robot2``).
"""

from __future__ import annotations

import math
from pathlib import Path

from glory_bag import BagError, BagReader, make_typestore, verify_bag
from glory_common.arena_names import bag_robot, in_namespace, robot_topic
from glory_common.mission_goals import GoalLog
import numpy as np

from .goal_metrics import goal_metrics
from .mission_data import MissionData, Series
from .planner_phase import PlannerPhase, phase_name

#: How much of the time before the goal the time panels show [s].
LEAD_IN_S = 1.0

#: The shading of each planner phase on the time plots (IDLE is not shaded).
PHASE_COLOURS = {
    PlannerPhase.ACCELERATING: '#fde0c5',
    PlannerPhase.CRUISING: '#d5f0d5',
    PlannerPhase.DECELERATING: '#d6e4f5',
    PlannerPhase.REACHED: '#e8d5f0',
    PlannerPhase.HOLDING: '#eeeeee',
    PlannerPhase.REJECTED: '#f5c6c6',
}
TOPICS = {
    'odom': '/glory/sim/odom',
    'pose': '/glory/pose',
    'goal': '/goal_pose',
    'weights': '/glory/weights',
    'motor': '/glory/motor_cmd',
    'applied': '/glory/mcu/applied',
    'status': '/glory/planner/status',
    'tracker': '/glory/tracker/status',
}


def _stamp(msg: object) -> float:
    h = getattr(msg, 'header', None)
    if h is None:
        return math.nan
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def load_mission(path: str | Path, robot: str = '') -> MissionData:
    """Read the report topics of a bag (BagError on a bad bag or a bag without a track).

    ``robot`` (``robot2``): that robot's topics of an arena bag (``/robot2/glory/pose``, ...);
    '' a one-robot bag's (an arena bag without a robot is a BagError listing its robots).
    """
    store = make_typestore()
    verify_bag(path, store)
    rows: dict[str, list] = {k: [] for k in TOPICS}
    goal_log = GoalLog()
    with BagReader(path, store) as reader:
        present = {c.topic for c in reader.connections}
        try:
            robot = bag_robot(present, robot, (TOPICS['odom'], TOPICS['pose']))
        except ValueError as exc:
            raise BagError(f'{path}: {exc}') from None
        by_topic = {robot_topic(robot, v): k for k, v in TOPICS.items()}
        wanted = [
            t for t in present if t in by_topic or (GoalLog.wanted(t) and in_namespace(t, robot))
        ]
        for topic, stamp, msg in reader.decoded(wanted):
            goal_log.add(topic, stamp, msg)
            key = by_topic.get(topic)
            if key is not None and key != 'goal':
                rows[key].append((stamp * 1e-9, _stamp(msg), _values(key, msg)))
    goals = goal_log.goals()
    # placed by when they came (log time), whatever clock their stamps are on
    rows['goal'] = [(g.log_ns * 1e-9, math.nan, [g.x, g.y]) for g in goals]
    if not rows['motor'] and rows['applied']:
        rows['motor'] = rows['applied']
    series = {}
    for key, items in rows.items():
        if items:
            series[key] = Series(
                np.array([r[0] for r in items]),
                np.array([r[1] for r in items]),
                np.array([r[2] for r in items], dtype=float),
            )
        else:
            series[key] = Series()
    if not len(series['odom']) and not len(series['pose']):
        odom, pose = robot_topic(robot, TOPICS['odom']), robot_topic(robot, TOPICS['pose'])
        raise BagError(f'{path}: no {odom} and no {pose} messages: nothing to plot')
    data = MissionData(
        Path(path),
        series['odom'],
        series['pose'],
        series['goal'],
        series['weights'],
        series['motor'],
        series['status'],
        goals=goals,
        robot=robot,
    )
    log = np.concatenate([data.odom.log, data.pose.log])
    stamp = np.concatenate([data.odom.stamp, data.pose.stamp])
    ok = np.isfinite(stamp) & (stamp > 0)
    if ok.sum() >= 2:
        order = np.argsort(log[ok], kind='stable')
        log, stamp = log[ok][order], np.maximum.accumulate(stamp[ok][order])
        if stamp[-1] > stamp[0]:
            data.time_map = (log, stamp)
    if len(data.goal):
        data.t0 = float(data.goal.log[0])
    else:  # from the first sample of either track (odometry may be matched later)
        data.t0 = min(float(s.log[0]) for s in (data.odom, data.pose) if len(s))
    return data


def _values(key: str, msg: object) -> list[float]:
    if key == 'odom':
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        # |v| is frame-invariant: the twist may be in map or in child_frame_id (REP-105)
        return [p.x, p.y, v.x, v.y, v.z]
    if key in ('pose', 'goal'):
        return [msg.pose.position.x, msg.pose.position.y]
    if key == 'weights':
        return [float(x) for x in msg.position]
    if key in ('motor', 'applied'):
        return [float(x) for x in msg.direction]
    if key == 'status':
        return [
            float(msg.phase),
            float(msg.distance_remaining),
            float(msg.speed),
            float(msg.goal.x),
            float(msg.goal.y),
        ]
    return []


def _speed_from_positions(t: np.ndarray, xy: np.ndarray, window: float = 0.2) -> np.ndarray:
    """|v| [m/s] by central differences over ``window`` s (tracked poses are noisy)."""
    if len(t) < 3:
        return np.zeros(len(t))
    lo = np.searchsorted(t, t - window / 2)
    hi = np.clip(np.searchsorted(t, t + window / 2), 0, len(t) - 1)
    dt = t[hi] - t[lo]
    d = np.linalg.norm(xy[hi] - xy[lo], axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(dt > 0, d / dt, 0.0)


def mission_metrics(
    data: MissionData, tolerance: float = 0.02, start: tuple[float, float] | None = None
) -> dict:
    """Start, goal, final error, mission time, cross-track, path length (m, s).

    ``start``: the known start point [m] (e.g. the simulator's initial_position); default:
    where the ball was at t = 0 (the first goal), from the ground truth, else the tracker.
    With several goals, ``goals`` lists every goal's own metrics (:func:`goal_metrics`: from
    its arrival to the next goal's) and the top-level goal keys are those of the last goal
    the planner accepted.
    """
    track = data.odom if len(data.odom) else data.pose
    t = data.t(track)
    xy = track.values[:, :2]
    i0 = int(np.clip(np.searchsorted(t, 0.0), 0, len(t) - 1))
    if start is not None:
        start = np.asarray(start, dtype=float)
    elif t[0] > 0.05 and len(data.pose) and track is data.odom and data.t(data.pose)[0] < t[0]:
        start = data.pose.values[0, :2]  # ground truth matched late: the tracker saw the start
    else:
        start = xy[max(0, i0 - 1)] if t[i0] > 0 and i0 > 0 else xy[i0]
    out: dict = {
        'source': 'ground truth (/glory/sim/odom)' if len(data.odom) else 'tracker (/glory/pose)',
        'start_m': [round(float(v), 4) for v in start],
        'final_m': [round(float(v), 4) for v in xy[-1]],
        'path_length_m': round(float(np.sum(np.linalg.norm(np.diff(xy[i0:], axis=0), axis=1))), 4),
        'duration_s': round(float(t[-1] - max(t[0], 0.0)), 3),
    }
    if not len(data.goal):
        return out
    goal_t = data.t(data.goal)
    goals = [
        goal_metrics(data, k, tolerance, start if k == 0 else None) for k in range(len(goal_t))
    ]
    accepted = [g for g in goals if g['verdict'] != 'rejected' and 'final_error_m' in g]
    last = (accepted or goals)[-1]
    keys = ('goal_m', 'final_error_m', 'max_cross_track_m', 'reached', 'mission_time_s')
    for key in (*keys, 'planner_reached_s'):
        if key in last:
            out[key] = last[key]
    if len(goals) > 1:
        out['goals'] = goals
    return out


def plot_mission(
    data: MissionData,
    out: str | Path,
    title: str = '',
    start: tuple[float, float] | None = None,
    tolerance: float = 0.02,
) -> dict:
    """Write the report PNG; returns the metrics printed under it (see mission_metrics)."""
    import matplotlib.pyplot as plt

    fig, metrics = mission_figure(data, title, start, tolerance)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return metrics


def mission_figure(
    data: MissionData,
    title: str = '',
    start: tuple[float, float] | None = None,
    tolerance: float = 0.02,
):
    """The report's matplotlib figure (Agg) and its metrics (the caller closes the figure)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    metrics = mission_metrics(data, tolerance, start)
    fig = plt.figure(figsize=(14, 10), dpi=100)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.35, 1], hspace=0.42, wspace=0.22)
    ax_d = fig.add_subplot(gs[0, 0])
    ax_v = fig.add_subplot(gs[1, 0], sharex=ax_d)
    ax_w = fig.add_subplot(gs[2, 0], sharex=ax_d)
    ax_xy = fig.add_subplot(gs[0:2, 1])
    ax_m = fig.add_subplot(gs[2, 1], sharex=ax_d)
    _phase_background(data, [ax_d, ax_v])
    _plot_track(data, metrics, ax_d, ax_v, ax_xy)
    _plot_weights(data, ax_w)
    _plot_motors(data, ax_m)
    ax_d.set_xlim(*time_span(data))  # one time axis for the four time panels
    from glory_sim.fit.report import plain_tick_labels

    for ax in (ax_d, ax_v, ax_w, ax_xy, ax_m):
        plain_tick_labels(ax)  # 0.184, not 1.83999x10^-1 or an offset
    of = f' ({data.robot})' if data.robot else ''
    title = _figure_title(metrics, title or f'Glory mission report: {data.bag}{of}', tolerance)
    fig.suptitle(title, fontsize=12)
    return fig, metrics


def time_span(data: MissionData) -> tuple[float, float]:
    """The time panels' common span [s]: from `LEAD_IN_S` before t = 0 (or the track's first
    sample, if later) to its last; a tracker fix long before the goal does not stretch it."""
    track = data.odom if len(data.odom) else data.pose
    t = data.t(track)
    lo = max(float(t[0]), -LEAD_IN_S)
    hi = float(t[-1])
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def _plot_track(data: MissionData, metrics: dict, ax_d, ax_v, ax_xy) -> None:
    """Distance from the start and speed vs time, the xy path: ground truth and tracker."""
    start = np.array(metrics['start_m'])
    goal = np.array(metrics['goal_m']) if 'goal_m' in metrics else None
    if len(data.odom):
        t = data.t(data.odom)
        xy = data.odom.values[:, :2]
        ax_d.plot(
            t, np.linalg.norm(xy - start, axis=1), 'b-', lw=1.5, label='ground truth', zorder=3
        )
        speed = np.linalg.norm(data.odom.values[:, 2:5], axis=1)
        ax_v.plot(t, speed, 'b-', lw=1.5, label='ground truth', zorder=3)
        ax_xy.plot(xy[:, 0], xy[:, 1], 'b-', lw=1.5, label='ground truth', zorder=3)
    if len(data.pose):
        t = data.t(data.pose)
        xy = data.pose.values[:, :2]
        ax_d.plot(t, np.linalg.norm(xy - start, axis=1), 'r.', ms=2, label='tracker')
        ax_v.plot(
            t,
            _speed_from_positions(t, xy),
            'r-',
            lw=0.8,
            alpha=0.8,
            label='tracker (0.2 s differences)',
        )
        ax_xy.plot(xy[:, 0], xy[:, 1], 'r.', ms=2, label='tracker')
    if goal is not None:
        ax_d.axhline(
            float(np.linalg.norm(goal - start)), color='k', ls=':', lw=1, label='goal distance'
        )
        ax_xy.plot([start[0], goal[0]], [start[1], goal[1]], 'k--', lw=1, label='straight line')
        ax_xy.plot(goal[0], goal[1], 'rx', ms=12, mew=2.5, label='goal')
    for k, g in enumerate(metrics.get('goals', [])[:-1]):  # the earlier goals of the bag
        mark = 'k+' if g['verdict'] == 'rejected' else 'mx'
        ax_xy.plot(*g['goal_m'], mark, ms=10, mew=2, label=f'goal {k + 1} ({g["verdict"]})')
    ax_xy.plot(start[0], start[1], 'go', ms=9, label='start')
    ax_d.set_ylabel('distance from start [m]')
    ax_d.set_title('distance of the centre from the start point')
    ax_v.set_ylabel('|v| [m/s]')
    ax_v.set_title('absolute velocity')
    ax_xy.set_xlabel('x [m]')
    ax_xy.set_ylabel('y [m]')
    ax_xy.set_title('path in the xy plane (map)')
    ax_xy.set_aspect('equal', adjustable='datalim')
    for ax in (ax_d, ax_v, ax_xy):
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)


def _plot_weights(data: MissionData, ax) -> None:
    """The weight positions along the spokes [cm] vs time."""
    if len(data.weights):
        t = data.t(data.weights)
        for i in range(data.weights.values.shape[1]):
            ax.plot(t, data.weights.values[:, i] * 100, lw=1.2, label=f'spoke {i + 1}')
        ax.legend(loc='best', fontsize=8, ncol=4)
    ax.set_ylabel('weight position [cm]')
    ax.set_xlabel('time from the goal [s]' if len(data.goal) else 'time [s]')
    ax.set_title('weight positions along the spokes')
    ax.grid(True, alpha=0.3)


def _plot_motors(data: MissionData, ax) -> None:
    """The motor status (-1/0/+1 per spoke) vs time, with the share of steps each moved."""
    if len(data.motor):
        t = data.t(data.motor)
        img = data.motor.values.T
        ax.imshow(
            img,
            aspect='auto',
            cmap='coolwarm',
            vmin=-1,
            vmax=1,
            interpolation='nearest',
            extent=(float(t[0]), float(t[-1]), img.shape[0] + 0.5, 0.5),
        )
        ax.set_yticks(range(1, img.shape[0] + 1))
        moving = np.mean(np.abs(data.motor.values) > 0, axis=0)
        ax.set_title(
            'motor status (red +1 outward, blue -1); active '
            + ', '.join(f'{100 * m:.0f}%' for m in moving)
        )
    else:
        ax.set_title('motor status: no /glory/motor_cmd in the bag')
    ax.set_ylabel('spoke')
    ax.set_xlabel('time from the goal [s]' if len(data.goal) else 'time [s]')


def headline(metrics: dict, tolerance: float = 0.02) -> str:
    """The mission's figures under their names (module docstring): final error, mission time,
    planner REACHED; the PNG's title and the demo's closing line ('' without a goal)."""
    m, within = metrics, f'goal to within {tolerance * 100:g} cm'
    facts = [
        (m.get('final_error_m'), lambda v: f'final error {v * 100:.2f} cm (last sample)'),
        (m.get('mission_time_s'), lambda v: f'mission time {v:.2f} s ({within})'),
        (m.get('planner_reached_s'), lambda v: f'planner REACHED after {v:.2f} s'),
    ]
    return ', '.join(text(v) for v, text in facts if v is not None)


def _figure_title(metrics: dict, title: str, tolerance: float = 0.02) -> str:
    """The report's title: ``title``, the `headline`, then the source, cross-track, path."""
    second = [f'source: {metrics["source"]}']
    if 'max_cross_track_m' in metrics:
        second.append(f'max cross-track {metrics["max_cross_track_m"] * 100:.1f} cm')
    second.append(f'path {metrics["path_length_m"]:.3f} m')
    return '\n'.join(filter(None, [title, headline(metrics, tolerance), ', '.join(second)]))


def _phase_background(data: MissionData, axes: list) -> None:
    if not len(data.status):
        return
    t = data.t(data.status)
    phase = data.status.values[:, 0].astype(int)
    edges = np.nonzero(np.diff(phase))[0] + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(phase) - 1]])
    seen = set()
    for a, b in zip(starts, ends, strict=True):
        colour = PHASE_COLOURS.get(int(phase[a]))
        if colour is None:
            continue
        name = phase_name(phase[a])
        for ax in axes:
            ax.axvspan(
                t[a],
                t[b],
                color=colour,
                alpha=0.6,
                lw=0,
                label=name.lower() if name not in seen and ax is axes[0] else None,
            )
        seen.add(name)
