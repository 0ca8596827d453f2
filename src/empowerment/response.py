r"""Linear response of future states to past actions (the paper's eqs. LinRes, LinRespMat).

Around the nominal trajectory the deviations obey
$\delta x_{k+1} = A_k\,\delta x_k + \tilde B_k\,\tilde a_k + \tilde W_k\,\tilde w_k$ (see
`linearize`), so the response of $x_s$ to $\tilde a_r$ is $\Phi(s, r+1)\tilde B_r$ with
$\Phi(s, r+1) = A_{s-1}\cdots A_{r+1}$ — eq. (LinRes) in power-normalized inputs.

A window is (T_e, T_a, ΔT): actions at steps $0..T_a-1$, states observed (through C, with
noise R) at steps $s_1 = T_a+\Delta T$ to $T_e$. Three ways to get what the capacity needs:

* `final_state_gramians` — for a single observed step ($s_1 = T_e$): the discrete
  controllability Gramian $G = \sum_{r<T_a}\Phi(T_e,r+1)\tilde B_r\tilde B_r^\top\Phi^\top$ by the
  forward recursion $G \leftarrow A G A^\top + \tilde B\tilde B^\top$, $O(T d^3)$, and the
  process-noise Gramian the same way over all $T_e$ steps.
* `information_matrix` — any window: the Fisher information $J = \mathcal F^\top\Sigma^{-1}\mathcal F$
  of the actions, through a Kalman-filter (innovations) recursion that whitens the
  time-correlated process noise without forming $\Sigma$: $O(T(d^3 + d^2 m + d_y m^2))$,
  m = d_a T_a.
* `sensitivity_matrix` and `observed_noise_covariance` — the explicit big matrices, for
  reference and tests.

JAX systems are linearized on the fly inside the recursion (nothing of size T is stored);
a precomputed `Linearization` (e.g. a black box's, from finite differences) can be passed
instead, with `system=None`: the sizes are then read from its Jacobians (a black box's tangent
space, d_t × d_t), and the system is not needed at all.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks, _symeig
from .linearize import Linearization, scalar_step, scalar_step_jacobians, step_jacobians
from .systems import DiscreteSystem

UNROLL_MAX_DIM = 6  # below this, small matrices are kept as scalars (batch-contiguous, fast)
#: Time steps per loop iteration of the fused scan: a trade of compile time for speed where few
#: states run at once. Measured with jaxlib 0.10.2 on this project's 2-core CPU: the 30 s
#: swing-up episode at Δt = 1 ms (3 candidates, T = 500) runs in 0.25 s with 5 or 10 and 0.32 s
#: with 1; a 101×101 landscape is as fast with 1 as with 10 (0.049 s Euler); compiling a
#: controlled-Lyapunov value at T = 40 takes 0.7 s with 1, 1.8 s with 5 and 3.9 s with 10 (its
#: gradient 2.3, 6.5 and 13.5 s). Results do not depend on it (tests/test_response.py). The
#: environment variable EMPOWERMENT_UNROLL_STEPS, read once at import, sets another (the test
#: suite runs with 1: it compiles hundreds of small measures, where unrolling only costs time).
DEFAULT_UNROLL_STEPS = 5


def _unroll_steps_from_environment() -> int:
    text = os.environ.get("EMPOWERMENT_UNROLL_STEPS", str(DEFAULT_UNROLL_STEPS))
    if not text.strip().isdigit() or int(text) < 1:
        raise _checks.EmpowermentError(f"EMPOWERMENT_UNROLL_STEPS must be a whole number >= 1, got {text!r}")
    return int(text)


UNROLL_STEPS = _unroll_steps_from_environment()
#: ... but only for steps of at most this many operations (the pendulum's RK4 step has 105, the
#: cart-pole's 245): XLA's compile time grows faster than the unrolled program, and a step of ten
#: RK4 sub-steps (1050) unrolled 5 times took 60 s to compile against 5 s rolled.
UNROLL_MAX_OPERATIONS = 300


def _unroll(system, x, n: int, scalar: bool = False) -> int:
    """Time steps per scan iteration for `system`'s step: UNROLL_STEPS when the step is small,
    1 for a step taken apart into scalars (`scalar`: fastest unrolled once, for a batch of 3
    states as for 10201)."""
    if scalar:
        return 1
    zeros_a, zeros_w = jnp.zeros(system.action_dim, x.dtype), jnp.zeros(system.noise_dim, x.dtype)
    jaxpr = jax.make_jaxpr(lambda y: system.step(y, zeros_a, zeros_w, system.params))(
        jax.ShapeDtypeStruct(x.shape, x.dtype))
    return min(UNROLL_STEPS, n) if len(jaxpr.jaxpr.eqns) <= UNROLL_MAX_OPERATIONS else 1


def _sizes(system, lin: Linearization | None) -> tuple[int, int]:
    """(d, d_a) of the linear response: the Jacobians' sizes when stored, else the system's."""
    if lin is not None:
        return int(lin.A.shape[-1]), int(lin.B.shape[-1])
    return system.state_dim, system.action_dim


# ---------------------------------------------------------------- marching along the trajectory

def _march(system, x, k0: int, n: int, carry, update, with_noise: bool, lin: Linearization | None,
           scalar: bool = False):
    """Apply `update(carry, k, A_k, B_k, W_k)` for k = k0..k0+n-1 along the nominal trajectory.

    `x` is the state at step k0 (ignored with a stored `lin`). With `scalar` (an `update` that
    indexes A, B, W entry by entry) and a step small enough (`linearize.scalar_step`), the
    Jacobians come as object arrays of scalars: trajectory, Jacobians and `update` fuse into
    one loop body with every entry a contiguous batch array under `vmap`. Returns
    (x_{k0+n}, carry)."""
    if n == 0:
        return x, carry
    ks = jnp.arange(k0, k0 + n)
    if lin is None:
        d = system.state_dim
        jacobians = _scalar_jacobians(system, x, with_noise) if scalar else None
        if jacobians is None:
            def jacobians(xt):
                return step_jacobians(system, jnp.stack(xt), with_noise)

        def body(c, k):
            xt, inner = c
            xn, A, B, W = jacobians(xt)
            return (tuple(xn[i] for i in range(d)), update(inner, k, A, B, W)), None

        (xt, carry), _ = jax.lax.scan(body, (tuple(x[i] for i in range(d)), carry), ks,
                                      unroll=_unroll(system, x, n, scalar))
        return jnp.stack(xt), carry

    def body(inner, kABW):
        k, A, B, W = kABW
        return update(inner, k, A, B, W if with_noise else None), None

    sl = slice(k0, k0 + n)
    carry, _ = jax.lax.scan(body, carry, (ks, lin.A[sl], lin.B[sl], lin.W[sl]))
    return x, carry


def _scalar_jacobians(system, x, with_noise: bool):
    """`step_jacobians` on a tuple of state scalars, the Jacobians as object arrays of scalars
    (`linearize.scalar_step_jacobians`); None when the step is not taken apart."""
    step = scalar_step(system, jnp.result_type(x, float))
    if step is None:
        return None
    shared = with_noise and system.noise_like_action  # W̃ = B̃: not differentiated twice

    def jacobians(xt):
        xn, A, B, W = scalar_step_jacobians(step, xt, system.action_dim, system.noise_dim, system.dt,
                                            with_noise and not shared)
        return xn, A, B, (B if shared else W)

    return jacobians


def _times(W, M):
    """W M for W an array or an object array of scalars (then entry by entry)."""
    if isinstance(W, np.ndarray) and W.dtype == object:
        entries = np.empty(M.shape, dtype=object)
        for idx in np.ndindex(M.shape):
            entries[idx] = M[idx]
        return np.dot(W, entries)
    return W @ M


# ---------------------------------------------------------------- small symmetric matrices

class _Unrolled:
    """Symmetric d×d matrices as tuples of upper-triangle scalars; products written out.

    Under `vmap` each scalar becomes one contiguous batch array, which XLA's CPU backend
    fuses into a few vectorized loops (about 2× faster than batched (N, d, d) arrays)."""

    def __init__(self, d):
        self.d = d
        self.idx = [(i, j) for i in range(d) for j in range(i, d)]

    def zeros(self, dtype):
        return tuple(jnp.zeros((), dtype) for _ in self.idx)

    def full(self, S):
        pos = {ij: n for n, ij in enumerate(self.idx)}
        rows = [[S[pos[(min(i, j), max(i, j))]] for j in range(self.d)] for i in range(self.d)]
        return jnp.stack([jnp.stack(r) for r in rows])

    def sandwich_add(self, A, S, Bs):
        """A S Aᵀ + Σ_b B_b B_bᵀ, with S packed, A (d, d) and each B_b (d, m) arrays or object
        arrays of scalars; the upper triangle of the result, packed."""
        d = self.d
        pos = {ij: n for n, ij in enumerate(self.idx)}
        a = [[A[i, k] for k in range(d)] for i in range(d)]
        s = [[S[pos[(min(i, j), max(i, j))]] for j in range(d)] for i in range(d)]
        AS = [[_sum(a[i][k] * s[k][j] for k in range(d)) for j in range(d)] for i in range(d)]
        out = []
        for i, j in self.idx:
            v = _sum(AS[i][k] * a[j][k] for k in range(d))
            for B in Bs:
                v = v + _sum(B[i, c] * B[j, c] for c in range(B.shape[1]))
            out.append(v)
        return tuple(out)


def _sum(terms):
    """The sum of a non-empty sequence, left to right (no leading 0 + ...)."""
    terms = iter(terms)
    total = next(terms)
    for t in terms:
        total = total + t
    return total


class _Dense:
    def __init__(self, d):
        self.d = d

    def zeros(self, dtype):
        return jnp.zeros((self.d, self.d), dtype)

    def full(self, S):
        return S

    def sandwich_add(self, A, S, Bs):
        out = A @ S @ A.T
        for B in Bs:
            out = out + B @ B.T
        return out


def _sym_ops(d: int):
    return _Unrolled(d) if d <= UNROLL_MAX_DIM else _Dense(d)


# ---------------------------------------------------------------- fast paths

def final_state_gramians(system: DiscreteSystem | None, x0: ArrayLike, T_e: int, T_a: int, Q: ArrayLike | None = None,
                         lin: Linearization | None = None,
                         q_isotropic: bool = False) -> tuple[jax.Array, jax.Array | None]:
    r"""Controllability and process-noise Gramians of the state at step T_e.

    $G_a = \sum_{r<T_a}\Phi(T_e, r+1)\tilde B_r\tilde B_r^\top\Phi(T_e, r+1)^\top$ and
    $G_w = \sum_{r<T_e}\Phi(T_e, r+1)\tilde W_r Q\tilde W_r^\top\Phi(T_e, r+1)^\top$ (None if
    `Q` is None), both (d_x, d_x), by the forward recursion in $O(T_e d^3)$.

    With `q_isotropic` (Q = q·I) and noise entering like the action, $G_w = q\,G_{all}$ where
    $G_{all}$ is the action Gramian over all $T_e$ steps: no separate noise recursion.

    **Arguments:**

    - `system`: the `DiscreteSystem`, linearized on the fly inside the recursion; `None` when
      `lin` is given.
    - `x0`: the initial state $\bar x_0$, shape (d_x,). With a stored `lin` only its dtype is
      used.
    - `T_e`: the horizon in steps (the last observed state is $x_{T_e}$).
    - `T_a`: the number of action steps, actions $\tilde a_0..\tilde a_{T_a-1}$ (1 ≤ T_a ≤ T_e).
    - `Q`: the process-noise Wiener intensity, (d_w, d_w) (covariance Q·Δt per step); `None`
      (default) for no process noise.
    - `lin`: a precomputed `Linearization` of at least T_e steps (e.g. a black box's), used
      instead of linearizing `system`; `None` (default) to linearize on the fly.
    - `q_isotropic`: promise that Q = q·I (enables the shortcut above when `lin` is None).

    **Returns:** `(G_a, G_w)`, each (d_x, d_x) [(state unit)² per (action unit)² s for $G_a$];
    `G_w` is None without `Q`.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        G_a, G_w = emp.final_state_gramians(pend, jnp.zeros(2), T_e=5, T_a=5, Q=0.1 * jnp.eye(1))
        G_a.shape, G_w.shape       # (2, 2), (2, 2)
    """
    if Q is not None and q_isotropic and lin is None and system.noise_like_action:
        return _gramians_noise_like_action(system, x0, T_e, T_a, Q[0, 0])
    d, _ = _sizes(system, lin)
    ops = _sym_ops(d) if lin is None else _Dense(d)
    dtype = jnp.result_type(x0, float)
    with_noise = Q is not None
    Qh = None
    if with_noise:
        # Q = Qh Qhᵀ (Q may be singular): for d_w ≤ 8 the symmetric root Q^½ by Jacobi rotations
        # in pure JAX (no LAPACK call, see `_symeig`), else V·diag(√λ) from LAPACK's eigh.
        if Q.shape[-1] <= _symeig.MAX_DIM:
            Qh = _symeig.psd_sqrt(Q)
        else:
            ev, V = jnp.linalg.eigh(Q)
            Qh = V * jnp.sqrt(jnp.maximum(ev, 0.0))[None, :]

    def make_update(drive):
        def update(c, k, A, B, W):
            Ga, Gw = c
            Ga = ops.sandwich_add(A, Ga, [B] if drive else [])
            if with_noise:
                Gw = ops.sandwich_add(A, Gw, [_times(W, Qh)])
            return Ga, Gw
        return update

    carry = (ops.zeros(dtype), ops.zeros(dtype) if with_noise else None)
    scalar = isinstance(ops, _Unrolled)
    x, carry = _march(system, x0, 0, T_a, carry, make_update(True), with_noise, lin, scalar)
    x, carry = _march(system, x, T_a, T_e - T_a, carry, make_update(False), with_noise, lin, scalar)
    Ga, Gw = carry
    return ops.full(Ga), (ops.full(Gw) if with_noise else None)


def _gramians_noise_like_action(system, x0, T_e, T_a, q):
    ops = _sym_ops(system.state_dim)
    dtype = jnp.result_type(x0, float)

    def drive(c, k, A, B, W):
        return ops.sandwich_add(A, c, [B])

    def both(c, k, A, B, W):
        Ga, Gall = c
        return ops.sandwich_add(A, Ga, []), ops.sandwich_add(A, Gall, [B])

    scalar = isinstance(ops, _Unrolled)
    x, Ga = _march(system, x0, 0, T_a, ops.zeros(dtype), drive, False, None, scalar)
    x, (Ga, Gall) = _march(system, x, T_a, T_e - T_a, (Ga, Ga), both, False, None, scalar)
    return ops.full(Ga), q * ops.full(Gall)


def final_state_response(system: DiscreteSystem | None, x0: ArrayLike, T_e: int, T_a: int,
                         Q: ArrayLike | None = None,
                         lin: Linearization | None = None) -> tuple[jax.Array, jax.Array | None]:
    r"""The block row $[\Phi(T_e,1)\tilde B_0, \dots, \Phi(T_e,T_a)\tilde B_{T_a-1}]$ (d_x, d_a T_a),
    in forward action order, and the process-noise Gramian at T_e (None without `Q`).

    Cheaper than the Gramian when d_a·T_a is smaller than d_y (e.g. the controlled Lyapunov
    exponent, T_a = 1).

    **Arguments:**

    - `system`: the `DiscreteSystem`, linearized on the fly inside the recursion; `None` when
      `lin` is given.
    - `x0`: the initial state $\bar x_0$, shape (d_x,). With a stored `lin` only its dtype is
      used.
    - `T_e`: the horizon in steps (the last observed state is $x_{T_e}$).
    - `T_a`: the number of action steps, actions $\tilde a_0..\tilde a_{T_a-1}$ (1 ≤ T_a ≤ T_e).
    - `Q`: the process-noise Wiener intensity, (d_w, d_w) (covariance Q·Δt per step); `None`
      (default) for no process noise.
    - `lin`: a precomputed `Linearization` of at least T_e steps (e.g. a black box's), used
      instead of linearizing `system`; `None` (default) to linearize on the fly.

    **Returns:** `(M, G_w)`: the (d_x, d_a T_a) response [state unit per (action unit · √s)] and
    the (d_x, d_x) noise Gramian (or None).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        M, G_w = emp.final_state_response(pend, jnp.zeros(2), T_e=5, T_a=1)
        M.shape, G_w          # (2, 1): the response of x_5 to the kick at step 0; None
    """
    d, da = _sizes(system, lin)
    dtype = jnp.result_type(x0, float)
    with_noise = Q is not None

    def make_update(drive):
        def update(c, k, A, B, W):
            M, Gw = c
            M = A @ M
            if drive:
                M = jax.lax.dynamic_update_slice(M, B, (0, k * da))
            if with_noise:
                Gw = A @ Gw @ A.T + W @ Q @ W.T
            return M, Gw
        return update

    carry = (jnp.zeros((d, da * T_a), dtype), jnp.zeros((d, d), dtype) if with_noise else None)
    x, carry = _march(system, x0, 0, T_a, carry, make_update(True), with_noise, lin)
    x, carry = _march(system, x, T_a, T_e - T_a, carry, make_update(False), with_noise, lin)
    return carry


def information_matrix(system: DiscreteSystem | None, x0: ArrayLike, T_e: int, T_a: int, delta_T: int,
                       C: ArrayLike, R: ArrayLike, Q: ArrayLike | None = None,
                       lin: Linearization | None = None) -> jax.Array:
    r"""Fisher information $J = \mathcal F^\top \Sigma^{-1}\mathcal F$ (m × m, m = d_a T_a) of the
    actions $\tilde a_0..\tilde a_{T_a-1}$ (forward order) about the observations
    $y_s = C x_s + v_s$, $v_s\sim\mathcal N(0,R)$, $s = T_a+\Delta T..T_e$.

    Kalman-filter form: with $D_s = \partial\hat x_{s|s-1}/\partial\tilde a$ and innovation
    covariance $S_s = CP_sC^\top + R$, $J = \sum_s D_s^\top C^\top S_s^{-1} C D_s$; the update
    $D \leftarrow (I - K_sC)D$ and prediction $D\leftarrow A D + \tilde B E_s$ follow the filter.
    The innovations are independent, so this equals the whitened big matrix exactly.

    **Arguments:**

    - `system`: the `DiscreteSystem`, linearized on the fly inside the recursion; `None` when
      `lin` is given.
    - `x0`: the initial state $\bar x_0$, shape (d_x,). With a stored `lin` only its dtype is
      used.
    - `T_e`: the horizon in steps (the last observed state is $x_{T_e}$).
    - `T_a`: the number of action steps, actions $\tilde a_0..\tilde a_{T_a-1}$ (1 ≤ T_a ≤ T_e).
    - `delta_T`: the gap ΔT ≥ 0 in steps between the last action and the first observed state
      (T_a + ΔT ≤ T_e).
    - `C`: the (d_y, d_x) observation matrix.
    - `R`: the (d_y, d_y) observation-noise covariance, positive definite.
    - `Q`: the process-noise Wiener intensity, (d_w, d_w) (covariance Q·Δt per step); `None`
      (default) for no process noise.
    - `lin`: a precomputed `Linearization` of at least T_e steps (e.g. a black box's), used
      instead of linearizing `system`; `None` (default) to linearize on the fly.

    **Returns:** the symmetric (m, m) information matrix J; its eigenvalues are the channel
    gains.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        J = emp.information_matrix(pend, jnp.zeros(2), 5, 2, 1, C=jnp.eye(2), R=jnp.eye(2))
        J.shape                            # (2, 2): m = d_a T_a
        emp.capacity_from_gains(jnp.linalg.eigvalsh(J), 1.0)   # the measure C^{5,2,1}
    """
    d, da = _sizes(system, lin)
    m = da * T_a
    s1 = T_a + delta_T
    dtype = jnp.result_type(x0, float)
    with_noise = Q is not None
    C = jnp.asarray(C, dtype)

    def observe(c, k):
        # Measurement update at state index k (applied when k >= s1).
        D, P, J = c
        S = C @ P @ C.T + R
        CD = C @ D
        J_new = J + CD.T @ jnp.linalg.solve(S, CD)
        K = jnp.linalg.solve(S, C @ P).T  # P Cᵀ S⁻¹ (S, P symmetric)
        D_new = D - K @ CD
        P_new = P - K @ C @ P
        P_new = 0.5 * (P_new + P_new.T)
        obs = k >= s1
        return (jnp.where(obs, D_new, D), jnp.where(obs, P_new, P), jnp.where(obs, J_new, J))

    def update(c, k, A, B, W):
        # State index k is x_k; first update on y_k (if observed), then predict x_{k+1}.
        D, P, J = observe(c, k)
        D = A @ D
        D = jnp.where(k < T_a, jax.lax.dynamic_update_slice(D, B, (0, jnp.minimum(k, T_a - 1) * da)), D)
        if with_noise:
            P = A @ P @ A.T + W @ Q @ W.T
        else:
            P = A @ P @ A.T
        return D, P, J

    carry = (jnp.zeros((d, m), dtype), jnp.zeros((d, d), dtype), jnp.zeros((m, m), dtype))
    _, carry = _march(system, x0, 0, T_e, carry, update, with_noise, lin)
    _, _, J = observe(carry, T_e)  # the last observed state x_{T_e}
    return 0.5 * (J + J.T)


# ---------------------------------------------------------------- explicit reference matrices

def transition(A, s: int, r: int):
    """$\\Phi(s, r) = A_{s-1}\\cdots A_r$ (identity when s = r)."""
    out = jnp.eye(A.shape[-1], dtype=A.dtype)
    for k in range(r, s):
        out = A[k] @ out
    return out


def sensitivity_matrix(lin: Linearization, T_e: int, T_a: int, delta_T: int) -> np.ndarray:
    r"""The explicit sensitivity matrix $\mathcal F^{s_1, s_2}_{r_1, r_2}$ of eq. (LinRespMat).

    Rows: observed steps $s = s_2 = T_e$ down to $s_1 = T_a+\Delta T$ (reverse time order, as the
    paper writes it), d_x rows each; columns: actions $r = r_2 = T_a-1$ down to $r_1 = 0$, d_a
    columns each. Block (s, r) is $\Phi(s, r+1)\tilde B_r$ for s > r, zero otherwise.
    Built naively from products of Jacobians, for reference: $O(T^3)$.

    **Arguments:**

    - `lin`: the `Linearization` (at least T_e steps) whose `A` and `B` are multiplied out.
    - `T_e`: the horizon in steps (the last observed step).
    - `T_a`: the number of action steps (actions $0..T_a-1$).
    - `delta_T`: the gap ΔT ≥ 0 in steps; the first observed step is $s_1 = T_a+\Delta T$.

    **Returns:** a NumPy array of shape ((T_e − s_1 + 1)·d_x, T_a·d_a).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        lin = emp.linearize(pend, jnp.zeros(2), 5)
        emp.sensitivity_matrix(lin, T_e=5, T_a=2, delta_T=1).shape   # (6, 2): steps 5, 4, 3
    """
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    d, da = B.shape[1], B.shape[2]
    s1 = T_a + delta_T
    rows = []
    for s in range(T_e, s1 - 1, -1):
        blocks = []
        for r in range(T_a - 1, -1, -1):
            if s > r:
                blocks.append(np.asarray(transition(jnp.asarray(A), s, r + 1)) @ B[r])
            else:
                blocks.append(np.zeros((d, da)))
        rows.append(np.concatenate(blocks, axis=1))
    return np.concatenate(rows, axis=0)


def observed_noise_covariance(lin: Linearization, T_e: int, s1: int, C: ArrayLike, R: ArrayLike,
                              Q: ArrayLike | None = None) -> np.ndarray:
    r"""Covariance of the stacked observation noise for steps $T_e$ down to $s_1$:
    $\mathrm{Cov}(C\delta x_s, C\delta x_{s'}) + R\,\delta_{ss'}$ with the process noise
    $\delta x_s = \sum_{k<s}\Phi(s, k+1)\tilde W_k\tilde w_k$, $\tilde w_k\sim\mathcal N(0,Q)$.
    Explicit, for reference.

    **Arguments:**

    - `lin`: the `Linearization` (at least T_e steps) whose `A` and `W` are multiplied out.
    - `T_e`: the last observed step.
    - `s1`: the first observed step $s_1$ (= T_a + ΔT).
    - `C`: the (d_y, d_x) observation matrix.
    - `R`: the (d_y, d_y) observation-noise covariance, added at every observed step.
    - `Q`: the process-noise Wiener intensity, (d_w, d_w); `None` (default) for none, which
      leaves the block-diagonal I ⊗ R.

    **Returns:** a NumPy array of shape ((T_e − s_1 + 1)·d_y, (T_e − s_1 + 1)·d_y), blocks in
    the same reverse step order as `sensitivity_matrix`.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        lin = emp.linearize(pend, jnp.zeros(2), 5)
        Sigma = emp.observed_noise_covariance(lin, 5, 3, C=np.eye(2), R=np.eye(2), Q=0.1 * np.eye(1))
        Sigma.shape                        # (6, 6)
    """
    A, W = np.asarray(lin.A), np.asarray(lin.W)
    C, R = np.asarray(C), np.asarray(R)
    steps = list(range(T_e, s1 - 1, -1))
    dy = C.shape[0]
    n = len(steps)
    out = np.kron(np.eye(n), R)
    if Q is None:
        return out
    Q = np.asarray(Q)
    # Response of each observed state to each noise input, then Σ = Ψ (I⊗Q) Ψᵀ.
    Psi = []
    for s in steps:
        blocks = [C @ np.asarray(transition(jnp.asarray(A), s, k + 1)) @ W[k] if s > k else np.zeros((dy, W.shape[2]))
                  for k in range(T_e)]
        Psi.append(np.concatenate(blocks, axis=1))
    Psi = np.concatenate(Psi, axis=0)
    return out + Psi @ np.kron(np.eye(T_e), Q) @ Psi.T
