#!/usr/bin/env python3
"""The arena graph's CPU (issue 26, Proof: "the arena graph's CPU with 3 robots"), per node.

Starts ``bringup.py <profile> --set robots=N`` (default ``arena``, 3 robots, real time) as
a user does and waits until every robot's planner holds its place with odometry flowing.
Then it measures each node process's CPU (``/proc/PID/stat`` utime + stime of the bringup's
child processes, named by their script and namespace) over ``--window`` s at rest, and over
``--window`` s while the robots roll: each goes to the next one's start (a rotation), sent
as ``PoseStamped`` on /robotK/goal_pose. Prints per node the % of one core at rest and
rolling, the total in cores (this machine has ``os.cpu_count()``), the load average, and
what a starved graph shows in the rolling window: the commands the simulator dropped as
stale (its /diagnostics ``commands_stale``), the planners' status messages HOLDING for a
lost camera, and whether each goal was reached.

Usage: bench/bench_arena_graph.py [--profile arena] [--robots 3] [--window 20]
[--param NODE.KEY:=VALUE ...]
(a DDS domain is leased unless ROS_DOMAIN_ID is set)
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from glory_testing import RosNode, domain_for_bench, node_env, script_path, wait_for
from glory_testing.load import cpu_seconds


def children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc/*/stat's parent field)."""
    parents: dict[int, int] = {}
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                fields = (d / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            parents[int(d.name)] = int(fields[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out


def node_name(pid: int) -> str:
    """The node's name from its command line: the script, and its namespace when it has one."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return f'pid {pid}'
    args = [a.decode(errors='replace') for a in argv if a]
    script = next((Path(a).stem for a in args if a.endswith('.py')), Path(args[0]).name)
    ns = next((a.split(':=', 1)[1] for a in args if a.startswith('__ns:=')), '')
    return f'{ns.strip("/")}.{script}' if ns else script


def sample(pids: list[int]) -> dict[int, float]:
    """CPU s so far of each of ``pids`` still running."""
    out = {}
    for p in pids:
        try:
            out[p] = cpu_seconds(p)
        except OSError:  # it ended
            pass
    return out


def window(pids: list[int], seconds: float) -> dict[str, float]:
    """% of one core per node over ``seconds`` of wall time."""
    t0, c0 = time.monotonic(), sample(pids)
    time.sleep(seconds)  # the measurement's own window (a bench, not a test)
    t1, c1 = time.monotonic(), sample(pids)
    return {node_name(p): 100.0 * (c1[p] - c0[p]) / (t1 - t0) for p in c0 if p in c1 and p in c0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--profile', default='arena', help='arena or arena-lockstep')
    ap.add_argument('--robots', type=int, default=3, choices=(1, 2, 3, 4))
    ap.add_argument('--window', type=float, default=20.0, help='s measured at rest, then rolling')
    ap.add_argument(
        '--param',
        action='append',
        default=[],
        help="bringup.py's --param NODE.KEY:=VALUE (repeatable), e.g. arena_sim.weights_rate:=25",
    )
    args = ap.parse_args()

    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from glory_msgs.msg import PlannerStatus
    from nav_msgs.msg import Odometry

    AT_REST = (PlannerStatus.HOLDING, PlannerStatus.REACHED)  # no goal: holding its place
    domain, lease = domain_for_bench()
    robots = [f'robot{k}' for k in range(1, args.robots + 1)]
    with tempfile.TemporaryDirectory(prefix='glory_arena_cpu_') as tmp:
        env = node_env(domain, Path(tmp) / 'home')
        log = open(Path(tmp) / 'bringup.log', 'w')  # noqa: SIM115 (open while the graph runs)
        graph = subprocess.Popen(
            [
                sys.executable,
                str(script_path('glory_bringup', 'bringup.py')),
                args.profile,
                '--set',
                f'robots={args.robots}',
                *(a for p in args.param for a in ('--param', p)),
            ],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        ros = RosNode(domain, 'bench_arena_graph')
        try:
            odoms = {r: ros.collect(Odometry, f'/{r}/glory/sim/odom', 100) for r in robots}
            status = {
                r: ros.collect(PlannerStatus, f'/{r}/glory/planner/status', 10) for r in robots
            }
            diags = ros.collect(DiagnosticArray, '/diagnostics', 100)
            t_start = time.monotonic()
            wait_for(
                lambda: (
                    graph.poll() is not None
                    or all(odoms[r].messages and status[r].messages for r in robots)
                    and all(status[r].messages[-1].phase in AT_REST for r in robots)
                ),
                300,
                0.2,
            )
            if graph.poll() is not None:
                sys.exit(f'the graph ended: {(Path(tmp) / "bringup.log").read_text()[-3000:]}')
            print(
                f'{args.profile}, {args.robots} robots: up in {time.monotonic() - t_start:.1f} s'
            )
            pids = children(graph.pid)
            load0 = os.getloadavg()[0]
            rest = window(pids, args.window)
            starts = {}
            for r in robots:
                p = odoms[r].messages[-1].pose.pose.position
                starts[r] = (p.x, p.y)
            pubs = {
                r: ros.node.create_publisher(PoseStamped, f'/{r}/goal_pose', 10) for r in robots
            }
            wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 30)
            for k, r in enumerate(robots):
                goal = PoseStamped()
                goal.header.frame_id = 'map'
                goal.pose.position.x, goal.pose.position.y = starts[robots[(k + 1) % len(robots)]]
                goal.pose.orientation.w = 1.0
                pubs[r].publish(goal)
            n_diag = len(diags.messages)
            n_status = {r: len(status[r].messages) for r in robots}
            load1 = os.getloadavg()[0]
            rolling = window(pids, args.window)
            stale = _stale(diags.messages[n_diag:])
            holds = {r: _camera_holds(status[r].messages[n_status[r] :]) for r in robots}
            reached = {r: _reached(status[r].messages) for r in robots}
        finally:
            ros.close()
            os.killpg(graph.pid, signal.SIGINT)
            try:
                graph.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(graph.pid, signal.SIGKILL)
            log.close()
            if lease is not None:
                lease.release()
    print('| node | at rest [% of a core] | rolling [% of a core] |')
    print('|---|---|---|')
    for name in sorted(rest):
        print(f'| {name} | {rest[name]:.0f} | {rolling.get(name, float("nan")):.0f} |')
    cores = os.cpu_count() or 1
    print(
        f'| **total** | **{sum(rest.values()) / 100:.2f} cores** | '
        f'**{sum(rolling.values()) / 100:.2f} cores** |'
    )
    print(f'machine: {cores} cores; load average (1 min) {load0:.1f} at rest, {load1:.1f} rolling')
    print(
        f'while rolling: commands dropped as stale by the simulator (its /diagnostics '
        f'commands_stale, growth over the window) {stale}; planner status messages HOLDING for a '
        f'lost camera per robot {holds}; goal reached within the window {reached}'
    )


def _stale(arrays: list) -> dict[str, int]:
    """Per /diagnostics status with a ``commands_stale`` value: its growth over ``arrays``."""
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    for arr in arrays:
        for st in arr.status:
            for kv in st.values:
                if kv.key == 'commands_stale' and kv.value.isdigit():
                    first.setdefault(st.name, int(kv.value))
                    last[st.name] = int(kv.value)
    return {name: last[name] - first[name] for name in last}


def _camera_holds(messages: list) -> int:
    """Planner status messages HOLDING for a camera loss (a silent or lost pose stream)."""
    from glory_msgs.msg import PlannerStatus

    return sum(
        m.phase == PlannerStatus.HOLDING and ('pose' in m.text or 'tracker' in m.text)
        for m in messages
    )


def _reached(messages: list) -> bool:
    from glory_msgs.msg import PlannerStatus

    return any(m.phase == PlannerStatus.REACHED for m in messages)


if __name__ == '__main__':
    main()
