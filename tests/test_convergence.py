"""Δt convergence of empowerment (the paper's Fig. 3 claim) for the pendulum.

With the power budget P fixed as an energy ∫|a|²dt and B̃ = ∂step/∂a/√Δt, the discrete
channel converges to the continuous one as Δt → 0:
* Euler (the paper's discretization) converges at first order: quartering Δt quarters the
  error.
* RK4 with inputs held over a step is the exact zero-order-hold channel up to O(Δt⁴); the ZOH
  Gramian itself is a midpoint-type sum of the continuous Gramian, so RK4 converges at
  **second** order (quartering Δt divides the error by 16), not first.
At the two equilibria (upright θ = 0, hanging θ = π) the nominal trajectory stays put, the
linearization is time-invariant, and the continuous-time limit is known exactly (Van Loan).
"""

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla

import empowerment as emp

G, L, M = 9.81, 1.0, 1.0
T_SECONDS = 0.5
DTS = np.array([0.004, 0.001, 0.00025, 0.0000625])
STATES = {"top": (0.0, 0.0), "bottom": (np.pi, 0.0), "swing": (1.0, 0.5), "fast": (-2.0, 3.0)}


def continuous_gramian(A, B, t):
    """∫_0^t e^{As} B Bᵀ e^{Aᵀs} ds by Van Loan's block exponential."""
    n = A.shape[0]
    Mb = np.block([[-A, B @ B.T], [np.zeros((n, n)), A.T]]) * t
    E = sla.expm(Mb)
    W = E[n:, n:].T @ E[:n, n:]
    # Self-check of the reference: A W + W Aᵀ = e^{At} B Bᵀ e^{Aᵀt} - B Bᵀ.
    eAt = sla.expm(A * t)
    np.testing.assert_allclose(A @ W + W @ A.T, eAt @ B @ B.T @ eAt.T - B @ B.T, atol=1e-10 * np.abs(W).max())
    return 0.5 * (W + W.T)


def water_fill(g, P):
    g = np.sort(g)[::-1]
    for k in range(len(g), 0, -1):
        nu = (P + np.sum(1 / g[:k])) / k
        if nu > 1 / g[k - 1]:
            return 0.5 * np.sum(np.log(nu * g[:k]))
    return 0.0


def continuous_empowerment(theta, P, sigma2):
    A = np.array([[0.0, 1.0], [G / L * np.cos(theta), 0.0]])
    B = np.array([[0.0], [1.0 / (M * L**2)]])
    return water_fill(np.linalg.eigvalsh(continuous_gramian(A, B, T_SECONDS)) / sigma2, P)


@pytest.fixture(scope="module")
def values():
    pend = emp.systems.pendulum()
    out = {}
    for method in ("euler", "rk4"):
        for dt in DTS:
            d = emp.discretize(pend, float(dt), method=method)
            T = d.steps(T_SECONDS)
            for name, x in STATES.items():
                out[method, name, dt] = float(emp.empowerment(d, jnp.asarray(x), T_e=T, power=1.0, obs_noise=1.0))
    return out


def series(values, method, name):
    return np.array([values[method, name, dt] for dt in DTS])


ORDER = {"euler": 1.0, "rk4": 2.0}


@pytest.mark.parametrize("method", ["euler", "rk4"])
@pytest.mark.parametrize("name", list(STATES))
def test_order_of_convergence(values, method, name):
    E = series(values, method, name)
    p = ORDER[method]
    diffs = np.abs(np.diff(E))
    # Successive differences shrink by 4^p when dt shrinks by 4 (no limit value needed).
    ratios = diffs[:-1] / diffs[1:]
    np.testing.assert_allclose(ratios, 4.0**p, rtol=0.05)  # asymptotic regime: within 5%
    # Extrapolate without assuming the order (Aitken Δ²), then fit log|E - E∞| vs log dt.
    d1, d2 = E[2] - E[1], E[3] - E[2]
    E_inf = E[3] - d2**2 / (d2 - d1)
    err = np.abs(E[:-1] - E_inf)
    slope = np.polyfit(np.log(DTS[:-1]), np.log(err), 1)[0]
    assert p - 0.2 <= slope <= p + 0.2
    # The limit is a genuine O(1) value, not an artefact that vanishes or blows up with dt.
    assert 0.01 < E_inf < 5.0


@pytest.mark.parametrize("method", ["euler", "rk4"])
@pytest.mark.parametrize("name", ["top", "bottom"])
def test_continuous_limit_at_equilibria(values, method, name):
    E_c = continuous_empowerment(STATES[name][0], 1.0, 1.0)
    E = series(values, method, name)
    err = np.abs(E - E_c)
    p = ORDER[method]
    # Errors against the exact continuous value fall as dt^p.
    np.testing.assert_allclose(err[:-1] / err[1:], 4.0**p, rtol=0.05)
    # At the finest step the discrete value matches the continuous one: Euler's relative error
    # is ≈ c·dt with c of order the growth rate √(g/ℓ) ≈ 3/s (bound 10·dt); RK4's is ≈ c·dt²
    # (bound 10·dt²). A wrong power of dt anywhere would miss by orders of magnitude.
    dt = DTS[-1]
    assert E[-1] == pytest.approx(E_c, rel=10 * dt if method == "euler" else 10 * dt**2)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_refining_dt_at_fixed_power_does_not_change_the_value(values, method):
    # A missing 1/√dt (power per step instead of energy) would multiply gains by dt, so every
    # refinement by 4 would change the value by a large factor; a missing √dt in the other
    # direction would multiply them by 1/dt. Here each refinement changes it by < 3%.
    for name in STATES:
        E = series(values, method, name)
        assert np.all(np.abs(E[1:] / E[:-1] - 1) < 0.03), name


def test_doubling_resolution_with_fixed_power():
    pend = emp.systems.pendulum()
    x = jnp.array([0.3, -0.4])
    e = {}
    for dt in (0.01, 0.005):
        d = emp.discretize(pend, dt, method="euler")
        e[dt] = float(emp.empowerment(d, x, T_e=d.steps(0.5), power=2.0))
    # Twice the steps, same energy: the value moves by O(dt) (here < 2%), it does not double.
    assert e[0.005] == pytest.approx(e[0.01], rel=0.02)
