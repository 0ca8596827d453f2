r"""The single pendulum of the paper's eq. (pendulum-equation-ito).

$$d\theta = \dot\theta\,dt,\qquad d\dot\theta = \frac{g}{\ell}\sin\theta\,dt + \frac{da + dW}{m\ell^2}$$

| | |
|---|---|
| state | $(\theta, \dot\theta)$: angle from the **upright** vertical [rad], angular velocity [rad/s] |
| action | torque $a$ at the pivot [N·m], $|a| \le 1$ |
| noise | Wiener torque $dW$ entering like the action ($h = g$) |
| defaults | m = 1 kg, ℓ = 1 m, g = 9.81 m/s² |

θ = 0 is upright (unstable), θ = ±π hanging down (stable). The gravity torque at the
horizontal is mgℓ = 9.81 N·m, so |a| ≤ 1 cannot lift the pendulum directly: it must pump.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._fastmath import sincos
from ._base import ControlSystem
from .task import CatchCalibration, Task


class PendulumParams(NamedTuple):
    """The pendulum's parameters (`ControlSystem.params`): `m` the bob's mass [kg], `l` the
    rod's length [m], `g` the gravitational acceleration [m/s²]."""

    m: float = 1.0  #: mass [kg]
    l: float = 1.0  #: length [m]
    g: float = 9.81  #: gravitational acceleration [m/s²]

    UNITS = {"m": "kg", "l": "m", "g": "m/s^2"}  # not a field: each parameter's unit, for listings


def _drift(x, p):
    return jnp.stack([x[1], p.g / p.l * sincos(x[0])[0]])


def _gain(x, p):
    return jnp.stack([jnp.zeros_like(x[:1]), jnp.ones_like(x[:1]) / (p.m * p.l**2)])


def links(x: ArrayLike, params: PendulumParams | None = None) -> np.ndarray:
    """Pivot and bob positions (2, 2) [m] at state x (θ from upright, y up), for drawing."""
    l = float(getattr(params, "l", 1.0))
    return np.array([[0.0, 0.0], [l * np.sin(x[0]), l * np.cos(x[0])]])


#: The swing-up task: from hanging at rest (θ = π) to upright (θ = 0) within 0.2 rad, with the
#: library's default controller (its measure `controller.DEFAULT_MEASURE`: the authors' script's
#: numbers read in the library's units, about 10× the script's power and process noise; the
#: script's θ = 0 is hanging, this pendulum's upright). The LQR catch level (not the paper's
#: rule; `python -m empowerment.catch` recomputes it) holds at the default parameters, bound 1
#: and a decision step of 0.01 s.
TASK = Task(
    start=(np.pi, 0.0), goal=(0.0, 0.0), angles=(0,), link_angles=((1.0, 0.0),), goal_tolerance=0.2,
    catch=CatchCalibration(level=60.8874, decision_dt=0.01, action_bound=1.0, params=tuple(PendulumParams())),
    links=links,
)


def pendulum(m: float = 1.0, l: float = 1.0, g: float = 9.81, action_bound: float = 1.0,
             observation: tuple[int, ...] | ArrayLike | None = None) -> ControlSystem:
    """The paper's pendulum (θ from upright); see the module docstring for equations and units.

    **Arguments:**

    - `m`: the mass of the bob [kg] (default 1).
    - `l`: the length of the (massless) rod, pivot to bob [m] (default 1).
    - `g`: the gravitational acceleration [m/s²] (default 9.81).
    - `action_bound`: the largest pivot torque |a| a controller may apply [N·m] (default 1).
    - `observation`: what is observed: `None` (default: the whole state), a tuple of state
      indices, or a matrix C of shape (d_y, 2).

    **Returns:** a `ControlSystem` with state (θ, θ̇) [rad, rad/s], one torque action [N·m] and
    its swing-up `task` (whose LQR catch level was calibrated at the default parameters).
    """
    return ControlSystem(
        drift=_drift, gain=_gain, params=PendulumParams(m, l, g), state_dim=2, action_dim=1,
        observation=observation, action_bound=action_bound, name="pendulum",
        state_names=("theta", "theta_dot"), state_units=("rad", "rad/s"), action_units="N m",
        description="single pendulum, theta from upright, torque at the pivot (paper eq. pendulum-equation-ito)",
        task=TASK,
    )
