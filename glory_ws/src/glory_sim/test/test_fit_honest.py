"""The fit claims only what it can stand by (issue 27 section 3).

A fit stopped by the iteration limit says NOT CONVERGED and claims nothing; residuals that
are a systematic misfit (residual inflation above INFLATION_WITHDRAW) withdraw the claims;
a correlation alone withdraws nothing when the marginal stds are determined, and a
confounded member names how many of the group's combinations are determined (fewer than
the group); commands the simulator dropped make the missed-step count an upper bound.
"""

from __future__ import annotations

import math

from glory_sim.fit.identify import GLOBAL_NAMES, N_G, MissedSteps, count_missed, identifiability
from glory_sim.fit.replay import ReplayPlan
from glory_sim.fit.solver import INFLATION_WITHDRAW, Convergence, withdrawal
import numpy as np

STATS = {
    'duration_s': 60.0,
    'path_m': 4.0,
    'rolled_rad': 27.0,
    'max_speed_mps': 0.15,
    'max_spin_radps': 0.5,
    'direction_spread': 0.6,
    'moves': 5000.0,
}
MISSED = MissedSteps(np.ones(4), np.ones(4), 0.0, 0.01, np.zeros(4), True)
CX, SY = GLOBAL_NAMES.index('com_x'), GLOBAL_NAMES.index('slope_y')


def _corr(rho: float) -> np.ndarray:
    c = np.eye(N_G)
    c[CX, SY] = c[SY, CX] = rho
    return c


def test_a_correlated_pair_with_determined_marginals_is_claimed():
    """COM x and slope y correlated at 0.995, each marginal std well below its useful
    precision (0.5 mm, 1.745 mrad): both determined, so both are claimed."""
    sd = np.array([0.05, 0.05, 0.05, 0.005, 0.2, 0.2, 0.1, 0.1])
    ident, reasons, combos = identifiability(sd, _corr(0.995), STATS, MISSED, np.zeros(N_G))
    assert ident['com_x'] and ident['slope_y'], reasons
    assert 'com_x' not in reasons and 'slope_y' not in reasons
    assert combos == []


def test_a_confounded_member_names_fewer_combinations_than_the_group():
    """COM x 2 mm and slope y 3.5 mrad, correlated at -0.999: only their sum is determined;
    neither is claimed, and the reason says 1 of the 2 combinations, with it."""
    sd = np.array([2.0, 0.05, 0.05, 0.005, 0.2, 0.2, 0.1, 3.5])
    g = np.zeros(N_G)
    g[CX] = 1.2
    ident, reasons, combos = identifiability(sd, _corr(-0.999), STATS, MISSED, g)
    assert not ident['com_x'] and not ident['slope_y']
    assert ident['com_y'] and ident['slope_x']
    why = reasons['com_x']
    assert 'only 1 of the 2 independent combinations' in why, why
    assert len(combos) == 1 and set(combos[0].names) == {'com_x', 'slope_y'}
    # the combination's value is the estimate's (1.2 mm of com_x, slope y at 0) and it is
    # determined far better than either member
    c = combos[0]
    k = c.names.index('com_x')
    assert math.isclose(c.value, 1.2 * c.coefficients[k], rel_tol=1e-3)  # coefficients: 4 digits
    assert c.std < 0.2 * sd[GLOBAL_NAMES.index(c.names[0])]


def test_claims_are_withdrawn_when_not_converged_or_a_systematic_misfit():
    ok = Convergence(True, 9, 'no step lowers the cost from a fresh Jacobian')
    assert withdrawal(ok, 1.1) == ''
    assert withdrawal(ok, INFLATION_WITHDRAW - 0.1) == ''
    why = withdrawal(ok, 9.95)
    assert 'residual inflation 9.95' in why and 'systematic misfit' in why
    stopped = Convergence(False, 25, 'NOT CONVERGED: the iteration limit (25) was reached')
    assert 'NOT CONVERGED' in withdrawal(stopped, 1.0)


def _plan(commanded: np.ndarray, moves: np.ndarray, dropped) -> ReplayPlan:
    n = len(moves)
    return ReplayPlan(
        t0=0.0,
        dt=0.01,
        moves=moves,
        commanded=commanded,
        steps0=(0, 0, 0, 0),
        quat0=(1.0, 0.0, 0.0, 0.0),
        pose_t=np.linspace(0.0, n * 0.01, 10),
        pose_xy=np.zeros((10, 2)),
        exact_moves=True,
        dropped=dropped,
    )


def test_dropped_commands_make_the_missed_step_count_an_upper_bound():
    """100 commanded moves, 97 executed: with no command dropped they are 3 % missed steps;
    with 3 commands dropped as stale the weights cannot tell them apart: not observable."""
    cmd = np.zeros((200, 4), dtype=int)
    cmd[::2, 0] = 1
    moves = cmd.copy()
    moves[[0, 2, 4], 0] = 0
    none = count_missed(_plan(cmd, moves, {'stale': 0, 'overflowed': 0, 'refused': 0}))
    assert none.observable and math.isclose(none.prob, 0.03)
    some = count_missed(_plan(cmd, moves, {'stale': 3, 'overflowed': 0, 'refused': 0}))
    assert not some.observable
    assert '3 commands (3 stale)' in some.why and 'upper bound' in some.why, some.why
    # drops that left no commanded move unexecuted change nothing
    full = count_missed(_plan(cmd, cmd.copy(), {'stale': 5, 'overflowed': 0, 'refused': 0}))
    assert full.observable and full.prob == 0.0


def test_tick_labels_are_plain_numbers():
    """A drift under 1 cm on the symlog axis and a distance axis near 100.18 m: matplotlib's
    defaults label them 1.83999x10^-1 / with an offset; plain_tick_labels gives numbers."""
    import matplotlib

    matplotlib.use('Agg')
    from glory_sim.fit.report import plain_tick_labels
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2)
    a.plot([0, 1, 2], [0.0, 0.184, 0.3])
    a.set_yscale('symlog', linthresh=1.0)
    b.plot([0, 1, 2], [100.1800, 100.1840, 100.1850])
    for ax in (a, b):
        plain_tick_labels(ax)
    fig.canvas.draw()
    for ax in (a, b):
        labels = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
        assert labels, ax
        for text in labels:
            assert 'times' not in text and '^' not in text and 'e' not in text, labels
            float(text.replace('\u2212', '-'))
        assert ax.yaxis.get_offset_text().get_text() == ''
    assert any(float(t.get_text()) >= 100.18 for t in b.get_yticklabels() if t.get_text())
    plt.close(fig)
