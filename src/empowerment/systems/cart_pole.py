r"""The cart-pole of the paper's eq. (cart-pole): a pole on a cart, force on the cart only.

The pole is a point mass $m$ on a massless rod of length $\ell$, hinged on a cart of mass $M$
that rolls without friction on an unbounded horizontal rail. With $\theta$ measured from the
**upright** vertical (like the pendulum) and $D(\theta) = M + m\sin^2\theta$:

$$\ddot x = \frac{a + \dot W + m\sin\theta\,(g\cos\theta - \ell\dot\theta^2)}{D(\theta)},\qquad
\ddot\theta = \frac{(a + \dot W)\cos\theta + (M+m)\,g\sin\theta
- m\ell\dot\theta^2\sin\theta\cos\theta}{\ell\,D(\theta)}.$$

Conversion from the paper: the paper measures its angle $\vartheta$ from hanging down, and its
$\ddot\vartheta$ equation lacks the denominator $\ell(M + m\sin^2\vartheta)$ (see the paper
notes); with the denominator it is the standard form (e.g. Tedrake, *Underactuated Robotics*,
ch. 3). Here $\theta = \vartheta - \pi$, so $\sin\vartheta = -\sin\theta$,
$\cos\vartheta = -\cos\theta$, and $\sin\vartheta\cos\vartheta = \sin\theta\cos\theta$, which gives
the equations above. The sense of rotation is the paper's: the pole's mass is at
$(x - \ell\sin\theta,\ \ell\cos\theta)$ ($y$ up), so $\theta > 0$ leans the pole towards $-x$,
and pushing the cart towards $+x$ ($a > 0$) rotates the pole towards $\theta > 0$.

| | |
|---|---|
| state | $(x, \theta, \dot x, \dot\theta)$ [m, rad, m/s, rad/s] |
| angle | $\theta$ of the pole from the **upright** vertical; θ = 0 upright (unstable), ±π hanging (stable) |
| action | horizontal force $a$ on the cart [N], $|a| \le 1$; $a > 0$ pushes towards $+x$ |
| noise | Wiener force $dW$ on the cart, entering like the action ($h = g$) |
| defaults | M = 1 kg, m = 0.1 kg, ℓ = 0.5 m, g = 9.81 m/s² |

The control-affine form: drift $f$ is the above with $a = \dot W = 0$; gain
$g(x) = (0, 0, 1/D, \cos\theta/(\ell D))^\top$ (4 × 1). The cart position $x$ is cyclic (every
$x$ is an equilibrium), so the linearization has a double zero eigenvalue.

Why these defaults. The paper gives no values; the requirement is that $|a| \le 1$ N be at most a
fifth of the largest gravity force it works against, so that, as for the pendulum (1 N·m against
mgℓ = 9.81 N·m), the pole cannot be lifted directly and swinging up requires pumping. The cart
force acts horizontally and turns the pole only by accelerating the pivot: in the cart's frame the
pole feels gravity $g$ and an inertial acceleration $-\ddot x$. To hold the pole still at a lean
$\theta$ the cart must accelerate at $g\tan\theta$, which takes the force $(M+m)\,g\tan\theta$
(set $\ddot\theta = \dot\theta = 0$ above). That grows without bound towards the horizontal (a
horizontal pole cannot be held by pushing its pivot at all), so the scale of the gravity force
the cart force works against is $(M+m)\,g$: the force at which the pivot's acceleration equals
$g$ (a 45° lean). With M = 1 kg and m = 0.1 kg it is 10.8 N, so the bound is 1/10.8 of it
(< 1/5), and 1 N holds the pole statically only within arctan(1/10.8) = 0.092 rad of upright. A
held push of 1 N from hanging tilts the pole's apparent vertical by about $\arctan(a/(Mg))$ =
0.10 rad and so swings it by about 0.2 rad and no more. The pole's weight $mg$ = 0.98 N is not
the relevant scale: for $m \ll M$ the pole's motion depends on $m$ only through $m/M$, and what
sets the pivot's acceleration is $a/M$. ℓ = 0.5 m (the usual half-metre pole) sets the time scale
$\sqrt{\ell/g}$ = 0.23 s and does not enter the force ratio.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._fastmath import sincos
from ._base import ControlSystem
from .task import CatchCalibration, Task


class CartPoleParams(NamedTuple):
    """The cart-pole's parameters (`ControlSystem.params`): `M` the cart's mass [kg], `m` the
    pole's point mass [kg], `l` the pole's length, pivot to its mass [m], `g` the
    gravitational acceleration [m/s²]."""

    M: float = 1.0  #: cart mass [kg]
    m: float = 0.1  #: pole mass (a point mass at the end of the rod) [kg]
    l: float = 0.5  #: pole length, pivot to the pole's mass [m]
    g: float = 9.81  #: gravitational acceleration [m/s²]

    UNITS = {"M": "kg", "m": "kg", "l": "m", "g": "m/s^2"}  # not a field: each parameter's unit


def _drift(x, p):
    th, v, w = x[1], x[2], x[3]
    s, c = sincos(th)
    den = p.M + p.m * s**2
    xdd = p.m * s * (p.g * c - p.l * w**2) / den
    thdd = ((p.M + p.m) * p.g * s - p.m * p.l * w**2 * s * c) / (p.l * den)
    return jnp.stack([v, w, xdd, thdd])


def _gain(x, p):
    th = x[1]
    s, c = sincos(th)
    den = p.M + p.m * s**2
    zero = jnp.zeros_like(den)
    return jnp.stack([zero, zero, 1.0 / den, c / (p.l * den)])[:, None]


def links(x: ArrayLike, params: CartPoleParams | None = None) -> np.ndarray:
    """Cart and pole-mass positions (2, 2) [m] at state x (θ from upright, y up)."""
    l = float(getattr(params, "l", 0.5))
    c = np.array([x[0], 0.0])
    return np.array([c, c + [l * np.sin(x[1]), l * np.cos(x[1])]])


#: The swing-up task: from the pole hanging at rest to upright within 0.3 rad, the cart free.
#: Controller defaults measured from hanging at rest, 30 s, deterministic plant: upright
#: (< 0.3 rad) from 16.54 s and held to the end (13.46 s), cart excursion 1.53 m. With
#: sim_noise=1e-3, seeds 0-3: reached 15.5-17.8 s, held 12.2-14.5 s, excursion 1.2-7.2 m.
#: (Observing the full state, or lookahead 0.2 s, stalls at a ~1.2 rad swing; empowerment and
#: kicked CEF stay at rest.)
TASK = Task(
    start=(0.0, np.pi, 0.0, 0.0), goal=(0.0, 0.0, 0.0, 0.0), angles=(1,), free=(0,),
    link_angles=((0.0, 1.0, 0.0, 0.0),), goal_tolerance=0.3,
    controller={"measure": "controlled-lyapunov", "horizon": 1.0, "observation": (1, 3), "lookahead": 0.1,
                "process_noise": 0.1},
    catch=CatchCalibration(level=36.2039, decision_dt=0.01, action_bound=1.0, params=tuple(CartPoleParams())),
    links=links, ground=True, excursions={"cart_excursion_m": 0},
)


def cart_pole(M: float = 1.0, m: float = 0.1, l: float = 0.5, g: float = 9.81,
              action_bound: float = 1.0, observation: tuple[int, ...] | ArrayLike | None = None) -> ControlSystem:
    """The paper's cart-pole (θ from upright, force on the cart); see the module docstring.

    **Arguments:**

    - `M`: the cart mass [kg] (default 1).
    - `m`: the pole mass, a point mass at the end of a massless rod [kg] (default 0.1).
    - `l`: the pole length, pivot to the pole's mass [m] (default 0.5).
    - `g`: the gravitational acceleration [m/s²] (default 9.81).
    - `action_bound`: the largest horizontal force |a| on the cart a controller may apply [N]
      (default 1).
    - `observation`: what is observed: `None` (default: the whole state), a tuple of state
      indices, or a matrix C of shape (d_y, 4).

    **Returns:** a `ControlSystem` with state (x, θ, ẋ, θ̇) [m, rad, m/s, rad/s], one force
    action [N] and its swing-up `task` (the cart position free; the LQR catch level was
    calibrated at the default parameters).
    """
    return ControlSystem(
        drift=_drift, gain=_gain, params=CartPoleParams(M, m, l, g), state_dim=4, action_dim=1,
        observation=observation, action_bound=action_bound, name="cart-pole",
        state_names=("x", "theta", "x_dot", "theta_dot"), state_units=("m", "rad", "m/s", "rad/s"),
        action_units="N",
        description="cart-pole, theta from upright, horizontal force on the cart "
                    "(paper eq. cart-pole with the denominator l(M + m sin^2 theta))",
        task=TASK,
    )
