r"""Episodes whose true plant is stepped on the host: a Gymnasium environment, MuJoCo, any
simulator with a `step(x, a) -> x'` that JAX cannot trace.

`control.run_episode` compiles the whole episode (plant and controller) into one `lax.scan`;
that needs the plant in JAX. Here the plant is a Python callable and the loop is a Python
loop (`run_host_episode`; `control.run` calls it for a `control.HostPlant`); the decision rule
is any `policy(x, key) -> (action, score)`, for example `control.make_policy(model,
controller)` jitted, which scores candidates on a matching JAX model of the simulator. The
result is the same `Episode`, so the summaries and the episode writers apply unchanged.

`host_policy(black_box, controller)` is the same decision rule, with the same `select`,
scored on the black box itself (e.g. a MuJoCo model): no JAX model of the plant needed.
"""

from __future__ import annotations

from typing import Callable

import jax
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError, NonFiniteDynamicsError
from .controller import Controller, Episode
from .rules import Greedy, candidate_grid, lookahead_draws, require_bound
from .systems import BlackBoxSystem


def run_host_episode(step: Callable[[np.ndarray, np.ndarray], ArrayLike],
                     policy: Callable[[np.ndarray, jax.Array], tuple[ArrayLike, ArrayLike]], x0: ArrayLike, *,
                     decision_dt: float, duration: float, seed: int = 0,
                     to_model: Callable[[np.ndarray], ArrayLike] | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     done: Callable[[], bool] | None = None) -> Episode:
    r"""Run `duration` seconds of the loop "observe, decide, step" on the host.

    **Arguments:**

    - `step`: `step(x, a) -> x'` advances the true plant by one decision step of
      `decision_dt` seconds (it may keep its own internal state, e.g. an environment; `x'` is
      what it reports).
    - `policy`: `policy(x_model, key) -> (a, score)`, the decision rule (a JAX PRNG key per
      decision, split from `seed`).
    - `x0`: the plant's state (d_x,) at the start.
    - `decision_dt`: the decision step [s].
    - `duration`: the episode's length [s], a whole number of decision steps.
    - `seed`: the seed of the policy's keys (default 0).
    - `to_model`: `to_model(x) -> x_model` maps the plant's state into the coordinates the
      policy expects (default None: the same).
    - `progress`: `progress(done, total)` after each decision (e.g. a `progress.Progress`), or
      None (default).
    - `done`: `done() -> bool`, asked after each step: True ends the episode there (the plant
      ended it, e.g. a Gymnasium env's `terminated`); default None: run the whole duration.

    **Returns:** an `Episode` with the times (n+1,) [s], the plant's states (n+1, d_x), the
    applied actions (n, d_a) and the scores (n,) [nats], as NumPy arrays, n the decisions taken
    (fewer than `duration` / `decision_dt` when `done` ended it). Raises
    `NonFiniteDynamicsError` naming the step where the plant returned a non-finite state.
    """
    decision_dt = _checks.positive_float("decision_dt", decision_dt)
    n = _checks.steps_from_seconds("duration", duration, decision_dt)
    x = np.asarray(x0, dtype=float)
    convert = (lambda v: v) if to_model is None else to_model
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    states, actions, scores = [x], [], []
    for k in range(n):
        a, s = policy(np.asarray(convert(x), dtype=float), keys[k])
        a = np.atleast_1d(np.asarray(a, dtype=float))
        x = np.asarray(step(x, a), dtype=float)
        if not np.all(np.isfinite(x)):
            raise NonFiniteDynamicsError(
                f"the plant returned a non-finite state at decision step {k} (t = {k * decision_dt:.6g} s) "
                f"after action {a.tolist()}")
        states.append(x)
        actions.append(a)
        scores.append(float(s))
        if progress is not None:
            progress(k + 1, n)
        if done is not None and done():
            break
    n = len(actions)
    return Episode(times=np.arange(n + 1) * decision_dt, states=np.stack(states), actions=np.stack(actions),
                   scores=np.asarray(scores))


def host_policy(system: BlackBoxSystem, controller: Controller, rollout: BlackBoxSystem | None = None
                ) -> Callable[[ArrayLike, jax.Array], tuple[np.ndarray, float]]:
    r"""The controller's decision rule scored on a black box: `policy(x, key) -> (a, score)`.

    The same rule as `control.make_policy` (the rule's `choose`, here on NumPy arrays, and
    the same lookahead draws, `rules.lookahead_draws`): each candidate of the
    grid over $[-b, b]^{d_a}$ ($b$ = `system.action_bound`) is held for the lookahead with
    `rollout.step` (default: `system.step`) and scored by `controller.measure` bound to the
    same black box. "gradient" is refused: a black box is not differentiable.

    Time steps (the documented rule): the black box's own step is the measure's $\Delta t$,
    so the measure's `dt` must equal `system.dt` (build the black box with that step, e.g.
    `mujoco_system(..., frame_skip=dt/timestep)`), and `lookahead` must be a whole multiple of
    the rollout's step `rollout.dt` (`lookahead_dt` is not used: the rollout's own step is).
    The measure's `observation` (if given) replaces the system's: tangent-space indices or a
    (d_y, tangent_dim) matrix. With `lookahead_noise` > 0 the rollout holds $a + w_k$,
    $w_k \sim \mathcal N(0, \text{lookahead\_noise}/\Delta t)$ per step, averaged over
    `noise_samples` draws from `key` (the same draws for every candidate, drawn as
    `rules.lookahead_draws` draws them for a JAX model).

    **Arguments:**

    - `system`: the `BlackBoxSystem` the measure is computed on (its `dt` is the measure's Δt).
    - `controller`: the `Controller` (rule "grid" or "parabola").
    - `rollout`: the `BlackBoxSystem` whose steps hold each candidate for the lookahead
      (default None: `system` itself).

    **Returns:** `policy(x, key) -> (a, score)`: the action (d_a,) [action unit] as a NumPy
    array and its score [nats] as a float.
    """
    if not isinstance(system, BlackBoxSystem):
        raise EmpowermentError(f"host_policy needs a BlackBoxSystem, got {type(system).__name__} "
                               "(for a JAX system use control.make_policy)")
    rule = controller.rule
    if not isinstance(rule, Greedy):
        raise EmpowermentError(f"rule={rule.name!r} needs a JAX model to roll its plans out; on a black box use "
                               "rule='parabola' or 'grid'")
    rule.check(system)
    _checks.same_step("the controller's dt", controller.measure.dt, system.dt, "the black box",
                      " (the measure is linearized in the black box's own steps)")
    bound = require_bound(system)
    da = system.action_dim
    measure = controller.measure.bind(system)
    roll = system if rollout is None else rollout
    if not isinstance(roll, BlackBoxSystem) or roll.state_dim != system.state_dim \
            or roll.action_dim != system.action_dim:
        raise EmpowermentError("rollout must be a BlackBoxSystem with the system's state and action sizes")
    n_look = rule.lookahead_steps(roll.dt)
    grid = np.asarray(candidate_grid(bound, rule.candidates_per_axis, da), dtype=float)
    noisy = rule.noisy and n_look > 0

    def reached(x, a, w):
        for k in range(n_look):
            x = np.asarray(roll.step(x, a if w is None else a + w[k]), dtype=float)
        return x

    def policy(x, key):
        x = np.asarray(x, dtype=float)
        if noisy:  # common random numbers: every candidate sees the same draws
            draws = np.asarray(lookahead_draws(rule, key, n_look, da, roll.dt))
            scores = np.array([np.mean([float(measure(reached(x, a, w))) for w in draws]) for a in grid])
        else:
            scores = np.array([float(measure(reached(x, a, None))) for a in grid])
        a, s = rule.choose(grid, scores, bound, xp=np)
        return np.asarray(a, dtype=float), float(s)

    return policy
