"""Seeded arena sequences for the arena tracker's tests and bench (issue 26).

``crossing_paths``: two balls whose straight paths cross, timed so that their centres come
exactly ``gap`` apart (default 2R + 5 cm) at the middle of the run, plus optional others
kept away; each ball rolls without slip (its orientation follows its path). ``render_run``
renders a run; ``score_run`` runs an :class:`~glory_vision.arena_tracker.ArenaTracker` over
it and counts, against the truth: identity swaps (a robot's tracked position nearer another
ball's true centre than its own, or a robot's detection that is another ball), frames with an
unidentified detection, and the position errors of the TRACKING robots. ``tracker_cost``:
the CPU time per frame of the arena tracker with 1 and 3 balls (issue 26's target: 3 balls
<= 1.5x one ball), for bench_vision and bench_arena_tracker.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Any

from glory_common.rotations import quat_wxyz_to_matrix, rolling_rotation
from glory_sim.render import OverheadRenderer, RenderOptions, SceneBall
from glory_vision.arena_tracker import ArenaTracker
from glory_vision.tracker import Tracker, TrackState
import numpy as np

__all__ = ['RunScore', 'cost_ratios', 'crossing_paths', 'render_run', 'score_run', 'tracker_cost']

R = 0.29
NEAR_GAP = 2 * R + 0.05  # m between centres: the near pass (5 cm between shells)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


def crossing_paths(
    seed: int,
    n_frames: int = 60,
    fps: float = 30.0,
    n_balls: int = 2,
    gap: float = NEAR_GAP,
    speed: tuple[float, float] = (0.25, 0.5),
) -> np.ndarray:
    """Centres (n_frames, n_balls, 2), m: balls 0 and 1 on crossing straight paths, their
    closest approach ``gap`` at the middle frame; further balls on paths at least ``gap``
    from every other ball at every frame (drawn until they are). Seeded."""
    rng = np.random.default_rng(seed)
    t = (np.arange(n_frames) - (n_frames - 1) / 2.0) / fps
    centre = np.array([rng.uniform(0.5, 1.1), rng.uniform(0.7, 1.7)])
    th_a = rng.uniform(0, 2 * math.pi)
    th_b = th_a + rng.uniform(0.5, math.pi - 0.5) * rng.choice([-1, 1])
    u_a = rng.uniform(*speed) * np.array([math.cos(th_a), math.sin(th_a)])
    u_b = rng.uniform(*speed) * np.array([math.cos(th_b), math.sin(th_b)])
    w = u_a - u_b
    a = 0.5 * gap * np.array([-w[1], w[0]]) / np.linalg.norm(w)  # perpendicular: closest at 0
    out = np.zeros((n_frames, n_balls, 2))
    out[:, 0] = centre + a + t[:, None] * u_a
    out[:, 1] = centre - a + t[:, None] * u_b
    for k in range(2, n_balls):
        for _ in range(1000):
            p0 = np.array([rng.uniform(-0.3, 1.9), rng.uniform(-0.3, 2.7)])
            th = rng.uniform(0, 2 * math.pi)
            u = rng.uniform(0.0, speed[1]) * np.array([math.cos(th), math.sin(th)])
            path = p0 + t[:, None] * u
            d = np.linalg.norm(out[:, :k] - path[:, None], axis=2)
            inside = (path[:, 0] > -0.4) & (path[:, 0] < 2.0) & (path[:, 1] > -0.4)
            if d.min() >= gap and np.all(inside & (path[:, 1] < 2.8)):
                out[:, k] = path
                break
        else:
            raise RuntimeError(f'seed {seed}: no room for ball {k}')
    return out


def truth_rotations(centres: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n_frames, n_balls, 3, 3) rotations body -> map of balls rolling without slip along
    ``centres`` (n_frames, n_balls, 2) from a seeded random orientation (:func:`render_run`'s)."""
    rng = np.random.default_rng(seed + 1000)
    n_frames, n_balls = centres.shape[:2]
    out = np.zeros((n_frames, n_balls, 3, 3))
    out[0] = [_random_rotation(rng) for _ in range(n_balls)]
    for f in range(1, n_frames):
        for k in range(n_balls):
            out[f, k] = rolling_rotation(centres[f, k] - centres[f - 1, k], R) @ out[f - 1, k]
    return out


def render_run(
    renderer: OverheadRenderer, appearances: list[Any], centres: np.ndarray, seed: int = 0
) -> list[np.ndarray]:
    """Frames of ``centres`` (n_frames, n_balls, 2): ball k with ``appearances[k]``, rolling
    without slip from a seeded random orientation (:func:`truth_rotations`)."""
    rots = truth_rotations(centres, seed)
    return [
        renderer.render_balls(
            [
                SceneBall((*centres[f, k], R), rots[f, k], appearances[k])
                for k in range(centres.shape[1])
            ]
        )
        for f in range(centres.shape[0])
    ]


@dataclass(frozen=True)
class RunScore:
    """What a run gave, against the truth (module docstring)."""

    frames: int
    swaps: int  # frames with a swap
    unidentified_frames: int  # frames with at least one unidentified detection
    errors: np.ndarray  # m, every TRACKING robot's position error, frame by frame
    tracking: int  # robot-frames TRACKING
    robot_frames: int  # robot-frames in the run

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.errors**2))) if self.errors.size else math.nan


def score_run(
    tracker: ArenaTracker,
    frames: list[np.ndarray],
    centres: np.ndarray,
    fps: float = 30.0,
) -> RunScore:
    """Run ``tracker`` over ``frames``; robot k is ball k (``centres`` (n_frames, n, 2))."""
    swaps = unid = tracking = 0
    errors = []
    n = centres.shape[1]
    for f, img in enumerate(frames):
        res = tracker.process(img, f / fps)
        swapped = False
        for k, rob in enumerate(res.robots[:n]):
            if rob.position is None:
                continue
            d = np.linalg.norm(centres[f] - rob.position[:2], axis=1)
            if rob.detection is not None:
                dd = np.linalg.norm(centres[f] - rob.detection.center[:2], axis=1)
                if int(np.argmin(dd)) != k and dd.min() < R:
                    swapped = True
            if int(np.argmin(d)) != k and d.min() < R:
                swapped = True
            if rob.state == TrackState.TRACKING:
                tracking += 1
                errors.append(d[k])
        swaps += swapped
        unid += bool(res.unidentified)
    return RunScore(len(frames), swaps, unid, np.array(errors), tracking, len(frames) * n)


def tracker_cost(
    camera: Any,
    arena: Any,
    n_frames: int,
    seeds: Any,
    render: RenderOptions,
    options: Any = None,
    repeats: int = 3,
) -> dict[str, np.ndarray]:
    """CPU ms per frame (rendering not timed) over the ``crossing_paths`` of each seed:
    the arena tracker of ``arena`` (3 robots) with 1 ball in view (the first; the others
    LOST) and with 3, the one-ball ``Tracker`` on the 1-ball frames, and an arena tracker of
    robot1 alone on them (its one track served every frame: the per-ball cost).

    Paired: the four trackers take each frame in turn (one after the other on the same
    frame, then the next frame), so that a slower or faster spell of the machine falls on all
    four; each is run ``repeats`` times from a fresh start and each frame's figure is its
    least CPU time over the repeats (the one least disturbed by other load)."""
    three = list(arena.appearances)
    makers = {
        'arena tracker, 1 ball': lambda: ArenaTracker(camera, arena, options),
        'arena tracker, 3 balls': lambda: ArenaTracker(camera, arena, options),
        'one-ball Tracker': lambda: Tracker(camera, three[0]),
        'arena tracker of robot1 alone, 1 ball': lambda: ArenaTracker(
            camera, arena.first(1), options
        ),
    }
    rows: dict[str, list[np.ndarray]] = {name: [] for name in makers}
    for seed in seeds:
        c = crossing_paths(seed, n_frames=n_frames, n_balls=3)
        one = render_run(OverheadRenderer(camera, three[0], render), three[:1], c[:, :1], seed)
        many = render_run(OverheadRenderer(camera, three[0], render), three, c, seed)
        frames = {name: many if '3 balls' in name else one for name in makers}
        runs = {name: np.full((repeats, n_frames), np.inf) for name in makers}
        for k in range(repeats):
            trackers = {name: make() for name, make in makers.items()}
            for f in range(n_frames):
                for name, tracker in trackers.items():
                    t0 = time.thread_time()
                    tracker.process(frames[name][f], f / 30.0)
                    runs[name][k, f] = 1e3 * (time.thread_time() - t0)
        for name, ms in runs.items():
            rows[name].append(ms.min(axis=0))
    return {k: np.concatenate(v) for k, v in rows.items()}


def cost_ratios(rows: dict[str, np.ndarray]) -> list[str]:
    """The lines :func:`tracker_cost`'s benches print: 3 balls against each 1-ball row
    (medians); issue 26's target is 3 balls <= 1.5x one ball."""
    three = float(np.median(rows['arena tracker, 3 balls']))
    return [
        f'3 balls / {name} (medians): {three / float(np.median(rows[name])):.2f} '
        '(issue 26 target <= 1.5)'
        for name in (
            'arena tracker, 1 ball',
            'arena tracker of robot1 alone, 1 ball',
            'one-ball Tracker',
        )
    ]
