"""Run structures of a stop sequence (pure): the link's limits and the builders.

A stop sequence is sent as at most MAX_RUNS (8) runs of equal statuses (1..MAX_RUN_LENGTH
(255) steps each, MAX_STEPS (500) steps in all: glory_msgs/StopSequence's constants; protocol
v2, docs/radio_protocol.md section 3); the robot executes one status per step under the
no-reversal rule and inside the travel. ``check_runs`` says whether runs obey all
of that; ``move_runs``, ``timed_runs`` and ``fit_runs`` build them from an ideal weight
trajectory (stop_sequence.py, which chooses among them by simulation).
"""

from __future__ import annotations

from glory_msgs.msg import StopSequence
import numpy as np

# the shared contract (glory_msgs/StopSequence): steps, runs, steps per run
MAX_STEPS = StopSequence.MAX_STEPS
MAX_RUNS = StopSequence.MAX_RUNS
MAX_RUN_LENGTH = StopSequence.MAX_RUN_LENGTH

Status = tuple[int, int, int, int]
Run = tuple[Status, int]
HOLD: Status = (0, 0, 0, 0)


def expand(runs: tuple[Run, ...] | list[Run]) -> tuple[int, ...]:
    """The flattened per-step directions (4 per step) of a run list."""
    out: list[int] = []
    for status, count in runs:
        out.extend(list(status) * count)
    return tuple(out)


def check_runs(
    runs: tuple[Run, ...] | list[Run],
    previous: np.ndarray | tuple[int, ...],
    steps: np.ndarray | tuple[int, ...],
    step_min: int,
    step_max: int,
) -> str:
    """'' if ``runs`` is a valid stop sequence after ``previous`` with the weights at ``steps``
    (at most 8 runs of 1..255 equal statuses, 500 steps, no reversal, inside the travel);
    else what is wrong."""
    if len(runs) > MAX_RUNS:
        return f'{len(runs)} runs: at most {MAX_RUNS}'
    total = sum(c for _, c in runs)
    if total > MAX_STEPS:
        return f'{total} steps: at most {MAX_STEPS}'
    prev = [int(p) for p in previous]
    pos = [int(s) for s in steps]
    for k, (status, count) in enumerate(runs):
        if not 1 <= count <= MAX_RUN_LENGTH:
            return f'run {k}: count {count} outside 1..{MAX_RUN_LENGTH}'
        if len(status) != 4 or any(d not in (-1, 0, 1) for d in status):
            return f'run {k}: status {status} is not four of -1, 0, 1'
        for i, d in enumerate(status):
            if d * prev[i] < 0:
                return f'run {k}: motor {i + 1} reverses {prev[i]} -> {d}'
            pos[i] += d * count
            if not step_min <= pos[i] <= step_max:
                return f'run {k}: weight {i + 1} leaves the travel ({pos[i]} steps)'
        prev = list(status)
    return ''


def move_runs(start: np.ndarray, target: np.ndarray, previous: Status) -> list[Run]:
    """Runs that move every weight monotonically from ``start`` to ``target`` steps, all at
    once (each motor stops when it arrives: at most 4 runs); a motor that would reverse
    after ``previous`` waits one step first (a run whose other motors already move)."""
    delta = [int(t) - int(s) for s, t in zip(start, target, strict=True)]
    sign = tuple(int(np.sign(d)) for d in delta)
    left = [abs(d) for d in delta]
    runs: list[Run] = []
    if any(sign[i] * previous[i] < 0 for i in range(4)):
        first = tuple(0 if sign[i] * previous[i] < 0 else sign[i] for i in range(4))
        runs.append((first, 1))  # type: ignore[arg-type]
        left = [n - abs(f) for n, f in zip(left, first, strict=True)]
    while any(left):
        n = min(x for x in left if x > 0)
        status = tuple(sign[i] if left[i] > 0 else 0 for i in range(4))
        runs.append((status, n))  # type: ignore[arg-type]
        left = [x - n if x > 0 else 0 for x in left]
    return runs


def split_long(runs: list[Run]) -> list[Run]:
    out: list[Run] = []
    for s, c in runs:
        out += [(s, MAX_RUN_LENGTH)] * ((c - 1) // MAX_RUN_LENGTH)
        out.append((s, c - MAX_RUN_LENGTH * ((c - 1) // MAX_RUN_LENGTH)))
    return out


FRACTIONS = (0.25, 0.75, 0.33, 0.67, 0.15, 0.85)


def timed_runs(ideal: np.ndarray, scale: float, previous: Status) -> list[Run]:
    """Runs in which every weight follows the ideal brake's timing: it leaves at once for its
    farthest excursion at the full step rate, and starts back so as to reach its final steps
    when the ideal's last weight does (times ``scale``); a leg that would start too early
    (before the first one ended, plus a step to reverse) starts later. Legs keep their
    lengths (``fit_runs`` then makes it 8 runs at most)."""
    s0, ext, fin = ideal[0], extremes(ideal), ideal[-1]
    moving = np.nonzero(np.any(np.diff(ideal, axis=0) != 0, axis=1))[0]
    end = int(round((int(moving[-1]) + 1 if len(moving) else 0) * scale))
    legs: list[list[int]] = []  # [motor, start, length, sign]
    for i in range(4):
        l1, l2 = abs(int(ext[i] - s0[i])), abs(int(fin[i] - ext[i]))
        d1, d2 = int(np.sign(ext[i] - s0[i])), int(np.sign(fin[i] - ext[i]))
        wait = 1 if d1 * int(previous[i]) < 0 else 0
        if l1:
            legs.append([i, wait, l1, d1])
        if l2:
            after = (wait + l1 + (1 if d1 * d2 < 0 else 0)) if l1 else 0
            legs.append([i, max(end - l2, after), l2, d2])
    return _legs_to_runs(legs)


def matched_runs(
    ideal: np.ndarray, previous: Status, shift: int = 0, final: np.ndarray | None = None
) -> list[Run]:
    """Runs in which every weight makes the ideal brake's two moves (out to its farthest
    excursion, back to its final steps) at the full step rate, each placed so that its mean
    step time equals the ideal's (the same time integral of the weight's position: to first
    order the same momentum from gravity, as the brake is the COM offset integrated over
    time); the return legs ``shift`` steps later (earlier when negative). A leg never starts
    before the previous one ended (plus a step to reverse). ``final``: other final steps
    (the return legs keep the ideal's mean times, with the lengths to reach them)."""
    s0, ext = ideal[0], extremes(ideal)
    fin = ideal[-1] if final is None else np.asarray(final, dtype=np.int64)
    d = np.diff(ideal, axis=0)
    k_ext = np.argmax(np.abs(ideal - s0), axis=0)  # the row where each weight turns back
    legs: list[list[int]] = []  # [motor, start, length, sign]
    for i in range(4):
        l1, l2 = abs(int(ext[i] - s0[i])), abs(int(fin[i] - ext[i]))
        d1, d2 = int(np.sign(ext[i] - s0[i])), int(np.sign(fin[i] - ext[i]))
        wait = 1 if d1 * int(previous[i]) < 0 else 0
        a1 = wait
        if l1:
            a1 = max(wait, _leg_start(d[: k_ext[i], i], d1, l1))
            legs.append([i, a1, l1, d1])
        if l2:
            after = (
                (a1 + l1 + (1 if d1 * d2 < 0 else 0))
                if l1
                else (1 if d2 * int(previous[i]) < 0 else 0)
            )
            a2 = _leg_start(d[k_ext[i] :, i], d2, l2) + int(k_ext[i]) + shift
            legs.append([i, max(a2, after), l2, d2])
    return _legs_to_runs(legs)


def _leg_start(delta: np.ndarray, sign: int, length: int) -> int:
    """The start of a full-rate leg of ``length`` steps whose mean step time (a leg started at
    a steps at a, ..., a + length - 1) is the ideal's (``delta``: its per-step moves; moves
    against ``sign`` count negative)."""
    w = sign * delta.astype(float)
    total = float(np.sum(w))
    if total <= 0:
        return 0
    mean = float(np.sum(w * np.arange(len(w)))) / total
    return max(0, int(round(mean - 0.5 * (length - 1))))


def _legs_to_runs(legs: list[list[int]]) -> list[Run]:
    """Per-step statuses of the legs ([motor, start, length, sign]) as runs."""
    total = max((a + n for _, a, n, _ in legs), default=0)
    status = np.zeros((total, 4), dtype=np.int64)
    for i, a, n, d in legs:
        status[a : a + n, i] = d
    if not total:
        return []
    # a run starts where the status changes (numpy: no per-step Python loop)
    starts = np.concatenate([[0], 1 + np.nonzero(np.any(status[1:] != status[:-1], axis=1))[0]])
    counts = np.diff(np.concatenate([starts, [total]]))
    runs: list[Run] = [
        (tuple(int(v) for v in status[a]), int(c))  # type: ignore[misc]
        for a, c in zip(starts, counts, strict=True)
    ]
    return split_long(runs)


def fit_runs(runs: list[Run], previous: Status) -> list[Run] | None:
    """``runs`` in at most 8 runs: while too many, the shortest run is given the status of a
    neighbour (the one differing in fewer motors) whose new neighbours do not then reverse a
    motor; its motors that differ move a few steps more or less. None if no merge is legal."""
    runs = [r for r in runs if r[1] > 0]
    while len(runs) > MAX_RUNS:
        merged = _merge_shortest(runs, previous)
        if merged is None:
            return None
        runs = merged
    return runs


def _merge_shortest(runs: list[Run], previous: Status) -> list[Run] | None:
    """One merge of `fit_runs` (the shortest run that can be merged legally), or None.
    Removing run k only replaces the pairs (k - 1, k) and (k, k + 1) by (k - 1, k + 1), so
    a merge is legal when no other pair reverses and that new pair does not."""
    statuses = [previous, *(s for s, _ in runs)]  # statuses[i + 1] is run i
    bad = {i for i in range(len(runs)) if _reverses(statuses[i], statuses[i + 1])}
    for k in sorted(range(len(runs)), key=lambda j: runs[j][1]):
        if bad - {k, k + 1}:
            continue  # another pair reverses whatever merges here
        for nb in sorted((k - 1, k + 1), key=lambda j: _differ(runs, k, j)):
            if not 0 <= nb < len(runs):
                continue
            if k + 1 < len(runs) and _reverses(statuses[k], statuses[k + 2]):
                continue
            trial = [*runs[:k], *runs[k + 1 :]]
            j = nb if nb < k else nb - 1
            trial[j] = (trial[j][0], trial[j][1] + runs[k][1])
            return _join(trial)
    return None


def _reverses(a: Status, b: Status) -> bool:
    """A motor goes from 1 to -1 (or back) from status a to status b."""
    return any(x * y < 0 for x, y in zip(a, b, strict=True))


def _differ(runs: list[Run], k: int, j: int) -> int:
    if not 0 <= j < len(runs):
        return 99
    return sum(a != b for a, b in zip(runs[k][0], runs[j][0], strict=True))


def _join(runs: list[Run]) -> list[Run]:
    out: list[Run] = []
    for st, c in runs:
        if out and out[-1][0] == st and out[-1][1] + c <= MAX_RUN_LENGTH:
            out[-1] = (st, out[-1][1] + c)
        else:
            out.append((st, c))
    return out


def extremes(ideal: np.ndarray) -> np.ndarray:
    """Each weight's farthest excursion from its start along the ideal brake (where it
    turns back)."""
    d = ideal - ideal[0]
    k = np.argmax(np.abs(d), axis=0)
    return ideal[0] + d[k, range(4)]


def truncate(runs: list[Run], max_steps: int) -> list[Run]:
    out: list[Run] = []
    left = max_steps
    for s, c in runs:
        if left <= 0:
            break
        out.append((s, min(c, left)))
        left -= c
    return out
