"""Lyapunov spectra against exact spectra and published values.

Convention under test: exponents per unit time, λ = lim (1/t) ln σ(M_t), largest first.

The default suite checks exact truths on short runs: linear flows and maps, the cat map seen in
curved coordinates (chaotic, nonlinear, exponents known in closed form), and identities that hold
at any length (Σλ = ln|det|, the controlled spectrum of G = I). The 100,000-step comparisons with
published values of the Hénon map and the Lorenz system are `slow` (`python -m pytest -m slow`).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp

LAM = np.array([0.3, -0.5, -1.2])


def diagonal_system(gain_index=None):
    gain = (lambda x, p: jnp.eye(3)) if gain_index is None else (lambda x, p: jnp.eye(3)[:, gain_index:gain_index + 1])
    return emp.ControlSystem(drift=lambda x, p: p * x, gain=gain, params=jnp.asarray(LAM),
                             state_dim=3, action_dim=3 if gain_index is None else 1)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_diagonal_flow_spectrum(method):
    dt, n = 0.01, 500
    d = emp.discretize(diagonal_system(), dt, method=method)
    spec = np.asarray(emp.lyapunov_spectrum(d, jnp.array([1.0, -2.0, 0.5]), n))
    z = LAM * dt
    if method == "euler":
        # The discrete map is x ← (1 + λdt)x exactly: exponent ln(1 + λdt)/dt, to round-off.
        np.testing.assert_allclose(spec, np.sort(np.log1p(z) / dt)[::-1], rtol=1e-12)
    else:
        exact = np.log(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) / dt
        np.testing.assert_allclose(spec, np.sort(exact)[::-1], rtol=1e-12)
        # ... which is λ up to the RK4 truncation |z|^5/120/dt ≈ 2e-11.
        np.testing.assert_allclose(spec, np.sort(LAM)[::-1], atol=1e-9)


def test_lyapunov_spectrum_sorted_and_time_units():
    # A map with dt = 0.5 s: exponents are per second, i.e. ln|μ|/dt, largest first.
    mu = np.array([0.5, 2.0])
    m = emp.discrete_map(lambda x, p: p * x, lambda x, p: jnp.eye(2), jnp.asarray(mu), state_dim=2, action_dim=2, dt=0.5)
    spec = np.asarray(emp.lyapunov_spectrum(m, jnp.array([1.0, 1.0]), 10))
    np.testing.assert_allclose(spec, [np.log(2.0) / 0.5, np.log(0.5) / 0.5], rtol=1e-13)


def test_non_normal_and_rotating_linear_flows():
    # Exponents of a linear flow are the real parts of the eigenvalues of A, whatever the
    # eigenvectors: a rotation-contraction (complex pair) and a strongly non-normal shear.
    for A, ref in [(np.array([[-0.1, 2.0], [-2.0, -0.1]]), [-0.1, -0.1]),
                   (np.array([[0.2, 5.0], [0.0, -0.4]]), [0.2, -0.4])]:
        sys = emp.ControlSystem(drift=lambda x, p: p @ x, gain=lambda x, p: jnp.eye(2), params=jnp.asarray(A),
                                state_dim=2, action_dim=2)
        d = emp.discretize(sys, 0.01)
        n = 20000  # 200 s: the O(1/t) transient of the non-normal part is ≲ ln(25)/200 ≈ 0.016
        spec = np.asarray(emp.lyapunov_spectrum(d, jnp.array([1.0, 1.0]), n))
        np.testing.assert_allclose(spec, ref, atol=0.02)
        # Σλ = ln|det A_d|/dt = tr A up to the RK4 truncation of det e^{A dt}, ~|λ dt|^5/5!/dt ≈ 3e-9.
        assert spec.sum() == pytest.approx(np.trace(A), abs=1e-8)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_controlled_spectrum_of_diagonal_system(k):
    # Gain e_k: the response to one action stays on axis k and grows at λ_k, whatever the
    # other exponents (e_2 is the most contracting direction: a generic frame would give λ_0).
    dt, n = 0.01, 500
    d = emp.discretize(diagonal_system(gain_index=k), dt, method="euler")
    spec = np.asarray(emp.controlled_lyapunov_spectrum(d, jnp.array([0.3, 0.2, -0.4]), n))
    assert spec.shape == (1,)
    assert spec[0] == pytest.approx(np.log1p(LAM[k] * dt) / dt, rel=1e-12)


# ------------------------------------------------------------------ a chaotic map with exact exponents

#: Arnold's cat map w' = C w (mod 1) on the torus: C is symmetric with eigenvalues μ^{±1},
#: μ = (3 + √5)/2, so its exponents are ±ln μ, per step, from every starting point.
CAT = np.array([[2.0, 1.0], [1.0, 1.0]])
CAT_EXPONENT = np.log((3 + np.sqrt(5)) / 2)
EPS = 0.1  # the amplitude of the change of coordinates below


def _shears(w, eps):
    """h = s2 ∘ s1, s1(x, y) = (x + ε sin 2πy, y), s2(x, y) = (x, y + ε sin 2πx): a smooth map of
    the torus onto itself with a smooth inverse (undo s2, then s1) and det Dh = 1."""
    x = w[0] + eps * jnp.sin(2 * jnp.pi * w[1])
    return jnp.stack([x, w[1] + eps * jnp.sin(2 * jnp.pi * x)])


def _unshear(z, eps):
    y = z[1] - eps * jnp.sin(2 * jnp.pi * z[0])
    return jnp.stack([z[0] - eps * jnp.sin(2 * jnp.pi * y), y])


def _cat_in_curved_coordinates(z, eps):
    return _shears(jnp.mod(jnp.asarray(CAT) @ _unshear(z, eps), 1.0), eps)


def test_cat_map_in_curved_coordinates_has_the_exponents_of_the_cat_map():
    # F = h ∘ C ∘ h⁻¹ is a nonlinear chaotic map whose Jacobian changes from point to point, but
    # its n-step Jacobian telescopes: DFⁿ(z_0) = Dh(w_n) Cⁿ Dh(w_0)⁻¹ with w = h⁻¹(z). So, exactly,
    # - Σλ = ln|det DFⁿ|/n = 0 (shears and C have det 1): to round-off;
    # - the QR frame starts as the identity, so λ_1 = ln‖DFⁿ e_1‖/n. With v = Dh(w_0)⁻¹ e_1, u and s
    #   the unit eigenvectors of μ and 1/μ, Cⁿv = μⁿ(u·v)u + μ⁻ⁿ(s·v)s, and ‖Dh‖, ‖Dh⁻¹‖ ≤ K: hence
    #   |λ_1 − ln μ| ≤ (|ln|u·v|| + ln K)/n, K = ‖Ds‖² with ‖Ds‖ = (a + √(a² + 4))/2, a = 2πε.
    # The tolerance is that bound: a 1/n truth, not a statistical one (2000 steps: 3.4e-4; the
    # estimate is 2.9e-5 from ln μ, of which ln|u·v|/n = 2.7e-5).
    m = emp.discrete_map(_cat_in_curved_coordinates, lambda z, p: jnp.eye(2), EPS, state_dim=2, action_dim=2)
    z0 = jnp.array([0.3, 0.6])
    n = 2000
    spec = np.asarray(emp.lyapunov_spectrum(m, z0, n))
    w0 = np.asarray(_unshear(z0, EPS))
    Dh = np.asarray(jax.jacfwd(_shears)(jnp.asarray(w0), EPS))
    v = np.linalg.solve(Dh, [1.0, 0.0])
    mu_vectors = np.linalg.eigh(CAT)[1]  # ascending: the last column is μ's
    a = 2 * np.pi * EPS
    K = ((a + np.sqrt(a**2 + 4)) / 2) ** 2
    bound = (abs(np.log(abs(mu_vectors[:, 1] @ v))) + np.log(K)) / n
    assert abs(spec[0] - CAT_EXPONENT) <= bound
    assert abs(spec[1] + CAT_EXPONENT) <= bound
    assert spec.sum() == pytest.approx(0.0, abs=1e-12)
    # Without the change of coordinates (ε = 0: A_k = C at every step) the same argument is an
    # equality, λ_1 = ln μ + ln|u_1|/n up to μ^(-4n), so it holds to round-off.
    flat = np.asarray(emp.lyapunov_spectrum(m.replace(params=0.0), z0, n))
    assert flat[0] == pytest.approx(CAT_EXPONENT + np.log(abs(mu_vectors[0, 1])) / n, abs=1e-12)


# ------------------------------------------------------------------ Hénon and Lorenz: short runs, exact identities

#: The standard deviation of the largest Hénon exponent estimated over 2000 steps (identity frame
#: at the start), over 50 consecutive 2000-step windows of the orbit from (0.1, 0.1) after 1000
#: steps: 0.0072 (mean 0.4195; the largest deviation from 0.41922 among the 50 was 0.015, 2.1 of
#: them). Measured once with an own NumPy QR loop; the 100,000-step run scatters by ~0.3%.
HENON_SCATTER_2000 = 0.0072


def test_henon_spectrum_identities_on_a_short_run():
    h = emp.systems.henon()
    x0 = jnp.array([0.1, 0.1])
    n = 2000
    spec = np.asarray(emp.lyapunov_spectrum(h, x0, n, transient=1001))
    # |det J| = b at every point, so Σλ = ln b to round-off, at any length.
    assert spec.sum() == pytest.approx(np.log(0.3), abs=1e-9)
    # G = I exactly for the map, so B̃ = I: the response Φ(s, 1)B̃_0 is the ordinary tangent
    # dynamics started one step later, i.e. the ordinary spectrum after transient + 1 steps.
    cspec = np.asarray(emp.controlled_lyapunov_spectrum(h, x0, n, transient=1000))
    np.testing.assert_allclose(cspec, spec, rtol=1e-12)
    # The published value (Sprott 2003, 0.41922) with the scatter of a 2000-step estimate: over
    # 50 consecutive 2000-step windows of this orbit the estimate has standard deviation
    # HENON_SCATTER_2000 (measured once, see its comment); 4 of them cover this one window.
    assert spec[0] == pytest.approx(0.41922, abs=4 * HENON_SCATTER_2000)


def test_lorenz_spectrum_sum_on_a_short_run():
    # Σλ = ⟨div f⟩ = -(σ + 1 + β) exactly along any trajectory, at any length; RK4 with dt = 0.01
    # changes each step's det A by O(dt⁵), i.e. the mean by O(dt⁴) ~ 1e-4 per second: within 1e-3.
    # 2000 steps (20 s) after the transient instead of 100,000: the identity does not average.
    d = emp.discretize(emp.systems.lorenz(), 0.01, method="rk4")
    spec = np.asarray(emp.lyapunov_spectrum(d, jnp.array([1.0, 1.0, 1.0]), 2000, transient=1000))
    assert spec.sum() == pytest.approx(-(10 + 1 + 8 / 3), abs=1e-3)
    assert spec[0] > 0 > spec[2]  # one expanding and one contracting direction (values: the slow tests)


# ------------------------------------------------------------------ published values: 100,000 steps (-m slow)

@pytest.fixture(scope="module")
def lorenz_spectra():
    d = emp.discretize(emp.systems.lorenz(), 0.01, method="rk4")
    x0 = jnp.array([1.0, 1.0, 1.0])
    spec = np.asarray(emp.lyapunov_spectrum(d, x0, 100_000, transient=1000))  # 1000 s
    cspec = np.asarray(emp.controlled_lyapunov_spectrum(d, x0, 100_000, transient=1000))
    return spec, cspec


@pytest.mark.slow
def test_lorenz_spectrum(lorenz_spectra):
    spec, _ = lorenz_spectra
    assert np.all(np.isfinite(spec))  # QR re-orthonormalization: no overflow over 1000 s
    # Published (Sprott 2003): (0.9056, 0, -14.5723). Finite-time estimates over 1000 s scatter
    # by ~0.5% between initial conditions, so: largest within 2%, the neutral one (flow
    # direction) within 0.01, the most negative within 0.5%.
    assert spec[0] == pytest.approx(0.9056, rel=0.02)
    assert abs(spec[1]) < 0.01
    assert spec[2] == pytest.approx(-14.5723, rel=0.005)
    # Σλ = ⟨div f⟩ = -(σ + 1 + β) exactly; RK4 with dt = 0.01 changes det A by O(dt⁴).
    assert spec.sum() == pytest.approx(-(10 + 1 + 8 / 3), abs=1e-3)


@pytest.mark.slow
def test_lorenz_controlled_spectrum_with_identity_gain(lorenz_spectra):
    spec, cspec = lorenz_spectra
    assert cspec.shape == (3,)
    assert np.all(np.isfinite(cspec))
    # g = I spans everything: same exponents. The two start from different orthonormal frames
    # (I vs QR of the RK4 input Jacobian), which shifts a 1000-s average by O(1/1000).
    np.testing.assert_allclose(cspec, spec, atol=1e-3)


@pytest.mark.slow
def test_henon_spectrum():
    h = emp.systems.henon()
    x0 = jnp.array([0.1, 0.1])
    spec = np.asarray(emp.lyapunov_spectrum(h, x0, 100_000, transient=1000))
    # Published (Sprott 2003): (0.41922, -1.62319); 1e5 iterations scatter by ~0.3%.
    assert spec[0] == pytest.approx(0.41922, rel=0.01)
    assert spec[1] == pytest.approx(-1.62319, rel=0.01)
    # |det J| = b at every point, so Σλ = ln b to round-off.
    assert spec.sum() == pytest.approx(np.log(0.3), abs=1e-9)
    cspec = np.asarray(emp.controlled_lyapunov_spectrum(h, x0, 100_000, transient=1000))
    # As on the short run: the ordinary spectrum after transient + 1 steps.
    spec = np.asarray(emp.lyapunov_spectrum(h, x0, 100_000, transient=1001))
    np.testing.assert_allclose(cspec, spec, rtol=1e-12)


def test_diverging_dynamics_raise():
    # x' = x² from x = 10 overflows: the spectrum must not be returned as a number.
    m = emp.discrete_map(lambda x, p: x**2, lambda x, p: jnp.eye(1), None, state_dim=1, action_dim=1)
    with pytest.raises(emp.NonFiniteDynamicsError):
        emp.lyapunov_spectrum(m, jnp.array([10.0]), 50)
