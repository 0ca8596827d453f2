r"""Episodes whose true plant is stepped on the host: a Gymnasium environment, MuJoCo, any
simulator with a `step(x, a) -> x'` that JAX cannot trace.

`control.run_episode` compiles the whole episode (plant and controller) into one `lax.scan`;
that needs the plant in JAX. Here the plant is a Python callable and the loop is a Python
loop; the decision rule is any `policy(x, key) -> (action, score)`, for example
`control.make_policy(model, controller)` jitted, which scores candidates on a matching JAX
model of the simulator. The result is the same `control.Episode`, so `control.episode_metrics`
and the episode writers apply unchanged.

`host_policy(black_box, controller)` is the same decision rule scored on the black box itself
(e.g. a MuJoCo model, `adapters.mujoco.run_controller`): no JAX model of the plant needed.
"""

from __future__ import annotations

from typing import Callable

import jax
import numpy as np

from . import _checks
from ._checks import EmpowermentError, NonFiniteDynamicsError
from .control import Controller, Episode
from .measures import generalized_empowerment, named_window
from .systems._base import BlackBoxSystem


def run_host_episode(step: Callable, policy: Callable, x0, *, decision_dt: float, duration: float,
                     seed: int = 0, to_model: Callable | None = None) -> Episode:
    r"""Run `duration` seconds of the loop "observe, decide, step" on the host.

    - `step(x, a) -> x'`: advances the true plant by one decision step of `decision_dt`
      seconds (it may keep its own internal state, e.g. an environment; `x'` is what it
      reports).
    - `policy(x_model, key) -> (a, score)`: the decision rule (a JAX PRNG key per decision,
      split from `seed`).
    - `to_model(x) -> x_model`: maps the plant's state into the coordinates the policy
      expects (default: the same).

    Returns an `Episode` with the plant's states (n+1, d_x), the applied actions (n, d_a) and
    the scores (n,). Raises `NonFiniteDynamicsError` naming the step where the plant returned
    a non-finite state.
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
    return Episode(times=np.arange(n + 1) * decision_dt, states=np.stack(states), actions=np.stack(actions),
                   scores=np.asarray(scores))


def host_policy(system: BlackBoxSystem, controller: Controller, rollout: BlackBoxSystem | None = None) -> Callable:
    r"""The controller's decision rule scored on a black box: `policy(x, key) -> (a, score)`.

    The same selection as `control.make_policy`: the candidates are the grid of
    `n_candidates` actions per axis over $[-b, b]^{d_a}$ ($b$ = `system.action_bound`); each is
    held for `controller.lookahead` seconds with `rollout.step` (default: `system.step`) and
    scored by the measure
    (`controller.measure`, `horizon`, `power`, `obs_noise`, `process_noise`, `observation`)
    of the state reached, on the same black box. "grid" takes the best; "parabola" ($d_a = 1$)
    the clipped vertex of the parabola through the scores of $-b, 0, b$ (the best of the three
    if it is convex). "gradient" is refused: a black box is not differentiable.

    Time steps (the documented rule): the black box's own step is the measure's $\Delta t$,
    so `controller.dt` must equal `system.dt` (build the black box with that step, e.g.
    `mujoco_system(..., frame_skip=dt/timestep)`); `horizon` must be a whole multiple of it, and
    `lookahead` a whole multiple of the rollout's step `rollout.dt` (`lookahead_dt` is not
    used: the rollout's own step is). The true-simulation fields are not used either. `controller.observation` (if given) replaces the system's
    observation: tangent-space indices or a (d_y, tangent_dim) matrix. With
    `lookahead_noise` > 0 the rollout holds $a + w_k$, $w_k \sim \mathcal N(0,
    \text{lookahead\_noise}/\Delta t)$ per step, averaged over `noise_samples` draws from
    `key` (the same draws for every candidate).
    """
    if not isinstance(system, BlackBoxSystem):
        raise EmpowermentError(f"host_policy needs a BlackBoxSystem, got {type(system).__name__} "
                               "(for a JAX system use control.make_policy)")
    c = controller
    if c.rule == "gradient":
        raise EmpowermentError("rule='gradient' needs a differentiable score; a BlackBoxSystem is not "
                               "differentiable: use rule='parabola' or 'grid'")
    if abs(c.dt - system.dt) > 1e-9 * system.dt:
        raise EmpowermentError(f"controller dt = {c.dt} s must equal the black box's step dt = {system.dt} s "
                               "(the measure is linearized in the black box's own steps)")
    bound = system.action_bound
    if bound is None:
        raise EmpowermentError(f"system {system.name!r} has no action_bound; the controller needs a bounded action box")
    da = system.action_dim
    if c.rule == "parabola" and da != 1:
        raise EmpowermentError(f"rule='parabola' needs a one-dimensional action (action_dim = {da}); use rule='grid'")
    msys = system if c.observation is None else system.replace(observation=c.observation)
    T_e = _checks.steps_from_seconds("horizon", c.horizon, system.dt)
    T_a, delta_T = named_window(c.measure, T_e)
    roll = system if rollout is None else rollout
    if not isinstance(roll, BlackBoxSystem) or roll.state_dim != system.state_dim \
            or roll.action_dim != system.action_dim:
        raise EmpowermentError("rollout must be a BlackBoxSystem with the system's state and action sizes")
    n_look = 0 if c.lookahead == 0 else _checks.steps_from_seconds("lookahead", c.lookahead, roll.dt)
    axis = np.linspace(-bound, bound, c.n_candidates)
    grid = np.stack([m.ravel() for m in np.meshgrid(*([axis] * da), indexing="ij")], axis=-1)
    noise_scale = np.sqrt(c.lookahead_noise / roll.dt)
    noisy = c.lookahead_noise > 0 and n_look > 0

    def reached(x, a, w):
        for k in range(n_look):
            x = np.asarray(roll.step(x, a if w is None else a + w[k]), dtype=float)
        return x

    def measure(x):
        return float(generalized_empowerment(msys, x, T_e=T_e, T_a=T_a, delta_T=delta_T, power=c.power,
                                             obs_noise=c.obs_noise, process_noise=c.process_noise))

    def policy(x, key):
        x = np.asarray(x, dtype=float)
        if noisy:  # common random numbers: every candidate sees the same draws
            draws = noise_scale * np.asarray(jax.random.normal(key, (c.noise_samples, n_look, da)))
            scores = np.array([np.mean([measure(reached(x, a, w)) for w in draws]) for a in grid])
        else:
            scores = np.array([measure(reached(x, a, None)) for a in grid])
        best = int(np.argmax(scores))
        if c.rule == "grid":
            return grid[best], float(scores[best])
        s_lo, s_mid, s_hi = scores
        curvature = s_lo - 2.0 * s_mid + s_hi
        if curvature < 0:
            a = float(np.clip(bound * 0.5 * (s_lo - s_hi) / curvature, -bound, bound))
        else:
            a = float(grid[best, 0])
        return np.array([a]), float(scores[best])

    return policy
