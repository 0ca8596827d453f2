"""Water-filling and Gaussian-channel capacity against independent truths.

References used here never call the library: scipy.optimize on the concave program, the KKT
conditions, closed forms (one channel, equal channels), and an explicit optimal input
covariance built from an eigendecomposition of the noise.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import minimize

import empowerment as emp
from empowerment.capacity import generalized_eigvals, symmetric_eigvals


def random_gains(seed, n=7, n_zero=2):
    rng = np.random.default_rng(seed)
    g = rng.lognormal(mean=0.0, sigma=1.5, size=n)  # spread over ~2 decades: several inactive
    g[rng.choice(n, size=n_zero, replace=False)] = 0.0
    return g


def objective(g, p):
    return 0.5 * np.sum(np.log1p(g * p))


def bisection_water_filling(g, P):
    """Own reference: find the water level ν with Σ (ν − 1/g_i)^+ = P by bisection."""
    pos = g > 0
    inv = 1.0 / g[pos]
    lo, hi = 0.0, P + inv.max()
    for _ in range(200):
        nu = 0.5 * (lo + hi)
        if np.sum(np.maximum(nu - inv, 0.0)) > P:
            hi = nu
        else:
            lo = nu
    nu = 0.5 * (lo + hi)
    p = np.zeros_like(g)
    p[pos] = np.maximum(nu - inv, 0.0)
    return nu, p


# ---------------------------------------------------------------- water_filling

@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("P", [0.05, 1.0, 20.0])
def test_water_filling_matches_slsqp(seed, P):
    g = random_gains(seed)
    wf = emp.water_filling(jnp.asarray(g), P)
    n = g.size
    res = minimize(lambda p: -objective(g, p), np.full(n, P / n), method="SLSQP",
                   jac=lambda p: -0.5 * g / (1 + g * p),
                   bounds=[(0.0, None)] * n,
                   constraints=[{"type": "eq", "fun": lambda p: p.sum() - P, "jac": lambda p: np.ones(n)}],
                   options={"ftol": 1e-15, "maxiter": 1000})
    assert res.success
    c_opt = objective(g, np.clip(res.x, 0, None))
    # SLSQP converges to ~1e-10 in the objective; the exact solution can never be beaten.
    assert float(wf.capacity) == pytest.approx(c_opt, rel=1e-8, abs=1e-10)
    assert float(wf.capacity) >= c_opt - 1e-12
    # Powers from a generic solver are accurate to ~sqrt(ftol)-ish; 1e-5·P is ample and would
    # still catch a misplaced channel (errors O(P)).
    np.testing.assert_allclose(np.asarray(wf.powers), np.clip(res.x, 0, None), atol=1e-5 * max(P, 1))


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("P", [1e-3, 0.3, 3.0, 100.0])
def test_water_filling_kkt(seed, P):
    g = random_gains(seed)
    wf = emp.water_filling(jnp.asarray(g), P)
    p, nu = np.asarray(wf.powers), float(wf.level)
    inv = np.where(g > 0, 1.0 / np.where(g > 0, g, 1.0), np.inf)
    # Exact arithmetic gives equality; 1e-12 relative is float64 round-off over ~10 terms.
    np.testing.assert_allclose(p, np.maximum(nu - inv, 0.0), rtol=1e-12, atol=1e-12 * P)
    assert p.sum() == pytest.approx(P, rel=1e-12)
    assert np.all(p >= 0)
    assert np.all(p[g == 0] == 0)
    # Stationarity: the marginal gain g/(1+gp) equals 1/ν on active channels, ≤ 1/ν elsewhere.
    marg = g / (1 + g * p)
    act = p > 0
    np.testing.assert_allclose(marg[act], 1 / nu, rtol=1e-12)
    assert np.all(marg[~act] <= 1 / nu * (1 + 1e-12))
    assert int(wf.active) == act.sum()
    # Capacity is the objective at those powers, and matches an independent bisection solver.
    assert float(wf.capacity) == pytest.approx(objective(g, p), rel=1e-12)
    nu_ref, p_ref = bisection_water_filling(g, P)
    assert nu == pytest.approx(nu_ref, rel=1e-12)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-12 * P)


def test_water_filling_closed_forms():
    # One channel: C = ½ ln(1 + gP). Rounding only.
    assert float(emp.water_filling(jnp.array([2.5]), 0.7).capacity) == pytest.approx(0.5 * np.log(1 + 2.5 * 0.7), rel=1e-14)
    # n equal channels share P equally: C = (n/2) ln(1 + gP/n).
    wf = emp.water_filling(jnp.full(4, 3.0), 2.0)
    assert float(wf.capacity) == pytest.approx(2.0 * np.log(1 + 3.0 * 0.5), rel=1e-14)
    np.testing.assert_allclose(np.asarray(wf.powers), 0.5, rtol=1e-14)
    # Two channels, the weaker inactive: g = (4, 1), P = 0.5 → ν = 0.5 + 1/4 = 0.75 < 1/1.
    wf = emp.water_filling(jnp.array([1.0, 4.0]), 0.5)
    np.testing.assert_allclose(np.asarray(wf.powers), [0.0, 0.5], atol=1e-15)
    assert float(wf.level) == pytest.approx(0.75, rel=1e-15)
    # ... and at P = 3 both active: ν = (3 + 1 + 1/4)/2.
    wf = emp.water_filling(jnp.array([1.0, 4.0]), 3.0)
    assert float(wf.level) == pytest.approx(4.25 / 2, rel=1e-15)
    assert float(wf.capacity) == pytest.approx(0.5 * np.log(4.25 / 2) + 0.5 * np.log(4 * 4.25 / 2), rel=1e-14)


def test_water_filling_powers_sum_to_the_budget_for_very_weak_and_strong_channels():
    # Over gains from 1e-14 to 1e14 and budgets from 1e-6 to 1e6 (P·ρ from 1e-20 to 1e20) the
    # powers must sum to P to 1e-12 relative: rounding, with a margin of ~10^4 over the unit
    # roundoff for sums of up to 8 terms. The plain form ν − 1/ρ_i cancels: at P·ρ = 1e-14 it
    # keeps about two digits. Equal gains (ties) and zero gains are included on purpose.
    rng = np.random.default_rng(12)
    worst = 0.0
    for _ in range(400):
        n = int(rng.integers(1, 9))
        g = 10.0 ** rng.uniform(-14, 14, n)
        if rng.random() < 0.3:
            g[:] = g[0]
        if n > 1 and rng.random() < 0.2:
            g[0] = 0.0
        P = 10.0 ** rng.uniform(-6, 6)
        wf = emp.water_filling(jnp.asarray(g), P)
        p = np.asarray(wf.powers)
        assert np.all(p >= 0.0) and np.all(p[g == 0] == 0.0)
        worst = max(worst, abs(p.sum() - P) / P)
    assert worst < 1e-12
    # One very weak channel beside a weaker one: all the power goes to the strongest, exactly,
    # and the capacity is ½ log1p(ρP) to rounding (not 0, not the cancelled value).
    wf = emp.water_filling(jnp.array([3e-14, 1e-14]), 1e-6)
    np.testing.assert_allclose(np.asarray(wf.powers), [1e-6, 0.0], rtol=1e-15)
    assert float(wf.capacity) == pytest.approx(0.5 * np.log1p(3e-20), rel=1e-14)


def test_water_filling_order_is_kept():
    # Powers are returned in the order of the given gains, not sorted.
    g = np.array([0.5, 0.0, 8.0, 2.0])
    p = np.asarray(emp.water_filling(jnp.asarray(g), 1.0).powers)
    nu_ref, p_ref = bisection_water_filling(g, 1.0)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-13)


def test_capacity_zero_power_and_zero_gains():
    g = random_gains(5)
    wf = emp.water_filling(jnp.asarray(g), 0.0)
    assert float(wf.capacity) == 0.0
    assert np.all(np.asarray(wf.powers) == 0.0)
    assert float(emp.water_filling(jnp.zeros(3), 5.0).capacity) == 0.0  # no channel, no information


def test_capacity_strictly_increasing_and_concave_in_power():
    g = jnp.asarray(random_gains(6))
    Ps = np.linspace(0.0, 10.0, 201)
    C = np.array([float(emp.capacity_from_gains(g, P)) for P in Ps])
    assert np.all(np.diff(C) > 0)
    # Concave (max of concave program under a linear budget); 1e-13 absorbs round-off.
    assert np.all(np.diff(C, 2) <= 1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("P", [0.2, 4.0])
def test_capacity_gradients(seed, P):
    g = random_gains(seed)
    wf = emp.water_filling(jnp.asarray(g), P)
    p, nu = np.asarray(wf.powers), float(wf.level)
    # Envelope theorem: ∂C/∂g_i = ½ p_i / (1 + g_i p_i).
    dg = jax.grad(lambda gg: emp.water_filling(gg, P).capacity)(jnp.asarray(g))
    np.testing.assert_allclose(np.asarray(dg), 0.5 * p / (1 + g * p), rtol=1e-10, atol=1e-14)
    # With k active channels C = ½ Σ ln(ν g_i), ν = (P + Σ 1/g_i)/k ⇒ ∂C/∂P = 1/(2ν).
    dP = jax.grad(lambda PP: emp.water_filling(jnp.asarray(g), PP).capacity)(P)
    assert float(dP) == pytest.approx(1 / (2 * nu), rel=1e-12)
    # And the same against central differences of the objective at the reference solution.
    h = 1e-6 * P
    fd = (objective(g, bisection_water_filling(g, P + h)[1]) - objective(g, bisection_water_filling(g, P - h)[1])) / (2 * h)
    assert float(dP) == pytest.approx(fd, rel=1e-6)  # O(h²) + O(eps/h) ≈ 1e-9 relative


def test_capacity_gradient_at_zero_power():
    g = jnp.array([0.5, 3.0, 1.0])
    dP = jax.grad(lambda PP: emp.water_filling(g, PP).capacity)(0.0)
    # C(P) = ½ ln(1 + g_max P) for small P ⇒ dC/dP(0+) = g_max / 2.
    assert float(dP) == pytest.approx(1.5, rel=1e-12)


def test_bits_are_nats_over_ln2():
    g = jnp.asarray(random_gains(7))
    nats = float(emp.capacity_from_gains(g, 2.0))
    assert float(emp.capacity_from_gains(g, 2.0, units="bits")) == pytest.approx(nats / np.log(2), rel=1e-14)
    # An absolute anchor: one channel with gP = 3 carries ½ log2(4) = 1 bit exactly.
    assert float(emp.capacity_from_gains(jnp.array([3.0]), 1.0, units="bits")) == pytest.approx(1.0, rel=1e-14)
    assert float(emp.to_units(1.0, "bits")) == pytest.approx(1 / np.log(2), rel=1e-15)
    with pytest.raises(emp.EmpowermentError):
        emp.to_units(1.0, "bans")


# ---------------------------------------------------------------- Gaussian channel

def random_spd(rng, n, cond=30.0):
    Qm, _ = np.linalg.qr(rng.normal(size=(n, n)))
    ev = np.geomspace(1.0, cond, n) * rng.uniform(0.5, 2.0)
    return (Qm * ev) @ Qm.T


def optimal_input_covariance(F, N, P):
    """Σ* = V diag(p) Vᵀ from the SVD of N^{-1/2} F (own construction, no library call)."""
    ev, U = sla.eigh(N)
    N_mhalf = (U / np.sqrt(ev)) @ U.T  # symmetric N^{-1/2}
    _, s, Vt = np.linalg.svd(N_mhalf @ F, full_matrices=False)
    _, p = bisection_water_filling(s**2, P)
    return (Vt.T * p) @ Vt


def mutual_information(F, N, Sigma):
    """½ ln det(I + N⁻¹ F Σ Fᵀ) for Gaussian input of covariance Σ."""
    M = np.eye(N.shape[0]) + np.linalg.solve(N, F @ Sigma @ F.T)
    sign, logdet = np.linalg.slogdet(M)
    assert sign > 0
    return 0.5 * logdet


@pytest.mark.parametrize("shape", [(4, 3), (3, 5), (2, 2)])
@pytest.mark.parametrize("P", [0.1, 2.0, 50.0])
def test_gaussian_channel_coloured_noise(shape, P):
    rng = np.random.default_rng(hash(shape) % 2**32 + int(P * 10))
    F = rng.normal(size=shape)
    N = random_spd(rng, shape[0])
    C_lib = float(emp.gaussian_channel_capacity(jnp.asarray(F), P, noise_cov=jnp.asarray(N)))
    Sigma = optimal_input_covariance(F, N, P)
    assert np.trace(Sigma) == pytest.approx(P, rel=1e-12)
    # The capacity-achieving Gaussian input gives exactly C; 1e-10 allows the logdet round-off.
    assert C_lib == pytest.approx(mutual_information(F, N, Sigma), rel=1e-10)
    # Any other feasible input covariance (PSD, trace P) gives less.
    for _ in range(20):
        X = rng.normal(size=(shape[1], shape[1] + 1))
        S = X @ X.T
        S *= P / np.trace(S)
        assert mutual_information(F, N, S) < C_lib
    # Also above beamforming on the top right singular vector of the *unwhitened* F (optimal
    # only for white noise).
    v = np.linalg.svd(F)[2][0]
    assert C_lib >= mutual_information(F, N, P * np.outer(v, v)) - 1e-12


def test_gaussian_channel_noise_is_a_variance():
    # y = 2a + n, var n = σ² = 4, P = 1: SNR = 4·1/4 = 1 → C = ½ ln 2. (σ instead of σ² gives ½ ln 3.)
    assert float(emp.gaussian_channel_capacity(jnp.array([[2.0]]), 1.0, noise_cov=jnp.array([[4.0]]))) == pytest.approx(0.5 * np.log(2), rel=1e-14)
    # Gain is the squared singular value: F = diag(3, 1), unit noise, P large enough for both:
    # ν = (P + 1/9 + 1)/2, C = ½ ln(9ν) + ½ ln ν.
    P = 5.0
    nu = (P + 1 / 9 + 1) / 2
    assert float(emp.gaussian_channel_capacity(jnp.diag(jnp.array([3.0, 1.0])), P)) == pytest.approx(0.5 * np.log(9 * nu) + 0.5 * np.log(nu), rel=1e-14)
    assert float(emp.gaussian_channel_capacity(jnp.array([[2.0]]), 1.0, noise_cov=jnp.array([[4.0]]), units="bits")) == pytest.approx(0.5, rel=1e-14)


def test_whitened_gains_are_generalized_eigenvalues():
    rng = np.random.default_rng(11)
    F = rng.normal(size=(5, 3))
    N = random_spd(rng, 5, cond=1e3)
    ref = sla.eigh(F.T @ np.linalg.solve(N, F), eigvals_only=True)[::-1]  # eig(Fᵀ N⁻¹ F)
    got = np.asarray(emp.whitened_gains(jnp.asarray(F), jnp.asarray(N)))
    np.testing.assert_allclose(got, ref, rtol=1e-10)  # cond(N)=1e3 costs ~3 digits of 1e-16


@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("cond", [1.0, 1e6])
def test_small_eigenvalue_closed_forms(n, cond):
    rng = np.random.default_rng(n * 7 + int(np.log10(cond)))
    X = rng.normal(size=(n, n))
    U, _, Vt = np.linalg.svd(X)
    S = (U * np.geomspace(1.0, 1.0 / cond, n)) @ U.T  # PSD with chosen conditioning
    N = random_spd(rng, n, cond=10.0)
    ref_sym = np.sort(sla.eigh(S, eigvals_only=True))[::-1]
    ref_gen = np.sort(sla.eigh(S, N, eigvals_only=True))[::-1]  # S v = λ N v
    got_sym = np.sort(np.asarray(symmetric_eigvals(jnp.asarray(S))))[::-1]
    got_gen = np.sort(np.asarray(generalized_eigvals(jnp.asarray(S), jnp.asarray(N))))[::-1]
    # Relative to the largest eigenvalue: backward-stable eigensolvers give ~1e-15·‖S‖; the
    # closed forms avoid cancellation so 1e-12·‖S‖ is a safe bound even at cond 1e6.
    np.testing.assert_allclose(got_sym, ref_sym, rtol=1e-9, atol=1e-12 * ref_sym[0])
    np.testing.assert_allclose(got_gen, ref_gen, rtol=1e-9, atol=1e-12 * ref_gen[0])
