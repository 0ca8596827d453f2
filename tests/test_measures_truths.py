"""Measures and channel gains against independent truths.

* Every fast path ("gramian", "response", "information") and the library's "dense" reference
  against an explicit big matrix built here from `jax.jacfwd` Jacobians of the step (see
  conftest), for several windows, noise settings and observations.
* Closed forms for a scalar linear system (empowerment, kicked CEF, controlled Lyapunov, with
  and without process noise and a separate noise gain).
* Information inequalities that hold for any system (data processing, more noise, more power).
* Finite-difference black box vs autodiff; jax.grad vs finite differences.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import explicit_channel, explicit_gains, explicit_linearization, make_nonlinear_system

import empowerment as emp


def own_capacity(gains, P):
    """Water-filling by bisection on the level (independent of the library)."""
    g = np.asarray(gains)
    g = g[g > 1e-300]
    lo, hi = 0.0, P + (1 / g).max()
    for _ in range(200):
        nu = 0.5 * (lo + hi)
        lo, hi = (lo, nu) if np.maximum(nu - 1 / g, 0).sum() > P else (nu, hi)
    p = np.maximum(nu - 1 / g, 0)
    return 0.5 * np.sum(np.log1p(g * p))


def compare_gains(got, ref, label):
    got = np.sort(np.asarray(got))[::-1]
    ref = np.sort(np.asarray(ref))[::-1]
    top = ref[0]
    k = min(got.size, ref.size)
    # float64: the Kalman recursion, Gramian recursion and the Cholesky/SVD of the big matrix
    # agree to ~1e-15·max gain; 1e-10 relative (1e-12·max for tiny gains) leaves room for the
    # conditioning of Σ while any wrong factor (√dt, σ vs σ², a missing noise term) is O(1).
    np.testing.assert_allclose(got[:k], ref[:k], rtol=1e-10, atol=1e-12 * top, err_msg=label)
    # Extra entries (a method may return d_a·T_a values) must be zero channels.
    assert np.all(np.abs(got[k:]) <= 1e-12 * top), label
    assert np.all(np.abs(ref[k:]) <= 1e-12 * top), label


T_E = 6
WINDOWS = {  # name: (T_a, delta_T)
    "empowerment": (T_E, 0),
    "kicked-cef": (1, 0),
    "controlled-lyapunov": (1, T_E - 1),
    "middle": (3, 1),  # actions 0..2, observe x_4..x_6
    "single-T_a2": (2, T_E - 2),  # one observed step, d_a T_a = 4 > d_y
}
R_COLOURED = np.array([[0.5, 0.2], [0.2, 0.3]])
Q_COLOURED = np.array([[0.4, 0.1], [0.1, 0.2]])
C_MATRIX = np.array([[1.0, -0.4, 0.3], [0.2, 0.9, -0.5]])


@pytest.fixture(scope="module")
def cmatrix_case():
    # Euler keeps XLA compile times down; the comparison does not depend on the scheme.
    dsys = emp.discretize(make_nonlinear_system(seed=0, observation=C_MATRIX), 0.05, method="euler")
    x0 = np.array([0.5, -0.3, 0.9])
    return "C-matrix", dsys, x0, C_MATRIX, explicit_linearization(dsys, x0, T_E)


@pytest.fixture(scope="module")
def indices_case(cmatrix_case):
    # Observation given as state indices (0, 2). `replace` keeps the same step function, so the
    # library reuses its compiled programs (the observation is data, not code).
    _, dsys, x0, _, lin = cmatrix_case
    return "indices-0-2", dsys.replace(observation=(0, 2)), x0, np.eye(3)[[0, 2]], lin


NOISE = {  # name: (R, Q) as matrices, and as passed to the library
    "coloured-R": (R_COLOURED, None),
    "coloured-R+Q": (R_COLOURED, Q_COLOURED),
    "scalar-R+Q": (0.3 * np.eye(2), 0.5 * np.eye(2)),
}


@pytest.mark.parametrize("case,window,noise", [
    *[("C-matrix", w, n) for w in WINDOWS for n in NOISE],
    *[("indices-0-2", w, n) for w in WINDOWS for n in ("coloured-R", "coloured-R+Q")],
])
def test_fast_paths_vs_explicit_matrix(request, case, window, noise):
    obs_name, dsys, x0, C, (xs, As, Bs, Ws) = request.getfixturevalue(
        "cmatrix_case" if case == "C-matrix" else "indices_case")
    T_a, dT = WINDOWS[window]
    R, Q = NOISE[noise]
    obs_arg = 0.3 if noise.startswith("scalar") else R
    q_arg = 0.5 if noise.startswith("scalar") else (0.0 if Q is None else Q)
    F, Sigma = explicit_channel(As, Bs, Ws, T_E, T_a, dT, C, R, Q)
    ref = explicit_gains(F, Sigma)
    single = T_a + dT == T_E
    methods = ["information"] + (["gramian", "response"] if single else [])
    if noise == "coloured-R+Q" and case == "C-matrix":
        methods.append("dense")  # the library's NumPy reference recompiles every call: once per window
    for method in methods:
        got = emp.channel_gains(dsys, jnp.asarray(x0), T_e=T_E, T_a=T_a, delta_T=dT, obs_noise=obs_arg,
                                process_noise=q_arg, method=method)
        compare_gains(got, ref, f"{window}/{noise}/{method}")
    # The capacity ("auto" method) equals water-filling on the explicit gains.
    P = 1.7
    E = emp.generalized_empowerment(dsys, jnp.asarray(x0), T_e=T_E, T_a=T_a, delta_T=dT, power=P,
                                    obs_noise=obs_arg, process_noise=q_arg)
    assert float(E) == pytest.approx(own_capacity(ref, P), rel=1e-10)


def test_named_measures_are_their_windows(cmatrix_case):
    _, dsys, x0, C, (xs, As, Bs, Ws) = cmatrix_case
    for name, fn in [("empowerment", emp.empowerment), ("kicked-cef", emp.kicked_cef),
                     ("controlled-lyapunov", emp.controlled_lyapunov)]:
        T_a, dT = emp.named_window(name, T_E)
        assert (T_a, dT) == WINDOWS[name]
        F, S = explicit_channel(As, Bs, Ws, T_E, T_a, dT, C, 0.8 * np.eye(2), 0.25 * np.eye(2))
        E = fn(dsys, jnp.asarray(x0), T_e=T_E, power=2.0, obs_noise=0.8, process_noise=0.25)
        assert float(E) == pytest.approx(own_capacity(explicit_gains(F, S), 2.0), rel=1e-10), name
        assert emp.measure(name) is fn


# ---------------------------------------------------------------- scalar closed forms

def scalar_euler(lam, b, dt, c_noise=None):
    kw = {} if c_noise is None else dict(noise_gain=lambda x, p: jnp.reshape(c_noise * p["b"], (1, 1)))
    return emp.discretize(emp.ControlSystem(drift=lambda x, p: p["lam"] * x, gain=lambda x, p: jnp.reshape(p["b"], (1, 1)),
                                            params={"lam": lam, "b": b}, state_dim=1, action_dim=1, **kw),
                          dt, method="euler")


@pytest.mark.parametrize("q", [0.0, 0.6])
@pytest.mark.parametrize("c_noise", [None, 2.5])
def test_scalar_empowerment_closed_form(q, c_noise):
    lam, b, dt, T = -0.5, 1.2, 0.02, 40
    sigma2, P = 0.3, 2.0
    d = scalar_euler(lam, b, dt, c_noise)
    a = 1 + lam * dt
    G = b**2 * dt * (1 - a ** (2 * T)) / (1 - a**2)  # Σ_r a^{2r} (b√dt)²
    Gw = q * (1.0 if c_noise is None else c_noise**2) * G  # noise through h = c·b, intensity q
    ref = 0.5 * np.log(1 + P * G / (sigma2 + Gw))
    E = emp.empowerment(d, jnp.array([0.7]), T_e=T, power=P, obs_noise=sigma2, process_noise=q)
    assert float(E) == pytest.approx(ref, rel=1e-12)  # closed form, round-off only
    Eb = emp.empowerment(d, jnp.array([0.7]), T_e=T, power=P, obs_noise=sigma2, process_noise=q, units="bits")
    assert float(Eb) == pytest.approx(ref / np.log(2), rel=1e-12)


def test_scalar_kicked_cef_and_controlled_lyapunov_closed_forms():
    lam, b, dt, T = 0.3, 0.8, 0.05, 12
    sigma2, P, q = 0.5, 3.0, 0.4
    d = scalar_euler(lam, b, dt)
    a, Bt = 1 + lam * dt, b * np.sqrt(dt)
    x0 = jnp.array([0.0])
    # Controlled Lyapunov: one kick, read x_T: gain B̃² a^{2(T-1)} / σ².
    cl = emp.controlled_lyapunov(d, x0, T_e=T, power=P, obs_noise=sigma2)
    assert float(cl) == pytest.approx(0.5 * np.log(1 + P * Bt**2 * a ** (2 * (T - 1)) / sigma2), rel=1e-12)
    # Kicked CEF without process noise: independent observations, gains add.
    kc = emp.kicked_cef(d, x0, T_e=T, power=P, obs_noise=sigma2)
    g = Bt**2 * np.sum(a ** (2 * np.arange(T))) / sigma2
    assert float(kc) == pytest.approx(0.5 * np.log(1 + P * g), rel=1e-12)
    # With process noise (h = g, intensity q): f_s = a^{s-1} B̃,
    # Cov(x_s, x_s') = q B̃² Σ_{k<min(s,s')} a^{s-1-k} a^{s'-1-k} + σ² δ.
    s = np.arange(1, T + 1)
    f = a ** (s - 1) * Bt
    S = sigma2 * np.eye(T)
    for i in range(T):
        for j in range(T):
            k = np.arange(min(s[i], s[j]))
            S[i, j] += q * Bt**2 * np.sum(a ** (s[i] - 1 - k) * a ** (s[j] - 1 - k))
    g = f @ np.linalg.solve(S, f)
    kc = emp.kicked_cef(d, x0, T_e=T, power=P, obs_noise=sigma2, process_noise=q)
    assert float(kc) == pytest.approx(0.5 * np.log(1 + P * g), rel=1e-11)


def test_obs_noise_is_a_variance_and_power_an_energy():
    # Scaling σ² and P together leaves the SNR, hence the capacity, unchanged; scaling σ² alone
    # by 4 equals scaling P by 1/4 (it would be 1/2 if σ were taken for σ²).
    d = scalar_euler(-0.2, 1.0, 0.1)
    x0 = jnp.array([0.0])
    e = lambda P, s2: float(emp.empowerment(d, x0, T_e=10, power=P, obs_noise=s2))  # noqa: E731
    assert e(2.0, 4.0) == pytest.approx(e(0.5, 1.0), rel=1e-13)
    assert e(3.0, 1.5) == pytest.approx(e(1.0, 0.5), rel=1e-13)


# ---------------------------------------------------------------- information inequalities

@pytest.fixture(scope="module")
def pend():
    return emp.discretize(emp.systems.pendulum(), 0.01, method="rk4")


def test_pendulum_sanity(pend):
    T = pend.steps(0.5)
    f = jax.jit(lambda x, P, s2, q: emp.empowerment(pend, x, T_e=T, power=P, obs_noise=s2, process_noise=q))
    top, bottom = jnp.array([0.0, 0.0]), jnp.array([np.pi, 0.0])
    # Upright is unstable: actions are amplified; hanging down they are not.
    assert float(f(top, 1.0, 1.0, 0.0)) > 1.5 * float(f(bottom, 1.0, 1.0, 0.0))
    for x in (top, bottom, jnp.array([1.0, -2.0])):
        Ps = [0.0, 0.1, 1.0, 10.0, 100.0]
        Es = [float(f(x, P, 1.0, 0.0)) for P in Ps]
        assert Es[0] == 0.0
        assert np.all(np.diff(Es) > 0)  # more power, more capacity
        s2s = [0.01, 0.1, 1.0, 10.0]
        Es = [float(f(x, 1.0, s, 0.0)) for s in s2s]
        assert np.all(np.diff(Es) < 0)  # more observation noise, less capacity
        qs = [0.0, 0.1, 1.0]
        Es = [float(f(x, 1.0, 1.0, q)) for q in qs]
        assert np.all(np.diff(Es) < 0)  # more process noise, less capacity
    nats = float(emp.empowerment(pend, top, T_e=T, power=1.0))
    bits = float(emp.empowerment(pend, top, T_e=T, power=1.0, units="bits"))
    assert bits == pytest.approx(nats / np.log(2), rel=1e-14)


def test_data_processing_inequalities(cmatrix_case):
    # Same actions, fewer observations ⇒ no more information; more inputs under the same
    # budget ⇒ no less. (Windows as in the fast-path test, so compiled programs are reused.)
    _, dsys, x0, _, _ = cmatrix_case
    kw = dict(power=1.5, obs_noise=0.4, process_noise=0.3)

    def ge(window, sys=dsys, **over):
        T_a, dT = WINDOWS[window]
        return float(emp.generalized_empowerment(sys, jnp.asarray(x0), T_e=T_E, T_a=T_a, delta_T=dT, **{**kw, **over}))

    e = {w: ge(w) for w in WINDOWS}
    assert e["kicked-cef"] >= e["controlled-lyapunov"]  # x_T ⊂ x_1..x_T
    assert e["empowerment"] >= e["single-T_a2"] >= e["controlled-lyapunov"]  # a_0 ⊂ a_0..1 ⊂ a_0..5
    assert e["middle"] >= e["single-T_a2"]  # a_0..1 ⊂ a_0..2 and x_6 ⊂ x_4..6
    assert e["controlled-lyapunov"] > 0
    # Observing x_0, x_2 (a sub-vector of the noisy full observation, same σ²) gives no more
    # than observing the whole state. (Not so for C x: C can amplify the signal over the noise.)
    full, part = dsys.replace(observation=None), dsys.replace(observation=(0, 2))
    assert ge("empowerment", full) >= ge("empowerment", part) > 0
    for w in WINDOWS:
        # More observation noise, more process noise, less power: each gives less.
        assert ge(w, obs_noise=0.8) < e[w]
        assert ge(w, process_noise=0.6) < e[w]
        assert ge(w, power=0.75) < e[w]


# ---------------------------------------------------------------- black box and gradients

@pytest.fixture(scope="module")
def black_box_pair():
    dsys = emp.discretize(make_nonlinear_system(seed=4, noise_gain=False), 0.05, method="euler")  # h = g for the black box
    return dsys, emp.as_black_box(dsys)


@pytest.mark.parametrize("window", ["empowerment", "controlled-lyapunov", "middle"])  # gramian/response/information
def test_black_box_matches_autodiff(black_box_pair, window):
    dsys, bb = black_box_pair
    x0 = jnp.array([0.2, -0.5, 0.8])
    T = 8
    T_a, dT = {"empowerment": (T, 0), "controlled-lyapunov": (1, T - 1), "middle": (4, 2)}[window]
    kw = dict(T_e=T, T_a=T_a, delta_T=dT, power=2.0, obs_noise=0.5, process_noise=0.2)
    e_ad = float(emp.generalized_empowerment(dsys, x0, **kw))
    e_bb = float(emp.generalized_empowerment(bb, np.asarray(x0), **kw))
    # Central differences with h ≈ 6e-6 give Jacobians to ~1e-10 relative; through T steps and
    # the capacity that stays far below 1e-7.
    assert e_bb == pytest.approx(e_ad, rel=1e-7)
    assert e_ad > 1e-3  # not a vacuous comparison of two zeros
    if window != "empowerment":
        return
    # The black box's finite-difference linearization itself, against autodiff.
    lin_bb = emp.linearize(bb, np.asarray(x0), 3)
    lin_ad = emp.linearize(dsys, x0, 3)
    for a, b in zip(lin_bb, lin_ad):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-8, atol=1e-9)


def test_gradients_match_finite_differences():
    from empowerment.systems import PendulumParams

    pc = emp.systems.pendulum()

    def E(x, m):
        d = emp.discretize(pc.replace(params=PendulumParams(m, 1.0, 9.81)), 0.02)
        return emp.empowerment(d, x, T_e=20, power=2.0, process_noise=0.1)

    x0, m0 = jnp.array([0.6, 0.2]), 1.3
    gx, gm = jax.jit(jax.grad(E, argnums=(0, 1)))(x0, m0)
    Ej = jax.jit(E)
    h = 1e-5
    fd = [(Ej(x0 + h * e, m0) - Ej(x0 - h * e, m0)) / (2 * h) for e in jnp.eye(2)]
    fdm = (Ej(x0, m0 + h) - Ej(x0, m0 - h)) / (2 * h)
    # Central differences: O(h²) ≈ 1e-10 plus round-off eps·E/h ≈ 1e-11; 1e-7 is safe.
    np.testing.assert_allclose(np.asarray(gx), np.asarray(fd), rtol=1e-7, atol=1e-9)
    assert float(gm) == pytest.approx(float(fdm), rel=1e-7)
    assert abs(float(gm)) > 1e-3


# ---------------------------------------------------------------- windows

def test_windows_and_validation(pend):
    assert emp.named_window("empowerment", 9) == (9, 0)
    assert emp.named_window("kicked-cef", 9) == (1, 0)
    assert emp.named_window("controlled-lyapunov", 9) == (1, 8)
    with pytest.raises(emp.EmpowermentError):
        emp.check_window(5, 6, 0)
    with pytest.raises(emp.EmpowermentError):
        emp.check_window(5, 3, 3)
    with pytest.raises(emp.EmpowermentError):
        emp.channel_gains(pend, jnp.zeros(2), T_e=5, T_a=2, delta_T=0, method="gramian")
    with pytest.raises(emp.EmpowermentError):
        emp.empowerment(pend, jnp.zeros(2), T_e=5, obs_noise=0.0)
    with pytest.raises(emp.EmpowermentError):
        emp.empowerment(emp.systems.pendulum(), jnp.zeros(2), T_e=5)  # not discretized
