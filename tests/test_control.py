"""The empowerment-maximizing controller: the paper's pendulum swing-up, metrics, batching."""

import jax
import numpy as np
import pytest

import empowerment as emp
from empowerment import control


@pytest.mark.parametrize("measure", ["empowerment", "kicked-cef", "controlled-lyapunov"])
def test_pendulum_swings_up_and_balances_with_weak_torque(measure):
    # Acceptance from the hanging state at rest: upright (|θ| < 0.2 rad) for good within 20 s
    # of a 30 s episode, with mean |a| < 0.1 N·m over the last 5 s. |a| <= 1 N·m is a tenth of
    # the gravity torque at the horizontal, so this needs pumping.
    pend = emp.systems.pendulum()
    ctl = control.default_controller("pendulum", measure=measure)
    ep = control.run_episode(pend, control.HANGING["pendulum"], ctl, duration=30.0, seed=0)
    m = control.summarize(pend, ep, ctl)
    assert m["reached_at_s"] is not None and m["reached_at_s"] < 20.0
    assert m["mean_abs_action_last_5s"] < 0.1
    assert np.max(np.abs(np.asarray(ep.actions))) <= 1.0 + 1e-12
    # It must have pumped: the first seconds use (nearly) the full torque.
    assert np.mean(np.abs(np.asarray(ep.actions[:300]))) > 0.5


def test_batched_episodes_equal_single_episodes():
    pend = emp.systems.pendulum()
    ctl = control.default_controller("pendulum", sim_noise=0.01)
    x0s = np.array([[np.pi, 0.0], [np.pi - 0.2, 0.1]])
    eps = control.run_episodes(pend, x0s, [3, 4], ctl, duration=2.0)
    for i in range(2):
        one = control.run_episode(pend, x0s[i], ctl, duration=2.0, seed=i + 3)
        np.testing.assert_allclose(np.asarray(eps.states[i]), np.asarray(one.states), rtol=1e-10, atol=1e-12)
    # Different seeds give different noisy plants; the same seed the same one.
    assert not np.allclose(np.asarray(eps.states[0]), np.asarray(eps.states[1]))


def test_metrics_on_a_known_trace():
    times = np.arange(11) * 0.5
    ep = control.Episode(times, np.zeros((11, 2)), np.ones((10, 1)) * 0.5, np.zeros(10))
    inside = np.array([0, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1], bool)
    m = control.episode_metrics(ep, inside, dt=0.5, last_s=1.0)
    assert m["reached_at_s"] == 2.5          # stays inside from index 5 on
    assert m["held_s"] == 2.5                # six states in a row = five intervals
    assert m["mean_abs_action_last_5s"] == 0.5
    assert m["action_energy"] == pytest.approx(10 * 0.25 * 0.5)
    inside[-1] = False
    assert control.episode_metrics(ep, inside, dt=0.5)["reached_at_s"] is None


def test_wrap_angle():
    np.testing.assert_allclose(np.asarray(control.wrap_angle(np.array([0.1, 2 * np.pi + 0.1, -np.pi + 0.1, 3 * np.pi]))),
                               [0.1, 0.1, -np.pi + 0.1, np.pi], atol=1e-12)


@pytest.mark.parametrize("kw, needle", [
    (dict(measure="entropy"), "measure"), (dict(rule="random"), "rule"), (dict(dt=0.0), "dt"),
    (dict(horizon=0.55, dt=0.1), "horizon"), (dict(lookahead=0.405), "lookahead"),
    (dict(n_candidates=5), "parabola"), (dict(power=-1.0), "power"), (dict(noise_samples=0), "noise_samples"),
])
def test_controller_settings_are_checked(kw, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        control.Controller(**kw)


def test_grid_and_gradient_rules_run_and_respect_the_bound():
    pend = emp.systems.pendulum()
    for rule, n in (("grid", 5), ("gradient", 3)):
        ctl = control.default_controller("pendulum", rule=rule, n_candidates=n)
        ep = control.run_episode(pend, control.HANGING["pendulum"], ctl, duration=1.0)
        a = np.asarray(ep.actions)
        assert np.all(np.isfinite(a)) and np.max(np.abs(a)) <= 1.0 + 1e-12


def test_control_cli_json(capsys):
    import json

    from empowerment.cli import main

    assert main(["control", "pendulum", "--duration", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("reached_at_s", "held_s", "mean_abs_action_last_5s", "wall_s", "settings"):
        assert key in out
    assert out["reached_at_s"] is not None and out["settings"]["measure"] == "empowerment"
