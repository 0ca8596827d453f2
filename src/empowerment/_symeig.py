r"""Small symmetric eigenproblems (n ≤ `MAX_DIM`) in pure JAX: no LAPACK custom calls.

With jaxlib 0.10.2, batched LAPACK calls (syevd, potrf, trsm) on two XLA host devices at once
were seen to deadlock, so a program that calls LAPACK runs on one device (`devices`). The
matrices of a measure are small (the observed components, d_y ≤ 8 for the built-in systems),
and for them these routines trace into plain elementwise arithmetic that any device can run.

**Jacobi rotations, parallel (round-robin) order.** A rotation in the plane (p, q),
$M \leftarrow J^\top M J$ with $J_{pp} = J_{qq} = c$, $J_{pq} = -J_{qp} = s$, zeroes $M_{pq}$ for
$t = s/c = 2M_{pq}\,\mathrm{sgn}(d)/(|d| + \sqrt{d^2 + 4M_{pq}^2})$, $d = M_{qq} - M_{pp}$
(Golub & Van Loan, Alg. 8.5.1, with τ = d/2M_pq cleared from the denominators: |t| ≤ 1, no
overflow, t = 0 for $M_{pq} = 0$). An even n = 2h splits into h disjoint planes, rotated at once;
n − 1 rounds with the pairs of a round-robin tournament (the circle method: one index fixed, the
others moved one place along a ring) meet every plane once — a sweep. After every round the
matrix is permuted by one fixed permutation, so that the planes of the next round are again the
adjacent positions (0, 1), (2, 3), …: the loop body is the same for every round, and the whole
solver is one `lax.fori_loop` of a few dozen elementwise operations (no Python unrolling over
the n² planes, whatever the number of sweeps). An odd n is padded with a zero row and column at
the fixed index; its rotations have $M_{pq} = 0$, so they are exactly the identity and the
padding stays exactly zero.

Each plane's diagonal is updated as $a_{pp} - t\,a_{pq}$, $a_{qq} + t\,a_{pq}$ (Rutishauser) and
its off-diagonal set to exactly 0, and a plane whose $|a_{pq}| \le \epsilon\sqrt{|a_{pp}a_{qq}|}$
is skipped, so converged planes stay exactly as they are. Cyclic Jacobi converges quadratically
once the off-diagonal is small; `default_sweeps` is what reached rounding on random, graded and
clustered matrices, plus a margin (see its docstring). The result is backward stable (the
eigenvalues of $M + E$, $\|E\| = O(\epsilon\|M\|)$), as LAPACK's: against 40-digit references the
eigenvalues were within 3 ε‖M‖, LAPACK's (`numpy.linalg.eigvalsh`) within 6 ε‖M‖.

(An earlier pure-JAX Jacobi, sweeps unrolled in Python and differentiated through, was removed
after XLA crashed compiling a coloured-noise measure late in the test suite. That crash was the
process reaching the kernel's limit of memory mappings, which every live XLA executable draws on
(tests/conftest.py now drops compiled programs between modules), not an operation of the solver.)

The functions take (..., n, n) arrays (any leading batch dimensions) and work under `vmap`;
NaN and ±inf entries propagate to the results. `eigvalsh` and `psd_sqrt` carry their own
derivatives (`custom_jvp`, from the eigenvectors the rotations accumulate) rather than the
derivative of the iteration; `cholesky`, `solve_lower` and `solve_spd` are `fori_loop`s over
the n columns or rows, differentiated by JAX as they are.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

#: The largest size these routines are meant for (callers use LAPACK above it): the loop body
#: is O(n²) elementwise work per round, n rounds per sweep.
MAX_DIM = 8


def default_sweeps(n: int) -> int:
    """Sweeps for an n × n matrix. On 20 000 float64 matrices of each kind and size — random
    SPD and indefinite, rank 1 and 2, repeated, clustered (1 ± 1e-9), graded (eigenvalues over
    20 decades), diagonally scaled — the eigenvalues were within 20 ε‖M‖ of LAPACK's after at
    most 4 sweeps for n ≤ 4, 6 for n ≤ 6 and 8 for n ≤ 8 (graded matrices the slowest); this
    allows two more. Extra sweeps cost time only: the planes of a converged matrix are skipped
    (|a_pq| ≤ ε√|a_pp a_qq|, see `_rotate_pairs`), which leaves M and V exactly as they are."""
    return 6 if n <= 4 else 8 if n <= 6 else 10


def _arrangement(m: int, r: int) -> np.ndarray:
    """Round r of the circle method for even m (position → index): index m−1 fixed at position
    0 and paired with r mod (m−1); (r+k) mod (m−1) paired with (r−k) mod (m−1), k = 1..m/2−1, at
    positions (2k, 2k+1). Over the m−1 rounds of a sweep every pair of indices meets exactly
    once, and round m−1 is round 0 again."""
    arr = [m - 1, r % (m - 1)]
    for k in range(1, m // 2):
        arr += [(r + k) % (m - 1), (r - k) % (m - 1)]
    return np.array(arr)


@functools.cache
def _schedule(m: int) -> np.ndarray:
    """The position permutation π that carries each round's arrangement to the next,
    `_arrangement(m, r)[π] == _arrangement(m, r + 1)` for every r (the ring moves one place)."""
    perm = np.argsort(_arrangement(m, 0))[_arrangement(m, 1)]
    for r in range(m - 1):
        assert np.array_equal(_arrangement(m, r)[perm], _arrangement(m, r + 1))
    return perm


def _rotate_pairs(M, V):
    """One round: rotate the planes (2k, 2k+1), k < m/2, of M (..., m, m) at once so that their
    off-diagonal entries vanish; accumulate the rotations into V (..., m, m) unless it is None."""
    m = M.shape[-1]
    diag = jnp.diagonal(M, axis1=-2, axis2=-1)
    app, aqq = diag[..., 0::2], diag[..., 1::2]
    apq = jnp.diagonal(M[..., 0::2, 1::2], axis1=-2, axis2=-1)
    d = aqq - app
    denom = jnp.abs(d) + jnp.hypot(d, 2.0 * apq)
    # t = tan θ; sgn(0) = +1 (a 45° rotation for equal diagonals); t = 0 for a zero plane.
    t = jnp.where(denom > 0, 2.0 * apq * jnp.where(d >= 0, 1.0, -1.0) / jnp.where(denom > 0, denom, 1.0), 0.0)
    # Skip a plane whose a_pq is below rounding relative to its diagonal, |a_pq| ≤ ε√|a_pp a_qq|
    # (dropping it is a relative perturbation of ε; Demmel & Veselić's test). Rotating such
    # planes only reshuffles rounding noise, which for (nearly) repeated eigenvalues goes on
    # in every sweep and adds ε to V each time; skipped, converged planes leave M and V as
    # they are, and the margin sweeps cost no accuracy.
    noise = jnp.abs(apq) <= jnp.finfo(M.dtype).eps * jnp.sqrt(jnp.abs(app)) * jnp.sqrt(jnp.abs(aqq))
    t = jnp.where(noise, 0.0, t)
    c = 1.0 / jnp.sqrt(1.0 + t * t)
    s = t * c

    def columns(X):  # X J: columns p ← c x_p − s x_q, q ← s x_p + c x_q
        pairs = X.reshape(X.shape[:-1] + (m // 2, 2))
        xp, xq = pairs[..., 0], pairs[..., 1]
        cc, ss = c[..., None, :], s[..., None, :]
        return jnp.stack([cc * xp - ss * xq, ss * xp + cc * xq], axis=-1).reshape(X.shape)

    M = jnp.swapaxes(columns(jnp.swapaxes(columns(M), -1, -2)), -1, -2)  # Jᵀ M J
    # The rotated planes' 2 × 2 blocks are set to what they are in exact arithmetic:
    # diag(a_pp − t a_pq, a_qq + t a_pq) (Rutishauser's update: the change is t·a_pq, so once
    # a_pq is at rounding level, rotations no longer add rounding of the size of the diagonal)
    # and zeros off the diagonal (which keeps M exactly symmetric).
    new_diag = jnp.stack([app - t * apq, aqq + t * apq], axis=-1).reshape(diag.shape)
    keep = _leading(_outside_pair_blocks(m), M.ndim)
    return M * keep + new_diag[..., None] * _leading(np.eye(m), M.ndim), None if V is None else columns(V)


def _leading(a: np.ndarray, ndim: int) -> np.ndarray:
    """A constant with leading axes of length 1 added up to `ndim` (explicit broadcasting)."""
    return a.reshape((1,) * (ndim - a.ndim) + a.shape)


@functools.cache
def _outside_pair_blocks(m: int) -> np.ndarray:
    """0 on the 2 × 2 diagonal blocks (2k..2k+1, 2k..2k+1) of an m × m matrix, 1 elsewhere."""
    return 1.0 - np.kron(np.eye(m // 2), np.ones((2, 2)))


def jacobi_eigh(M, sweeps: int | None = None, vectors: bool = True):
    r"""Eigenvalues and eigenvectors of symmetric `M` (..., n, n), unsorted: `(w, V)` with
    $M \approx V\,\mathrm{diag}(w)\,V^\top$ and V orthogonal (..., n, n), column i belonging to
    `w[..., i]`; V is None with `vectors=False` (the rotations are then not accumulated).

    Both triangles are read, so M must be symmetric (symmetrize it first). `sweeps` defaults to
    `default_sweeps(n)`. Not meant to be differentiated itself (the derivative of the iteration
    is not that of the eigenvalues at convergence): use `eigvalsh` or `psd_sqrt`."""
    M = jnp.asarray(M)
    n = M.shape[-1]
    sweeps = default_sweeps(n) if sweeps is None else int(sweeps)
    m = n + n % 2
    if m > n:  # odd n: a zero row and column at index n = m − 1, the fixed index (position 0)
        M = jnp.pad(M, [(0, 0)] * (M.ndim - 2) + [(0, 1), (0, 1)])
    perm, start = _schedule(m), _arrangement(m, 0)
    # Work in positions: M_pos = Vᵀ M V with V = I[:, start] to begin with, so that the planes of
    # round 0 are the adjacent positions; every round is then rotate, then permute by π.
    M = M[..., start, :][..., :, start]
    V = jnp.broadcast_to(jnp.eye(m, dtype=M.dtype)[:, start], M.shape) if vectors else None

    def one_round(_, MV):
        M, V = _rotate_pairs(*MV)
        return M[..., perm, :][..., :, perm], None if V is None else V[..., :, perm]

    M, V = jax.lax.fori_loop(0, sweeps * (m - 1), one_round, (M, V))
    w = jnp.diagonal(M, axis1=-2, axis2=-1)
    if m > n:  # whole sweeps end in round 0's arrangement: the padding is at position 0, with
        w = w[..., 1:]  # eigenvalue exactly 0 and eigenvector exactly e_n
        V = None if V is None else V[..., :n, 1:]
    return w, V


def _sorted_eigh(M):
    """`jacobi_eigh` sorted ascending (eigenvector columns with their eigenvalues)."""
    w, V = jacobi_eigh(M)
    order = jnp.argsort(w, axis=-1)
    return jnp.take_along_axis(w, order, axis=-1), jnp.take_along_axis(V, order[..., None, :], axis=-1)


def _symmetrize(M):
    return 0.5 * (M + jnp.swapaxes(M, -1, -2))


@jax.custom_jvp
def _eigvalsh_symmetric(M):
    return jnp.sort(jacobi_eigh(M, vectors=False)[0], axis=-1)


@_eigvalsh_symmetric.defjvp
def _eigvalsh_jvp(primals, tangents):
    # dλ_i = v_iᵀ dM v_i (first-order perturbation; exact for a simple eigenvalue, and for a
    # repeated one the derivative of the sorted eigenvalues wherever that exists).
    (M,), (dM,) = primals, tangents
    w, V = _sorted_eigh(M)
    return w, jnp.sum(V * (_symmetrize(dM) @ V), axis=-2)


def eigvalsh(M):
    r"""Eigenvalues of the symmetric part of `M` (..., n, n), ascending, as
    `jnp.linalg.eigvalsh` but by Jacobi rotations (pure JAX; meant for n ≤ `MAX_DIM`).

    Accurate to a few ε‖M‖ (backward stable). The derivative is $d\lambda_i = v_i^\top\,dM\,v_i$
    with the accumulated eigenvectors $v_i$ (a `custom_jvp`): finite everywhere, and the true
    derivative wherever the eigenvalue is simple."""
    return _eigvalsh_symmetric(_symmetrize(jnp.asarray(M)))


def _root_from_eigh(w, V):
    """V diag(√λ⁺) Vᵀ, symmetrized (the matrix product's rounding is not)."""
    X = (V * jnp.sqrt(jnp.maximum(w, 0.0))[..., None, :]) @ jnp.swapaxes(V, -1, -2)
    return _symmetrize(X)


@jax.custom_jvp
def _psd_sqrt_symmetric(M):
    return _root_from_eigh(*jacobi_eigh(M))


@_psd_sqrt_symmetric.defjvp
def _psd_sqrt_jvp(primals, tangents):
    # X = V diag(√λ) Vᵀ: dX = V (G ∘ Vᵀ dM V) Vᵀ with the divided differences of √ (Daleckii–
    # Krein), G_ij = (√λ_i − √λ_j)/(λ_i − λ_j) = 1/(√λ_i + √λ_j), finite at repeated eigenvalues;
    # set to 0 where both are zero (the root has no derivative into its null space).
    (M,), (dM,) = primals, tangents
    w, V = jacobi_eigh(M)
    r = jnp.sqrt(jnp.maximum(w, 0.0))
    X = _root_from_eigh(w, V)
    total = r[..., :, None] + r[..., None, :]
    G = jnp.where(total > 0, 1.0 / jnp.where(total > 0, total, 1.0), 0.0)
    Vt = jnp.swapaxes(V, -1, -2)
    return X, V @ (G * (Vt @ _symmetrize(dM) @ V)) @ Vt


def psd_sqrt(M):
    r"""The symmetric square root $M^{1/2} = V\,\mathrm{diag}(\sqrt{\lambda_i^+})\,V^\top$ of the
    symmetric part of a PSD `M` (..., n, n) (rounding-size negative eigenvalues count as 0), by
    Jacobi rotations; $M^{1/2}M^{1/2} = M$ to a few ε‖M‖, singular M allowed.

    Derivative (a `custom_jvp`): $dX = V(G\circ V^\top dM\,V)V^\top$,
    $G_{ij} = 1/(\sqrt{\lambda_i} + \sqrt{\lambda_j})$, which stays finite at repeated
    eigenvalues (M = q·I); set to 0 where $\lambda_i = \lambda_j = 0$, where the root has none."""
    return _psd_sqrt_symmetric(_symmetrize(jnp.asarray(M)))


def cholesky(N):
    r"""Lower Cholesky factor L of the symmetric part of positive-definite `N` (..., n, n),
    $\tfrac12(N + N^\top) = LL^\top$ (symmetrized as `jnp.linalg.cholesky` does, so that the
    derivative is spread over both triangles alike), column by column:
    $\ell_{jj} = \sqrt{N_{jj} - \sum_{k<j}\ell_{jk}^2}$,
    $\ell_{ij} = (N_{ij} - \sum_{k<j}\ell_{ik}\ell_{jk})/\ell_{jj}$ for i > j.

    One `fori_loop` over the columns; the sums run over all k, the columns not yet formed being
    exact zeros, so every step has the same shapes. NaN where N is not positive definite, as
    `jnp.linalg.cholesky`."""
    N = _symmetrize(jnp.asarray(N))
    n = N.shape[-1]
    rows = _leading(np.arange(n), N.ndim - 1)

    def column(j, L):
        v = jax.lax.dynamic_index_in_dim(N, j, axis=-1, keepdims=False)
        v = v - jnp.einsum("...ik,...k->...i", L, jax.lax.dynamic_index_in_dim(L, j, axis=-2, keepdims=False))
        pivot = jnp.sqrt(jax.lax.dynamic_index_in_dim(v, j, axis=-1))
        col = jnp.where(rows > j, v / pivot, jnp.where(rows == j, pivot, 0.0))
        return jax.lax.dynamic_update_index_in_dim(L, col, j, axis=-1)

    return jax.lax.fori_loop(0, n, column, jnp.zeros_like(N))


def solve_lower(L, B):
    r"""$X = L^{-1}B$ for lower-triangular `L` (..., n, n) and `B` (..., n, k) by forward
    substitution, $x_i = (b_i - \sum_{k<i}L_{ik}x_k)/L_{ii}$: one `fori_loop` over the rows
    (the rows of X not yet formed are zeros, and L is zero above its diagonal)."""
    L, B = jnp.asarray(L), jnp.asarray(B)

    def row(i, X):
        Li = jax.lax.dynamic_index_in_dim(L, i, axis=-2, keepdims=False)  # (..., n)
        b = jax.lax.dynamic_index_in_dim(B, i, axis=-2, keepdims=False) - jnp.einsum("...k,...kj->...j", Li, X)
        x = b / jax.lax.dynamic_index_in_dim(Li, i, axis=-1)
        return jax.lax.dynamic_update_index_in_dim(X, x, i, axis=-2)

    return jax.lax.fori_loop(0, L.shape[-1], row, jnp.zeros_like(B))


def solve_spd(N, B):
    r"""$X = N^{-1}B$ for symmetric positive-definite `N` (..., n, n) and `B` (..., n, k):
    $N = LL^\top$ (`cholesky`), $Y = L^{-1}B$, $X = L^{-\top}Y$, the last by forward
    substitution in reversed order ($JL^\top J$ is lower triangular for the reversal J).

    The pure-JAX counterpart of `jnp.linalg.solve` for the small SPD systems of a measure (the
    noise covariance of the "response" method, the innovation covariance of the "information"
    recursion), which call LAPACK's LU there."""
    L = cholesky(N)
    Y = solve_lower(L, jnp.asarray(B))
    flip = lambda X: jnp.flip(X, axis=-2)
    upper_flipped = jnp.flip(jnp.swapaxes(L, -1, -2), axis=(-2, -1))  # J Lᵀ J
    return flip(solve_lower(upper_flipped, flip(Y)))
