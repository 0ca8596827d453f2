"""Linear response: Gramians, response blocks, big matrices and Jacobians against closed forms,
continuous-time limits and independent constructions.

Power normalization under test: B̃ = (∂step/∂a)/√Δt, so Σ_r Φ B̃ B̃ᵀ Φᵀ is a Riemann sum of the
continuous Gramian ∫ e^{As} B Bᵀ e^{Aᵀs} ds. A missing or doubled √Δt multiplies every Gramian
by Δt^{±1} and fails the continuous-limit checks by orders of magnitude.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
from conftest import explicit_channel, explicit_linearization, make_nonlinear_system

import empowerment as emp
from empowerment import response
from empowerment.response import information_matrix


def scalar_system(lam, b):
    return emp.ControlSystem(drift=lambda x, p: p["lam"] * x, gain=lambda x, p: jnp.reshape(p["b"], (1, 1)),
                             params={"lam": lam, "b": b}, state_dim=1, action_dim=1)


def scalar_discrete_gramian(lam, b, dt, T, method):
    """Σ_{r<T} a^{2(T-1-r)} B̃² with the scheme's own one-step factors (closed geometric sum)."""
    z = lam * dt
    if method == "euler":
        a, Bt = 1 + z, b * dt / np.sqrt(dt)
    else:  # RK4 on a linear ODE: a = Σ_{k≤4} z^k/k!, ∂/∂u = b (a - 1)/λ
        a = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
        Bt = b * (a - 1) / lam / np.sqrt(dt)
    return Bt**2 * (1 - a ** (2 * T)) / (1 - a**2)


def continuous_scalar_gramian(lam, b, t):
    return b**2 * (np.exp(2 * lam * t) - 1) / (2 * lam)


@pytest.mark.parametrize("method", ["euler", "rk4"])
@pytest.mark.parametrize("lam", [-0.7, 0.8])
def test_scalar_gramian_discrete_and_continuous(method, lam):
    b, t = 1.3, 1.0
    sys = scalar_system(lam, b)
    errs = []
    for dt in (0.02, 0.01, 0.005):
        T = round(t / dt)
        d = emp.discretize(sys, dt, method=method)
        Ga, Gw = emp.final_state_gramians(d, jnp.array([0.3]), T, T)
        assert Gw is None
        G = float(Ga[0, 0])
        # The library sums exactly this geometric series; only round-off (~T·eps) separates them.
        assert G == pytest.approx(scalar_discrete_gramian(lam, b, dt, T, method), rel=1e-12)
        errs.append(abs(G - continuous_scalar_gramian(lam, b, t)) / continuous_scalar_gramian(lam, b, t))
    errs = np.array(errs)
    if method == "euler":
        # First order: relative error ≈ c·dt with c of order |λ| (2|λ| bounds it), halving dt halves it.
        assert np.all(errs < 2 * abs(lam) * np.array([0.02, 0.01, 0.005]))
        np.testing.assert_allclose(errs[:-1] / errs[1:], 2.0, rtol=0.05)
    else:
        # ZOH input + RK4 is second order in dt (mid-interval variance term λ²dt²/12).
        assert np.all(errs < abs(lam) ** 2 * np.array([0.02, 0.01, 0.005]) ** 2)
        np.testing.assert_allclose(errs[:-1] / errs[1:], 4.0, rtol=0.05)


@pytest.mark.parametrize("T_a", [1, 7, 20])
def test_scalar_gramian_partial_action_window(T_a):
    # Actions only in steps < T_a, state read at T_e: G = a^{2(T_e - T_a)} × (T_a-step Gramian).
    lam, b, dt, T_e = -0.4, 0.9, 0.05, 20
    d = emp.discretize(scalar_system(lam, b), dt, method="euler")
    Ga, _ = emp.final_state_gramians(d, jnp.array([1.0]), T_e, T_a)
    ref = (1 + lam * dt) ** (2 * (T_e - T_a)) * scalar_discrete_gramian(lam, b, dt, T_a, "euler")
    assert float(Ga[0, 0]) == pytest.approx(ref, rel=1e-12)  # exact up to round-off


def double_integrator():
    return emp.ControlSystem(drift=lambda x, p: jnp.stack([x[1], 0.0 * x[1]]),
                             gain=lambda x, p: jnp.array([[0.0], [1.0]]), params=None,
                             state_dim=2, action_dim=1)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_double_integrator_gramian(method):
    t = 1.0
    errs = []
    for dt in (0.01, 0.005):
        T = round(t / dt)
        Ga, _ = emp.final_state_gramians(emp.discretize(double_integrator(), dt, method=method), jnp.zeros(2), T, T)
        Ga = np.asarray(Ga)
        if method == "euler":  # Φ^j B̃ = (j dt^{3/2}, dt^{1/2})
            exact = np.array([[dt**3 * (T - 1) * T * (2 * T - 1) / 6, dt**2 * T * (T - 1) / 2],
                              [dt**2 * T * (T - 1) / 2, T * dt]])
        else:  # exact ZOH: Φ^j B̃ = ((j + ½) dt^{3/2}, dt^{1/2})
            exact = np.array([[dt**3 * (T**3 / 3 - T / 12), dt**2 * T**2 / 2], [dt**2 * T**2 / 2, T * dt]])
        np.testing.assert_allclose(Ga, exact, rtol=1e-12)  # closed-form sums; round-off only
        cont = np.array([[t**3 / 3, t**2 / 2], [t**2 / 2, t]])
        errs.append(np.abs(Ga - cont).max())
        if method == "euler":
            # Leading error: G11 by t² dt/2, G12 by t dt/2.
            assert np.abs(Ga - cont).max() <= 0.51 * t**2 * dt
        else:
            # Only G11 differs, by t dt²/12.
            assert np.abs(Ga - cont).max() == pytest.approx(t * dt**2 / 12, rel=1e-6)
    assert errs[0] / errs[1] == pytest.approx(2.0 if method == "euler" else 4.0, rel=0.02)


def random_hurwitz(seed, d, margin=0.5):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(d, d)) / np.sqrt(d)
    A -= (np.linalg.eigvals(A).real.max() + margin) * np.eye(d)
    return A, rng


def linear_system(A, B, H=None):
    kw = {}
    if H is not None:
        kw = dict(noise_gain=lambda x, p: p["H"], noise_dim=H.shape[1])
    return emp.ControlSystem(drift=lambda x, p: p["A"] @ x, gain=lambda x, p: p["B"],
                             params={"A": jnp.asarray(A), "B": jnp.asarray(B), "H": None if H is None else jnp.asarray(H)},
                             state_dim=A.shape[0], action_dim=B.shape[1], **kw)


@pytest.mark.parametrize("d", [3, 7])  # 3: unrolled scalar path; 7: dense-matrix path
def test_stable_gramian_vs_lyapunov(d):
    A, rng = random_hurwitz(d, d)
    B = rng.normal(size=(d, 2))
    H = rng.normal(size=(d, 2))
    Qn = np.array([[0.7, 0.2], [0.2, 0.4]])
    sys = linear_system(A, B, H)
    Wa = sla.solve_continuous_lyapunov(A, -B @ B.T)  # A W + W Aᵀ + B Bᵀ = 0
    Ww = sla.solve_continuous_lyapunov(A, -H @ Qn @ H.T)
    t = 30.0  # e^{2·(-0.5)·30} ≈ 1e-13: the finite horizon is indistinguishable from ∞
    x0 = jnp.asarray(rng.normal(size=d))
    errs = {}
    for method in ("euler", "rk4"):
        for dt in (0.02, 0.01):
            T = round(t / dt)
            Ga, Gw = emp.final_state_gramians(emp.discretize(sys, dt, method=method), x0, T, T, Q=jnp.asarray(Qn))
            errs[method, dt] = (np.abs(np.asarray(Ga) - Wa).max() / np.abs(Wa).max(),
                                np.abs(np.asarray(Gw) - Ww).max() / np.abs(Ww).max())
    normA = np.linalg.norm(A, 2)
    for k in range(2):
        # Euler: O(dt) with constant ~‖A‖; RK4 with held input: O(dt²).
        assert errs["euler", 0.01][k] < normA * 0.01
        assert errs["euler", 0.02][k] / errs["euler", 0.01][k] == pytest.approx(2.0, rel=0.1)
        assert errs["rk4", 0.01][k] < normA**2 * 0.01**2
        assert errs["rk4", 0.02][k] / errs["rk4", 0.01][k] == pytest.approx(4.0, rel=0.1)


def test_noise_gramian_with_singular_Q():
    # Q = diag(1, 0): only the first noise input acts; the Gramian is that of column 0 of H.
    A, rng = random_hurwitz(5, 3)
    B, H = rng.normal(size=(3, 1)), rng.normal(size=(3, 2))
    sys = linear_system(A, B, H)
    dt, t = 0.01, 25.0
    _, Gw = emp.final_state_gramians(emp.discretize(sys, dt), jnp.zeros(3), round(t / dt), 1, Q=jnp.diag(jnp.array([1.0, 0.0])))
    W = sla.solve_continuous_lyapunov(A, -np.outer(H[:, 0], H[:, 0]))
    np.testing.assert_allclose(np.asarray(Gw), W, rtol=0, atol=1e-4 * np.abs(W).max())  # RK4 O(dt²)


# ---------------------------------------------------------------- response blocks and big matrices

@pytest.fixture(scope="module")
def nl_lin():
    dsys = emp.discretize(make_nonlinear_system(seed=1), 0.05, method="euler")
    x0 = np.array([0.4, -0.8, 0.3])
    T = 7
    return dsys, x0, T, explicit_linearization(dsys, x0, T)


def test_final_state_response_and_gramians_vs_explicit(nl_lin):
    dsys, x0, T_e, (xs, As, Bs, Ws) = nl_lin
    Q = np.array([[0.5, 0.1], [0.1, 0.3]])
    T_a = 4

    def Phi(s, r):
        out = np.eye(3)
        for k in range(r, s):
            out = As[k] @ out
        return out

    M_ref = np.concatenate([Phi(T_e, r + 1) @ Bs[r] for r in range(T_a)], axis=1)
    Gw_ref = sum(Phi(T_e, k + 1) @ Ws[k] @ Q @ Ws[k].T @ Phi(T_e, k + 1).T for k in range(T_e))
    M, Gw = emp.final_state_response(dsys, jnp.asarray(x0), T_e, T_a, Q=jnp.asarray(Q))
    np.testing.assert_allclose(np.asarray(M), M_ref, rtol=1e-12, atol=1e-14)  # same products, other order
    np.testing.assert_allclose(np.asarray(Gw), Gw_ref, rtol=1e-12, atol=1e-14)
    Ga, Gw2 = emp.final_state_gramians(dsys, jnp.asarray(x0), T_e, T_a, Q=jnp.asarray(Q))
    np.testing.assert_allclose(np.asarray(Ga), M_ref @ M_ref.T, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.asarray(Gw2), Gw_ref, rtol=1e-12, atol=1e-14)


def test_sensitivity_and_noise_matrices_vs_explicit(nl_lin):
    dsys, x0, T_e, (xs, As, Bs, Ws) = nl_lin
    T_a, dT = 3, 2
    C = np.array([[1.0, 0.5, -0.2], [0.0, 1.0, 0.7]])
    R = np.array([[0.4, 0.1], [0.1, 0.2]])
    Q = np.array([[0.5, 0.1], [0.1, 0.3]])
    lin = emp.linearize(dsys, jnp.asarray(x0), T_e)
    np.testing.assert_allclose(np.asarray(lin.states), xs, rtol=1e-13, atol=1e-14)
    F_fwd, S_fwd = explicit_channel(As, Bs, Ws, T_e, T_a, dT, C, R, Q)
    # The library orders rows s = T_e..s1 and columns r = T_a-1..0 (reverse time, as in the paper).
    n_obs = T_e - (T_a + dT) + 1
    rows = np.concatenate([np.arange(3 * i, 3 * i + 3) for i in reversed(range(n_obs))])
    cols = np.concatenate([np.arange(2 * r, 2 * r + 2) for r in reversed(range(T_a))])
    F_state, _ = explicit_channel(As, Bs, Ws, T_e, T_a, dT, np.eye(3), np.eye(3), None)
    F_lib = emp.sensitivity_matrix(lin, T_e, T_a, dT)
    np.testing.assert_allclose(F_lib, F_state[rows][:, cols], rtol=1e-12, atol=1e-14)
    rows_y = np.concatenate([np.arange(2 * i, 2 * i + 2) for i in reversed(range(n_obs))])
    S_lib = emp.observed_noise_covariance(lin, T_e, T_a + dT, C, R, Q)
    np.testing.assert_allclose(S_lib, S_fwd[rows_y][:, rows_y], rtol=1e-12, atol=1e-14)
    # Fisher information of the actions: Fᵀ Σ⁻¹ F (forward action order).
    J_ref = F_fwd.T @ np.linalg.solve(S_fwd, F_fwd)
    J = information_matrix(dsys, jnp.asarray(x0), T_e, T_a, dT, jnp.asarray(C), jnp.asarray(R), jnp.asarray(Q))
    np.testing.assert_allclose(np.asarray(J), J_ref, rtol=1e-9, atol=1e-11 * np.abs(J_ref).max())  # Kalman vs direct solve


# ---------------------------------------------------------------- Jacobians vs finite differences

def central_fd(f, z, h):
    cols = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = h
        cols.append((np.asarray(f(z + e)) - np.asarray(f(z - e))) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_step_jacobians_vs_finite_differences(method):
    dsys = emp.discretize(make_nonlinear_system(seed=2), 0.05, method=method)
    x = np.array([0.3, -1.1, 0.6])
    d, da, dw = 3, 2, 2
    f = jax.jit(lambda z: dsys.step(z[:d], z[d:d + da], z[d + da:], dsys.params))
    J = central_fd(f, np.concatenate([x, np.zeros(da + dw)]), 1e-5)
    xn, A, B, W = emp.step_jacobians(dsys, jnp.asarray(x))
    # Central differences with h = 1e-5: truncation ~h²|f'''| ≈ 1e-10, round-off ~eps/h ≈ 1e-11.
    tol = 1e-8
    np.testing.assert_allclose(np.asarray(A), J[:, :d], atol=tol)
    np.testing.assert_allclose(np.asarray(B), J[:, d:d + da] / np.sqrt(dsys.dt), atol=tol / np.sqrt(dsys.dt))
    np.testing.assert_allclose(np.asarray(W), J[:, d + da:] / np.sqrt(dsys.dt), atol=tol / np.sqrt(dsys.dt))
    np.testing.assert_allclose(np.asarray(xn), np.asarray(f(np.concatenate([x, np.zeros(4)]))), rtol=1e-15)
    # The continuous-time meaning of B̃: (∂step/∂a)/√dt ≈ g(x)·√dt to O(dt^{3/2}).
    g = np.asarray(make_nonlinear_system(seed=2).gain(jnp.asarray(x), dsys.params))
    np.testing.assert_allclose(np.asarray(B) / np.sqrt(dsys.dt), g, atol=0.1)  # O(dt·|∂f|) = 0.05·~2
    # linearize stacks the same Jacobians along the trajectory.
    lin = emp.linearize(dsys, jnp.asarray(x), 3)
    np.testing.assert_allclose(np.asarray(lin.A[0]), J[:, :d], atol=tol)
    x1 = np.asarray(lin.states[1])
    J1 = central_fd(f, np.concatenate([x1, np.zeros(4)]), 1e-5)
    np.testing.assert_allclose(np.asarray(lin.A[1]), J1[:, :d], atol=tol)
    np.testing.assert_allclose(np.asarray(lin.B[1]), J1[:, d:d + da] / np.sqrt(dsys.dt), atol=tol / np.sqrt(dsys.dt))


def test_finite_difference_jacobian_known_function():
    f = lambda z: np.array([np.sin(z[0]) * z[1], z[0] ** 2 + np.exp(z[1]), 3.0 * z[1]])  # noqa: E731
    z = np.array([0.7, 2.5])
    exact = np.array([[np.cos(0.7) * 2.5, np.sin(0.7)], [1.4, np.exp(2.5)], [0.0, 3.0]])
    J = emp.finite_difference_jacobian(f, z, 1e-5)
    # h_j = 1e-5·max(1,|z_j|) → truncation h²|f'''|/6 ≲ 1e-9 relative.
    np.testing.assert_allclose(J, exact, rtol=1e-8, atol=1e-9)


def test_substeps_are_repeated_steps():
    # discretize(..., substeps=k) equals k manual Euler steps of dt/k with the inputs held.
    sys = make_nonlinear_system(seed=3)
    dt, k = 0.1, 4
    d1 = emp.discretize(sys, dt, method="euler", substeps=k)
    x, a, w = jnp.array([0.2, 0.1, -0.5]), jnp.array([0.3, -0.7]), jnp.array([0.1, 0.2])
    y = x
    for _ in range(k):
        y = y + dt / k * sys.vector_field(y, a, w)
    np.testing.assert_allclose(np.asarray(d1.step(x, a, w, d1.params)), np.asarray(y), rtol=1e-14)
    # vector_field is f + g a + h w (h the noise gain, not g).
    v = np.asarray(sys.vector_field(x, a, w))
    ref = np.asarray(sys.drift(x, sys.params) + sys.gain(x, sys.params) @ a + sys.noise_gain(x, sys.params) @ w)
    np.testing.assert_allclose(v, ref, rtol=1e-15)


@pytest.mark.parametrize("measure, with_grad", [(emp.empowerment, True), (emp.kicked_cef, False),
                                              (emp.controlled_lyapunov, False)])
def test_unrolling_does_not_change_results(measure, with_grad, monkeypatch):
    # The suite runs with one step per scan iteration (conftest); the shipped unroll must give
    # the same values (the three fast paths: Gramian, information, response) and gradients, to
    # rounding, on a grid of states with process noise; T_e = 23 leaves a partial iteration.
    from conftest import SHIPPED_UNROLL

    from empowerment import response

    pend = emp.discretize(emp.systems.pendulum(), dt=0.01)
    states = emp.state_grid({0: np.linspace(-3, 3, 4), 1: np.linspace(-2, 2, 3)}, [0.0, 0.0]).reshape(-1, 2)

    def values():
        f = lambda x: measure(pend, x, T_e=23, power=2.0, process_noise=0.3)  # noqa: E731
        grads = np.asarray(jax.vmap(jax.grad(f))(states)) if with_grad else np.zeros(0)
        return np.asarray(jax.vmap(f)(states)), grads

    one = values()
    monkeypatch.setattr(response, "UNROLL_STEPS", SHIPPED_UNROLL)
    jax.clear_caches()
    shipped = values()
    assert SHIPPED_UNROLL > 1
    for a, b in zip(one, shipped):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-14)


def test_only_small_steps_are_unrolled(monkeypatch):
    # The measure's scan unrolls UNROLL_STEPS steps per iteration for a small step (the
    # pendulum's RK4: 105 operations) and none for a large one (ten RK4 sub-steps: 1050), whose
    # unrolled program compiled 10x slower.
    from conftest import SHIPPED_UNROLL

    monkeypatch.setattr(response, "UNROLL_STEPS", SHIPPED_UNROLL)  # the suite runs with 1
    pend = emp.systems.pendulum()
    x = jnp.zeros(2)
    assert response._unroll(emp.discretize(pend, 0.1), x, 40) == SHIPPED_UNROLL == 5
    assert response._unroll(emp.discretize(pend, 0.1, substeps=10), x, 40) == 1
    assert response._unroll(emp.discretize(pend, 0.1), x, 2) == 2  # never more than the steps


@pytest.mark.parametrize("name, method", [("pendulum", "rk4"), ("pendulum", "euler")])
def test_scalar_step_gramians_equal_the_array_path(name, method, monkeypatch):
    # The Gramian recursion takes a small step apart into scalars (`linearize.scalar_step`:
    # one batch array per entry); the array path (`step_jacobians` on (d_x,) arrays) must give
    # the same Gramians, to rounding, with process noise (gradients: test_autodiff_and_batching).
    from empowerment.linearize import scalar_step

    model = emp.discretize(getattr(emp.systems, name)(), dt=0.02, method=method)
    x0 = jnp.linspace(0.3, 0.9, model.state_dim)
    Q = 0.3 * jnp.eye(model.noise_dim)

    def run():
        Ga, Gw = jax.jit(lambda x: response.final_state_gramians(model, x, 12, 8, Q))(x0)
        return np.asarray(Ga), np.asarray(Gw)

    assert scalar_step(model, jnp.float64) is not None
    scalar = run()
    monkeypatch.setattr(response, "_scalar_jacobians", lambda *args: None)
    jax.clear_caches()
    array = run()
    for a, b in zip(scalar, array):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert np.abs(scalar[0]).min() > 0


def test_a_step_with_a_loop_keeps_the_array_path():
    # More than UNROLLED_SUBSTEPS substeps run as a fori_loop, and the double pendulum's RK4
    # step is large: neither is taken apart into scalars.
    from empowerment.linearize import scalar_step

    assert scalar_step(emp.discretize(emp.systems.double_pendulum(), 0.1), jnp.float64) is None
    pend = emp.systems.pendulum()
    assert scalar_step(emp.discretize(pend, 0.1, substeps=20), jnp.float64) is None
    assert scalar_step(emp.discretize(pend, 0.1, "euler", substeps=2), jnp.float64) is not None
