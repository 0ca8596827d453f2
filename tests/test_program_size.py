"""The planner's and the stability analysis' programs stay small (issue 22): how many times they
trace the measure, and how many equations their jaxprs hold.

A score that counts its own traces stands for the measure (the measure is traced the same way:
each call of it inside a traced function is one more copy of it in the program, and each copy
of its derivative costs tens of seconds of tracing and minutes of XLA's compile for the double
pendulum). The counts are exact: the receding-horizon planner's closed loop traces the score
twice (its derivatives, in the loop that finds and polishes the plan, and its value at the
trial plans), where it was 13 times (the plan found twice, once for the action and once for the
gain, each stage with its own copy). The equation ceilings are the counts measured when they
were set (jax 0.10.2) plus 25 %, a margin for JAX's own changes, not for another copy.
"""

import jax
import jax.numpy as jnp

import empowerment as emp
from empowerment import control, stability

W = jnp.diag(jnp.array([1.0, 0.2]))


def linear_system():
    F, G = jnp.array([[0.0, 1.0], [2.0, -0.3]]), jnp.array([[0.0], [1.0]])
    return emp.ControlSystem(drift=lambda x, p: F @ x, gain=lambda x, p: G, params=(), state_dim=2, action_dim=1,
                             action_bound=50.0, name="linear")


def counting_score():
    traces = []

    def score(x):
        traces.append(1)
        return -x @ W @ x

    return score, traces


def equations(jaxpr) -> int:
    """Equations of a jaxpr, those of its sub-jaxprs (loop bodies, calls) included."""
    total = 0
    for eqn in jaxpr.eqns:
        total += 1
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else [value]:
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    total += equations(inner)
    return total


CONTROLLER = control.Controller().with_settings(rule="plan", plan_horizon=0.3, plan_segments=3, sim_substeps=10,
                                                lookahead_dt=0.05)


def test_the_plan_rule_closed_loop_traces_the_measure_twice():
    system, (score, traces) = linear_system(), counting_score()
    action, gain = stability.feedback(system, CONTROLLER, score=score)
    step = stability.plant_step(system, CONTROLLER)
    jaxpr = jax.make_jaxpr(lambda x: stability._linearized(step, action, gain, x))(jnp.zeros(2))
    assert len(traces) == 2
    assert equations(jaxpr.jaxpr) <= 1.25 * 801  # 2203 before issue 22


def test_the_planner_episode_traces_the_measure_four_times():
    system, (score, traces) = linear_system(), counting_score()
    planner = CONTROLLER.rule.planner(system, score)
    # `initial` and `decide` each: the derivatives in the Newton loop and the trials' values
    # (no value of the plan it starts from: every iteration returns its own).
    jaxpr = jax.make_jaxpr(lambda x: planner.decide(x, planner.initial(x)))(jnp.zeros(2))
    assert len(traces) == 4
    assert equations(jaxpr.jaxpr) <= 1.25 * 715  # 819 before issue 22
