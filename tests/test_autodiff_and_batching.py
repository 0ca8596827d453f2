"""Gradients (state and parameters) against finite differences; batching against a loop."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp

MEASURES = [emp.empowerment, emp.kicked_cef, emp.controlled_lyapunov]


def central_diff(f, x, h):
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("measure", MEASURES)
@pytest.mark.parametrize("process_noise", [0.0, 0.3])
def test_gradient_wrt_state_matches_finite_differences(measure, process_noise):
    pend = emp.discretize(emp.systems.pendulum(), dt=0.01)
    f = lambda x: float(measure(pend, jnp.asarray(x), T_e=40, power=2.0, process_noise=process_noise))
    x0 = np.array([0.7, -0.4])
    g = jax.grad(lambda x: measure(pend, x, T_e=40, power=2.0, process_noise=process_noise))(jnp.asarray(x0))
    # Central differences with h = 1e-5 are accurate to ~h² · f''' + eps/h ≈ 1e-10 here.
    np.testing.assert_allclose(np.asarray(g), central_diff(f, x0, 1e-5), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("measure", MEASURES)
def test_gradient_wrt_parameters_matches_finite_differences(measure):
    base = emp.discretize(emp.systems.pendulum(), dt=0.01)  # one step function: one compiled program

    def value(g_acc, length):
        return measure(base.replace(params=base.params._replace(g=g_acc, l=length)), jnp.array([0.3, 0.2]),
                       T_e=40, power=1.0)

    grad = jax.grad(value, argnums=(0, 1))(9.81, 1.0)
    fd_g = (float(value(9.81 + 1e-5, 1.0)) - float(value(9.81 - 1e-5, 1.0))) / 2e-5
    fd_l = (float(value(9.81, 1.0 + 1e-6)) - float(value(9.81, 1.0 - 1e-6))) / 2e-6
    np.testing.assert_allclose([float(grad[0]), float(grad[1])], [fd_g, fd_l], rtol=1e-6)


def test_gradient_through_a_whole_system_pytree():
    pend = emp.discretize(emp.systems.pendulum(), dt=0.01)
    value = lambda s: emp.empowerment(s, jnp.array([0.3, 0.0]), T_e=30)
    grads = jax.grad(value)(pend)
    assert isinstance(grads, emp.DiscreteSystem)
    # The pytree gradient's g-component against central differences of the system with g moved
    # (step 1e-4 m/s²: truncation ~1e-8, rounding ~1e-12 relative).
    def at_g(g):
        return float(value(pend.replace(params=pend.params._replace(g=g))))
    g0, h = float(pend.params.g), 1e-4
    np.testing.assert_allclose(float(grads.params.g), (at_g(g0 + h) - at_g(g0 - h)) / (2 * h), rtol=1e-6)


def test_gradient_finite_with_degenerate_gains():
    # Controlled Lyapunov on a 2-D system with one action has a rank-1 channel: one zero gain.
    # The double-pendulum-like case of several zero gains is checked with a 3-D linear system.
    lin3 = emp.discretize(emp.ControlSystem(drift=lambda x, p: p @ x, gain=lambda x, p: jnp.array([[0.0], [0.0], [1.0]]),
                                            params=jnp.array([[0, 1.0, 0], [0, 0, 1.0], [-1.0, -2, -1]]),
                                            state_dim=3, action_dim=1), dt=0.02)
    x0, h = np.array([0.1, 0.2, 0.3]), 1e-5
    for m in MEASURES:
        g = np.asarray(jax.grad(lambda x: m(lin3, x, T_e=20))(jnp.asarray(x0)))
        # A linear system's gains do not depend on the state: the exact gradient is 0, and
        # central differences agree (both to rounding).
        fd = [(float(m(lin3, x0 + h * e, T_e=20)) - float(m(lin3, x0 - h * e, T_e=20))) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(g, fd, atol=1e-9)
        np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_vmap_equals_loop_and_landscape_is_one_call():
    pend = emp.discretize(emp.systems.pendulum(), dt=0.02)
    fn = lambda x: emp.empowerment(pend, x, T_e=25, power=1.0)
    rng = np.random.default_rng(0)
    xs = rng.uniform([-np.pi, -5], [np.pi, 5], size=(7, 2))
    loop = np.array([float(fn(jnp.asarray(x))) for x in xs])
    np.testing.assert_allclose(np.asarray(jax.vmap(fn)(jnp.asarray(xs))), loop, rtol=1e-12)
    # 10^4 states in one public call; spot-check against the loop values on a few.
    grid = emp.state_grid({0: np.linspace(-np.pi, np.pi, 100), 1: np.linspace(-8, 8, 100)}, [0.0, 0.0])
    vals = emp.landscape(fn, grid)
    assert vals.shape == (100, 100)
    for i, j in [(0, 0), (50, 50), (99, 10)]:
        assert vals[i, j] == pytest.approx(float(fn(jnp.asarray(grid[i, j]))), rel=1e-12)
    # Chunked evaluation gives the same numbers.
    np.testing.assert_allclose(emp.landscape(fn, grid[:10], chunk_size=7), vals[:10], rtol=1e-12)


def test_state_grid_orders_axes():
    g = emp.state_grid({1: [1.0, 2.0, 3.0], 0: [5.0, 6.0]}, [0.0, 9.0, 7.0])
    assert g.shape == (3, 2, 3)
    assert g[2, 1].tolist() == [6.0, 3.0, 7.0]
