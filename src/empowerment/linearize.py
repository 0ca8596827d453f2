r"""Step Jacobians along the action-free ("nominal") trajectory.

For a step $x_{k+1} = \mathrm{step}(x_k, a_k, w_k)$ the linear response needs, at
$\bar x_k$ with $a = w = 0$,

$$A_k = \partial_x \mathrm{step}, \qquad \tilde B_k = \partial_a \mathrm{step}/\sqrt{\Delta t},
\qquad \tilde W_k = \partial_w \mathrm{step}/\sqrt{\Delta t}.$$

The $1/\sqrt{\Delta t}$ makes the inputs power-normalized: with $\tilde a_k = a_k\sqrt{\Delta t}$,
$\sum_k|\tilde a_k|^2 = \int|a|^2dt$ (the energy budget $P$), and with
$\tilde w_k \sim \mathcal N(0, Q)$ the noise increment has covariance $Q\,\Delta t$ per step.
So $\sum_k \Phi \tilde B_k \tilde B_k^\top \Phi^\top$ is a Riemann sum of the continuous
controllability Gramian and converges as $\Delta t \to 0$.

JAX systems are differentiated exactly (forward-mode autodiff of the same step that advances the
trajectory); black-box systems by their own `jacobians` (e.g. MuJoCo's) or by central finite
differences (see `BlackBoxSystem`).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._checks import EmpowermentError, NonFiniteDynamicsError, step_count
from .systems import BlackBoxSystem, DiscreteBase, DiscreteSystem


class Linearization(NamedTuple):
    """The nominal trajectory and its power-normalized step Jacobians.

    - `states`: (T+1, d_x), $\\bar x_0 \\dots \\bar x_T$.
    - `A`: (T, d_x, d_x), $A_k = \\partial \\bar x_{k+1}/\\partial \\bar x_k$.
    - `B`: (T, d_x, d_a), $\\tilde B_k$ (action, divided by $\\sqrt{\\Delta t}$).
    - `W`: (T, d_x, d_w), $\\tilde W_k$ (process noise, divided by $\\sqrt{\\Delta t}$).

    For a `BlackBoxSystem` with a tangent space (MuJoCo: 2nv + na), `A`, `B` and `W` have the
    tangent size d_t in place of d_x; `states` keep the simulator's coordinates.
    """

    states: jax.Array
    A: jax.Array
    B: jax.Array
    W: jax.Array


def step_jacobians(system: DiscreteSystem, x: ArrayLike,
                   with_noise: bool = True) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array | None]:
    """One step from `x` with zero inputs and its Jacobians: (x_next, A, B̃, W̃).

    **Arguments:**

    - `system`: the `DiscreteSystem` whose `step` is differentiated (forward-mode autodiff).
    - `x`: the state (d_x,) the step starts from; action and noise are held at zero.
    - `with_noise`: also compute the noise Jacobian W̃ (default `True`). With
      `with_noise=False`, W̃ is returned as None (and not computed).

    **Returns:** `x_next` (d_x,), `A` (d_x, d_x), B̃ = ∂step/∂a / √Δt (d_x, d_a) and
    W̃ = ∂step/∂w / √Δt (d_x, d_w). For a system whose noise enters like the action
    (`noise_like_action`), W̃ is B̃ itself.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        x1, A, B, W = emp.step_jacobians(pend, jnp.array([0.0, 0.0]))
        A.shape, B.shape             # (2, 2), (2, 1); B = ∂x_1/∂a_0 / √Δt
    """
    d, da, dw = system.state_dim, system.action_dim, system.noise_dim
    params = system.params
    zw = jnp.zeros(dw, dtype=jnp.result_type(x))

    shared = with_noise and getattr(system, "noise_like_action", False)
    if with_noise and not shared:
        def fz(z):
            return system.step(z[:d], z[d:d + da], z[d + da:], params)
        z = jnp.concatenate([x, jnp.zeros(da + dw, dtype=jnp.result_type(x))])
    else:
        def fz(z):
            return system.step(z[:d], z[d:], zw, params)
        z = jnp.concatenate([x, jnp.zeros(da, dtype=jnp.result_type(x))])
    basis = jnp.eye(z.shape[0], dtype=z.dtype)
    x_next, J = jax.vmap(lambda v: jax.jvp(fz, (z,), (v,)), out_axes=(None, 1))(basis)
    scale = 1.0 / np.sqrt(system.dt)
    A = J[:, :d]
    B = J[:, d:d + da] * scale
    if shared:  # h = g: the noise Jacobian is the action's
        return x_next, A, B, B
    W = J[:, d + da:] * scale if with_noise else None
    return x_next, A, B, W


def nominal_trajectory(system: DiscreteSystem, x0: ArrayLike, n_steps: int) -> jax.Array:
    """The action-free, noise-free trajectory $\\bar x_0..\\bar x_T$, shape (T+1, d_x).

    **Arguments:**

    - `system`: the `DiscreteSystem` to step (with a = 0 and w = 0).
    - `x0`: the initial state $\\bar x_0$, shape (d_x,).
    - `n_steps`: the number of steps T ≥ 0 (T = 0 returns `x0` alone, shape (1, d_x)).

    **Returns:** the states $\\bar x_0..\\bar x_T$, shape (T+1, d_x), in the system's units.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        xs = emp.nominal_trajectory(pend, jnp.array([0.1, 0.0]), 10)    # 1 s of falling
        xs.shape                     # (11, 2)
    """
    n_steps = step_count("n_steps", n_steps, 0)
    zero_a = jnp.zeros(system.action_dim)
    zero_w = jnp.zeros(system.noise_dim)

    def body(x, _):
        xn = system.step(x, zero_a, zero_w, system.params)
        return xn, xn

    _, xs = jax.lax.scan(body, x0, None, length=n_steps)
    return jnp.concatenate([x0[None], xs], axis=0)


def linearize(system: DiscreteBase, x0: ArrayLike, n_steps: int) -> Linearization:
    """Nominal trajectory and step Jacobians for `n_steps` steps from `x0`.

    **Arguments:**

    - `system`: a `DiscreteSystem` (autodiff; works under jit/vmap/grad) or a `BlackBoxSystem`
      (eager, NumPy: its own `jacobians`, or else central finite differences).
    - `x0`: the initial state $\\bar x_0$, shape (d_x,).
    - `n_steps`: the number of steps T ≥ 1.

    **Returns:** a `Linearization`. A black box's `states` are in its own coordinates
    (state_dim) and its A, B, W in its tangent space (tangent_dim); its W is its B (the noise
    enters like the action).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        lin = emp.linearize(pend, jnp.array([jnp.pi, 0.0]), 5)
        lin.states.shape, lin.A.shape, lin.B.shape     # (6, 2), (5, 2, 2), (5, 2, 1)
    """
    n_steps = step_count("n_steps", n_steps, 1)
    if isinstance(system, BlackBoxSystem):
        return _linearize_fd(system, np.asarray(x0, dtype=float), n_steps)

    def body(x, _):
        xn, A, B, W = step_jacobians(system, x)
        return xn, (xn, A, B, W)

    _, (xs, A, B, W) = jax.lax.scan(body, x0, None, length=n_steps)
    return Linearization(jnp.concatenate([x0[None], xs], axis=0), A, B, W)


def finite_difference_jacobian(fun: Callable[[np.ndarray], ArrayLike], z: ArrayLike, rel_step: float) -> np.ndarray:
    """Central-difference Jacobian of `fun` at `z`, step $h_j = $ rel_step·max(1, |z_j|).

    **Arguments:**

    - `fun`: a NumPy function of the 1-D vector `z` returning a 1-D vector.
    - `z`: the point (1-D) at which to differentiate.
    - `rel_step`: the relative step; coordinate j is perturbed by ±`rel_step`·max(1, |z_j|).

    **Returns:** the (len(fun(z)), len(z)) Jacobian, a NumPy array.

    **Example:**

        emp.finite_difference_jacobian(lambda z: np.array([z[0] * z[1], np.sin(z[0])]),
                                       np.array([1.0, 2.0]), rel_step=1e-6)   # ≈ [[2, 1], [cos 1, 0]]
    """
    z = np.asarray(z, dtype=float)
    h = rel_step * np.maximum(1.0, np.abs(z))
    cols = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = h[j]
        cols.append((np.asarray(fun(z + e), dtype=float) - np.asarray(fun(z - e), dtype=float)) / (2 * h[j]))
    return np.stack(cols, axis=1)


def _linearize_fd(system: BlackBoxSystem, x0: np.ndarray, n_steps: int) -> Linearization:
    """The black box's nominal trajectory (states in its own coordinates, (T+1, d_x)) and its
    Jacobians in its tangent space ((T, d_t, d_t) and (T, d_t, d_a)): from `system.jacobians`
    when given, else central differences of `system.step` with `system.fd_step`."""
    d, dt_, da = system.state_dim, system.tangent_dim, system.action_dim
    zero_a = np.zeros(da)
    scale = 1.0 / np.sqrt(system.dt)
    xs, As, Bs = [x0], [], []
    x = x0
    for k in range(n_steps):
        if system.jacobians is not None:
            x_next, A, B = system.jacobians(x, zero_a)
            x_next = np.asarray(x_next, dtype=float)
            A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
            if A.shape != (dt_, dt_) or B.shape != (dt_, da):
                raise EmpowermentError(
                    f"black-box jacobians must return A of shape ({dt_}, {dt_}) and B of shape ({dt_}, {da}) "
                    f"(tangent_dim {dt_}, action_dim {da}); returned {A.shape} and {B.shape} at step {k}")
        else:
            J = finite_difference_jacobian(lambda z: system.step(z[:d], z[d:]), np.concatenate([x, zero_a]),
                                           system.fd_step)
            x_next = np.asarray(system.step(x, zero_a), dtype=float)
            A, B = J[:, :d], J[:, d:]
        if x_next.shape != (d,):
            raise NonFiniteDynamicsError(
                f"black-box step must return shape ({d},), returned {x_next.shape} at step {k}"
            )
        if not (np.all(np.isfinite(x_next)) and np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise NonFiniteDynamicsError(
                f"black-box dynamics returned a non-finite value at step {k} "
                f"(t = {k * system.dt:.6g} s) from state {x.tolist()}"
            )
        As.append(A)
        Bs.append(B * scale)
        xs.append(x_next)
        x = x_next
    B = jnp.asarray(np.stack(Bs))
    return Linearization(jnp.asarray(np.stack(xs)), jnp.asarray(np.stack(As)), B, B)


def first_nonfinite_step(system: DiscreteSystem, x0, n_steps: int):
    """The first step k whose result $\\bar x_{k+1}$ or Jacobians are not finite, else None.

    Used to turn a NaN into an error message that says where the dynamics broke."""
    lin = jax.jit(lambda x: linearize(system, x, n_steps))(jnp.asarray(x0))
    ok = (
        np.all(np.isfinite(np.asarray(lin.states[1:])), axis=1)
        & np.all(np.isfinite(np.asarray(lin.A)), axis=(1, 2))
        & np.all(np.isfinite(np.asarray(lin.B)), axis=(1, 2))
        & np.all(np.isfinite(np.asarray(lin.W)), axis=(1, 2))
    )
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else None
