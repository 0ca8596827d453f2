"""The empowerment-maximizing controller: the paper's pendulum swing-up, the selection rule
against closed forms and brute force, metrics, batching, and the controller's parts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import control
from empowerment.controller import DEFAULT_MEASURE


@pytest.fixture(scope="module")
def swing_up():
    """The pendulum's 30 s default episode (the paper's swing-up), compiled once for this module at
    the suite's episode unroll (tests/conftest.py): (episode, summary)."""
    return control.run(emp.systems.pendulum(), duration=30.0, seed=0)


def _accepts_the_swing_up(ep, m):
    # Acceptance from the hanging state at rest: upright (|θ| < 0.2 rad) for good within 20 s
    # of a 30 s episode, with mean |a| < 0.1 N·m over the last 5 s. |a| <= 1 N·m is a tenth of
    # the gravity torque at the horizontal, so this needs pumping.
    assert m["reached_at_s"] is not None and m["reached_at_s"] < 20.0
    assert m["mean_abs_action_last_5s"] < 0.1
    # It must have pumped: the first seconds use (nearly) the full torque.
    assert np.mean(np.abs(np.asarray(ep.actions[:300]))) > 0.5


def test_pendulum_swings_up_and_balances_with_weak_torque(swing_up, shipped_episode_unroll):
    # The paper's measure, at the library's own episode unroll (4 decisions per scan iteration
    # for the pendulum): the acceptance, and the suite's unroll of 1 (tests/conftest.py, which
    # every other in-process episode uses) gives the same episode bit for bit.
    pend = emp.systems.pendulum()
    assert control.default_controller(pend).rule.episode_unroll(pend.state_dim) == 4  # the shipped unroll
    ep, m = control.run(pend, duration=30.0, seed=0)
    _accepts_the_swing_up(ep, m)
    np.testing.assert_array_equal(np.asarray(ep.states), np.asarray(swing_up[0].states))
    np.testing.assert_array_equal(np.asarray(ep.actions), np.asarray(swing_up[0].actions))


# Each other measure is its own compiled 30 s episode: they run with -m slow (the same rule and
# plant; bench/robustness.py and the table of docs/results.md cover all three).
@pytest.mark.slow
@pytest.mark.parametrize("measure", ["kicked-cef", "controlled-lyapunov"])
def test_pendulum_swings_up_with_the_other_measures(measure):
    pend = emp.systems.pendulum()
    _accepts_the_swing_up(*control.run(pend, control.default_controller(pend, measure=measure), duration=30.0, seed=0))


def test_a_renamed_builtin_keeps_its_task_and_swings_up_identically(swing_up):
    # 30 s, the module's shared episode of the built-in: only the renamed copy compiles here.
    mine = emp.systems.pendulum().replace(name="my-pendulum")
    a, sa = swing_up
    b, sb = control.run(mine, duration=30.0)
    np.testing.assert_array_equal(np.asarray(a.states), np.asarray(b.states))
    assert sb["system"] == "my-pendulum" and sb["reached_at_s"] == sa["reached_at_s"] is not None


def test_a_system_without_a_task_needs_x0_and_reports_no_goal():
    bare = emp.systems.pendulum().replace(task=None)
    with pytest.raises(emp.EmpowermentError, match="x0"):
        control.run(bare, duration=0.1)
    _, s = control.run(bare, x0=[np.pi, 0.0], duration=0.1)
    assert s["goal"] is None and s["reached_at_s"] is None


def test_batched_episodes_equal_single_episodes():
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend, sim_noise=0.01)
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


def test_task_distance_wraps_each_link_angle():
    dp = emp.systems.double_pendulum().task
    # Link 2's absolute angle is θ₁ + θ₂: at (0.1, -0.1) link 1 is 0.1 rad off, link 2 upright.
    assert float(dp.distance(np.array([0.1, -0.1, 5.0, 5.0]))) == pytest.approx(0.1, abs=1e-15)
    assert float(dp.distance(np.array([2 * np.pi + 0.05, 0.2, 0, 0]))) == pytest.approx(0.25, abs=1e-12)
    cp = emp.systems.cart_pole().task
    assert float(cp.distance(np.array([7.0, -np.pi + 0.1, 0, 0]))) == pytest.approx(np.pi - 0.1, abs=1e-12)
    np.testing.assert_allclose(np.asarray(emp.systems.wrap_angle(np.array([0.1, 2 * np.pi + 0.1, 3 * np.pi]))),
                               [0.1, 0.1, np.pi], atol=1e-12)


@pytest.mark.parametrize("name", ["pendulum", "double-pendulum", "cart-pole"])
def test_task_start_and_goal_are_equilibria_of_the_equations(name):
    system = emp.systems.get(name)
    for state in (system.task.start, system.task.goal):
        f = system.drift(jnp.asarray(state), system.params)
        np.testing.assert_allclose(np.asarray(f), 0.0, atol=1e-12)
    assert float(system.task.distance(np.asarray(system.task.goal))) == 0.0
    assert float(system.task.distance(np.asarray(system.task.start))) == pytest.approx(np.pi, abs=1e-12)


# ------------------------------------------------------------------------------- selection

def test_parabola_rule_returns_the_vertex_of_a_concave_quadratic():
    # Scores of s(a) = -(a - a0)² + c at -b, 0, b: the parabola through them is s itself.
    b = 2.0
    cands = np.array([[-b], [0.0], [b]])
    for a0, expected in ((0.7, 0.7), (-1.3, -1.3), (5.0, b), (-9.0, -b)):
        scores = -(cands[:, 0] - a0) ** 2 + 3.0
        a, s = control.Parabola().choose(cands, scores, b)
        assert float(a[0]) == pytest.approx(expected, abs=1e-12)
        assert float(s) == pytest.approx(float(np.max(scores)), abs=0)
    convex = np.array([1.0, 0.0, 2.0])  # not concave: the best of the three
    a, _ = control.Parabola().choose(cands, convex, b)
    assert float(a[0]) == b


def test_grid_rule_takes_the_argmax():
    cands = np.asarray(control.candidate_grid(1.0, 5, 2))
    assert cands.shape == (25, 2) and {tuple(c) for c in cands} >= {(-1.0, -1.0), (0.0, 0.5), (1.0, 1.0)}
    scores = -np.sum((cands - np.array([0.5, -0.5])) ** 2, axis=1)
    a, _ = control.Grid(n_candidates=5).choose(cands, scores, 1.0)
    np.testing.assert_array_equal(np.asarray(a), [0.5, -0.5])


def test_policy_scores_equal_the_measure_of_the_rolled_out_state():
    # The policy's score of each candidate must be the bound measure at the state reached by
    # holding the candidate for the lookahead (an independent RK4 rollout here).
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend, rule="grid", n_candidates=5)
    x = jnp.array([2.0, 1.0])
    rollout = emp.discretize(pend, dt=ctl.rule.lookahead_dt)
    measure = ctl.measure.bind(pend)
    scores = []
    for a in np.linspace(-1, 1, 5):
        y = x
        for _ in range(ctl.rule.lookahead_steps()):
            y = rollout(y, jnp.array([a]))
        scores.append(float(measure(y)))
    action, score = jax.jit(control.make_policy(pend, ctl))(x, jax.random.PRNGKey(0))
    assert float(action[0]) == np.linspace(-1, 1, 5)[int(np.argmax(scores))]
    assert float(score) == pytest.approx(max(scores), rel=1e-12)


def test_gradient_rule_finds_the_maximum_of_a_brute_force_scan():
    pend = emp.systems.pendulum()
    ctl = control.default_controller(pend, rule="gradient", n_candidates=3, gradient_steps=12)
    x = jnp.array([2.5, -0.5])
    policy = jax.jit(control.make_policy(pend, ctl))
    a, s = policy(x, jax.random.PRNGKey(0))
    grid_ctl = ctl.with_settings(rule="grid", n_candidates=401)
    a_brute, s_brute = jax.jit(control.make_policy(pend, grid_ctl))(x, jax.random.PRNGKey(0))
    # 401 points over [-1, 1] are 0.005 apart; the ascent must land within a few of them and
    # score at least the brute force's best to within the score's curvature over that spacing.
    assert abs(float(a[0]) - float(a_brute[0])) < 0.02
    assert float(s) >= float(s_brute) - 1e-6


# ------------------------------------------------------------------------------- the parts

@pytest.mark.parametrize("kw, needle", [
    (dict(measure="entropy"), "measure"), (dict(rule="random"), "rule"), (dict(dt=0.0), "dt"),
    (dict(horizon=0.55, dt=0.1), "horizon"), (dict(lookahead=0.405), "lookahead"),
    (dict(n_candidates=5), "parabola"), (dict(power=-1.0), "power"), (dict(noise_samples=0), "noise_samples"),
    (dict(decision_dt=-1.0), "decision_dt"), (dict(horizons=1.0), "unknown controller setting"),
    (dict(rule="grid", plan_segments=5), "plan_segments is a setting of rule 'plan', not of rule 'grid'"),
    (dict(rule="plan", lookahead=0.2), "lookahead is a setting of rule 'grid' or 'parabola' or 'gradient'"),
])
def test_controller_settings_are_checked(kw, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        control.Controller.from_settings(**kw)


def test_with_settings_routes_flat_names_to_the_parts():
    ctl = control.Controller().with_settings(measure="kicked-cef", lookahead=0.2, sim_noise=0.5)
    assert ctl.measure == DEFAULT_MEASURE.replace(measure="kicked-cef")
    assert ctl.rule == control.Parabola(lookahead=0.2)
    assert ctl.plant == control.SimulatedPlant(sim_noise=0.5)
    spec = emp.MeasureSpec(horizon=1.0, dt=0.1)
    assert control.Controller().with_settings(measure=spec).measure is spec
    # The cart-pole's task settings reach its default controller, on top of the library's.
    cp = control.default_controller(emp.systems.cart_pole())
    assert cp.measure.measure == "controlled-lyapunov" and cp.measure.observation == (1, 3)
    assert cp.measure.power == DEFAULT_MEASURE.power and cp.rule.lookahead == 0.1
    # Changing the rule keeps the settings both rules have, and drops the task's own rule
    # settings that the chosen rule does not have (the cart-pole's lookahead, for the planner).
    assert ctl.with_settings(rule="grid").rule == control.Grid(lookahead=0.2)
    assert control.default_controller(emp.systems.cart_pole(), rule="plan").rule == control.Plan()
    # The planner decides once per segment: the plant follows, at the same integration step.
    plan = control.Controller().with_settings(rule="plan", plan_horizon=1.0, plan_segments=5)
    assert plan.rule == control.Plan(horizon=1.0, segments=5)
    assert plan.plant == control.SimulatedPlant(decision_dt=0.2, sim_substeps=200)


def test_control_cli_reports_what_the_library_computes(capsys, swing_up):
    import json

    from empowerment.cli import main

    # 30 s: the module's shared episode (`swing_up`) is the library's answer.
    assert main(["control", "pendulum", "--duration", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    _, ref = swing_up
    for key in ("reached_at_s", "held_s", "mean_abs_action_last_5s", "action_energy"):
        assert out[key] == ref[key]
    assert out["settings"] == control.Controller().settings()


def test_specs_and_systems_stay_hashable_and_picklable():
    # A spec built from JAX arrays equals (and hashes like) the one built from floats, so it can be
    # a static jit argument; a system that has been bound still pickles, and round-trips.
    import pickle

    spec = emp.MeasureSpec(dt=0.1, obs_noise=jnp.array(2.0), process_noise=jnp.eye(1))
    same = emp.MeasureSpec(dt=0.1, obs_noise=2.0, process_noise=[[1.0]])
    assert spec == same and hash(spec) == hash(same)
    pend = emp.systems.pendulum()
    x = jnp.array([0.3, 0.0])
    value = float(spec.bind(pend)(x))
    copy = pickle.loads(pickle.dumps(pend))
    assert copy.name == pend.name and copy.task == pend.task and float(spec.bind(copy)(x)) == value


def test_batched_episode_devices_follow_the_observation():
    # Empowerment's eigenvalues are pure JAX up to 8 observed components (capacity._symeig),
    # so observing 2 or all 4 needs no LAPACK; the kicked CEF's solve does (one device: see
    # empowerment.devices).
    from empowerment import devices
    from empowerment.control import _episodes_jit

    dp = emp.systems.double_pendulum()
    # The task's default measure (controlled Lyapunov, the angles observed) replaced by
    # empowerment observing what the system says.
    ctl = control.default_controller(dp, rule="parabola", measure="empowerment", observation=None)
    x0s, keys = jnp.zeros((1, 4)), jax.vmap(jax.random.PRNGKey)(jnp.zeros(1, int))
    lapack = {obs: devices.calls_lapack(_episodes_jit, dp.replace(observation=obs), x0s, keys, controller=ctl, n=1)
              for obs in ((0, 1), None)}
    assert lapack == {(0, 1): False, None: False}
    cef = control.default_controller(dp, rule="parabola", measure="kicked-cef", observation=None)
    assert devices.calls_lapack(_episodes_jit, dp, x0s, keys, controller=cef, n=1)


def test_a_new_rule_is_one_more_class():
    # A user's rule: a Greedy subclass with its own choice (here the worst candidate, which no
    # one would use, so that it cannot coincide with a built-in rule) runs through the same
    # controller, policy and candidate scores as the built-ins, with no registration.
    import dataclasses
    from typing import ClassVar

    from empowerment.rules import Greedy

    @dataclasses.dataclass(frozen=True)
    class Lowest(Greedy):
        name: ClassVar[str] = "lowest"

        @property
        def candidates_per_axis(self):
            return 5

        def choose(self, candidates, scores, bound, xp=jnp):
            return candidates[xp.argmin(scores)], scores[xp.argmin(scores)]

    pend = emp.systems.pendulum()
    ctl = control.Controller(rule=Lowest(lookahead=0.2))
    x, key = jnp.array([2.0, 1.0]), jax.random.PRNGKey(0)
    action, score = jax.jit(control.make_policy(pend, ctl))(x, key)
    value = control.make_candidate_score(pend, ctl)
    scores = [float(value(x, jnp.array([a]), key)) for a in np.linspace(-1, 1, 5)]
    assert float(action[0]) == np.linspace(-1, 1, 5)[int(np.argmin(scores))]
    assert float(score) == pytest.approx(min(scores), rel=1e-12)
    assert ctl.with_settings(lookahead=0.1).rule == Lowest(lookahead=0.1)
    assert ctl.settings()["decision"]["rule"] == "lowest"
