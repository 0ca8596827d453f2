r"""Time discretization: one step function that the trajectory and its Jacobians share.

The continuous system $\dot x = f(x) + g(x)a + h(x)w$ is integrated over one step of length
`dt` with $a$ and $w$ held constant (zero-order hold). Euler's step is the paper's eq.
(discretized-dynamics), $\bar x_{s} = \bar x_{s-1} + [f(\bar x_{s-1}) + g(\bar x_{s-1})a]\,dt$;
RK4 is the classical fourth-order Runge–Kutta step. `substeps` splits each step into equal
sub-steps of the same scheme (the held inputs stay the same).
"""

from __future__ import annotations

from typing import Callable

import jax
from jax.typing import ArrayLike

from ._checks import EmpowermentError, choice, positive_float
from .systems import ControlSystem, DiscreteSystem, check_shapes

INTEGRATORS = ("euler", "rk4")


def euler_step(vf: Callable[[ArrayLike], jax.Array], x: ArrayLike, h: float) -> jax.Array:
    """One explicit Euler step, $x + h\\,v(x)$.

    **Arguments:**

    - `vf`: the vector field $v$, a function of the state alone (inputs already held).
    - `x`: the state at the start of the step.
    - `h`: the step length in seconds.

    **Returns:** the state after the step.

    **Example:**

        emp.euler_step(lambda x: -x, jnp.array([1.0]), 0.1)     # [0.9]
    """
    return x + h * vf(x)


def rk4_step(vf: Callable[[ArrayLike], jax.Array], x: ArrayLike, h: float) -> jax.Array:
    """The classical Runge–Kutta step of order 4 for $\\dot x = v(x)$.

    **Arguments:**

    - `vf`: the vector field $v$, a function of the state alone (inputs already held).
    - `x`: the state at the start of the step.
    - `h`: the step length in seconds.

    **Returns:** the state after the step.

    **Example:**

        emp.rk4_step(lambda x: -x, jnp.array([1.0]), 0.1)       # [0.9048375] ≈ e^{-0.1}
    """
    k1 = vf(x)
    k2 = vf(x + 0.5 * h * k1)
    k3 = vf(x + 0.5 * h * k2)
    k4 = vf(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


_SCHEMES = {"euler": euler_step, "rk4": rk4_step}


#: Up to this many substeps are unrolled (fast for the usual 1-10); more run as a loop, whose
#: compile time does not grow with the count (a 0.1 s decision step at 1 ms is 100 substeps).
UNROLLED_SUBSTEPS = 10


def discretize(system: ControlSystem, dt: float, method: str = "rk4", substeps: int = 1) -> DiscreteSystem:
    """Turn a `ControlSystem` into a `DiscreteSystem` with steps of `dt` seconds.

    **Arguments:**

    - `system`: the continuous-time system.
    - `dt`: the step $\\Delta t$ in seconds (> 0). It is also the time resolution of the
      action sequence, and fixes the power normalization (energy $|a|^2\\Delta t$ per step).
    - `method`: "rk4" (default) or "euler" (the paper's eq. discretized-dynamics).
    - `substeps`: integrate each step with this many equal sub-steps (default 1).

    **Returns:** a `DiscreteSystem` with steps of `dt` seconds (the same parameters, observation,
    bound, names, units and `task`; `integrator` "rk4", "euler", or e.g. "rk4x10" with
    substeps), whose noise enters like the action when the system's does (h = g).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.01, method="rk4")
        pend.steps(0.5)                    # 50 steps in 0.5 s
        pend(jnp.array([0.1, 0.0]))        # one step from a tilt of 0.1 rad, no action
    """
    if not isinstance(system, ControlSystem):
        raise EmpowermentError(f"discretize expects a ControlSystem, got {type(system).__name__}")
    dt = positive_float("dt", dt)
    choice("method", method, INTEGRATORS)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise EmpowermentError(f"substeps must be a positive integer, got {substeps!r}")
    check_shapes(system)
    scheme = _SCHEMES[method]
    h = dt / substeps
    vector_field = system.vector_field

    def step(x, a, w, params):
        vf = lambda y: vector_field(y, a, w, params)  # noqa: E731
        if substeps > UNROLLED_SUBSTEPS:  # a loop: its body compiles once
            return jax.lax.fori_loop(0, substeps, lambda i, y: scheme(vf, y, h), x)
        for _ in range(substeps):
            x = scheme(vf, x, h)
        return x

    label = method if substeps == 1 else f"{method}x{substeps}"
    return DiscreteSystem(
        step=step, params=system.params, state_dim=system.state_dim,
        action_dim=system.action_dim, noise_dim=system.noise_dim, dt=dt,
        observation=system.observation, action_bound=system.action_bound, integrator=label,
        noise_like_action=system.noise_gain is None,
        name=system.name, state_names=system.state_names, state_units=system.state_units,
        action_units=system.action_units, description=system.description, task=system.task,
    )
