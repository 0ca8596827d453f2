"""The whole-trajectory maximizer (`empowerment.trajectory`): closed form, derivatives, feasibility
at the answer, no reward.

Independent truths:
- a linear system with a concave quadratic stand-in for the measure is an LQ problem: with no
  active bound its maximizer solves one linear system, built here from the RK4 polynomial of the
  system matrix (not from the library's integrator);
- with active bounds the answer must satisfy the box KKT conditions of the reduced (single
  shooting) problem, built from the same closed-form matrices;
- the objective's gradient and the constraint Jacobian IPOPT receives (through CasADi) equal
  central differences of the values;
- the objective does not read the system's task: changing its goal changes nothing.
"""

import sys

import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import trajectory
from empowerment._checks import EmpowermentError

A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 0.5], [0.2, 0.0, -0.4]])
B = np.array([[0.0, 0.0], [1.0, 0.3], [0.0, 1.0]])
W = np.diag([1.0, 0.5, 2.0]) + 0.1
C_PREF = np.array([0.4, -0.2, 0.3])
TAU, SUB, N = 0.2, 2, 12


@pytest.fixture(scope="module")
def casadi():
    return pytest.importorskip("casadi")


def linear_system(bound):
    return emp.ControlSystem(drift=lambda x, p: p["A"] @ x, gain=lambda x, p: p["B"],
                             params={"A": jnp.asarray(A), "B": jnp.asarray(B)}, state_dim=3, action_dim=2,
                             action_bound=bound, name="linear")


def quadratic(x):
    d = x - jnp.asarray(C_PREF)
    return -0.5 * d @ jnp.asarray(W) @ d


def lq_matrices():
    """x_k = S_k x0 + T_k u for RK4 with SUB sub-steps: per sub-step x+ = R(hA)x + h S(hA)B a."""
    h = TAU / SUB
    M = h * A
    I = np.eye(3)
    R = I + M + M @ M / 2 + M @ M @ M / 6 + M @ M @ M @ M / 24
    S = I + M / 2 + M @ M / 6 + M @ M @ M / 24
    F, G = I, np.zeros((3, 2))
    for _ in range(SUB):
        F, G = R @ F, R @ G + h * S @ B
    Sx = np.zeros((N * 3, 3))
    T = np.zeros((N * 3, N * 2))
    P = np.eye(3)
    for k in range(N):
        P = F @ P
        Sx[3 * k:3 * k + 3] = P
        for j in range(k + 1):
            T[3 * k:3 * k + 3, 2 * j:2 * j + 2] = np.linalg.matrix_power(F, k - j) @ G
    return Sx, T


X0 = np.array([0.1, 0.0, -0.2])


def test_linear_quadratic_optimum_is_the_closed_form(casadi):
    Sx, T = lq_matrices()
    Wb = np.kron(np.eye(N), W)
    r = Sx @ X0 - np.tile(C_PREF, N)
    u = -np.linalg.solve(T.T @ Wb @ T, T.T @ Wb @ r)
    assert np.max(np.abs(u)) < 5.0  # no active bound with b = 5
    X = Sx @ X0 + T @ u
    J = -0.5 * (X - np.tile(C_PREF, N)) @ Wb @ (X - np.tile(C_PREF, N))
    res = trajectory.maximize(linear_system(5.0), quadratic, X0, segments=N, segment_s=TAU, substeps=SUB,
                              max_iter=300, tol=1e-12)
    assert res.success, res.status
    np.testing.assert_allclose(res.actions.reshape(-1), u, atol=1e-5)
    np.testing.assert_allclose(res.states[1:].reshape(-1), X, atol=1e-6)
    np.testing.assert_allclose(res.objective, J, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.times, np.arange(N + 1) * TAU)
    assert res.states.shape == (N + 1, 3) and res.actions.shape == (N, 2) and res.scores.shape == (N,)
    np.testing.assert_allclose(np.sum(res.scores), res.objective, rtol=1e-12)
    assert res.iterations > 0 and res.history[-1] == pytest.approx(res.objective, rel=1e-8)


def test_active_bounds_hold_and_satisfy_the_box_kkt_conditions(casadi):
    b = 0.3
    Sx, T = lq_matrices()
    Wb = np.kron(np.eye(N), W)
    far = np.array([3.0, -1.0, 2.0])  # far from reach within the bound: the bound is active

    def score(x):
        return -0.5 * (x - jnp.asarray(far)) @ jnp.asarray(W) @ (x - jnp.asarray(far))

    res = trajectory.maximize(linear_system(b), score, X0, segments=N, segment_s=TAU, substeps=SUB,
                              max_iter=500, tol=1e-10)
    u = res.actions.reshape(-1)
    assert np.all(np.abs(u) <= b * (1 + 1e-7))
    active = np.abs(np.abs(u) - b) < 1e-5
    assert active.sum() >= 3  # the test means something
    # continuity to the solver's tolerance, and the states are the single-shooting rollout
    assert res.constraint_violation < 1e-8
    np.testing.assert_allclose(res.states, trajectory.rollout(linear_system(b), X0, res.actions, segment_s=TAU,
                                                              substeps=SUB), atol=1e-8)
    # reduced gradient dJ/du of the closed form: zero where free, pointing out where held
    X = Sx @ X0 + T @ u
    g = -T.T @ Wb @ (X - np.tile(far, N))
    scale = np.max(np.abs(g))
    assert np.all(np.abs(g[~active]) < 1e-5 * scale)
    assert np.all(g[active] * np.sign(u[active]) > 0)


#: A cheap smooth nonlinear stand-in for the measure (the measure's own derivatives are tested
#: with the measures; here the multiple-shooting plumbing is).
def toy_score(x):
    return jnp.sin(x[0]) * jnp.cos(x[1]) - 0.1 * x[2] ** 2 - 0.05 * x[3] ** 2 + 0.3 * jnp.sin(x[0] + x[1])


def random_point(problem, seed=0):
    rng = np.random.default_rng(seed)
    N, dx = problem.segments, problem.state_dim
    states = np.array([np.pi, 0.0, 0.0, 0.0]) + 0.4 * rng.standard_normal((N, dx))
    actions = rng.uniform(-0.9, 0.9, (N, problem.action_dim))
    return problem.pack(states, actions), np.array([np.pi - 0.1, 0.2, 0.3, -0.1])


@pytest.fixture(scope="module")
def dp_problem():
    """The double pendulum with no task at all: the maximizer never needs one."""
    dp = emp.systems.double_pendulum().replace(task=None)
    return dp, trajectory.build(dp, toy_score, segments=3, segment_s=0.1, substeps=2)


def test_gradient_and_sparse_jacobian_match_central_differences(casadi, dp_problem):
    _, problem = dp_problem
    z, x0 = random_point(problem)
    h = 1e-6
    E = np.eye(problem.n)
    fd_grad = np.array([(problem.objective(z + h * e) - problem.objective(z - h * e)) / (2 * h) for e in E])
    fd_jac = np.stack([(problem.constraints(z + h * e, x0) - problem.constraints(z - h * e, x0)) / (2 * h)
                       for e in E], axis=1)
    np.testing.assert_allclose(problem.gradient(z), fd_grad, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(problem.jacobian(z, x0), fd_jac, rtol=1e-6, atol=1e-8)
    # exactly what IPOPT receives: the CasADi callbacks and their sparse Jacobians
    fns = problem.nlp_functions(x0)
    np.testing.assert_allclose(np.asarray(fns["grad_f"](z)).ravel(), fd_grad, rtol=1e-6, atol=1e-8)
    jac = fns["jac_g"](z)
    np.testing.assert_allclose(np.asarray(jac), fd_jac, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(float(fns["f"](z)), problem.objective(z), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(fns["g"](z)).ravel(), problem.constraints(z, x0), rtol=1e-14)
    # the sparsity IPOPT gets is block-banded (4x4 + 4x1 + the diagonal of -I per segment), not dense
    dx, da, Nn = 4, 1, problem.segments
    assert jac.nnz() == (Nn - 1) * dx * dx + Nn * dx * da + Nn * dx


def test_nonlinear_answer_keeps_the_bound_and_continuity(casadi, dp_problem):
    dp, problem = dp_problem
    x0 = np.array([np.pi - 0.2, 0.1, 0.0, 0.0])
    warm = np.full((problem.segments, 1), 0.5)
    res = problem.solve(x0, warm_actions=warm, max_iter=100, tol=1e-9)
    assert res.success, res.status
    assert np.all(np.abs(res.actions) <= 1.0 * (1 + 1e-7))
    assert np.any(np.abs(res.actions) > 0.999)  # the bound is active somewhere
    assert res.constraint_violation < 1e-8
    np.testing.assert_allclose(res.states, trajectory.rollout(dp, x0, res.actions, segment_s=0.1, substeps=2),
                               atol=1e-8)
    np.testing.assert_allclose(res.states[0], x0)
    J0 = -problem.objective(problem.pack(trajectory.rollout(dp, x0, warm, segment_s=0.1, substeps=2)[1:], warm))
    assert res.objective > J0  # it improved on its (feasible) warm start
    # a re-solve from the answer is at a stationary point: it stays
    again = problem.solve(x0, warm_states=res.states, warm_actions=res.actions, max_iter=100, tol=1e-9)
    np.testing.assert_allclose(again.actions, res.actions, atol=1e-5)


def test_objective_does_not_read_the_task_goal():
    """The measure bound to the double pendulum, and to a copy whose task's goal (and start) moved:
    the NLP's objective is the same number (the constraints are the dynamics alone, and the
    other tests run on a double pendulum with no task at all)."""
    dp = emp.systems.double_pendulum()
    moved = dp.replace(task=dp.task.replace(goal=(np.pi, 0.0, 0.0, 0.0), start=(0.0, 0.0, 0.0, 0.0)))
    spec = emp.MeasureSpec("empowerment", horizon=0.1, dt=0.1, power=40.0, process_noise=0.1)
    one, other = (trajectory.build(s, spec.bind(s), segments=3, segment_s=0.1, substeps=2) for s in (dp, moved))
    for seed in range(2):
        z, _ = random_point(one, seed)
        assert other.objective(z) == one.objective(z)


def test_warm_start_and_argument_errors(dp_problem):
    dp, problem = dp_problem
    hanging = np.array([np.pi, 0.0, 0.0, 0.0])
    with pytest.raises(EmpowermentError, match="warm_actions"):
        problem.solve(hanging, warm_actions=np.zeros((5, 1)))
    with pytest.raises(EmpowermentError, match="warm_states"):
        problem.solve(hanging, warm_states=np.zeros((7, 4)))
    with pytest.raises(EmpowermentError, match="x0"):
        problem.solve([0.0, 1.0])
    with pytest.raises(EmpowermentError, match="segments"):
        trajectory.build(dp, quadratic, segments=0, segment_s=0.1)
    with pytest.raises(EmpowermentError, match="bound"):
        trajectory.build(dp.replace(action_bound=None), quadratic, segments=2, segment_s=0.1)
    with pytest.raises(EmpowermentError, match="weights"):
        trajectory.build(dp, quadratic, segments=2, segment_s=0.1, weights=[1.0])
    with pytest.raises(EmpowermentError, match="ControlSystem"):
        trajectory.build(emp.discretize(dp, dt=0.1), quadratic, segments=2, segment_s=0.1)


def test_missing_casadi_names_the_extra(dp_problem, monkeypatch):
    _, problem = dp_problem
    fresh = trajectory.build(problem.system, toy_score, segments=3, segment_s=0.1, substeps=2)
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(EmpowermentError, match=r"pip install empowerment\[plan\]"):
        fresh.solve(np.array([np.pi, 0.0, 0.0, 0.0]), max_iter=1)


def test_minimum_effort_reference_reaches_its_end_state(casadi):
    """The reward-based reference (not the library's method): min ∫|a|² with x_N fixed; LQ closed
    form: the least-norm u with T_N u = x* - S_N x0."""
    Sx, T = lq_matrices()
    end = np.array([0.2, 0.0, 0.1])
    TN, SN = T[-3:], Sx[-3:]
    u = TN.T @ np.linalg.solve(TN @ TN.T, end - SN @ X0)
    res = trajectory.minimum_effort(linear_system(5.0), X0, end, segments=N, segment_s=TAU, substeps=SUB,
                                    max_iter=300, tol=1e-12)
    np.testing.assert_allclose(res.states[-1], end, atol=1e-8)
    np.testing.assert_allclose(res.actions.reshape(-1), u, atol=1e-5)
    np.testing.assert_allclose(res.objective, TAU * u @ u, rtol=1e-6)
