r"""The double pendulum of the paper's eq. (double-pend): the acrobot of Sutton & Barto's book.

Torque acts on the middle joint only (between the links); the shoulder is a free pivot. These
are the book's equations (*Reinforcement Learning: An Introduction*, the acrobot, with the
$-m_2\ell_1\ell_{c2}\dot\theta_1^2\sin\theta_2$ term in $\ddot\theta_2$) rewritten with
$\theta_1$ measured from the **upright** vertical, like the pendulum:

$$M(\theta)\begin{pmatrix}\ddot\theta_1\\ \ddot\theta_2\end{pmatrix}
= -\begin{pmatrix}\phi_1\\ \psi_2\end{pmatrix} + \begin{pmatrix}0\\ 1\end{pmatrix}(a + \dot W),
\qquad M = \begin{pmatrix}d_1 & d_2\\ d_2 & d_3\end{pmatrix}$$

$$d_1 = m_1\ell_{c1}^2 + m_2(\ell_1^2 + \ell_{c2}^2 + 2\ell_1\ell_{c2}\cos\theta_2) + I_1 + I_2,
\quad d_2 = m_2(\ell_{c2}^2 + \ell_1\ell_{c2}\cos\theta_2) + I_2,\quad d_3 = m_2\ell_{c2}^2 + I_2$$

$$\phi_2 = -m_2\ell_{c2}\,g\sin(\theta_1+\theta_2),\qquad
\psi_2 = \phi_2 + m_2\ell_1\ell_{c2}\dot\theta_1^2\sin\theta_2$$

$$\phi_1 = -m_2\ell_1\ell_{c2}\dot\theta_2^2\sin\theta_2
- 2m_2\ell_1\ell_{c2}\dot\theta_1\dot\theta_2\sin\theta_2
- (m_1\ell_{c1} + m_2\ell_1)\,g\sin\theta_1 + \phi_2$$

Solved in closed form with $\Delta = d_1 d_3 - d_2^2 > 0$, the control-affine form is

$$\ddot\theta_1 = \frac{-d_3\phi_1 + d_2\psi_2}{\Delta} - \frac{d_2}{\Delta}(a + \dot W),\qquad
\ddot\theta_2 = \frac{d_2\phi_1 - d_1\psi_2}{\Delta} + \frac{d_1}{\Delta}(a + \dot W),$$

so the drift is $f = (\dot\theta_1, \dot\theta_2, \cdot, \cdot)$ and the gain
$g = (0, 0, -d_2/\Delta, d_1/\Delta)^\top$ (4 × 1); the Wiener torque enters like the action
($h = g$). Eliminating $\ddot\theta_1$ from the first row gives back the book's (and the paper's)
form $\ddot\theta_2 = (a + \tfrac{d_2}{d_1}\phi_1 - m_2\ell_1\ell_{c2}\dot\theta_1^2\sin\theta_2
- \phi_2)/(d_3 - d_2^2/d_1)$.

Angle convention, and how it was converted: the book measures $\theta_1$ from hanging down and
writes $\cos(\theta_1 - \pi/2) = \sin\theta_1$ and $\cos(\theta_1 + \theta_2 - \pi/2)$; the
paper writes $\cos\theta_1$, $\cos(\theta_1+\theta_2)$ (from the horizontal). Here
$\theta_1 = \theta_1^{\text{book}} - \pi$, which only flips the sign of the two gravity sines.
$\theta_2$ is the angle of link 2 relative to link 1 (unchanged). With the shoulder at the
origin and $y$ up, the elbow is at $\ell_1(\sin\theta_1, \cos\theta_1)$ and link 2's centre
of mass at that plus $\ell_{c2}(\sin(\theta_1+\theta_2), \cos(\theta_1+\theta_2))$.

| | |
|---|---|
| state | $(\theta_1, \theta_2, \dot\theta_1, \dot\theta_2)$ [rad, rad, rad/s, rad/s] |
| angles | $\theta_1$ of link 1 from the **upright** vertical; $\theta_2$ of link 2 relative to link 1 |
| equilibria | (0, 0) both links upright (unstable); (π, 0) both hanging (stable); (0, π), (π, π) folded |
| action | torque $a$ at the middle joint [N·m], $|a| \le 1$ |
| noise | Wiener torque $dW$ at the middle joint, entering like the action ($h = g$) |
| defaults | m₁ = m₂ = 1 kg, ℓ₁ = ℓ₂ = 1 m, ℓ_c1 = ℓ_c2 = 0.5 m, I₁ = I₂ = 1 kg·m², g = 9.8 m/s² |

The defaults are the book's. $I_i$ is link $i$'s moment of inertia about its centre of mass
(the parallel-axis terms are in $d_1$, $d_2$, $d_3$). $\ell_2$ does not enter the dynamics (only
$\ell_{c2}$ does); it is kept for drawing and energy. The largest gravity torque the middle-joint
torque works against directly is link 2's, $m_2\ell_{c2}g = 4.9$ N·m (link 2 horizontal), so
$|a| \le 1$ is 1/4.9 ≈ 0.204 of it, just over a fifth; the whole chain's gravity torque about
the shoulder, which any swing-up must overcome, is $(m_1\ell_{c1} + m_2\ell_1 + m_2\ell_{c2})g
= 19.6$ N·m, twenty times the bound. A held torque of 1 N·m from hanging bends the chain by a few
tenths of a radian and no more: swinging up requires pumping.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._fastmath import sincos
from ._base import ControlSystem
from .task import CatchCalibration, Task


class DoublePendulumParams(NamedTuple):
    """The double pendulum's parameters (`ControlSystem.params`): `m1`, `m2` the links' masses
    [kg]; `l1`, `l2` their lengths [m] (`l2` only for drawing); `lc1`, `lc2` the distances from
    each link's joint to its centre of mass [m]; `I1`, `I2` the links' moments of inertia about
    their centres of mass [kg m²]; `g` the gravitational acceleration [m/s²]."""

    m1: float = 1.0  #: mass of link 1 [kg]
    m2: float = 1.0  #: mass of link 2 [kg]
    l1: float = 1.0  #: length of link 1 [m]
    l2: float = 1.0  #: length of link 2 [m] (does not enter the dynamics)
    lc1: float = 0.5  #: shoulder to link 1's centre of mass [m]
    lc2: float = 0.5  #: middle joint to link 2's centre of mass [m]
    I1: float = 1.0  #: moment of inertia of link 1 about its centre of mass [kg m²]
    I2: float = 1.0  #: moment of inertia of link 2 about its centre of mass [kg m²]
    g: float = 9.8  #: gravitational acceleration [m/s²]

    UNITS = {"m1": "kg", "m2": "kg", "l1": "m", "l2": "m", "lc1": "m", "lc2": "m", "I1": "kg m^2", "I2": "kg m^2",
             "g": "m/s^2"}  # not a field: each parameter's unit


def mass_matrix(th2, p):
    c2 = sincos(th2)[1]
    d1 = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2 + 2 * p.l1 * p.lc2 * c2) + p.I1 + p.I2
    d2 = p.m2 * (p.lc2**2 + p.l1 * p.lc2 * c2) + p.I2
    d3 = p.m2 * p.lc2**2 + p.I2
    return d1, d2, d3, d1 * d3 - d2**2


def drift(x, p):
    th1, th2, w1, w2 = x[0], x[1], x[2], x[3]
    d1, d2, d3, det = mass_matrix(th2, p)
    s2 = sincos(th2)[0]
    k = p.m2 * p.l1 * p.lc2
    phi2 = -p.m2 * p.lc2 * p.g * sincos(th1 + th2)[0]
    phi1 = -k * w2**2 * s2 - 2 * k * w1 * w2 * s2 - (p.m1 * p.lc1 + p.m2 * p.l1) * p.g * sincos(th1)[0] + phi2
    psi2 = phi2 + k * w1**2 * s2
    return jnp.stack([w1, w2, (-d3 * phi1 + d2 * psi2) / det, (d2 * phi1 - d1 * psi2) / det])


def gain(x, p):
    d1, d2, _, det = mass_matrix(x[1], p)
    zero = jnp.zeros_like(d1)
    return jnp.stack([zero, zero, -d2 / det, d1 / det])[:, None]


def links(x: ArrayLike, params: DoublePendulumParams | None = None) -> np.ndarray:
    """Shoulder, elbow and tip positions (3, 2) [m] at state x (θ₁ from upright, y up)."""
    l1 = float(getattr(params, "l1", 1.0))
    l2 = float(getattr(params, "l2", 1.0))
    p1 = np.array([l1 * np.sin(x[0]), l1 * np.cos(x[0])])
    p2 = p1 + [l2 * np.sin(x[0] + x[1]), l2 * np.cos(x[0] + x[1])]
    return np.array([[0.0, 0.0], p1, p2])


#: The swing-up task: from both links hanging at rest to both upright, each link's absolute
#: angle (θ₁ and θ₁ + θ₂) within 0.3 rad. The paper's greedy rule cannot hold upright in any
#: setting analysed (its closed loop is unstable there: `empowerment stability double-pendulum
#: --rule parabola`), and the receding-horizon planner (rule "plan") holds upright but never
#: leaves hanging, so the default controller is the whole-trajectory rule (rule "trajectory",
#: an extension: the measure summed over a 45 s window by IPOPT, re-solved from the measured
#: state, no reward), which swings up and holds (docs/results.md, "Double pendulum"). Its measure is the
#: one whose summed value prefers the held swing-up most (`bench/measure_map.py`): controlled
#: Lyapunov, t_e = 1 s, the angles observed, Q = 0.1 (N·m)²/s, P = 40 (N·m)² s, with the greedy
#: warm start's lookahead 0.1 s (Fig. 4's traversal; `--rule parabola` is that traversal). The catch level is
#: the LQR region's at the default parameters, bound 1, decision step 0.01 s.
TASK = Task(
    start=(np.pi, 0.0, 0.0, 0.0), goal=(0.0, 0.0, 0.0, 0.0), angles=(0, 1),
    link_angles=((1.0, 0.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0)), goal_tolerance=0.3,
    controller={"rule": "trajectory", "measure": "controlled-lyapunov", "horizon": 1.0, "observation": (0, 1),
                "process_noise": 0.1, "lookahead": 0.1},
    catch=CatchCalibration(level=51.2, decision_dt=0.01, action_bound=1.0, params=tuple(DoublePendulumParams())),
    links=links,
)


def double_pendulum(m1: float = 1.0, m2: float = 1.0, l1: float = 1.0, l2: float = 1.0,
                    lc1: float = 0.5, lc2: float = 0.5, I1: float = 1.0, I2: float = 1.0,
                    g: float = 9.8, action_bound: float = 1.0,
                    observation: tuple[int, ...] | ArrayLike | None = None) -> ControlSystem:
    """The book acrobot (θ₁ from upright, torque at the middle joint); see the module docstring.

    **Arguments:**

    - `m1`: the mass of link 1 (shoulder to middle joint) [kg] (default 1).
    - `m2`: the mass of link 2 [kg] (default 1).
    - `l1`: the length of link 1 [m] (default 1).
    - `l2`: the length of link 2 [m] (default 1); used only for drawing, not in the dynamics.
    - `lc1`: the distance from the shoulder to link 1's centre of mass [m] (default 0.5).
    - `lc2`: the distance from the middle joint to link 2's centre of mass [m] (default 0.5).
    - `I1`: link 1's moment of inertia about its centre of mass [kg m²] (default 1).
    - `I2`: link 2's moment of inertia about its centre of mass [kg m²] (default 1).
    - `g`: the gravitational acceleration [m/s²] (default 9.8, the book's).
    - `action_bound`: the largest middle-joint torque |a| a controller may apply [N·m]
      (default 1).
    - `observation`: what is observed: `None` (default: the whole state), a tuple of state
      indices, or a matrix C of shape (d_y, 4).

    **Returns:** a `ControlSystem` with state (θ₁, θ₂, θ̇₁, θ̇₂) [rad, rad, rad/s, rad/s], one
    torque action [N·m] and its swing-up `task` (whose LQR catch level was calibrated at the
    default parameters).
    """
    return ControlSystem(
        drift=drift, gain=gain, params=DoublePendulumParams(m1, m2, l1, l2, lc1, lc2, I1, I2, g),
        state_dim=4, action_dim=1, observation=observation, action_bound=action_bound,
        name="double-pendulum", state_names=("theta1", "theta2", "theta1_dot", "theta2_dot"),
        state_units=("rad", "rad", "rad/s", "rad/s"), action_units="N m",
        description="double pendulum (Sutton & Barto book acrobot), theta1 from upright, theta2 "
                    "relative to link 1, torque at the middle joint (paper eq. double-pend)",
        task=TASK,
    )
