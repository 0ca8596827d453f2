"""The authors' pendulum script's units against the library's: `from_script_units`, and an
independent construction of the script's channel that the library must reproduce with the
converted P and Q (and must not reproduce with the script's numbers read as they stand)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment.capacity import capacity_from_gains
from empowerment.controller import DEFAULT_MEASURE, SCRIPT_MEASURE
from empowerment.measure_spec import from_script_units

DT, T = 0.1, 5                       # the script: t_e = 0.5 s in 5 Euler steps
POWER_SUM, NOISE_VARIANCE = 40.0, 1.0  # the script: sum of a_k^2 <= 40; w_k of variance 1 per step
STATES = [(np.pi, 0.0), (0.0, 0.0), (0.5, -1.0), (2.0, 3.0), (-2.5, 6.0)]


def test_the_scripts_numbers_in_library_units():
    assert from_script_units(power_sum=40, noise_variance=1, dt=0.1) == (4, 0.1)
    assert from_script_units(power_sum=0, noise_variance=0, dt=1e-3) == (0.0, 0.0)
    P, Q = from_script_units(power_sum=POWER_SUM, noise_variance=NOISE_VARIANCE, dt=DT)
    assert (SCRIPT_MEASURE.power, SCRIPT_MEASURE.process_noise) == (P, Q)
    # The script's channel differs from the defaults only in P and Q.
    assert SCRIPT_MEASURE == DEFAULT_MEASURE.replace(power=P, process_noise=Q)
    assert (DEFAULT_MEASURE.power, DEFAULT_MEASURE.process_noise) == (40.0, 1.0)


@pytest.mark.parametrize("kwargs, name", [
    ({"power_sum": -1.0, "noise_variance": 1.0, "dt": 0.1}, "power_sum"),
    ({"power_sum": math.nan, "noise_variance": 1.0, "dt": 0.1}, "power_sum"),
    ({"power_sum": "forty", "noise_variance": 1.0, "dt": 0.1}, "power_sum"),
    ({"power_sum": 40.0, "noise_variance": -0.5, "dt": 0.1}, "noise_variance"),
    ({"power_sum": 40.0, "noise_variance": math.inf, "dt": 0.1}, "noise_variance"),
    ({"power_sum": 40.0, "noise_variance": 1.0, "dt": 0.0}, "dt"),
    ({"power_sum": 40.0, "noise_variance": 1.0, "dt": -0.1}, "dt"),
    ({"power_sum": 40.0, "noise_variance": 1.0, "dt": None}, "dt"),
])
def test_bad_script_numbers_are_refused_by_name(kwargs, name):
    with pytest.raises(emp.EmpowermentError, match=name):
        from_script_units(**kwargs)


def test_arguments_are_keyword_only():
    with pytest.raises(TypeError):
        from_script_units(40.0, 1.0, 0.1)


def script_empowerment(x0):
    """The script's channel built by hand, in the script's units: Euler steps of Δt, the action
    entering step k as g·Δt·a_k with Σ a_k² ≤ 40, process noise w_k of variance 1 per step
    entering as g·Δt·w_k, the full final state observed with noise of variance 1 per component.
    Only the pendulum's f and g (and the water-filling) come from the library."""
    pend = emp.systems.pendulum()
    p = pend.params
    f = lambda x: np.asarray(pend.drift(jnp.asarray(x), p))  # noqa: E731
    grad_f = lambda x: np.asarray(jax.jacfwd(pend.drift)(jnp.asarray(x), p))  # noqa: E731
    g = lambda x: np.asarray(pend.gain(jnp.asarray(x), p))  # noqa: E731  (2, 1)
    xs, As, gs = [np.asarray(x0, float)], [], []
    for _ in range(T):
        x = xs[-1]
        As.append(np.eye(2) + grad_f(x) * DT)     # the Euler step's Jacobian
        gs.append(g(x))
        xs.append(x + f(x) * DT)                  # the action-free Euler trajectory

    def Phi(k):  # ∂x_T/∂x_k = A_{T-1} ··· A_k
        out = np.eye(2)
        for A in As[k:]:
            out = A @ out
        return out

    # Input of step k enters x_{k+1}; its effect on x_T is Φ(T, k+1) g Δt.
    F = np.hstack([Phi(k + 1) @ gs[k] * DT for k in range(T)])                     # (2, T)
    noise = sum(Phi(k + 1) @ gs[k] @ gs[k].T @ Phi(k + 1).T * DT**2 * NOISE_VARIANCE for k in range(T))
    Sigma = np.eye(2) + noise                                                       # + sensor noise 1
    L = np.linalg.cholesky(Sigma)
    gains = np.linalg.svd(np.linalg.solve(L, F), compute_uv=False) ** 2             # squared singular values
    return float(capacity_from_gains(jnp.asarray(gains), POWER_SUM))


@pytest.mark.parametrize("x0", STATES)
def test_library_reproduces_the_scripts_channel_with_the_converted_numbers(x0):
    euler = emp.discretize(emp.systems.pendulum(), DT, "euler")
    x = np.array(x0)
    want = script_empowerment(x0)
    P, Q = from_script_units(power_sum=POWER_SUM, noise_variance=NOISE_VARIANCE, dt=DT)
    got = float(emp.empowerment(euler, x, T_e=T, power=P, process_noise=Q))
    assert want > 0.05
    assert got == pytest.approx(want, rel=1e-10, abs=0)
    # The same through the controller's spec (its Euler variant) and its window.
    spec = SCRIPT_MEASURE.replace(integrator="euler")
    assert spec.window(DT) == (T, T, 0)
    assert float(spec.bind(emp.systems.pendulum())(x)) == pytest.approx(want, rel=1e-10, abs=0)
    # Reading the script's numbers as library units (the defaults' P = 40, Q = 1), or
    # converting by √Δt instead of Δt, gives a clearly different channel.
    for power, noise in ((POWER_SUM, NOISE_VARIANCE), (POWER_SUM * math.sqrt(DT), NOISE_VARIANCE * math.sqrt(DT)),
                         (P, NOISE_VARIANCE), (POWER_SUM, Q)):
        wrong = float(emp.empowerment(euler, x, T_e=T, power=power, process_noise=noise))
        assert abs(wrong - want) > 0.1 * want, (power, noise, wrong, want)
