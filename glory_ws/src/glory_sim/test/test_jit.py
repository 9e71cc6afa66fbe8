"""glory_sim's compiled integrator (glory_sim.model.jit) is the model's own, to round-off."""

from __future__ import annotations

from glory_sim.model import Disturbances, Model, dynamics, jit, make_params
import numpy as np

TOL = 1e-12


def _random_batch(rng: np.random.Generator, B: int, T: int) -> tuple:
    X = np.concatenate(
        [rng.uniform(-1, 1, (B, 2)), rng.normal(size=(B, 4)), rng.normal(0, 2.0, (B, 3))],
        axis=1,
    )
    X[:, 2:6] /= np.linalg.norm(X[:, 2:6], axis=1, keepdims=True)
    m = Model(make_params())
    base = np.array(m.props(m.weight_positions))
    P = base * (1.0 + 0.05 * rng.normal(size=(T, 3, B, 10)))
    g = np.column_stack([rng.normal(0, 0.05, (B, 2)), np.full(B, -9.81)])
    h = rng.uniform(0.005, 0.5, T)
    return X, h, P, g, 0.145, rng.uniform(0.3, 1.5, B), 0.02


def test_the_compiled_batch_is_the_plain_source_to_round_off():
    # the same functions compiled: random states, stage props, gravity, frictions, steps
    rng = np.random.default_rng(3)
    X, h, P, g, R, cr, cs = _random_batch(rng, 7, 12)
    plain = dynamics.rkmk4_batch(X, h, P, g, R, cr, cs, np.empty((13, 7, 9)))
    fast = jit.rkmk4_batch(X, h, P, g, R, cr, cs)
    assert fast.shape == (13, 7, 9)
    assert np.max(np.abs(fast - plain)) <= TOL
    assert np.all(np.isfinite(fast)) and np.max(np.abs(fast[-1] - X)) > 1e-3  # it moved
    assert jit.verify() <= TOL


def test_the_compiled_batch_steps_the_model_as_model_step_does():
    # glory_sim's Model (static level, a COM offset, a floor gradient) stepped with commands,
    # against the compiled batch with each step's props those of the weights after it (the
    # static level: the weights move first, then stay): equal to 1e-12 after 150 steps
    p = make_params()
    dist = Disturbances(com_offset=(0.001, -0.002, 0.0005), floor_slope=(0.004, -0.002))
    m = Model(p, quat=(0.9, 0.1, -0.3, 0.2), omega=(0.4, -1.1, 0.1), disturbances=dist)
    x0 = np.array([[*m.position, *m.quat, *m.omega_body]])
    g = np.array([m.gravity_at(*m.position)])
    rng = np.random.default_rng(5)
    statuses = [(1, 0, -1, 1)] * 60 + [(0, 0, 0, 0)] * 30 + [(-1, 1, 0, 0)] * 60
    props = []
    for s in statuses:
        if rng.random() < 0.9:  # some holds between the moves
            assert m.apply_command(s).applied
        m.step()
        props.append(m.props(m.weight_positions))
    P = np.repeat(np.array(props)[:, None, None, :], 3, axis=1)  # (T, 3, 1, 10)
    h = np.full(len(statuses), m.dt)
    out = jit.rkmk4_batch(
        x0, h, P, g, p.shell_radius, np.array([p.rolling_resistance]), p.spin_damping
    )
    end = np.array([*m.position, *m.quat, *m.omega_body])
    assert np.max(np.abs(out[-1, 0] - end)) <= TOL
    assert np.hypot(*(out[-1, 0, :2] - x0[0, :2])) > 0.05  # a real roll, not a rest
