r"""Long-horizon (controlled) Lyapunov spectra by QR re-orthonormalization.

The paper's eq. (LyapExp) takes $\Lambda = \lim_{s\to\infty}(M_sM_s^\top)^{1/s}$ with
$M_s = \partial\bar x_s/\partial a_0 = \Phi(s, 1)\,g(x_0)$. Forming $M_s$ overflows for a chaotic
flow, so, as in the standard algorithm (Benettin et al. 1980; Shimada & Nagashima 1979), we
propagate an orthonormal frame $Q_k$ and re-orthonormalize at every step:
$A_kQ_k = Q_{k+1}R_k$, $\lambda_i = \frac{1}{n\,\Delta t}\sum_k\ln|(R_k)_{ii}|$.

Convention: exponents are per unit time, $\lambda_i = \lim \frac1t\ln\sigma_i(M_t)$, the usual
one; the eigenvalues of the paper's $\Lambda$ are $e^{2\lambda_i\Delta t}$ (the log-eigenvalues
of $\Lambda$ per step are $2\lambda_i\Delta t$).

* `lyapunov_spectrum` — the ordinary spectrum (frame starts as the identity).
* `controlled_lyapunov_spectrum` — the frame starts as the column space of the action gain
  $\tilde B_0$: d_a exponents, the growth rates within the directions the agent can push.
  With g = identity the two coincide.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from . import _checks
from .linearize import step_jacobians
from .systems import DiscreteSystem


def _spectrum(system: DiscreteSystem, x0, Q0, n_steps: int, transient: int):
    zero_a = jnp.zeros(system.action_dim)
    zero_w = jnp.zeros(system.noise_dim)

    def advance(x, _):
        return system.step(x, zero_a, zero_w, system.params), None

    if transient:
        x0, _ = jax.lax.scan(advance, x0, None, length=transient)

    def body(c, _):
        x, Q, logs = c
        xn, A, _, _ = step_jacobians(system, x, with_noise=False)
        Qn, R = jnp.linalg.qr(A @ Q)
        diag = jnp.diagonal(R)
        # Keep the frame's orientation fixed (sign of R_ii) so Q evolves continuously.
        Qn = Qn * jnp.sign(jnp.where(diag == 0, 1.0, diag))[None, :]
        return (xn, Qn, logs + jnp.log(jnp.abs(diag))), None

    (x, Q, logs), _ = jax.lax.scan(body, (x0, Q0, jnp.zeros(Q0.shape[1])), None, length=n_steps)
    return jnp.sort(logs / (n_steps * system.dt))[::-1]


def lyapunov_spectrum(system: DiscreteSystem, x0: ArrayLike, n_steps: int, transient: int = 0) -> jax.Array:
    r"""The Lyapunov spectrum (d_x exponents, 1/s, largest first) along the action-free
    trajectory from `x0`, after `transient` discarded steps, averaged over `n_steps` steps.

    **Arguments:**

    - `system`: the `DiscreteSystem`; its step Jacobians $A_k$ are taken by autodiff.
    - `x0`: the initial state, shape (d_x,).
    - `n_steps`: the number of steps (≥ 1) the exponents are averaged over, i.e. a time of
      `n_steps`·Δt seconds.
    - `transient`: steps (≥ 0, default 0) run first and discarded, to reach the attractor.

    **Returns:** a (d_x,) array of exponents in 1/s (per unit time, not per step). Raises
    `NonFiniteDynamicsError` (when not traced) if a value is not finite.

    **Example:**

        # The Hénon map (Δt = 1): ≈ (0.42, −1.62) per iteration, summing to ln 0.3.
        emp.lyapunov_spectrum(emp.systems.henon(), [0.1, 0.1], n_steps=2000, transient=100)
    """
    n_steps = _checks.step_count("n_steps", n_steps, 1)
    transient = _checks.step_count("transient", transient, 0)
    x0 = _checks.state_vector(x0, system.state_dim)
    spec = _spectrum(system, x0, jnp.eye(system.state_dim), n_steps, transient)
    return _finite_or_raise(spec)


def controlled_lyapunov_spectrum(system: DiscreteSystem, x0: ArrayLike, n_steps: int,
                                 transient: int = 0) -> jax.Array:
    r"""The controlled Lyapunov spectrum (eq. LyapExp; d_a exponents, 1/s, largest first): growth
    rates of the response $\Phi(t, 1)\,\tilde B_0$ to one action at the start, with the frame
    initialized from the action gain at the state reached after `transient` steps.

    **Arguments:**

    - `system`: the `DiscreteSystem`; its Jacobians $A_k$, $\tilde B_0$ are taken by autodiff.
    - `x0`: the initial state, shape (d_x,).
    - `n_steps`: the number of steps (≥ 1) the exponents are averaged over, counted after the
      step that applies the action (from $x_1$), i.e. a time of `n_steps`·Δt seconds.
    - `transient`: steps (≥ 0, default 0) run first and discarded; the action gain is taken at
      the state they reach.

    **Returns:** a (d_a,) array of exponents in 1/s. With g = identity it equals
    `lyapunov_spectrum`. Raises `NonFiniteDynamicsError` (when not traced) if not finite.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.01)
        # Upright, the kick grows at the unstable rate: → √(g/ℓ) = 3.13 1/s as n_steps grows.
        emp.controlled_lyapunov_spectrum(pend, [0.0, 0.0], n_steps=500)
    """
    n_steps = _checks.step_count("n_steps", n_steps, 1)
    transient = _checks.step_count("transient", transient, 0)
    x0 = _checks.state_vector(x0, system.state_dim)
    zero_a = jnp.zeros(system.action_dim)
    zero_w = jnp.zeros(system.noise_dim)
    if transient:
        x0, _ = jax.lax.scan(lambda x, _: (system.step(x, zero_a, zero_w, system.params), None),
                             x0, None, length=transient)
    # The response to ã_0 is Φ(s, 1) B̃_0: take the gain at x_0, then propagate from x_1.
    x1, _, B, _ = step_jacobians(system, x0, with_noise=False)
    Q0, _ = jnp.linalg.qr(B)
    spec = _spectrum(system, x1, Q0, n_steps, 0)
    return _finite_or_raise(spec)


def _finite_or_raise(spec):
    import numpy as np

    if _checks.is_concrete(spec) and not np.all(np.isfinite(np.asarray(spec))):
        raise _checks.NonFiniteDynamicsError(
            "the Lyapunov spectrum is not finite: the trajectory or its Jacobians became "
            "non-finite (diverging dynamics?) or a direction collapsed exactly"
        )
    return spec
