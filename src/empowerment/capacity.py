r"""Capacity of the linear Gaussian channel $y = F\,\tilde a + n$ under a power budget.

With $n \sim \mathcal N(0, N)$ and $\mathbb E|\tilde a|^2 \le P$, whitening by $N^{-1/2}$ and an
SVD reduce the channel to parallel scalar channels with **gains** $\rho_i = s_i^2$, the squared
singular values of $N^{-1/2}F$ (eigenvalues of $F^\top N^{-1} F$). Capacity is then the
water-filling solution (Cover & Thomas, Thm. 9.4.1; the paper's eq. WaterFilling):

$$C = \max_{\sigma_i \ge 0,\ \sum_i\sigma_i = P}\ \tfrac12\sum_i \ln(1 + \rho_i\sigma_i),
\qquad \sigma_i = (\nu - 1/\rho_i)^+ .$$

`water_filling` solves it exactly: sort the gains, and for each number k of active channels the
water level is $\nu_k = (P + \sum_{i\le k} 1/\rho_i)/k$; the solution uses the largest k with
$\nu_k \ge 1/\rho_k$. No iteration. The powers are formed relative to the largest gain, in a
form with no cancellation: they sum to P to rounding for any product $P\rho$ (down to 1e-30). Information is in nats unless `units="bits"`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks, _symeig
from ._checks import EmpowermentError

LN2 = float(np.log(2.0))
UNITS = ("nats", "bits")


def to_units(nats: ArrayLike, units: str) -> ArrayLike:
    """Convert an information value from nats to the requested units.

    **Arguments:**

    - `nats`: the value (scalar or array) [nats].
    - `units`: "nats" (returned unchanged) or "bits" (divided by ln 2); anything else raises
      `EmpowermentError`.

    **Returns:** the value in `units`, of the same shape (and, for "nats", the same object).

    **Example:**

        emp.to_units(np.log(2.0), "bits")    # 1.0: ln 2 nats is one bit
    """
    if units == "nats":
        return nats
    if units == "bits":
        return nats / LN2
    raise EmpowermentError(f"units must be 'nats' or 'bits', got {units!r}")


class WaterFilling(NamedTuple):
    """The water-filling solution: `capacity` (nats), per-channel `powers` σ_i (in the order of
    the given gains, summing to P; all zero when no gain is positive), the water `level` ν, and `active`, the number of channels
    with σ_i > 0."""

    capacity: jax.Array
    powers: jax.Array
    level: jax.Array
    active: jax.Array


def water_filling(gains: ArrayLike, power: ArrayLike) -> WaterFilling:
    r"""Exact water-filling over channel `gains` $\rho_i \ge 0$ (1-D) with total `power` P ≥ 0.

    Differentiable in both (the active set is piecewise constant); zero gains are never active.

    **Arguments:**

    - `gains`: the 1-D channel gains $\rho_i \ge 0$, in any order (signal-to-noise ratio per
      unit input power: [1/P]).
    - `power`: the total power budget P ≥ 0 (the units of the input power the gains are per).

    **Returns:** a `WaterFilling`: the capacity $C$ [nats], the powers $\sigma_i$ in the order of
    `gains` (summing to P), the water level $\nu$ and the number of active channels.

    **Refused** (`EmpowermentError` naming the argument) on concrete input: a gain that is not
    finite or is negative beyond rounding (below $-10^{-9}\max|\rho|$; `_checks.GAIN_RTOL`:
    the rounding of an `eigvalsh` zero, which is treated as 0), and a power that is not a
    finite number ≥ 0. Under `jit`/`vmap`/`grad` (tracers) nothing is checked, at no cost to
    the compiled program: a NaN or ±inf gain makes the capacity NaN (never a plausible
    number), a negative gain counts as 0 (never active), and a negative or NaN power gives
    meaningless powers.

    **Example:**

        wf = emp.water_filling(jnp.array([4.0, 0.25]), 1.0)
        wf.level         # 1.25 = P + 1/4: below 1/0.25 = 4, so the weak channel stays dry
        wf.powers        # [1.0, 0.0]
        wf.capacity      # ½ ln(1 + 4·1) ≈ 0.805 nats
    """
    _checks.nonnegative_gains("gains", gains)
    power = _checks.nonnegative_scalar("power", power)
    gains = jnp.asarray(gains)
    if gains.ndim != 1:
        raise EmpowermentError(f"gains must be 1-D, got shape {gains.shape}")
    power = jnp.asarray(power, dtype=gains.dtype)
    n = gains.shape[0]
    order = jnp.argsort(-gains)
    g = gains[order]
    positive = g > 0
    safe = jnp.where(positive, g, 1.0)
    # Everything is measured from the largest gain g_1: e_j = 1/g_j - 1/g_1 >= 0, formed as
    # ((g_1 - g_j)/g_1)/g_j so that it is exact to rounding even when 1/g_j ~ 1e14 >> P.
    # With E_k = sum_{j<=k} e_j the level is nu_k = 1/g_1 + (P + E_k)/k and the powers are
    # sigma_i = nu_k - 1/g_i = (P + E_k - k e_i)/k: no term of the size 1/g cancels, so
    # sum_i sigma_i = P to rounding whatever P*g is (the plain nu - 1/g_i loses every digit
    # once P*g ~ 1e-16).
    g1 = safe[0]
    excess = jnp.where(positive, ((g1 - safe) / g1) / safe, 0.0)
    k = jnp.arange(1, n + 1, dtype=gains.dtype)
    excess_k = jnp.cumsum(excess)
    # k channels are feasible when the k-th still gets power: nu_k >= 1/g_k, i.e.
    # P + E_k - k e_k >= 0 (>= keeps channels exactly at the water line active: that changes no
    # value and gives the one-sided derivative dC/dP = g_max/2 at P = 0).
    feasible = positive & (power + excess_k - k * excess >= 0)
    # The feasible k form a prefix 1..k*: P + E_k - k e_k is non-increasing in k.
    n_active = jnp.sum(feasible)
    last = jnp.maximum(n_active - 1, 0)
    k_star = jnp.maximum(n_active, 1).astype(gains.dtype)
    level = jnp.where(n_active > 0, 1.0 / g1 + (power + excess_k[last]) / k_star, 0.0)
    active = jnp.arange(n) < n_active
    # Non-negative in exact arithmetic on the active prefix (e_i <= e_k*); the guard only removes
    # a rounding-size negative, and keeps the gradient at P = 0 one-sided.
    share = power + excess_k[last] - k_star * excess
    p_sorted = jnp.where(active & (share >= 0), share, 0.0) / k_star
    # ½ ln(1 + g σ) = ½ ln(ν g) on active channels; the log1p form is exactly 0 at zero power.
    capacity = 0.5 * jnp.sum(jnp.where(active, jnp.log1p(jnp.where(positive, g, 0.0) * p_sorted), 0.0))
    # A non-finite gain means a broken linearization: propagate it, never report it as zero.
    capacity = jnp.where(jnp.all(jnp.isfinite(gains)), capacity, jnp.nan)
    powers = jnp.zeros_like(gains).at[order].set(p_sorted)
    return WaterFilling(capacity, powers, level, n_active)


def capacity_from_gains(gains: ArrayLike, power: ArrayLike, units: str = "nats") -> jax.Array:
    """Water-filling capacity $\\tfrac12\\sum\\ln(1+\\rho_i\\sigma_i)$ for `gains` and `power`.

    **Arguments:**

    - `gains`: the 1-D channel gains $\\rho_i \\ge 0$ (see `water_filling`).
    - `power`: the total power budget P ≥ 0.
    - `units`: "nats" (default) or "bits".

    **Returns:** the capacity (a scalar) in `units`. Refused as in `water_filling` (concrete
    input only; under `jit` a NaN or ±inf gain gives NaN).

    **Example:**

        emp.capacity_from_gains(jnp.array([4.0, 0.25]), 1.0, units="bits")   # ½ log₂ 5 ≈ 1.16 bits
    """
    return to_units(water_filling(gains, power).capacity, units)


def whitened_gains(F: ArrayLike, noise_cov: ArrayLike) -> jax.Array:
    r"""Gains $\rho_i$ = squared singular values of $L^{-1}F$, $N = LL^\top$ (Cholesky).

    **Arguments:**

    - `F`: the (n_out, n_in) channel matrix of $y = F\tilde a + n$.
    - `noise_cov`: N, the (n_out, n_out) noise covariance, positive definite (the units of
      $y$ squared).

    **Returns:** the min(n_out, n_in) gains (eigenvalues of $F^\top N^{-1}F$), largest first.

    **Refused** (`EmpowermentError` naming the argument) on concrete input: `F` with a NaN or
    ±inf entry, and `noise_cov` that is not a finite symmetric positive-definite matrix of shape
    (n_out, n_out) (`_checks.covariance`). Under `jit`/`vmap`/`grad` (tracers) nothing is
    checked: a non-finite `F` gives NaN gains, and a `noise_cov` that is not positive definite
    a NaN Cholesky factor, so NaN gains.

    **Example:**

        F = jnp.array([[2.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
        emp.whitened_gains(F, 0.5 * jnp.eye(3))     # [8.0, 2.0]: s_i² / 0.5
    """
    _checks.finite_array("F", F)
    if _checks.is_concrete(noise_cov) and np.ndim(F) == 2:
        _checks.covariance("noise_cov", noise_cov, np.shape(F)[0], allow_zero=False,
                           scalar_meaning="noise variance")
    L = jnp.linalg.cholesky(noise_cov)
    Fw = jax.scipy.linalg.solve_triangular(L, F, lower=True)
    s = jnp.linalg.svd(Fw, compute_uv=False)
    return s**2


def gaussian_channel_capacity(F: ArrayLike, power: ArrayLike, noise_cov: ArrayLike | None = None,
                              units: str = "nats") -> jax.Array:
    r"""Capacity of $y = F\tilde a + n$, $n\sim\mathcal N(0, N)$, $\mathbb E|\tilde a|^2\le P$.

    **Arguments:**

    - `F`: (n_out, n_in) channel matrix.
    - `power`: the budget P ≥ 0 (the units of $|\tilde a|^2$).
    - `noise_cov`: N, (n_out, n_out) positive definite; `None` for the identity.
    - `units`: "nats" (default) or "bits".

    **Returns:** the capacity (a scalar) in `units`: water-filling over `whitened_gains`.

    **Example:**

        emp.gaussian_channel_capacity(jnp.eye(2), power=2.0)    # ln 2 ≈ 0.693 nats: ½ ln 2 per channel
    """
    F = jnp.asarray(F)
    N = jnp.eye(F.shape[0], dtype=F.dtype) if noise_cov is None else jnp.asarray(noise_cov)
    return capacity_from_gains(whitened_gains(F, N), power, units)


def symmetric_eigvals(M):
    r"""Eigenvalues of a small symmetric PSD matrix `M` (..., n, n) (its symmetric part
    $\tfrac12(M + M^\top)$ for n ≥ 2): the gains of a whitened channel.

    - n = 1, 2: closed forms, largest first. For n = 2,
      $\lambda_\pm = \tfrac12(a + d) \pm \sqrt{\tfrac14(a - d)^2 + b^2}$ with the small one
      formed as $\det M/\lambda_+$ (no cancellation for ill-conditioned Gramians) and clipped at 0;
      finite gradients at repeated eigenvalues.
    - 3 ≤ n ≤ 8 (`_symeig.MAX_DIM`): Jacobi rotations in pure JAX (`_symeig.eigvalsh`), ascending;
      within a few ε‖M‖ of LAPACK, with the derivative $d\lambda_i = v_i^\top dM\,v_i$. No
      LAPACK call, so a batch of them may run on every XLA host device (see `devices`).
    - n > 8: `jnp.linalg.eigvalsh` (LAPACK), ascending.

    The order differs between the cases; callers use the values as an unordered set of gains."""
    n = M.shape[-1]
    if n == 1:
        return M[..., 0]
    if n == 2:
        a, b, d = M[..., 0, 0], 0.5 * (M[..., 0, 1] + M[..., 1, 0]), M[..., 1, 1]
        mean = 0.5 * (a + d)
        s = (0.5 * (a - d)) ** 2 + b * b
        r = jnp.where(s > 0, jnp.sqrt(jnp.where(s > 0, s, 1.0)), 0.0)
        big = mean + r
        det = a * d - b * b
        # small = det / big avoids the cancellation in mean - r for ill-conditioned Gramians.
        small = jnp.where(big > 0, det / jnp.where(big > 0, big, 1.0), 0.0)
        return jnp.stack([big, jnp.maximum(small, 0.0)], axis=-1)
    if n <= _symeig.MAX_DIM:
        return _symeig.eigvalsh(M)
    return jnp.linalg.eigvalsh(0.5 * (M + jnp.swapaxes(M, -1, -2)))


def generalized_eigvals(S, N):
    r"""Eigenvalues of $N^{-1}S$ for symmetric PSD `S` and positive-definite `N` (the gains of a
    channel with signal covariance S and noise covariance N), largest first, clipped at 0.

    - n = 1, 2: closed forms (roots of $\det(S - \lambda N) = 0$).
    - 3 ≤ n ≤ 8: whitened by the Cholesky factor $N = LL^\top$, the gains being the eigenvalues
      of $L^{-1}SL^{-\top}$ (symmetrized), all in pure JAX: `_symeig.cholesky`,
      `_symeig.solve_lower` and the Jacobi `_symeig.eigvalsh`. No LAPACK call.
    - n > 8: the same with `jnp.linalg.cholesky`, `solve_triangular` and `eigvalsh` (LAPACK).

    S and N are (..., n, n) for n ≤ 8 (any batch dimensions), (n, n) above."""
    n = S.shape[-1]
    if n == 1:
        return S[..., 0] / N[..., 0, 0]
    if n == 2:
        s11, s12, s22 = S[..., 0, 0], 0.5 * (S[..., 0, 1] + S[..., 1, 0]), S[..., 1, 1]
        n11, n12, n22 = N[..., 0, 0], 0.5 * (N[..., 0, 1] + N[..., 1, 0]), N[..., 1, 1]
        det_n = n11 * n22 - n12 * n12
        det_s = jnp.maximum(s11 * s22 - s12 * s12, 0.0)
        b = s11 * n22 + s22 * n11 - 2.0 * s12 * n12
        disc = b * b - 4.0 * det_n * det_s
        r = jnp.where(disc > 0, jnp.sqrt(jnp.where(disc > 0, disc, 1.0)), 0.0)
        big = (b + r) / (2.0 * det_n)
        small = jnp.where(big > 0, det_s / (det_n * jnp.where(big > 0, big, 1.0)), 0.0)
        return jnp.stack([big, small], axis=-1)
    if n <= _symeig.MAX_DIM:
        L = _symeig.cholesky(N)
        X = _symeig.solve_lower(L, S)
        Sw = _symeig.solve_lower(L, jnp.swapaxes(X, -1, -2))  # L⁻¹ S L⁻ᵀ
        return jnp.maximum(_symeig.eigvalsh(Sw)[..., ::-1], 0.0)
    L = jnp.linalg.cholesky(N)
    X = jax.scipy.linalg.solve_triangular(L, S, lower=True)
    Sw = jax.scipy.linalg.solve_triangular(L, X.T, lower=True)
    return jnp.maximum(jnp.linalg.eigvalsh(0.5 * (Sw + Sw.T))[::-1], 0.0)
