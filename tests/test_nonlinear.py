"""The nonlinear channel check (`empowerment.nonlinear`) against independent truths.

On a linear system the nonlinear channel *is* the linear one, so the nested Monte Carlo
estimate of I(A; Y) with the water-filling Gaussian input must equal the capacity, computed
here in closed form (scalar) or from explicit matrix powers, `scipy.linalg.svdvals` and a
bisection water-filling (vector). The error bar must cover it at the rate a t interval
promises, and a wrong noise factor or information unit must fall outside it.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
from scipy import stats

import empowerment as emp
from empowerment import nonlinear
from empowerment.cli import main


def linear_system(A, B, dt):
    A, B = np.asarray(A, float), np.asarray(B, float)
    return emp.discretize(emp.ControlSystem(drift=lambda x, p: p["A"] @ x, gain=lambda x, p: p["B"],
                                            params={"A": jnp.asarray(A), "B": jnp.asarray(B)},
                                            state_dim=A.shape[0], action_dim=B.shape[1]), dt, method="euler")


def bisection_capacity(gains, P):
    """½ Σ ln(1 + g σ) with σ = (ν − 1/g)^+ and Σσ = P, ν by bisection (own reference)."""
    g = np.asarray(gains)[np.asarray(gains) > 1e-300]
    lo, hi = 0.0, P + (1.0 / g).max()
    for _ in range(200):
        nu = 0.5 * (lo + hi)
        lo, hi = (lo, nu) if np.sum(np.maximum(nu - 1.0 / g, 0.0)) > P else (nu, hi)
    return 0.5 * np.sum(np.log1p(g * np.maximum(nu - 1.0 / g, 0.0)))


def empowerment_truth(A, B, dt, T, P, sigma2):
    """Capacity of x_T = Σ_k Φ^{T−1−k} B_d a_k with Φ = I + AΔt, B_d = BΔt, ã_k = a_k√Δt, noise σ²I."""
    Phi, Bd = np.eye(len(A)) + np.asarray(A) * dt, np.asarray(B) * dt
    F = np.hstack([np.linalg.matrix_power(Phi, T - 1 - k) @ Bd / np.sqrt(dt) for k in range(T)])
    return bisection_capacity(sla.svdvals(F) ** 2 / sigma2, P)


def scalar_lyapunov_truth(lam, b, dt, T, P, sigma2):
    """C^{T,1,T−1} of ẋ = λx + b a (Euler): x_T = (1+λΔt)^{T−1} b√Δt ã_0, one gain."""
    gain = (1 + lam * dt) ** (2 * (T - 1)) * b**2 * dt / sigma2
    return 0.5 * np.log1p(gain * P)


A2 = [[0.0, 1.0], [-2.0, -0.3]]
B2 = [[0.0], [1.0]]


def estimates_over_seeds(model, spec, seeds, per_batch, batches, noise_paths=1):
    T_e, T_a, delta_T = spec.window(model.dt)
    R, Q = nonlinear._noises(model, spec)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds))
    run = jax.jit(jax.vmap(lambda k: nonlinear.channel_estimate(
        model, jnp.zeros(model.state_dim), k, T_e=T_e, T_a=T_a, delta_T=delta_T, power=spec.power, R=R, Q=Q,
        per_batch=per_batch, batches=batches, noise_paths=noise_paths)))
    linear, upper, lower = (np.asarray(v) for v in run(keys))
    return linear, upper.mean(1), upper.std(1, ddof=1) / np.sqrt(batches), lower.mean(1)


def test_linear_system_estimate_equals_the_capacity_within_its_error_bar():
    dt, T, P, s2 = 0.05, 10, 3.0, 0.5
    truth = empowerment_truth(A2, B2, dt, T, P, s2)
    model = linear_system(A2, B2, dt)
    spec = emp.MeasureSpec(horizon=T * dt, dt=dt, integrator="euler", power=P, obs_noise=s2)
    check = emp.nonlinear_channel(model, [0.0, 0.0], spec, samples=8192, batches=8, seed=3)
    assert check.linear == pytest.approx(truth, rel=1e-10)  # the autodiff channel is the closed form
    t = stats.t.ppf(0.995, check.batches - 1)
    assert abs(check.nonlinear - truth) < t * check.stderr + (check.nonlinear - check.lower)
    assert check.lower <= check.nonlinear  # the contrastive estimate sits below
    assert abs(check.relative_gap) < 0.05 and check.samples == 8192 and check.noise_paths == 1


def test_error_bar_covers_the_truth_at_the_stated_rate_over_seeds():
    # 60 seeds × 8 batches of 256: a 95 % t interval (t_{0.975,7} = 2.36 standard errors) must
    # cover the closed form in about 95 % of seeds. Binomial(60, 0.95) is below 52 with
    # probability 0.3 %, so ≥ 52 is a test that a correct estimator fails rarely, while a
    # stderr too small by 2× covers ~70 % and fails. The spread of the estimates over seeds
    # must also match the mean standard error (ratio 0.7-1.4, the sampling error of 60 seeds),
    # so an inflated stderr fails too. C = 0.537 nats: the bias bound (upper − lower, ~0.007) is
    # below half a standard error (~0.018), so it does not shift the coverage.
    lam, b, dt, T, P, s2 = 0.8, 1.5, 0.02, 25, 40.0, 2.0
    truth = scalar_lyapunov_truth(lam, b, dt, T, P, s2)
    model = linear_system([[lam]], [[b]], dt)
    spec = emp.MeasureSpec("controlled-lyapunov", horizon=T * dt, dt=dt, integrator="euler", power=P, obs_noise=s2)
    linear, est, se, lower = estimates_over_seeds(model, spec, np.arange(60), per_batch=256, batches=8)
    np.testing.assert_allclose(linear, truth, rtol=1e-12)
    t = stats.t.ppf(0.975, 7)
    covered = np.abs(est - truth) <= t * se
    assert covered.sum() >= 52, (covered.sum(), truth, est.mean())
    assert 0.7 < est.std(ddof=1) / se.mean() < 1.4
    assert np.mean(est - lower) < 0.5 * se.mean()


def test_a_wrong_noise_factor_or_unit_falls_outside_the_error_bar():
    # σ² = 4: reading it as σ (variance 2) or giving bits for nats moves the truth by far more
    # than 6 standard errors of an 8192-sample estimate.
    dt, T, P, s2 = 0.05, 10, 4.0, 4.0
    model = linear_system(A2, B2, dt)
    spec = emp.MeasureSpec(horizon=T * dt, dt=dt, integrator="euler", power=P, obs_noise=s2)
    check = emp.nonlinear_channel(model, [0.0, 0.0], spec, samples=8192, seed=1)
    right, sigma_for_variance = (empowerment_truth(A2, B2, dt, T, P, v) for v in (s2, np.sqrt(s2)))
    bits = emp.nonlinear_channel(model, [0.0, 0.0], spec.replace(units="bits"), samples=8192, seed=1)
    assert abs(check.nonlinear - right) < 4 * check.stderr
    assert abs(check.nonlinear - sigma_for_variance) > 6 * check.stderr
    assert abs(check.nonlinear - right / np.log(2)) > 6 * check.stderr  # bits reported as nats
    assert bits.nonlinear == pytest.approx(check.nonlinear / np.log(2), rel=1e-12)
    assert abs(bits.nonlinear - right / np.log(2)) < 4 * bits.stderr


def test_process_noise_is_averaged_over_paths():
    # Scalar, with process noise of intensity q entering through b (h = g): the linear channel's
    # noise at x_T is σ² + q b² Δt Σ_k a^{2k}; the estimate, with p(y | a) averaged over 64
    # noise paths, must match the closed form (the log of a 64-path average is biased low by
    # about Var/(2K); here under one standard error).
    lam, b, dt, T, P, s2, q = -0.4, 1.0, 0.02, 25, 2.0, 0.5, 5.0
    a = 1 + lam * dt
    noise = s2 + q * b**2 * dt * sum(a ** (2 * k) for k in range(T))
    truth = 0.5 * np.log1p(a ** (2 * (T - 1)) * b**2 * dt * P / noise)
    model = linear_system([[lam]], [[b]], dt)
    spec = emp.MeasureSpec("controlled-lyapunov", horizon=T * dt, dt=dt, integrator="euler", power=P,
                           obs_noise=s2, process_noise=q)
    check = emp.nonlinear_channel(model, [0.0], spec, samples=2048, batches=8, noise_paths=64, seed=2)
    assert check.linear == pytest.approx(truth, rel=1e-10)
    assert check.noise_paths == 64
    assert abs(check.nonlinear - truth) < 3.5 * check.stderr


@pytest.mark.parametrize("name,measure,obs,q", [
    ("pendulum", "empowerment", None, 0.0),
    ("pendulum", "kicked-cef", None, 0.3),
    ("cart-pole", "controlled-lyapunov", (2, 3), 0.0),
    ("double-pendulum", "empowerment", None, 0.2),
])
def test_linear_value_is_the_library_measure(name, measure, obs, q):
    # The check's channel is the Jacobian of the nonlinear rollout in the actions (autodiff),
    # an independent construction of the linear response the library computes by its own
    # recursions: the two capacities must agree to rounding.
    system = emp.systems.get(name)
    # 10 steps of 0.02 s (0.3 s before): a multi-step window is all the claim needs, and the
    # check's rollout Jacobian grows with the steps (the double pendulum's was 20 s of compiling).
    spec = emp.MeasureSpec(measure, horizon=0.2, dt=0.02, power=2.0, process_noise=q, observation=obs)
    x = np.linspace(0.3, 0.9, system.state_dim)
    check = emp.nonlinear_channel(system, x, spec, samples=64, batches=2, seed=0)
    assert check.linear == pytest.approx(float(spec.bind(system)(x)), rel=1e-9)


def test_weak_control_gap_is_small_and_grows_with_power():
    # The paper's weak-control regime: at upright the nonlinear channel carries what the linear
    # response says at small P and less at large P (the pendulum's sin bends the response).
    pend = emp.systems.pendulum()
    gaps = []
    for P in (0.1, 100.0):
        spec = emp.MeasureSpec(horizon=0.5, dt=0.01, integrator="euler", power=P)
        c = emp.nonlinear_channel(pend, [0.0, 0.0], spec, samples=4096, seed=0)
        gaps.append((c.relative_gap, c.stderr / c.linear))
    (small, se_small), (large, se_large) = gaps
    assert abs(small) < 4 * se_small + 0.02
    assert large < -0.05 and large + 4 * se_large < 0


def test_bad_input_is_refused_by_name():
    pend = emp.systems.pendulum()
    spec = emp.MeasureSpec(dt=0.01)
    with pytest.raises(emp.EmpowermentError, match="power must be > 0"):
        emp.nonlinear_channel(pend, [0.0, 0.0], spec.replace(power=0.0))
    with pytest.raises(emp.EmpowermentError, match="samples must be at least 2 per batch"):
        emp.nonlinear_channel(pend, [0.0, 0.0], spec, samples=6, batches=4)
    for seed in (-1, 2**32, 1.5, True):
        with pytest.raises(emp.EmpowermentError, match="seed must be an integer"):
            emp.nonlinear_channel(pend, [0.0, 0.0], spec, seed=seed)
    with pytest.raises(emp.EmpowermentError, match="state"):
        emp.nonlinear_channel(pend, [0.0, 0.0, 0.0], spec)
    box = emp.as_black_box(emp.discretize(pend, 0.01))
    with pytest.raises(emp.EmpowermentError, match="needs a JAX model"):
        emp.nonlinear_channel(box, [0.0, 0.0], spec)


def test_cli_validate_json_and_bad_input(capsys):
    assert main(["validate", "pendulum", "--state", "0,0", "--power", "1", "--horizon", "0.5", "--dt", "0.01",
                 "--integrator", "euler", "--obs-noise", "1", "--process-noise", "0", "--samples", "512",
                 "--seed", "4", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert {"linear", "nonlinear", "stderr", "relative_gap", "samples", "wall_s", "lower", "settings"} <= set(r)
    assert r["samples"] == 512 and r["settings"]["integrator"] == "euler" and r["seed"] == 4
    spec = emp.MeasureSpec(horizon=0.5, dt=0.01, integrator="euler", power=1.0)
    assert r["linear"] == pytest.approx(float(spec.bind(emp.systems.pendulum())(np.zeros(2))), rel=1e-9)
    for argv, needle in [(["--samples", "0"], "--samples"), (["--seed", "99999999999999999999"], "seed"),
                         (["--power", "0"], "power"), (["--batches", "1"], "batches")]:
        assert main(["validate", "pendulum", "--state", "0,0", "--dt", "0.01", *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1


def test_validation_figure_and_report(tmp_path):
    # The reproduce figure's pieces on a small computation: the plot renders, the report's
    # regime numbers come from the sweep (upright's gap grows with P), the table has every row.
    from empowerment import outputs
    from empowerment.experiments import validation
    from empowerment.experiments._shared import save

    data = validation.compute(n_powers=2, samples=256, grid=3, gap_samples=16)
    files = save(validation.plot, data, tmp_path, "validation")
    assert all(f.stat().st_size > 0 for f in files)
    r = validation.report(data)
    assert r["report"].count("| upright |") == 2 and "validation.png" in r["report"]
    regime = r["numbers"]["regime"]
    assert set(regime) >= {"upright_holds_up_to_power", "share_within_at_power_100"}
    assert 0.0 <= regime["share_within_at_power_10"] <= 1.0
    assert outputs.write_json(tmp_path / "n.json", r["numbers"]).exists()
