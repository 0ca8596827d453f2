"""Learned models of the step (`empowerment.learn`) against truths they must recover.

The truths: a linear system $x' = x + Fx + Ka + \\varepsilon$ with known $F$, $K$ and noise
covariance $\\Sigma$. Least squares must recover them to its sampling error, and the ensemble of
MLPs to a few per cent; the measure of a learned one-dimensional integrator must equal the
closed form $C = \\tfrac12 \\ln(1 + K^2 P/\\Delta t)$ (one step, observation noise 1) within
the fit's error. Tolerances are stated beside each check from the sampling error they allow.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import learn
from empowerment._checks import EmpowermentError

pytest.importorskip("equinox")
pytest.importorskip("optax")

DT = 0.1
F = np.array([[0.0, 0.1], [-0.2, -0.05]])  # x' − x = F x + K a: a damped oscillator's step
K = np.array([[0.0], [0.1]])
SIGMA = np.diag([1e-4, 4e-4])  # the increments' noise covariance per step


def linear_data(n, seed=0, sigma=SIGMA):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, (n, 2))
    a = rng.uniform(-1, 1, (n, 1))
    eps = rng.multivariate_normal(np.zeros(2), sigma, n)
    return learn.Transitions.of(x, a, x + x @ F.T + a @ K.T + eps, DT, action_bound=1.0)


def step_jacobians(system, x, a):
    w = jnp.zeros(system.noise_dim)
    return jax.jacfwd(lambda y, b: system.step(y, b, w, system.params), (0, 1))(jnp.asarray(x), jnp.asarray(a))


def test_least_squares_recovers_the_linear_step_and_its_noise():
    data = linear_data(20000)
    model = learn.fit_linear(data, members=0)
    A, B = step_jacobians(model.system, [0.3, -0.4], [0.2])
    # Sampling error of a coefficient: σ/(spread of its input · √N) ≈ 0.02/(1.15·141) ≈ 1.2e-4;
    # 1e-3 is about 8 of them, and a wrong factor (√Δt, Δt) is far outside.
    np.testing.assert_allclose(A, np.eye(2) + F, atol=1e-3)
    np.testing.assert_allclose(B, K, atol=1e-3)
    # A variance estimate from N samples has relative error √(2/N) = 1 %; 5 % is five of it.
    np.testing.assert_allclose(model.report["noise_variance"], np.diag(SIGMA), rtol=0.05)
    # The learned noise is the channel's process noise at Q = 1: the step's response to w,
    # with w ~ N(0, 1/Δt), has covariance Σ.
    S = jax.jacfwd(lambda w: model.system.step(jnp.zeros(2), jnp.zeros(1), w, model.system.params))(jnp.zeros(2))
    np.testing.assert_allclose(np.asarray(S @ S.T) / DT, SIGMA, rtol=0.05, atol=2e-6)


def test_the_measure_of_a_learned_integrator_is_the_closed_form():
    # x' = x + K a exactly (no noise): C = ½ ln(1 + K² P/Δt) for one step (T_e = 1), nats.
    k, power, dt = 0.3, 2.0, 0.5
    rng = np.random.default_rng(1)
    x, a = rng.uniform(-1, 1, (200, 1)), rng.uniform(-1, 1, (200, 1))
    model = learn.fit_linear(learn.Transitions.of(x, a, x + k * a, dt, action_bound=1.0), members=0)
    value = float(emp.empowerment(model.system, [0.2], T_e=1, power=power))
    assert value == pytest.approx(0.5 * math.log(1 + k**2 * power / dt), rel=1e-10)
    # A wrong factor of Δt in the energy (K²P instead of K²P/Δt) would miss by nearly half.
    assert abs(value - 0.5 * math.log(1 + k**2 * power)) > 0.05


@pytest.fixture(scope="module")
def ensemble():
    # Small on purpose (the suite's time): 3 members, width 32, 1500 steps on 4000 transitions.
    return learn.fit(linear_data(4000, seed=2), members=3, hidden=32, steps=1500, batch=256, seed=0)


def test_the_ensemble_recovers_a_linear_step(ensemble):
    for x, a in (([0.0, 0.0], [0.0]), ([1.0, -1.0], [0.5]), ([-1.5, 0.5], [-0.8])):
        A, B = step_jacobians(ensemble.system, x, a)
        # The increment's Jacobian F (entries 0.05-0.2) to 0.01 absolute, K (0.1) to 0.01.
        np.testing.assert_allclose(A - np.eye(2), F, atol=0.01)
        np.testing.assert_allclose(B, K, atol=0.01)
    # The learned variance per step: the data's noise to 25 % (the network fits a function of
    # (x, a) from 4000 samples; a wrong √Δt would be off by a factor 10 or more).
    np.testing.assert_allclose(ensemble.report["noise_variance"], np.diag(SIGMA), rtol=0.25)


def test_the_ensembles_measure_and_interval_hold_the_true_value(ensemble):
    true = emp.DiscreteSystem(lambda x, a, w, p: x + F @ x + K @ a + w * 0.0, None, 2, 1, DT, action_bound=1.0)
    for x in ([0.0, 0.0], [1.0, 1.0]):
        measure = lambda s: emp.empowerment(s, jnp.asarray(x), T_e=5, power=4.0)  # noqa: B023
        truth = float(measure(true))
        out = ensemble.interval(measure, level=0.9)
        assert float(out["value"]) == pytest.approx(truth, rel=0.03)
        assert out["members"].shape == (3,)
        assert float(out["low"]) <= truth <= float(out["high"])


def test_collect_steps_the_model_from_random_states_in_the_box():
    pend = emp.systems.pendulum()
    data = learn.collect(pend, 300, low=[-1.0, -2.0], high=[1.0, 2.0], dt=0.05, seed=3)
    assert data.size == 300 and data.dt == 0.05 and data.action_bound == pend.action_bound
    assert np.all(data.states >= [-1.0, -2.0]) and np.all(data.states <= [1.0, 2.0])
    assert np.all(np.abs(data.actions) <= pend.action_bound)
    step = emp.discretize(pend, dt=0.05)
    k = 17
    expected = step(jnp.asarray(data.states[k]), jnp.asarray(data.actions[k]))
    np.testing.assert_allclose(data.next_states[k], expected, rtol=1e-12)
    again = learn.collect(pend, 300, low=[-1.0, -2.0], high=[1.0, 2.0], dt=0.05, seed=3)
    np.testing.assert_array_equal(again.states, data.states)


@pytest.mark.parametrize("kwargs, words", [
    ({"n": 20}, "too few transitions: 20"),
    ({"nan": True}, "states holds a non-finite number (NaN or inf) in row 5"),
    ({"next_shape": (100, 3)}, "states and next_states must have the same shape"),
    ({"actions_rows": 99}, "actions must have one row per transition"),
    ({"bound": 0.5}, "actions must lie within |a| <= 0.5 (action_bound)"),
    ({"dt": -1.0}, "dt must be"),
])
def test_bad_data_is_one_clear_error(kwargs, words):
    rng = np.random.default_rng(0)
    n = kwargs.get("n", 100)
    x, a = rng.uniform(-1, 1, (n, 2)), rng.uniform(-1, 1, (kwargs.get("actions_rows", n), 1))
    y = rng.uniform(-1, 1, kwargs.get("next_shape", (n, 2)))
    if kwargs.get("nan"):
        x[5, 1] = np.nan
    with pytest.raises(EmpowermentError, match=None) as err:
        learn.Transitions.of(x, a, y, kwargs.get("dt", 0.1), action_bound=kwargs.get("bound", 1.0))
    assert words in str(err.value)


def test_a_saved_model_loads_to_the_same_numbers(ensemble, tmp_path):
    x, a = jnp.array([0.4, -0.3]), jnp.array([0.2])
    w = jnp.array([0.1, -0.2])
    lin = learn.fit_linear(linear_data(500), members=2)
    for model, folder in ((ensemble, tmp_path / "mlp"), (lin, tmp_path / "lin")):
        learn.save(model, folder)
        back = learn.load(folder)
        assert back.family == model.family and len(back.members) == len(model.members)
        for s0, s1 in zip((model.system, *model.members), (back.system, *back.members)):
            np.testing.assert_array_equal(s1.step(x, a, w, s1.params), s0.step(x, a, w, s0.params))
        assert back.system.dt == model.system.dt and back.system.action_bound == model.system.action_bound


def test_a_folder_without_a_model_is_one_clear_error(tmp_path):
    with pytest.raises(EmpowermentError, match="holds no learned model: model.json, model.npz missing"):
        learn.load(tmp_path)
    (tmp_path / "model.json").write_text('{"format": 99}')
    (tmp_path / "model.npz").write_bytes(b"")
    with pytest.raises(EmpowermentError, match="cannot read the learned model|is not a learned model"):
        learn.load(tmp_path)


def test_an_angle_enters_as_its_sine_and_cosine_so_the_model_is_periodic_in_it():
    from empowerment.learn.ensemble import ensemble_skeleton

    settings = {"state_dim": 2, "action_dim": 1, "dt": 0.1, "action_bound": 1.0, "name": "m", "members": 2,
                "hidden": 8, "depth": 1, "angles": [0]}
    model = ensemble_skeleton(settings)  # untrained networks: the property is the input's, not the fit's
    norm = {k: jnp.ones(2) if "std" in k else jnp.zeros(2) for k in ("x_mean", "x_std", "d_mean", "d_std")}
    params = {**model.system.params, "norm": {**norm, "a_mean": jnp.zeros(1), "a_std": jnp.ones(1)}}
    system = model.system.replace(params=params)
    x, a, w = jnp.array([3.0, 0.5]), jnp.array([0.3]), jnp.zeros(2)
    step = lambda y: system.step(y, a, w, system.params) - y
    np.testing.assert_allclose(step(x + jnp.array([2 * jnp.pi, 0.0])), step(x), rtol=1e-12, atol=1e-14)
    assert not np.allclose(step(x + jnp.array([1.0, 0.0])), step(x))


def test_a_fit_that_overflows_is_refused_not_returned():
    rng = np.random.default_rng(0)
    x, a = rng.uniform(-1, 1, (100, 2)) * 1e308, rng.uniform(-1, 1, (100, 1))
    with pytest.raises(EmpowermentError, match="least-squares fit overflowed"):
        learn.fit_linear(learn.Transitions.of(x, a, 0.5 * x, 0.1, action_bound=1.0))
