"""The closed-loop stability analysis and the receding-horizon planner, against closed forms.

Truths used here, none computed by the library's own linearization:

* a linear system $\\dot x = Fx + Ga$ with the quadratic score $s(x) = -x^\\top W x$: the
  parabola through three scores of a quadratic in $a$ is that quadratic, so the paper's rule
  is the exact maximizer $a = -(\\Gamma^\\top W\\Gamma)^{-1}\\Gamma^\\top W\\Phi_L x$ of the state
  after the lookahead ($\\Phi_L = e^{FL}$, $\\Gamma = \\int_0^L e^{Fs}ds\\,G$, by `scipy.linalg.expm`);
* for the planner on that system, $\\max_u \\sum_k s(x_k)$ is an unconstrained least-squares
  problem in the plan, solved here by `numpy.linalg.lstsq`;
* central differences of the feedback for its autodiff gain;
* the frictionless pendulum hanging at rest: its open loop has eigenvalues on the unit circle.

Tolerances: the rollouts are RK4 at 0.01 s on a system whose rates are about 1.4/s, so the
step matrices differ from `expm` by about $(1.4 \\cdot 0.01)^5/120 \\approx 5\\cdot10^{-12}$ per
step; 1e-8 relative leaves room for the products over a 0.4-2 s rollout and none for a wrong
sign, a missing factor of the lookahead or a transposed gain.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import empowerment as emp
from empowerment import control, stability
from empowerment._checks import EmpowermentError

F = np.array([[0.0, 1.0], [2.0, -0.3]])  # an inverted linear pendulum with damping
G = np.array([[0.0], [1.0]])
W = np.diag([1.0, 0.2])


def linear_system(bound=50.0):
    return emp.ControlSystem(drift=lambda x, p: jnp.asarray(F) @ x, gain=lambda x, p: jnp.asarray(G),
                             params=(), state_dim=2, action_dim=1, action_bound=bound, name="linear")


def quadratic_score(x):
    return -x @ jnp.asarray(W) @ x


def held(F, G, t):
    """(e^{Ft}, ∫_0^t e^{Fs} ds G) by the block-matrix exponential."""
    n, m = G.shape
    E = scipy.linalg.expm(np.block([[F, G], [np.zeros((m, n + m))]]) * t)
    return E[:n, :n], E[:n, n:]


def test_greedy_feedback_of_a_linear_system_with_quadratic_score_is_the_closed_form():
    ctl = control.Controller().with_settings(lookahead=0.4, lookahead_dt=0.01, decision_dt=0.05, sim_substeps=5)
    r = stability.closed_loop_stability(linear_system(), ctl, at=[0.0, 0.0], score=quadratic_score)
    Phi_L, Gamma = held(F, G, 0.4)
    K = -np.linalg.solve(Gamma.T @ W @ Gamma, Gamma.T @ W @ Phi_L)
    np.testing.assert_allclose(r.gain, K, rtol=1e-8)
    A, B = held(F, G, 0.05)
    expected = np.max(np.abs(np.linalg.eigvals(A + B @ K)))
    assert r.spectral_radius == pytest.approx(expected, rel=1e-8)
    assert r.open_loop_spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(A))), rel=1e-8)
    assert r.open_loop_spectral_radius > 1 > r.spectral_radius  # unstable alone, held by the rule


def test_planner_feedback_of_a_linear_system_is_the_least_squares_plan():
    K_seg, tau = 5, 0.1
    ctl = control.Controller().with_settings(rule="plan", plan_horizon=K_seg * tau, plan_segments=K_seg,
                                             lookahead_dt=0.01)
    assert ctl.decision_dt == pytest.approx(tau) and ctl.plant.sim_substeps == 100  # the plant's 1 ms step kept
    system = linear_system()
    # The plan maximizing Σ_k -|W^½ x_k|²: x_k = Φ^k x + Σ_{j<k} Φ^{k-1-j} Γ u_j, least squares in u.
    Phi, Gamma = held(F, G, tau)
    rows = [np.hstack([np.linalg.matrix_power(Phi, k - 1 - j) @ Gamma if j < k else np.zeros((2, 1))
                       for j in range(K_seg)]) for k in range(1, K_seg + 1)]
    free = [np.linalg.matrix_power(Phi, k) for k in range(1, K_seg + 1)]
    root = np.sqrt(W)
    S, P = np.vstack([root @ r for r in rows]), np.vstack([root @ f for f in free])
    gain_all = -np.linalg.lstsq(S, P, rcond=None)[0]  # u* = gain_all @ x
    x = np.array([0.02, -0.01])
    planner = ctl.rule.planner(system, quadratic_score)
    u = jax.jit(lambda x: planner.solve(x, planner.initial(x), 10)[0])(jnp.asarray(x))
    np.testing.assert_allclose(np.asarray(u)[:, 0], gain_all @ x, rtol=1e-7, atol=1e-12)
    r = stability.closed_loop_stability(system, ctl, at=[0.0, 0.0], score=quadratic_score)
    np.testing.assert_allclose(r.gain, gain_all[:1], rtol=1e-7)
    A, B = held(F, G, tau)
    assert r.spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(A + B @ gain_all[:1]))), rel=1e-7)


def test_planner_respects_the_bound_and_never_lowers_its_objective():
    ctl = control.Controller().with_settings(rule="plan", plan_horizon=0.5, plan_segments=5, sim_substeps=10,
                                             lookahead_dt=0.01)
    system = linear_system(bound=0.5)
    planner = ctl.rule.planner(system, quadratic_score)
    x = jnp.array([0.2, 0.0])  # the unconstrained plan exceeds the bound in its first segments only
    u0 = jnp.zeros((5, 1))
    assert not np.all(np.abs(np.asarray(planner.solve(x, u0, 15)[0])) == 0.5)
    u, value = jax.jit(lambda x: planner.solve(x, u0, 15))(x)
    assert np.all(np.abs(np.asarray(u)) <= 0.5 + 1e-15) and np.any(np.abs(np.asarray(u)) == 0.5)
    assert float(value) >= float(planner.objective(x, u0))
    # Projected stationarity: the free components have zero gradient, the held ones point out.
    g = np.asarray(jax.grad(planner.objective, 1)(x, u))[:, 0]
    at_bound = np.abs(np.asarray(u)[:, 0]) == 0.5
    assert np.all(np.abs(g[~at_bound]) < 1e-8 * np.max(np.abs(g)))
    assert np.all(g[at_bound] * np.sign(np.asarray(u)[at_bound, 0]) > 0)


def test_pendulum_holds_upright_and_hanging_is_open_loop_stable():
    p = emp.systems.pendulum()
    r = stability.closed_loop_stability(p)  # its default controller (the paper's parabola rule)
    assert r.holds and r.spectral_radius < 1 < r.open_loop_spectral_radius
    assert r.residual == 0.0 and np.allclose(r.action, 0.0)
    # Central differences of the feedback itself (the rule through rollout and measure).
    action, _ = stability.feedback(p, control.default_controller(p))
    eps = 1e-5
    fd = np.stack([(np.asarray(action(jnp.array([eps, 0.0]) * (i == 0) + jnp.array([0.0, eps]) * (i == 1)))
                    - np.asarray(action(-(jnp.array([eps, 0.0]) * (i == 0) + jnp.array([0.0, eps]) * (i == 1)))))
                   / (2 * eps) for i in range(2)], axis=-1)
    np.testing.assert_allclose(r.gain, fd, rtol=1e-6)
    hanging = stability.closed_loop_stability(p, at=[np.pi, 0.0])
    # Frictionless: eigenvalues e^{±iω Δt} on the unit circle (RK4 is dissipative at 1e-12 here).
    assert hanging.open_loop_spectral_radius == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(hanging.open_loop_eigenvalues.imag) > 0)


def test_stability_refuses_the_grid_rule_and_a_wrong_state():
    p = emp.systems.pendulum()
    with pytest.raises(EmpowermentError, match="piecewise constant"):
        stability.closed_loop_stability(p, control.default_controller(p, rule="grid"))
    with pytest.raises(EmpowermentError, match="at"):
        stability.closed_loop_stability(p, at=[0.0, 0.0, 0.0])


def test_plan_decision_settings_are_checked():
    with pytest.raises(EmpowermentError, match="decision_dt must equal"):
        control.Controller().with_settings(rule="plan", decision_dt=0.01)
    with pytest.raises(EmpowermentError, match="plan_objective"):
        control.Plan(objective="mean")
    with pytest.raises(EmpowermentError, match="keeps a plan between decisions"):
        control.make_policy(emp.systems.pendulum(), control.Controller().with_settings(rule="plan"))


def test_stability_command_json_and_bad_input(capsys):
    import json

    from empowerment import cli

    assert cli.main(["stability", "pendulum", "--lookahead", "0.1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("spectral_radius", "eigenvalues", "gain", "open_loop_spectral_radius"):
        assert key in out
    assert out["holds"] and out["spectral_radius"] < 1 < out["open_loop_spectral_radius"]
    assert np.shape(out["gain"]) == (1, 2) and np.shape(out["eigenvalues"]) == (2, 2)
    assert cli.main(["stability", "pendulum", "--at", "0,0,0"]) == 2
    assert "--at needs 2 values" in capsys.readouterr().err
    assert cli.main(["stability", "pendulum", "--sweep", "horizon"]) == 2
    assert cli.main(["stability", "pendulum", "--sweep", "nonsense=1,2"]) == 2
    assert "unknown controller setting 'nonsense'" in capsys.readouterr().err


def test_control_command_refuses_a_plan_segment_that_is_not_whole_steps(capsys):
    from empowerment import cli

    # τ = 0.25/2 = 0.125 s is not a whole number of the 0.01 s rollout steps: refused before compiling.
    assert cli.main(["control", "pendulum", "--rule", "plan", "--plan-horizon", "0.25", "--plan-segments", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "plan segment" in err


def test_shipped_settings_file_sweeps_the_stability(capsys):
    import json
    from pathlib import Path

    from empowerment import cli

    cfg = Path(__file__).resolve().parents[1] / "examples" / "settings.toml"
    assert cli.main(["stability", "--config", str(cfg), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["sweep"]
    # Lookahead 0.4 s holds with t_e = 0.5 s and not with t_e = 1 s: the success map of docs/results.md
    # (episodes, bench/robustness.py --map) has 100% and 0% in those two cells.
    assert [(r["horizon"], r["holds"]) for r in rows] == [(0.5, True), (1.0, False)]


@pytest.mark.parametrize("name", ["double-pendulum", "cart-pole"])  # the pendulum's: above
def test_hanging_at_rest_is_open_loop_stable(name):
    # The open loop does not depend on the score, so a cheap one keeps the compile short. The
    # frictionless equations put every open-loop eigenvalue on the unit circle (RK4 at 1 ms
    # is dissipative by about 1e-12 per step here); none may lie outside it.
    system = emp.systems.get(name)
    ctl = control.default_controller(system, rule="parabola", lookahead=0.01)
    r = stability.closed_loop_stability(system, ctl, at=system.task.start, score=lambda x: -x @ x)
    assert r.open_loop_spectral_radius == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(r.open_loop_eigenvalues) <= 1.0 + 1e-9)


# The planner's small settings (a 0.2 s measure, 3 segments) keep the compile short; the same
# controller and length as tests/test_tracking.py's host-loop check, so the run's shared
# compilation cache holds the episode's program for whichever file runs second.
PLAN_EPISODE = dict(rule="plan", horizon=0.2, plan_horizon=0.3, plan_segments=3, lookahead_dt=0.05,
                    plan_iterations=2, plan_start_iterations=3)


def test_planner_episode_applies_the_first_segment_and_warm_starts_from_the_shifted_plan():
    # The compiled episode against the planner's own functions (one jitted program for both
    # decisions): the first action comes from the restarted solve at x0, the second from refining
    # the shifted plan at x1.
    p = emp.systems.pendulum()
    ctl = control.default_controller(p, **PLAN_EPISODE)
    assert ctl.decision_dt == pytest.approx(0.1)
    x0 = jnp.array([0.3, 0.0])
    ep = control.run_episode(p, x0, ctl, duration=0.6)
    planner = ctl.rule.planner(p, ctl.measure.bind(p))

    @jax.jit
    def first_two(x0, x1):
        a0, _, shifted = planner.decide(x0, planner.initial(x0))
        a1, _, _ = planner.decide(x1, shifted)
        return jnp.stack([a0, a1])

    np.testing.assert_allclose(np.asarray(ep.actions[:2]), np.asarray(first_two(x0, ep.states[1])), rtol=1e-9,
                               atol=1e-12)
    assert np.all(np.abs(np.asarray(ep.actions)) <= 1.0)
