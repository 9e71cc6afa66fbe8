"""Scheduling classes of the graph's processes: nice always, a real-time policy where permitted.

Issue 24 Sec. 2: on a loaded base station the control path (simulator or radio bridge,
planner, tracker) must keep its timing ahead of the viewer, the markers and a recorder. A
profile names a class per node (``scheduling: control``); the classes are data
(``scheduling_classes:`` at the top of config/profiles.yaml), each a :class:`SchedClass`:

- ``nice``: an increment to the runner's own niceness (as ``nice -n`` does: under ``nice``
  the whole graph moves together); a negative one needs privilege and is refused otherwise;
- ``policy``: ``other`` (the normal time-sharing), or ``rr`` / ``fifo`` (SCHED_RR / SCHED_FIFO
  at ``priority`` 1-99, with SCHED_RESET_ON_FORK, so processes the node starts, e.g. the
  planner's stop-sequence worker, are normal again), where the system permits it (root,
  CAP_SYS_NICE or an ``ulimit -r`` limit); refused otherwise, and said so.

The runner passes the class to each child in ``GLORY_SCHED`` (:meth:`SchedClass.to_env`); the
child applies it to itself first thing (glory_bringup.named, before its imports: threads made
later inherit it) and prints one line saying what it got and what was refused
(:func:`apply`). ``GLORY_SCHED_REALTIME=0`` in the runner's environment leaves every policy at
``other`` (a shared machine whose users must not be outrun). No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import os

SCHED_ENV = 'GLORY_SCHED'
REALTIME_ENV = 'GLORY_SCHED_REALTIME'
POLICIES = ('other', 'rr', 'fifo')
DEFAULT_CLASS = 'normal'


class SchedClassError(ValueError):
    """A scheduling class that cannot be used (says which and why)."""


@dataclass(frozen=True)
class SchedClass:
    """A scheduling class: name, nice increment, policy and real-time priority."""

    name: str = DEFAULT_CLASS
    nice: int = 0
    policy: str = 'other'
    priority: int = 0

    def __post_init__(self) -> None:
        if not -20 <= self.nice <= 19:
            raise SchedClassError(f'class {self.name!r}: nice {self.nice} is not in [-20, 19]')
        if self.policy not in POLICIES:
            raise SchedClassError(
                f'class {self.name!r}: policy {self.policy!r} is not one of {POLICIES}'
            )
        if self.policy == 'other' and self.priority:
            raise SchedClassError(f'class {self.name!r}: priority needs policy rr or fifo')
        if self.policy != 'other' and not 1 <= self.priority <= 99:
            raise SchedClassError(
                f'class {self.name!r}: policy {self.policy} needs a priority in [1, 99]'
            )

    def to_env(self, realtime: bool = True) -> str:
        """``name nice policy priority`` for ``GLORY_SCHED`` (policy ``other`` if not
        ``realtime``)."""
        policy, priority = (self.policy, self.priority) if realtime else ('other', 0)
        return f'{self.name} {self.nice} {policy} {priority}'

    @classmethod
    def from_env(cls, text: str) -> SchedClass:
        name, nice, policy, priority = text.split()
        return cls(name, int(nice), policy, int(priority))


def parse_classes(raw: object, where: str) -> dict[str, SchedClass]:
    """``scheduling_classes:`` of a profiles file -> {name: SchedClass}; 'normal' always."""
    classes = {DEFAULT_CLASS: SchedClass()}
    if raw is None:
        return classes
    if not isinstance(raw, dict):
        raise SchedClassError(f'{where}: "scheduling_classes" must be a mapping')
    for name, body in raw.items():
        if not isinstance(body, dict) or set(body) - {'nice', 'policy', 'priority'}:
            raise SchedClassError(
                f'{where}: scheduling class {name!r} must be a mapping of nice, policy, priority'
            )
        values = {k: body[k] for k in ('nice', 'priority') if k in body}
        if any(isinstance(v, bool) or not isinstance(v, int) for v in values.values()):
            raise SchedClassError(
                f'{where}: scheduling class {name!r}: nice and priority are integers'
            )
        try:
            classes[str(name)] = SchedClass(
                str(name), policy=str(body.get('policy', 'other')), **values
            )
        except SchedClassError as exc:
            raise SchedClassError(f'{where}: {exc}') from None
    return classes


def realtime_allowed(env: dict[str, str]) -> bool:
    """False when ``GLORY_SCHED_REALTIME=0`` (every class at policy other)."""
    return env.get(REALTIME_ENV, '1').strip().lower() not in ('0', 'false', 'off', 'no')


_OS_POLICY = {'rr': 'SCHED_RR', 'fifo': 'SCHED_FIFO'}


def apply(sched: SchedClass) -> str:
    """Apply ``sched`` to this process (its calling thread and the threads it makes later);
    the line that says what was applied and what was refused."""
    got, refused = [], []
    if sched.nice:
        try:
            now = os.nice(sched.nice)
            got.append(f'nice {now} ({sched.nice:+d})')
        except OSError as exc:
            refused.append(f'nice {sched.nice:+d} ({exc.strerror}; needs root or CAP_SYS_NICE)')
    if sched.policy != 'other':
        name = _OS_POLICY[sched.policy]
        try:
            flag = getattr(os, 'SCHED_RESET_ON_FORK', 0)
            os.sched_setscheduler(0, getattr(os, name) | flag, os.sched_param(sched.priority))
            got.append(f'{name} priority {sched.priority} (reset on fork)')
        except (OSError, AttributeError) as exc:
            why = getattr(exc, 'strerror', None) or str(exc)
            refused.append(
                f'real-time {name} priority {sched.priority} ({why}; needs root, '
                'CAP_SYS_NICE or an rtprio limit, ulimit -r): time-sharing instead'
            )
    if not got:
        got.append('unchanged')
    text = f'scheduling class {sched.name}: ' + ', '.join(got)
    if refused:
        text += '; REFUSED: ' + '; '.join(refused)
    return text


def lift_niceness(pid: int, nice: int) -> bool:
    """Bring every thread of process ``pid`` niced above ``nice`` back to ``nice`` (the runner's
    own), where permitted (lowering a niceness needs root, CAP_SYS_NICE or ``ulimit -e``).

    For the stop: a ``display`` node (nice +10) asked to stop while the control path's real-time
    processes and a busy machine take the CPU got under 1 % of a core and did not finish its
    shutdown within the SIGINT grace (a cold CI run: SIGKILL). True if every thread was lifted
    or none needed it; False if one was refused or the process is gone."""
    try:
        tids = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
    except OSError:
        return False
    lifted = True
    for tid in tids:
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) > nice:
                os.setpriority(os.PRIO_PROCESS, tid, nice)  # Linux: one thread per id
        except OSError:
            lifted = False
    return lifted


def describe_process(pid: int) -> tuple[int, int]:
    """(nice, policy number) of a running process (from /proc; for checks and benches)."""
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return int(fields[16]), int(fields[38])
