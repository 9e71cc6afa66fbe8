"""Property tests (hypothesis): stepper rules hold and energy is kept for any input."""

import math

from glory_common.rotations import quat_wxyz_from_axis_angle
from glory_sim.model import Model, make_params
from hypothesis import given, settings
from hypothesis import strategies as st

P = make_params()
FREE = make_params({'rolling_resistance': 0.0, 'spin_damping': 0.0})
status = st.tuples(*[st.integers(-2, 2)] * 4)


@settings(max_examples=40, deadline=None)
@given(st.lists(status, min_size=1, max_size=60), st.integers(P.step_min, P.step_max))
def test_steppers_never_break_the_rules(cmds, start):
    m = Model(P, steps=(start, P.step_max, P.step_min, start))
    prev = (0, 0, 0, 0)
    for c in cmds:
        before = m.steps
        r = m.apply_command(c)
        m.step()
        delta = tuple(a - b for a, b in zip(m.steps, before, strict=True))
        if r.applied:
            assert delta == c
            assert all(p * d != -1 for p, d in zip(prev, c, strict=True))
            prev = c
        else:
            assert delta == (0, 0, 0, 0) and r.reason
            prev = (0, 0, 0, 0)
        assert all(P.step_min <= n <= P.step_max for n in m.steps)


vec = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=15, deadline=None)
@given(
    st.tuples(*[st.floats(FREE.travel_min, FREE.travel_max)] * 4),
    st.tuples(vec, vec, vec),
    st.tuples(vec, vec, vec),
    st.floats(0.0, math.pi),
)
def test_energy_kept_for_any_frozen_state(weights, axis, omega, angle):
    q = quat_wxyz_from_axis_angle(axis, angle) if any(axis) else (1.0, 0.0, 0.0, 0.0)
    m = Model(FREE, quat=q, omega=omega, weight_positions=weights)
    e0 = m.energy()
    for _ in range(200):
        m.step()
    assert abs(m.energy() - e0) <= 1e-6 * abs(e0)
