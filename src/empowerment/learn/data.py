r"""Transitions $(x_k, a_k, x'_k)$ of one step of duration $\Delta t$: checked once, collected
from a model.

A learned model is fitted to what a system did, not to what it is: `Transitions` holds the
states $x_k$ (N, d_x), the actions $a_k$ (N, d_a) held over the step, and the states
$x'_k$ one step of `dt` seconds later (N, d_x). Every fit reads them from here, so a shape, a
NaN, too few samples or an action outside the bound is refused once, in one line that names
the parameter.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError, positive_float, step_count
from .._checks import seed as check_seed
from ..systems import ControlSystem, DiscreteSystem

#: The fewest transitions a fit takes, per input dimension (d_x + d_a): below it a model of
#: the step is not determined even for a linear system with its offset (d_x + d_a + 1
#: unknowns per output), let alone an ensemble that holds out a part of the data.
MIN_PER_INPUT = 10


@dataclasses.dataclass(frozen=True)
class Transitions:
    r"""N transitions of one step each: $x'_k$ is the state `dt` seconds after $x_k$ under the
    held action $a_k$.

    **Arguments:**

    - `states`: $x_k$, (N, d_x).
    - `actions`: $a_k$, (N, d_a) [the system's action unit].
    - `next_states`: $x'_k$, (N, d_x).
    - `dt`: the step's duration [s] (> 0).
    - `action_bound`: $|a_i| \le$ this for every action, or None (unbounded); an action
      outside it is refused (the data would claim actions the system cannot take).

    Build with `Transitions.of(...)`, which converts and checks; the fields are float64
    NumPy arrays."""

    states: np.ndarray
    actions: np.ndarray
    next_states: np.ndarray
    dt: float
    action_bound: float | None = None

    @classmethod
    def of(cls, states: ArrayLike, actions: ArrayLike, next_states: ArrayLike, dt: float,
           action_bound: float | None = None) -> Transitions:
        """Checked transitions from arrays (a 1-D `actions` is one action per transition).

        **Arguments:** as the class's; array-likes of any float dtype.

        **Returns:** the `Transitions`."""
        x, a, y = (_matrix(name, v) for name, v in (("states", states), ("actions", actions),
                                                     ("next_states", next_states)))
        a = a.reshape(-1, 1) if a.ndim == 1 else a
        if x.shape != y.shape:
            raise EmpowermentError(f"states and next_states must have the same shape (N, d_x), got {x.shape} and "
                                   f"{y.shape}")
        if a.shape[0] != x.shape[0]:
            raise EmpowermentError(f"actions must have one row per transition: {x.shape[0]} states, "
                                   f"{a.shape[0]} actions")
        need = MIN_PER_INPUT * (x.shape[1] + a.shape[1])
        if x.shape[0] < need:
            raise EmpowermentError(f"too few transitions: {x.shape[0]}; a model of d_x = {x.shape[1]}, d_a = "
                                   f"{a.shape[1]} needs at least {need} ({MIN_PER_INPUT} per input dimension)")
        dt = positive_float("dt", dt)
        if action_bound is not None:
            action_bound = positive_float("action_bound", action_bound)
            worst = float(np.max(np.abs(a)))
            if worst > action_bound * (1 + 1e-12):
                k = int(np.argmax(np.max(np.abs(a), axis=1)))
                raise EmpowermentError(f"actions must lie within |a| <= {action_bound:g} (action_bound); "
                                       f"transition {k} has |a| = {worst:g}")
        return cls(x, a, y, dt, action_bound)

    @property
    def size(self) -> int:
        """N, the number of transitions."""
        return int(self.states.shape[0])

    @property
    def state_dim(self) -> int:
        """d_x."""
        return int(self.states.shape[1])

    @property
    def action_dim(self) -> int:
        """d_a."""
        return int(self.actions.shape[1])

    def subset(self, index: ArrayLike) -> Transitions:
        """The transitions at `index` (an integer array or a slice), unchecked (a part of
        checked data).

        **Arguments:**

        - `index`: which rows.

        **Returns:** the `Transitions`."""
        return dataclasses.replace(self, states=self.states[index], actions=self.actions[index],
                                   next_states=self.next_states[index])


def _matrix(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise EmpowermentError(f"{name} must be an array of numbers: {exc}") from None
    if arr.ndim not in (1, 2) or arr.size == 0 or (arr.ndim == 1 and name != "actions"):
        raise EmpowermentError(f"{name} must be a non-empty array of shape (N, d), got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise EmpowermentError(f"{name} holds a non-finite number (NaN or inf) in row {row}")
    return arr


def collect(system: ControlSystem | DiscreteSystem, n: int, *, low: ArrayLike, high: ArrayLike, dt: float | None = None,
            action_bound: float | None = None, seed: int = 0) -> Transitions:
    r"""N random transitions of a JAX model: states uniform in the box [`low`, `high`], actions
    uniform in $[-\bar a, \bar a]^{d_a}$, one step each, no process noise.

    The data a researcher would record by exciting a system with random inputs from random
    states (Jung, Polani & Stone 2011 collect so). A `ControlSystem` is stepped by RK4 over
    `dt` (its own step, `discretize(system, dt)`); a `DiscreteSystem` by its step.

    **Arguments:**

    - `system`: the model that plays the system.
    - `n`: the number of transitions.
    - `low`, `high`: the box of states (d_x,) each.
    - `dt`: the step [s] for a `ControlSystem` (required there); a `DiscreteSystem` has its own.
    - `action_bound`: $\bar a$ (default: the system's `action_bound`, which must then be set).
    - `seed`: seeds the states and the actions (an integer in [0, 2³² − 1]).

    **Returns:** the `Transitions` (with `action_bound` set)."""
    from ..discretize import discretize

    n = step_count("n", n, minimum=1)
    if isinstance(system, ControlSystem):
        if dt is None:
            raise EmpowermentError("collect needs dt (the step in seconds) for a continuous-time ControlSystem")
        step = discretize(system, dt=dt)
    elif isinstance(system, DiscreteSystem):
        step = system
    else:
        raise EmpowermentError(f"collect needs a ControlSystem or a DiscreteSystem, got {type(system).__name__}")
    bound = system.action_bound if action_bound is None else action_bound
    if bound is None:
        raise EmpowermentError("collect needs action_bound: the system has none, and actions must be drawn from a box")
    bound = positive_float("action_bound", bound)
    lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (system.state_dim,)) for v in (low, high))
    if not np.all(hi > lo):
        raise EmpowermentError(f"collect needs high > low in every state component, got low {lo}, high {hi}")
    kx, ka = jax.random.split(jax.random.PRNGKey(check_seed("seed", seed)))
    x = jax.random.uniform(kx, (n, system.state_dim), minval=lo, maxval=hi)
    a = jax.random.uniform(ka, (n, system.action_dim), minval=-bound, maxval=bound)
    w = jnp.zeros(step.noise_dim)
    y = jax.jit(jax.vmap(lambda xi, ai: step.step(xi, ai, w, step.params)))(x, a)
    return Transitions.of(np.asarray(x), np.asarray(a), np.asarray(y), step.dt, bound)
