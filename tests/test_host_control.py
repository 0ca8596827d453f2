"""The host loop must reproduce the compiled episode when the plant is the same JAX model."""

import jax
import numpy as np
import pytest

import empowerment as emp
from empowerment import control
from empowerment.host_control import run_host_episode


def test_host_loop_matches_compiled_episode():
    # Same plant (RK4, 10 substeps), same policy, same keys: the states must agree to rounding.
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend)
    # 0.5 s (50 decisions): the default episode's length in tests/test_catch.py too, so the run's
    # shared compilation cache holds its program for whichever file runs second.
    # From just off the hanging state: at rest exactly there the candidates ±1 score the same to
    # rounding, and which one wins is rounding (the compiled scan and the jitted policy may differ).
    x0 = [np.pi - 0.05, 0.0]
    compiled, s_compiled = control.run(pend, ctl, x0=x0, duration=0.5, seed=3)
    p = ctl.plant
    plant = emp.discretize(pend, dt=p.decision_dt, method=p.sim_integrator, substeps=p.sim_substeps)
    step = jax.jit(lambda x, a: plant.step(x, a, np.zeros(1), plant.params))
    host_plant = control.HostPlant(system=pend, policy=jax.jit(control.make_policy(pend, ctl)), step=step,
                                   decision_dt=p.decision_dt)
    host, s_host = control.run(host_plant, ctl, x0=x0, duration=0.5, seed=3)
    assert host.states.shape == (51, 2) and host.actions.shape == (50, 1)
    np.testing.assert_allclose(host.states, np.asarray(compiled.states), rtol=0, atol=1e-10)
    np.testing.assert_allclose(host.actions, np.asarray(compiled.actions), rtol=0, atol=1e-10)
    for key in ("reached_at_s", "held_s", "closest_to_upright_rad", "goal"):
        assert s_host[key] == pytest.approx(s_compiled[key], abs=1e-9)
    # The host plant's step is fixed: a controller deciding at another step is refused.
    with pytest.raises(emp.EmpowermentError, match="decision_dt"):
        control.run(host_plant, ctl.with_settings(decision_dt=0.02), duration=1.0)


def test_host_loop_names_the_step_of_a_nonfinite_plant():
    def step(x, a):
        return x + 1 if x[0] < 2 else x * np.nan

    with pytest.raises(emp.NonFiniteDynamicsError, match="decision step 2"):
        run_host_episode(step, lambda x, k: (np.zeros(1), 0.0), np.zeros(1), decision_dt=0.1, duration=1.0)
