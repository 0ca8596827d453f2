r"""What a swing-up task knows about a system, beside its equations: the `Task` record.

The core (measures, landscapes) needs only the equations. A controller experiment needs more:
where an episode starts (hanging at rest), which equilibrium is the goal (upright), which state
components are angles (wrapped to $(-\pi, \pi]$), how close to the goal counts as "reached",
which controller settings work, where an optional LQR catch was calibrated, and how to draw the
system. A `Task` holds all of it as plain data and travels with the system object
(`system.task`), so a renamed copy (`pendulum().replace(name="mine")`) or a user's system that
carries one behaves exactly like the built-in. Nothing outside `systems/` looks a system up by
its name.

**Distance from the goal.** Each row $r_i$ of `link_angles` maps a state deviation to the
absolute angle of one link from its goal orientation; the distance is
$\max_i |\mathrm{wrap}(r_i \cdot (x - x^\star))|$ [rad]. Pendulum: $r = (1, 0)$. Double pendulum:
$(1, 0, 0, 0)$ and $(1, 1, 0, 0)$ (link 2's absolute angle is $\theta_1 + \theta_2$). Cart-pole:
$(0, 1, 0, 0)$.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError, hashable


def wrap_angle(theta: ArrayLike) -> jax.Array:
    r"""Angle wrapped to $(-\pi, \pi]$: $\pi - ((\pi - \theta) \bmod 2\pi)$.

    **Arguments:**

    - `theta`: an angle or array of angles [rad] (any shape; elementwise, differentiable).

    **Returns:** the wrapped angles [rad], same shape.

    **Example:**

        emp.systems.wrap_angle(jnp.array([3.5, -np.pi, np.pi]))     # [3.5 − 2π, π, π]
    """
    return jnp.pi - jnp.mod(jnp.pi - theta, 2 * jnp.pi)


@dataclasses.dataclass(frozen=True)
class CatchCalibration:
    r"""Where the level $c$ of an LQR catch region $\delta x^\top S\,\delta x < c$ was calibrated
    (`empowerment.catch.estimate_level`): $S$ scales like $1/\Delta t$ and depends on the
    parameters and the bound, so the level is valid only under these conditions.

    **Arguments:**

    - `level`: $c$ (dimensionless: $S$ is the LQR cost-to-go with $Q = I$, $R = I$).
    - `decision_dt`: the decision step it was computed for [s].
    - `action_bound`: the bound $b$ of the clipped LQR [action unit].
    - `params`: the parameter values (as a tuple of floats, in the system's parameter order and
      units).
    """

    level: float
    decision_dt: float
    action_bound: float
    params: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class Task:
    r"""The swing-up task of a system (see the module docstring).

    **Arguments:**

    - `start`: the state an episode starts from by default (hanging at rest), (d_x,).
    - `goal`: the goal equilibrium $x^\star$ (upright), (d_x,).
    - `angles`: indices of the state components that are angles [rad] (wrapped when a
      deviation from the goal is taken).
    - `free`: indices of coordinates that are free at the goal (every value is an equilibrium,
      e.g. the cart position); an LQR about the goal drops them.
    - `link_angles`: rows mapping a deviation $x - x^\star$ to each link's angle from its goal
      orientation; the distance from the goal is the largest wrapped one [rad].
    - `goal_tolerance`: the goal region is distance < this [rad].
    - `controller`: controller settings that work for this system, as flat
      `Controller.with_settings` keywords (e.g. `{"measure": "controlled-lyapunov"}`); empty:
      the library's defaults (`controller.DEFAULT_MEASURE`: the authors' pendulum script's
      numbers read in the library's units, about 10× the script's power and process noise).
    - `catch`: a `CatchCalibration`, or None (a catch needs an explicit level).
    - `links`: `links(x, params) -> (k, 2)` joint positions [m] for drawing (params may be
      None: default lengths); None if it cannot be drawn.
    - `ground`: draw a horizontal rail (the cart-pole).
    - `excursions`: extra summary numbers `{name: state index}`: the largest |x_i| over an
      episode (e.g. `{"cart_excursion_m": 0}`).
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    angles: tuple[int, ...]
    link_angles: tuple[tuple[float, ...], ...]
    goal_tolerance: float
    free: tuple[int, ...] = ()
    controller: tuple[tuple[str, Any], ...] = ()
    catch: CatchCalibration | None = None
    links: Callable[[Any, Any], np.ndarray] | None = None
    ground: bool = False
    excursions: tuple[tuple[str, int], ...] = ()

    def __post_init__(self):
        # Everything is stored as (nested) tuples of plain numbers, so the record is hashable:
        # it rides in a system's static pytree metadata (a jit cache key).
        def numbers(name, value, kind, ndim):
            arr = np.asarray(value, dtype=float)
            if arr.ndim != ndim or not np.all(np.isfinite(arr)) or (kind is int and np.any(arr != np.round(arr))):
                raise EmpowermentError(f"task {name} must be a {'matrix' if ndim == 2 else 'list'} of finite "
                                       f"{'integers' if kind is int else 'numbers'}, got {value!r}")
            return tuple(tuple(kind(v) for v in row) for row in arr) if ndim == 2 else tuple(kind(v) for v in arr)

        for name, kind, ndim in (("start", float, 1), ("goal", float, 1), ("angles", int, 1), ("free", int, 1),
                                 ("link_angles", float, 2)):
            object.__setattr__(self, name, numbers(name, getattr(self, name), kind, ndim))
        d = len(self.goal)
        if len(self.start) != d:
            raise EmpowermentError(f"task start has {len(self.start)} components, goal {d}")
        if not self.link_angles or any(len(r) != d for r in self.link_angles):
            raise EmpowermentError(f"task link_angles must be rows of {d} numbers")
        for name in ("angles", "free"):
            idx = getattr(self, name)
            if any(not 0 <= i < d for i in idx):
                raise EmpowermentError(f"task {name} must be state indices in [0, {d}), got {idx}")
        if not (np.isfinite(self.goal_tolerance) and self.goal_tolerance > 0):
            raise EmpowermentError(f"task goal_tolerance must be a positive angle [rad], got {self.goal_tolerance!r}")
        object.__setattr__(self, "goal_tolerance", float(self.goal_tolerance))
        pairs = {name: dict(getattr(self, name)) for name in ("controller", "excursions")}
        object.__setattr__(self, "controller", tuple((str(k), hashable(v)) for k, v in pairs["controller"].items()))
        object.__setattr__(self, "excursions", tuple((str(k), int(i)) for k, i in pairs["excursions"].items()))
        try:
            hash(self)
        except TypeError as exc:
            raise EmpowermentError(f"task fields must be plain numbers, strings and tuples ({exc})") from None

    @property
    def controller_settings(self) -> dict:
        """The default controller settings as a dict of `Controller.with_settings` keywords."""
        return dict(self.controller)

    def distance(self, states: ArrayLike) -> jax.Array:
        r"""Distance from the goal [rad] of `states` (..., d_x): the largest wrapped link angle."""
        s = jnp.asarray(states)
        rows = jnp.asarray(self.link_angles, dtype=s.dtype)
        goal = jnp.asarray(self.goal, dtype=s.dtype)
        dev = s - jnp.broadcast_to(goal, s.shape)
        return jnp.max(jnp.abs(wrap_angle(dev @ rows.T)), axis=-1)

    def in_goal(self, states: ArrayLike) -> jax.Array:
        """Whether each state is in the goal region (distance < `goal_tolerance`)."""
        return self.distance(states) < self.goal_tolerance

    def deviation(self, x: ArrayLike) -> jax.Array:
        r"""$\delta x = x - x^\star$ with the angles wrapped and the free coordinates dropped."""
        x = jnp.asarray(x)
        d = x - jnp.broadcast_to(jnp.asarray(self.goal, dtype=jnp.result_type(x, float)), x.shape)
        if self.angles:
            idx = np.asarray(self.angles)
            d = d.at[..., idx].set(wrap_angle(d[..., idx]))
        return d[..., self.kept]

    @property
    def kept(self) -> np.ndarray:
        """Indices of the coordinates that are not free."""
        return np.array([i for i in range(len(self.goal)) if i not in self.free], dtype=int)

    def replace(self, **changes: Any) -> Task:
        """A copy with the fields in `changes` changed (validated again)."""
        return dataclasses.replace(self, **changes)


def require_task(system: object, needed_for: str) -> Task:
    """`system.task`, or an error saying what needs it and how to give one.

    **Arguments:**

    - `system`: any system; its `task` (a `Task`, or None) is read.
    - `needed_for`: what needs the task, for the error message (e.g. "a swing-up episode").

    **Returns:** the system's `Task`; raises `EmpowermentError` if it has none.

    **Example:**

        emp.systems.require_task(emp.systems.pendulum(), "a swing-up").goal     # (0.0, 0.0)
    """
    task = system.task
    if task is None:
        raise EmpowermentError(
            f"system {system.name!r} has no task (start state, goal equilibrium, tolerance), which "
            f"{needed_for} needs; give it one: system.replace(task=empowerment.systems.Task(...)), "
            "or copy a built-in's (e.g. empowerment.systems.pendulum().task)")
    return task
