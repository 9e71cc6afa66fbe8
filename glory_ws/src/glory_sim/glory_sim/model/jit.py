"""glory_sim's integrator compiled with numba: the same source as `dynamics.py`, faster.

numba compiles a Python function from its bytecode and its globals. Each function here is
compiled from the code object of its plain version (`dynamics.accel`, `dexpinv`,
`qmul_exp`, `rkmk4`, `rkmk4_batch`, glory_common's `quat_wxyz_multiply`) with the names it
calls bound to their compiled versions (`_rebound`), so the equations keep one home and
the compiled integrator is the plain one to round-off (`verify`, and glory_sim's
test_jit.py: equal to `Model.step` to 1e-12).

What it is for: many short rollouts of the model (the planner's stop sequence, about 90
rollouts of 30 steps per batch). numpy over a batch pays about 0.4 ms of per-call overhead
per RK4 step whatever the batch's size; compiled, the whole batch of steps is one call
(`rkmk4_batch`) that releases the GIL (``nogil``: a planner thread computing it leaves the
step timer alone).

Compile time: about 7 s of CPU the first time, then numba's on-disk cache (``cache=True``:
in ``__pycache__`` beside dynamics.py, or numba's user cache directory when the tree is
read-only) loads it in a fraction of a second. `make setup` warms that cache
(``python -m glory_sim.model.jit``); a process that must not compile on its control path
calls `warm()` before it starts (the planner node does). numba keys a cached function by
the file that defines it, and a compiled function contains its callees: dynamics.py holds
every function compiled here but the quaternion product (glory_common.rotations), so
`verify` checks the result against the plain functions once per process and, if a stale
cache disagrees, compiles afresh without it.
"""

from __future__ import annotations

from collections.abc import Callable
import math
import threading
import types
from typing import Any

from glory_common import rotations
import numba
import numpy as np

from . import dynamics

_LOCK = threading.Lock()
_COMPILED: dict[str, Any] = {}
TOLERANCE = 1e-12  # the compiled step against the plain one (same operations, same order)


def _sqrt(v: float) -> float:
    """math.sqrt as a compiled function (rkmk4 takes its square root as an argument)."""
    return math.sqrt(v)


def _rebound(f: Callable, names: dict[str, Any], defaults: tuple | None = None) -> Callable:
    """``f``'s own code with the globals in ``names`` (its compiled callees) and, if given,
    other defaults: the same source, compiled against compiled callees."""
    env = dict(f.__globals__)
    env.update(names)
    return types.FunctionType(
        f.__code__, env, f.__name__, f.__defaults__ if defaults is None else defaults
    )


def _build(cache: bool) -> dict[str, Any]:
    """The compiled functions (lazily typed at their first call, or loaded from the cache)."""
    jit = numba.njit(cache=cache, nogil=True, fastmath=False)
    qmul = jit(rotations.quat_wxyz_multiply)
    accel = jit(dynamics.accel)
    dexpinv = jit(dynamics.dexpinv)
    qexp = jit(_rebound(dynamics.qmul_exp, {'quat_wxyz_multiply': qmul}))
    sqrt = jit(_sqrt)
    rkmk4 = jit(_rebound(dynamics.rkmk4, {'accel': accel, 'dexpinv': dexpinv}, (qexp, sqrt)))
    props_of = jit(dynamics.props_of)
    batch = jit(_rebound(dynamics.rkmk4_batch, {'rkmk4': rkmk4, 'props_of': props_of}))
    return {'rkmk4': rkmk4, 'rkmk4_batch': batch}


def _compiled() -> dict[str, Any]:
    with _LOCK:
        if not _COMPILED:
            _COMPILED.update(_build(cache=True))
            if verify(_COMPILED) > TOLERANCE:  # a stale cache: compile afresh
                _COMPILED.update(_build(cache=False))
        return _COMPILED


def rkmk4_batch(
    X: np.ndarray,
    h: np.ndarray,
    P: np.ndarray,
    g: np.ndarray,
    R: float,
    cr: np.ndarray,
    cs: float,
) -> np.ndarray:
    """`dynamics.rkmk4_batch` compiled: B rollouts over T steps, the states (T + 1, B, 9).

    X: (B, 9) start states (x, y m, quaternion, body omega rad/s); h: (T,) step lengths, s;
    P: (T, 3, B, 10) props at each step's start, middle and end; g: (B, 3) m/s^2; R: radius,
    m; cr: (B,) rolling resistance, cs: spin damping, N m s/rad. Arrays are made C-ordered
    float64 here (another layout would compile another specialisation)."""
    f = _compiled()['rkmk4_batch']
    X = np.ascontiguousarray(X, dtype=np.float64)
    out = np.empty((len(h) + 1, X.shape[0], 9))
    return f(
        X,
        np.ascontiguousarray(h, dtype=np.float64),
        np.ascontiguousarray(P, dtype=np.float64),
        np.ascontiguousarray(g, dtype=np.float64),
        float(R),
        np.ascontiguousarray(cr, dtype=np.float64),
        float(cs),
        out,
    )


def _sample() -> tuple:
    """A fixed batch of two rollouts of three steps (a tilted, spinning ball, weights off
    centre) for `verify`: (X, h, P, g, R, cr, cs)."""
    X = np.array(
        [
            [0.1, -0.2, 0.9, 0.1, -0.3, 0.2, 0.4, -1.1, 0.3],
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.5, 0.2, -0.1],
        ]
    )
    X[:, 2:6] /= np.linalg.norm(X[:, 2:6], axis=1, keepdims=True)
    base = np.array([3.1, 0.004, -0.002, -0.009, 0.021, 0.022, 0.019, 1e-4, -2e-4, 3e-4])
    P = base + 1e-3 * np.arange(3 * 3 * 2 * 10).reshape(3, 3, 2, 10) / 180.0
    g = np.array([[0.0, 0.01, -9.81], [-0.02, 0.0, -9.81]])
    return X, np.array([0.01, 0.25, 1.0]), P, g, 0.145, np.array([0.8, 0.6]), 0.02


def verify(compiled: dict[str, Any] | None = None) -> float:
    """Largest difference of the compiled batch from the plain `dynamics.rkmk4_batch` on a
    fixed sample (0 on this machine: the same operations in the same order)."""
    f = (compiled or _compiled())['rkmk4_batch']
    X, h, P, g, R, cr, cs = _sample()
    plain = dynamics.rkmk4_batch(X, h, P, g, R, cr, cs, np.empty((len(h) + 1, 2, 9)))
    fast = f(X, h, P, g, R, cr, cs, np.empty((len(h) + 1, 2, 9)))
    return float(np.max(np.abs(plain - fast)))


def warm() -> float:
    """Compile (or load from the cache) and check; returns the check's difference."""
    return verify()


if __name__ == '__main__':  # make setup: fill numba's cache
    import time

    t0 = time.process_time()
    d = warm()
    print(
        f'glory_sim.model.jit: compiled and checked ({d:.1e}) in {time.process_time() - t0:.1f} s'
    )
