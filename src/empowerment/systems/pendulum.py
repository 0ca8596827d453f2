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

from ._base import ControlSystem


class PendulumParams(NamedTuple):
    m: float = 1.0  #: mass [kg]
    l: float = 1.0  #: length [m]
    g: float = 9.81  #: gravitational acceleration [m/s²]


def _drift(x, p):
    return jnp.stack([x[1], p.g / p.l * jnp.sin(x[0])])


def _gain(x, p):
    return jnp.stack([jnp.zeros_like(x[:1]), jnp.ones_like(x[:1]) / (p.m * p.l**2)])


def pendulum(m: float = 1.0, l: float = 1.0, g: float = 9.81, action_bound: float = 1.0,
             observation=None) -> ControlSystem:
    """The paper's pendulum (θ from upright); see the module docstring for equations and units."""
    return ControlSystem(
        drift=_drift, gain=_gain, params=PendulumParams(m, l, g), state_dim=2, action_dim=1,
        observation=observation, action_bound=action_bound, name="pendulum",
        state_names=("theta", "theta_dot"), state_units=("rad", "rad/s"), action_units="N m",
        description="single pendulum, theta from upright, torque at the pivot (paper eq. pendulum-equation-ito)",
    )
