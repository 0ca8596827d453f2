"""The optional "LQR catch" (not the paper's rule): Riccati solution, region, latch, defaults."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

import empowerment as emp
from empowerment import catch, control


@pytest.mark.parametrize("name", ["pendulum", "double-pendulum", "cart-pole"])
def test_riccati_and_discretization_match_scipy(name):
    system = emp.systems.get(name)
    design = catch.lqr(system, 0.01)
    A, B = np.asarray(design.A), np.asarray(design.B)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * 0.01)
    np.testing.assert_allclose(np.asarray(design.Ad), E[:n, :n], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.asarray(design.Bd), E[:n, n:], rtol=1e-12, atol=1e-14)
    S = solve_discrete_are(E[:n, :n], E[:n, n:], np.eye(n), np.eye(m))
    np.testing.assert_allclose(np.asarray(design.S), S, rtol=1e-8, atol=1e-8 * np.abs(S).max())
    closed = np.asarray(design.Ad - design.Bd @ design.K)
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
    # As Δt → 0 the discrete cost-to-go per step tends to the continuous one divided by Δt.
    P = solve_continuous_are(A, B, np.eye(n), np.eye(m))
    small = catch.lqr(system, 1e-4)
    np.testing.assert_allclose(np.asarray(small.S) * 1e-4, P, rtol=2e-3)


def test_dare_on_a_random_unstable_system():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5)) * 0.6
    B = rng.normal(size=(5, 2))
    Q = np.diag(rng.uniform(0.5, 2.0, 5))
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    assert np.max(np.abs(np.linalg.eigvals(A))) > 1.0
    np.testing.assert_allclose(np.asarray(catch.solve_dare(A, B, Q, R)), solve_discrete_are(A, B, Q, R),
                               rtol=1e-9)


def test_deviation_wraps_angles_and_drops_free_coordinates():
    task = emp.systems.cart_pole().task
    d = task.deviation(jnp.array([5.0, 2 * np.pi + 0.1, 0.2, 0.3]))  # cart position dropped
    np.testing.assert_allclose(np.asarray(d), [0.1, 0.2, 0.3], atol=1e-12)


@pytest.mark.parametrize("name", ["pendulum", "double-pendulum"])
def test_region_holds_inside_and_fails_clearly_outside(name):
    # Fresh rays (seed 7, not the calibration's seed 0) at 0.95 c: the clipped LQR holds from every one.
    system = emp.systems.get(name)
    c = system.task.catch.level
    inside = catch.ray_states(system, 0.01, 8, seed=7) * np.sqrt(0.95 * c)
    # Clearly outside: the first link 0.1 rad off upright at rest (the clipped LQR holds θ₁
    # offsets only up to ≈ 0.012 rad for the double pendulum, the static limit 0.102 for the pendulum).
    outside = np.zeros(system.state_dim)
    outside[0] = 0.1 if name == "double-pendulum" else 0.3
    held, ratio = catch.simulate_lqr(system, np.vstack([inside, outside]), duration=10.0)
    held = np.asarray(held)
    assert held[:-1].all()
    assert not held[-1]
    _, value, level = catch.make_catch(system, 0.01)
    assert float(value(jnp.asarray(outside))) > level
    # The latch's release level leaves ample room for the transient rise of V inside the region.
    assert np.max(np.asarray(ratio)[:-1]) < catch.LQRCatch().release


def test_cart_pole_compiled_episode_equals_its_loop_step_by_step():
    # The compiled episode (one lax.scan over decisions, the plant's sub-steps inside) against
    # the same loop written out: the jitted policy at each state with the episode's keys, then
    # `sim_substeps` separate RK4 steps of the plant's integration step.
    cp = emp.systems.cart_pole()
    ctl = control.default_controller(cp)
    n = 20
    ep = control.run_episode(cp, duration=n * ctl.decision_dt, seed=0)
    policy = jax.jit(control.make_policy(cp, ctl))
    step = emp.discretize(cp, dt=ctl.plant.integration_step, method="rk4")
    plant = jax.jit(lambda x, a: step(x, a))
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    x = jnp.asarray(cp.task.start, dtype=float)
    for k in range(n):
        a, _ = policy(x, keys[k])
        np.testing.assert_allclose(np.asarray(ep.actions[k]), np.asarray(a), rtol=1e-9, atol=1e-12)
        for _ in range(ctl.plant.sim_substeps):
            x = plant(x, a)
        np.testing.assert_allclose(np.asarray(ep.states[k + 1]), np.asarray(x), rtol=1e-9, atol=1e-12)


def test_catch_leaves_the_swing_up_alone_and_takes_over_inside_the_region():
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend)
    plain = control.run_episode(pend, None, ctl, duration=0.5, seed=0)
    # With the catch: from hanging it never engages in 0.5 s (the same episode as the greedy
    # rule's); from 0.05 rad it engages at once and the actions are the clipped LQR's.
    on = ctl.with_settings(catch=catch.LQRCatch())
    x0s = np.array([pend.task.start, [0.05, 0.0]])
    eps = control.run_episodes(pend, x0s, [0, 0], on, duration=0.5)
    np.testing.assert_allclose(np.asarray(eps.states[0]), np.asarray(plain.states), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.asarray(eps.actions[0]), np.asarray(plain.actions), rtol=1e-12, atol=1e-13)
    action, value, level = catch.make_catch(pend, on.decision_dt)
    assert float(value(jnp.asarray(x0s[1]))) < level
    assert not np.asarray(catch.catch_mask(pend, on.catch, on.decision_dt, eps.states[0])).any()
    assert np.asarray(catch.catch_mask(pend, on.catch, on.decision_dt, eps.states[1]))[:-1].all()
    expected = jax.vmap(action)(eps.states[1, :-1])
    np.testing.assert_allclose(np.asarray(eps.actions[1]), np.asarray(expected), rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(np.asarray(eps.actions))) <= 1.0 + 1e-12
    theta = np.abs(np.asarray(eps.states[1, :, 0]))
    assert theta[-1] < 0.6 * theta[0] and theta.max() <= theta[0] + 1e-12


@pytest.mark.parametrize("make, needle", [
    (lambda: control.Controller(catch="lqr"), "catch"), (lambda: catch.LQRCatch(level=-1.0), "level"),
    (lambda: catch.LQRCatch(release=0.5), "release"),
])
def test_catch_settings_are_checked(make, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        make()


def test_the_catch_follows_the_task_not_the_name():
    # A renamed copy carries the pendulum's task, calibration included; without a task, or a
    # task without a calibration, the catch says what it needs.
    renamed = emp.systems.pendulum().replace(name="my-pendulum")
    assert catch.make_catch(renamed, 0.01)[2] == emp.systems.pendulum().task.catch.level
    with pytest.raises(emp.EmpowermentError, match="no task"):
        catch.make_catch(renamed.replace(task=None), 0.01)
    with pytest.raises(emp.EmpowermentError, match="level"):
        catch.make_catch(renamed.replace(task=renamed.task.replace(catch=None)), 0.01)


def test_calibrated_level_is_refused_outside_its_calibration():
    # S scales like 1/Δt: the pendulum's calibrated level must not be reused at another step,
    # bound or parameter set.
    pend = emp.systems.pendulum()
    catch.make_catch(pend, 0.01)  # the calibration itself
    with pytest.raises(emp.EmpowermentError, match="level"):
        catch.make_catch(pend, 0.02)
    with pytest.raises(emp.EmpowermentError, match="level"):
        catch.make_catch(pend.replace(action_bound=2.0), 0.01)
    with pytest.raises(emp.EmpowermentError, match="level"):
        catch.make_catch(emp.systems.pendulum(m=2.0), 0.01)
    catch.make_catch(pend, 0.02, level=10.0)  # an explicit level is the user's call
