r"""Episodes whose true plant is stepped on the host: a Gymnasium environment, MuJoCo, any
simulator with a `step(x, a) -> x'` that JAX cannot trace.

`control.run_episode` compiles the whole episode (plant and controller) into one `lax.scan`;
that needs the plant in JAX. Here the plant is a Python callable and the loop is a Python
loop; the decision rule is any `policy(x, key) -> (action, score)`, for example
`control.make_policy(model, controller)` jitted, which scores candidates on a matching JAX
model of the simulator. The result is the same `control.Episode`, so `control.episode_metrics`
and the episode writers apply unchanged.
"""

from __future__ import annotations

from typing import Callable

import jax
import numpy as np

from . import _checks
from ._checks import NonFiniteDynamicsError
from .control import Episode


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
