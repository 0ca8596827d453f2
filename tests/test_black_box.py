"""Black-box systems: finite differences and given Jacobians against autodiff on the built-in
systems, a tangent space smaller than the state, the host landscape and the host controller.

The truths are independent of the black-box code: `jax.jacfwd` of the built-in step (conftest's
`explicit_linearization`), the library's autodiff measures on the same `DiscreteSystem`, and
`control.make_policy` for the decision rule.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import control
from empowerment.host_control import host_policy

from conftest import explicit_channel, explicit_gains, explicit_linearization

BUILTINS = {  # (system, a state off every equilibrium)
    "pendulum": (emp.systems.pendulum, [2.5, 0.7]),
    "double-pendulum": (emp.systems.double_pendulum, [2.5, 0.4, 0.3, -0.6]),
    "cart-pole": (emp.systems.cart_pole, [0.3, 2.4, -0.5, 0.8]),
}


@pytest.fixture(scope="module", params=sorted(BUILTINS))
def builtin(request):
    make, x0 = BUILTINS[request.param]
    dsys = emp.discretize(make(), dt=0.02)
    return dsys, emp.as_black_box(dsys), np.array(x0)


def explicit_value(dsys, x0, *, T_e, T_a, delta_T, power, obs_noise, process_noise):
    """The measure from conftest's independent pieces: jacfwd Jacobians, explicit big matrices,
    SVD gains (none of the library's linearization or response code)."""
    _, As, Bs, Ws = explicit_linearization(dsys, x0, T_e)
    C = np.asarray(dsys.observation)
    F, Sigma = explicit_channel(As, Bs, Ws, T_e, T_a, delta_T, C, obs_noise * np.eye(C.shape[0]),
                                process_noise * np.eye(dsys.noise_dim) if process_noise else None)
    return float(emp.capacity_from_gains(jnp.asarray(explicit_gains(F, Sigma)), power))


def test_finite_differences_match_autodiff_on_builtins(builtin):
    # The documented error: central differences with h = eps^(1/3) max(1, |z|) ≈ 6e-6 have
    # truncation h^2 |step'''| / 6 and rounding eps |step| / h; the rounding term dominates, an
    # absolute error of about eps |x'| / h ≈ 4e-11 |x'| in every entry of ∂step/∂(x, a).
    dsys, bb, x0 = builtin
    T = 6
    lin = emp.linearize(bb, x0, T)
    xs, As, Bs, _ = explicit_linearization(dsys, x0, T)
    np.testing.assert_allclose(np.asarray(lin.states), xs, rtol=0, atol=1e-13)  # the same step
    scale = max(1.0, np.max(np.abs(xs)))
    root_dt = np.sqrt(dsys.dt)  # compare ∂step/∂a itself, not the power-normalized B̃
    err_A = np.max(np.abs(np.asarray(lin.A) - As)) / scale
    err_B = np.max(np.abs(np.asarray(lin.B) - Bs)) * root_dt / scale
    assert err_A < 1e-9 and err_B < 1e-9, (err_A, err_B)
    np.testing.assert_array_equal(np.asarray(lin.W), np.asarray(lin.B))  # noise enters like the action


@pytest.mark.parametrize("measure", emp.MEASURES)
def test_black_box_measures_match_autodiff_on_builtins(builtin, measure):
    dsys, bb, x0 = builtin
    T_e = 10
    T_a, dT = emp.named_window(measure, T_e)
    kw = dict(T_e=T_e, T_a=T_a, delta_T=dT, power=2.0, obs_noise=0.5, process_noise=0.3)
    truth = explicit_value(dsys, x0, **kw)
    # Jacobians to ~1e-10; the capacity is a smooth function of them.
    assert float(emp.generalized_empowerment(bb, x0, **kw)) == pytest.approx(truth, rel=1e-7)
    assert truth > 1e-3


def _exact_jacobians(dsys):
    """(x, a) -> (x', A, B) by autodiff of the built-in step: a black box with its own derivatives."""
    f = lambda x, a: dsys.step(x, a, jnp.zeros(dsys.noise_dim), dsys.params)  # noqa: E731
    one = jax.jit(lambda x, a: (f(x, a), *jax.jacfwd(f, argnums=(0, 1))(x, a)))
    return lambda x, a: tuple(np.asarray(v) for v in one(jnp.asarray(x), jnp.asarray(a)))


def test_given_jacobians_are_used_and_match_autodiff(builtin):
    dsys, bb, x0 = builtin
    calls = []
    jac = _exact_jacobians(dsys)

    def counted(x, a):
        calls.append(1)
        return jac(x, a)

    exact = emp.BlackBoxSystem(step=bb.step, state_dim=bb.state_dim, action_dim=1, dt=bb.dt, jacobians=counted)
    kw = dict(T_e=8, T_a=8, delta_T=0, power=1.5, obs_noise=1.0, process_noise=0.2)
    assert float(emp.generalized_empowerment(exact, x0, **kw)) == pytest.approx(
        explicit_value(dsys, x0, **kw), rel=1e-11)
    assert len(calls) == 8  # one call per step: no finite differences


# ---------------------------------------------------------------- a tangent space

def _angle_pendulum(dt):
    """The pendulum with its angle stored as (cos θ, sin θ): state 3 numbers, tangent (θ, θ̇)."""
    dsys = emp.discretize(emp.systems.pendulum(), dt=dt)
    jac = _exact_jacobians(dsys)

    def to_angle(x):
        return np.array([np.arctan2(x[1], x[0]), x[2]])

    def from_angle(y):
        return np.array([np.cos(y[0]), np.sin(y[0]), y[1]])

    def step(x, a):
        return from_angle(np.asarray(dsys(jnp.asarray(to_angle(x)), jnp.asarray(a))))

    def jacobians(x, a):
        y, A, B = jac(to_angle(x), a)
        return from_angle(y), A, B

    return dsys, to_angle, from_angle, dict(step=step, state_dim=3, action_dim=1, dt=dt, jacobians=jacobians,
                                            tangent_dim=2)


def test_tangent_space_smaller_than_the_state():
    dsys, _, from_angle, kw = _angle_pendulum(0.05)
    bb = emp.BlackBoxSystem(**kw, observation=(0,))  # indices count tangent components: θ
    y0 = np.array([2.0, 0.4])
    x0 = from_angle(y0)
    lin = emp.linearize(bb, x0, 5)
    assert lin.states.shape == (6, 3) and lin.A.shape == (5, 2, 2) and lin.B.shape == (5, 2, 1)
    for m in emp.MEASURES:
        T_a, dT = emp.named_window(m, 10)
        w = dict(T_e=10, T_a=T_a, delta_T=dT, power=3.0, process_noise=0.5)
        truth = explicit_value(dsys.replace(observation=(0,)), y0, obs_noise=1.0, **w)
        assert float(emp.generalized_empowerment(bb, x0, **w)) == pytest.approx(truth, rel=1e-10)
        dense = float(emp.generalized_empowerment(bb, x0, **w, method="dense"))
        assert dense == pytest.approx(truth, rel=1e-8)


def test_tangent_space_errors():
    _, _, from_angle, kw = _angle_pendulum(0.05)
    with pytest.raises(emp.EmpowermentError, match=r"shape \(d_y, 2\).*tangent space of size 2"):
        emp.BlackBoxSystem(**kw, observation=np.ones((1, 3)))
    with pytest.raises(emp.EmpowermentError, match="jacobians"):
        emp.BlackBoxSystem(**{**kw, "jacobians": None})
    bad = emp.BlackBoxSystem(**{**kw, "jacobians": lambda x, a: (x, np.eye(3), np.ones((3, 1)))})
    with pytest.raises(emp.EmpowermentError, match=r"A of shape \(2, 2\)"):
        emp.empowerment(bad, from_angle([1.0, 0.0]), T_e=3)
    bb = emp.BlackBoxSystem(**kw)
    with pytest.raises(emp.EmpowermentError, match=r"shape \(3,\)"):
        emp.empowerment(bb, np.zeros(2), T_e=3)  # the state is in the simulator's 3 coordinates


def test_black_box_refuses_tracing():
    bb = emp.as_black_box(emp.discretize(emp.systems.pendulum(), dt=0.05))
    with pytest.raises(emp.EmpowermentError, match="host"):
        jax.jit(lambda x: emp.empowerment(bb, x, T_e=3))(jnp.zeros(2))


# ---------------------------------------------------------------- landscape on the host

def test_host_landscape_matches_the_compiled_one():
    dsys = emp.discretize(emp.systems.pendulum(), dt=0.05)
    bb = emp.as_black_box(dsys)
    grid = emp.state_grid({0: np.linspace(-3, 3, 4), 1: np.linspace(-2, 2, 3)}, [0.0, 0.0])
    compiled = emp.landscape(lambda x: emp.empowerment(dsys, x, T_e=10, power=2.0), grid)
    seen = []
    host = emp.landscape(lambda x: emp.empowerment(bb, x, T_e=10, power=2.0), grid, host=True,
                         progress=lambda d, t: seen.append((d, t)))
    assert host.shape == (4, 3)
    np.testing.assert_allclose(host, compiled, rtol=1e-7)
    assert seen[-1] == (12, 12) and len(seen) == 12


def test_run_landscape_on_a_black_box(tmp_path):
    pytest.importorskip("xarray")
    pytest.importorskip("matplotlib")
    from empowerment.experiments import landscape_files

    dsys = emp.discretize(emp.systems.pendulum(), dt=0.1)
    bb = emp.as_black_box(dsys)
    spec = emp.MeasureSpec(horizon=0.5, power=40.0, process_noise=1.0)
    ref = landscape_files.compute_landscape(dsys, spec, grid=(3, 4))["empowerment"].values
    r = landscape_files.run_landscape(bb, tmp_path / "bb", spec, progress=False, grid=(3, 4))
    assert r["grid"] == [3, 4] and all(f.endswith((".nc", ".png", ".pdf", ".zarr")) for f in r["files"])
    assert r["max"] == pytest.approx(float(ref.max()), rel=1e-7)
    with pytest.raises(emp.EmpowermentError, match="must equal the black box's own step"):
        landscape_files.compute_landscape(bb, spec.replace(dt=0.01), grid=(2, 2))
    with pytest.raises(emp.EmpowermentError, match="trajectory"):
        landscape_files.run_landscape(bb, tmp_path / "t", spec, trajectory_s=1.0, progress=False, grid=(3, 4))


# ---------------------------------------------------------------- the host controller

@pytest.mark.parametrize("rule", ["parabola", "grid"])
def test_host_policy_matches_make_policy(rule):
    # With lookahead_dt = dt the JAX rule's rollout is the measure model's own step, so the
    # black box of that model must choose the same action (to the finite-difference error).
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend, lookahead_dt=0.1, rule=rule,
                                     **({"n_candidates": 3} if rule == "grid" else {}))
    bb = emp.as_black_box(emp.discretize(pend, dt=ctl.measure.dt))
    jax_policy = jax.jit(control.make_policy(pend, ctl))
    policy = host_policy(bb, ctl)
    key = jax.random.PRNGKey(0)
    for x in ([np.pi, 0.0], [2.0, 1.5], [0.3, -2.0], [-1.0, 4.0]):
        a_ref, s_ref = jax_policy(jnp.asarray(x), key)
        a, s = policy(np.array(x), key)
        assert a.shape == (1,)
        assert s == pytest.approx(float(s_ref), rel=1e-7)
        np.testing.assert_allclose(a, np.asarray(a_ref), atol=1e-5)


def test_host_policy_errors():
    bb = emp.as_black_box(emp.discretize(emp.systems.pendulum(), dt=0.1))
    ctl = control.Controller()
    with pytest.raises(emp.EmpowermentError, match="differentiable"):
        host_policy(bb, ctl.with_settings(rule="gradient"))
    with pytest.raises(emp.EmpowermentError, match="must equal the black box's own step"):
        host_policy(bb, ctl.with_settings(dt=0.05))
    with pytest.raises(emp.EmpowermentError, match="lookahead"):
        host_policy(bb, ctl.with_settings(lookahead=0.15, lookahead_dt=0.05))
    with pytest.raises(emp.EmpowermentError, match="BlackBoxSystem"):
        host_policy(emp.systems.pendulum(), ctl)
