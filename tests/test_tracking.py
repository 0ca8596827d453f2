"""The whole-trajectory rule (`rules.Trajectory`, executed by `empowerment.tracking`).

Independent truths:
- on a one-dimensional integrator x' = a with a concave stand-in for the measure,
  -(x - c)², the best bounded plan is known without a solver: push at the bound towards c, then
  stay at c with a = 0; the episode, tracked from the measured state, must do that;
- a plan followed open loop (no re-solve) on the exact model ends where the plan does; a
  disturbance that the re-solves must absorb (a plant with noise) is absorbed only when they run;
- the rule's settings are validated by name, and it refuses what it cannot run.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import catch, control, tracking
from empowerment._checks import EmpowermentError
from empowerment.controller import Controller, SimulatedPlant, default_controller
from empowerment.rules import Trajectory

TARGET = 0.5


@pytest.fixture(scope="module")
def casadi():
    return pytest.importorskip("casadi")


class Quadratic(emp.MeasureSpec):
    """Not a measure: a concave stand-in, -(x - c)², that `Controller` accepts as one (test only)."""

    def bind(self, system):
        return lambda x: -jnp.sum((x - TARGET) ** 2)


def integrator():
    return emp.ControlSystem(drift=lambda x, p: jnp.zeros(1), gain=lambda x, p: jnp.ones((1, 1)), params=None,
                             state_dim=1, action_dim=1, action_bound=1.0, name="integrator")


def controller(**rule):
    settings = dict(window=1.0, segment=0.1, substeps=1, warm="pumping", iterations=100, track_every=0.2,
                    track_iterations=20)
    settings.update(rule)
    return Controller(measure=Quadratic(dt=0.1), rule=Trajectory(**settings),
                          plant=SimulatedPlant(decision_dt=0.1, sim_substeps=4))


def test_tracked_plan_pushes_at_the_bound_then_holds_the_maximum(casadi):
    episode, summary = control.run(integrator(), controller(), x0=[0.0], duration=2.0)
    x, a = np.asarray(episode.states)[:, 0], np.asarray(episode.actions)[:, 0]
    # From 0 to 0.5 at |a| <= 1 takes 0.5 s: the first four segments at the bound, the fifth
    # covers the remaining 0.1, then a = 0. IPOPT's tolerance (1e-8 relative to the scaled
    # problem) and the barrier's bound push leave the actions within 1e-3 of these.
    np.testing.assert_allclose(a[:4], 1.0, atol=1e-3)
    np.testing.assert_allclose(x[5:], TARGET, atol=1e-3)
    np.testing.assert_allclose(a[6:], 0.0, atol=1e-3)
    assert summary["plan_iterations"] > 0 and summary["track_solves"] == 9  # every 2 segments, after the plan
    assert summary["settings"]["decision"]["rule"] == "trajectory"


def test_open_loop_follows_the_plan_and_tracking_absorbs_plant_noise(casadi):
    noisy = dict(sim_noise=0.05)
    open_loop = controller(track_every=0.0).with_settings(**noisy)
    tracked = controller().with_settings(**noisy)
    ep_open, _ = control.run(integrator(), open_loop, x0=[0.0], duration=3.0, seed=1)
    ep_track, _ = control.run(integrator(), tracked, x0=[0.0], duration=3.0, seed=1)
    # The same plant noise (seed 1): open loop it accumulates as a random walk; tracked, each
    # re-solve pulls the state back to the maximum.
    tail_open = np.abs(np.asarray(ep_open.states)[-10:, 0] - TARGET).max()
    tail_track = np.abs(np.asarray(ep_track.states)[-10:, 0] - TARGET).max()
    assert tail_track < 0.5 * tail_open
    ep_exact, _ = control.run(integrator(), controller(track_every=0.0), x0=[0.0], duration=1.0)
    assert abs(float(ep_exact.states[-1, 0]) - TARGET) < 1e-3


def test_pumping_warm_start_and_shifted_plan():
    acts = tracking.pumping_actions(200, 0.05, 2.0, 2, seed=3)
    assert set(np.unique(acts)) <= {-2.0, 2.0}
    for axis in acts.T:
        switches = np.flatnonzero(np.diff(axis) != 0) + 1
        runs = np.diff(np.concatenate([[0], switches])) * 0.05
        assert runs.min() >= 0.3 - 0.05 and runs.max() <= 1.5 + 0.05
    np.testing.assert_array_equal(acts, tracking.pumping_actions(200, 0.05, 2.0, 2, seed=3))
    states = np.arange(6.0)[:, None]
    actions = np.arange(5.0)[:, None] + 10
    st, ac = tracking.shifted_plan(states, actions, 2)
    np.testing.assert_array_equal(st[:, 0], [3, 4, 5, 5, 5])
    np.testing.assert_array_equal(ac[:, 0], [12, 13, 14, 0, 0])


@pytest.mark.parametrize("settings, message", [
    (dict(window=1.05), "plan_window"),
    (dict(segment=0.0), "trajectory_segment"),
    (dict(track_every=0.25), "track_every"),
    (dict(warm="zeros"), "trajectory_warm"),
    (dict(track_iterations=0), "track_iterations"),
])
def test_settings_are_refused_by_name(settings, message):
    with pytest.raises(EmpowermentError, match=message):
        Trajectory(**{"segment": 0.1, **settings})


def test_flat_settings_and_refusals():
    ctl = default_controller(emp.systems.pendulum(), rule="trajectory", plan_window=10, track_every=1.0)
    assert isinstance(ctl.rule, Trajectory) and ctl.rule.window == 10 and ctl.decision_dt == ctl.rule.segment
    with pytest.raises(EmpowermentError, match="plan_window is a setting of rule 'trajectory'"):
        default_controller(emp.systems.pendulum(), rule="parabola", plan_window=10)
    with pytest.raises(EmpowermentError, match="IPOPT on the host"):
        control.run_episode(emp.systems.pendulum(), controller=ctl, duration=1.0)
    with pytest.raises(EmpowermentError, match="catch"):
        control.run(emp.systems.pendulum(), ctl.with_settings(catch=catch.LQRCatch()), duration=1.0)


def test_a_second_episode_reuses_the_compiled_problem_and_the_greedy_policy():
    system = emp.systems.pendulum()
    ctl = default_controller(system, rule="trajectory", plan_window=1.0)
    first, second = (ctl.rule.host_policy(system, ctl.measure.bind(system)) for _ in range(2))
    assert first.problem is second.problem and first.warm_policy is second.warm_policy
    copy = emp.systems.pendulum()
    other = ctl.rule.host_policy(copy, ctl.measure.bind(copy))  # another system object: its own
    assert other.problem is not first.problem


def test_a_users_rule_keeps_the_task_settings_it_shares():
    # default_controller(system, rule=<a user's Rule>) keeps the task's rule settings that the
    # user's class has (the cart-pole's lookahead 0.1 s), not only for built-in rules.
    import dataclasses
    from typing import ClassVar

    from empowerment.rules import Grid

    @dataclasses.dataclass(frozen=True)
    class Mine(Grid):
        name: ClassVar[str] = "mine"

    ctl = default_controller(emp.systems.cart_pole(), rule=Mine())
    assert isinstance(ctl.rule, Mine) and ctl.rule.lookahead == 0.1


def test_a_compiled_rule_on_the_host_loop_matches_its_compiled_episode():
    # One rule, two rollouts: the compiled lax.scan episode and the host loop
    # (Rule.host_policy, HostDecider with the plan as its memory, the jitted plant step) take
    # the same actions and reach
    # the same states. Both are float64 on the same operations, so they agree to rounding
    # (1e-9 allows for XLA fusing differently inside and outside the scan).
    system = emp.systems.pendulum()
    # The controller of tests/test_stability_and_planner.py's planner episode (the same program,
    # compiled once per run through the run's shared cache).
    ctl = default_controller(system, rule="plan", horizon=0.2, plan_horizon=0.3, plan_segments=3, lookahead_dt=0.05,
                             plan_iterations=2, plan_start_iterations=3)
    x0 = np.array([2.5, 0.3])
    compiled = control.run_episode(system, x0, ctl, duration=0.6)
    host, _ = control.simulated_host_episode(system, x0, ctl, duration=0.6)
    np.testing.assert_allclose(np.asarray(host.actions), np.asarray(compiled.actions), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.asarray(host.states), np.asarray(compiled.states), rtol=1e-9, atol=1e-9)


def test_without_the_plan_extra_the_cli_names_it_before_any_work(monkeypatch, capsys):
    import sys

    from empowerment import cli

    monkeypatch.setitem(sys.modules, "casadi", None)
    code = cli.main(["control", "double-pendulum", "--duration", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "pip install empowerment[plan]" in err[0]


def test_the_stability_analysis_refuses_the_rule_and_names_the_planner():
    from empowerment import stability

    dp = emp.systems.double_pendulum()
    with pytest.raises(EmpowermentError, match="--rule plan"):
        stability.closed_loop_stability(dp, default_controller(dp))


def test_the_warm_start_can_climb_another_measure_and_refuses_a_plain_score():
    # trajectory_warm_measure replaces only the warm start's measure: the greedy policy is built
    # on controlled Lyapunov while the plan keeps the controller's empowerment.
    system = emp.systems.pendulum()
    ctl = default_controller(system, rule="trajectory", plan_window=1.0, trajectory_warm_measure="controlled-lyapunov")
    score = ctl.measure.bind(system)
    tracker = ctl.rule.host_policy(system, score)
    x = jnp.array([0.4, 0.2])
    own = ctl.rule.replace(warm_measure=None).host_policy(system, score)
    cl = ctl.measure.replace(measure="controlled-lyapunov").bind(system)
    a_warm, s_warm = tracker.warm_policy(x, None)
    assert tracker.problem is own.problem  # the plan's objective is the controller's measure
    np.testing.assert_allclose(float(s_warm), float(ctl.rule.warm_rule(1).policy(system, cl)(x, None)[1]), rtol=1e-12)
    assert float(s_warm) != pytest.approx(float(own.warm_policy(x, None)[1]), rel=1e-3)
    with pytest.raises(EmpowermentError, match="trajectory_warm_measure needs"):
        ctl.rule.host_policy(system, lambda x: -jnp.sum(x ** 2))
