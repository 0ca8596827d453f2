"""The pure-JAX small symmetric eigensolver (`empowerment._symeig`) against independent truths.

* `numpy.linalg.eigvalsh` (LAPACK's syevd through NumPy: tridiagonalization and divide and
  conquer, an algorithm unrelated to Jacobi rotations) on random SPD, rank-1 and rank-2 PSD,
  repeated-eigenvalue, clustered, graded, diagonally scaled, diagonal and indefinite matrices,
  n = 3..8;
* identities every eigendecomposition, square root, Cholesky factor and triangular solve
  satisfies;
* derivatives against JAX's LAPACK `eigvalsh` and against exact identities;
* the measures: no LAPACK call left in a double-pendulum program, values and gradients equal to
  a LAPACK reference built here, and coloured-noise measures that compile and are right.

Tolerances are in units of ε‖M‖₂ (ε = 2.2e-16). Measured against 40-digit `mpmath.eigsy` (40
matrices of each family and size), the Jacobi eigenvalues were within 3 ε‖M‖ of the exact ones
and NumPy's within 6 ε‖M‖; over 2 000 matrices of each family and size the two differed by at
most 11 ε‖M‖, and the eigenvectors were orthogonal to 14 ε. 32 ε‖M‖ leaves room for that, while
a solver stopped before convergence (3 sweeps, say) is off by 1e3 to 1e14 ε‖M‖.

(The earlier pure-JAX Jacobi was removed because XLA aborted while compiling a coloured-noise
measure late in the suite. That was not an operation of the solver: a process near the kernel's
limit of memory mappings (vm.max_map_count = 65530; every live XLA CPU executable holds some)
makes XLA segfault while compiling whatever comes next, reproduced by holding ~65 000 mappings
and compiling such a measure. The suite now drops compiled programs after each module, see
conftest.)
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import (
    explicit_channel,
    explicit_gains,
    explicit_linearization,
    make_nonlinear_system,
)

import empowerment as emp
from empowerment import _symeig, devices
from empowerment.capacity import (
    capacity_from_gains,
    generalized_eigvals,
    symmetric_eigvals,
)

EPS = np.finfo(np.float64).eps
SIZES = range(3, _symeig.MAX_DIM + 1)


def test_max_dim_is_eight():
    # The contract the callers rely on (capacity.py, response.py): pure JAX up to 8 × 8.
    assert _symeig.MAX_DIM == 8


def families(n, count, seed):
    """Test matrices (count, n, n) by name; the exact eigenvalues are known for the rotated ones."""
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(count, n, n)))[0]

    def rotated(D):  # Q diag(D) Qᵀ
        return Q @ (D[..., None] * np.swapaxes(Q, -1, -2))

    A = rng.normal(size=(count, n, n))
    out = {"spd": A @ np.swapaxes(A, -1, -2)}
    for r in (1, 2):  # the Gramians of a measure with d_a·T_a < d_y are rank 1 or 2
        X = rng.normal(size=(count, n, r))
        out[f"rank{r}"] = X @ np.swapaxes(X, -1, -2)
    D = rng.normal(size=(count, n)) ** 2
    D[:, 1:-1] = D[:, :1]  # one eigenvalue n − 1 times
    out["repeated"] = rotated(D)
    out["identity-like"] = rotated(np.full((count, n), 0.7))
    out["clustered"] = rotated(1.0 + 1e-9 * rng.normal(size=(count, n)))
    out["graded"] = rotated(10.0 ** rng.uniform(-12, 8, size=(count, n)))  # 20 decades
    s = 10.0 ** rng.uniform(-6, 4, size=(count, n, 1))
    out["scaled"] = s * out["spd"] * np.swapaxes(s, -1, -2)  # D A D
    out["diagonal"] = np.eye(n) * rng.normal(size=(count, n, 1))
    G = rng.normal(size=(count, n, n))
    out["indefinite"] = G + np.swapaxes(G, -1, -2)
    return out


def norm2(M):
    return np.linalg.norm(M, 2, axis=(-2, -1))


_eigh = jax.jit(_symeig.jacobi_eigh)
_eigvalsh = jax.jit(_symeig.eigvalsh)
_sqrt = jax.jit(_symeig.psd_sqrt)
_generalized = jax.jit(generalized_eigvals)
COUNT = 100  # matrices of each kind: one compiled program per size serves every test


# ---------------------------------------------------------------- the rotation order

@pytest.mark.parametrize("m", [2, 4, 6, 8])
def test_round_robin_meets_every_plane_once_per_sweep(m):
    perm = _symeig._schedule(m)
    arr = _symeig._arrangement(m, 0)
    planes = []
    for _ in range(m - 1):
        planes += [frozenset(arr[2 * k:2 * k + 2]) for k in range(m // 2)]
        arr = arr[perm]
    assert len(planes) == len(set(planes)) == m * (m - 1) // 2
    assert np.array_equal(arr, _symeig._arrangement(m, 0))  # a sweep ends where it began


# ---------------------------------------------------------------- against LAPACK (NumPy)

@pytest.mark.parametrize("n", SIZES)
def test_eigenvalues_match_numpy(n):
    for name, M in families(n, COUNT, seed=n).items():
        got = np.asarray(_eigvalsh(jnp.asarray(M)))
        ref = np.linalg.eigvalsh(M)
        err = np.max(np.abs(got - ref) / norm2(M)[:, None])
        assert err < 32 * EPS, f"{name}: {err / EPS:.1f} ε‖M‖"
        assert np.all(np.diff(got, axis=-1) >= 0), name  # ascending, as eigvalsh
        if name == "diagonal":  # left exactly as they are: every rotation has t = 0
            np.testing.assert_array_equal(got, np.sort(np.diagonal(M, axis1=1, axis2=2)))


@pytest.mark.parametrize("n", SIZES)
def test_small_eigenvalues_of_psd_matrices(n):
    # Rank-deficient PSD (the Gramians): the zero eigenvalues come out at rounding level,
    # |λ| ≤ 32 ε‖M‖, as LAPACK's do; symmetric_eigvals hands them to water-filling unclipped
    # and generalized_eigvals clips them at 0.
    for r in (1, 2):
        M = families(n, COUNT, seed=n)[f"rank{r}"]
        got = np.asarray(_eigvalsh(jnp.asarray(M)))
        assert np.max(np.abs(got[:, : n - r]) / norm2(M)[:, None]) < 32 * EPS
        gen = np.asarray(_generalized(jnp.asarray(M), jnp.broadcast_to(jnp.eye(n), M.shape)))
        assert np.all(gen >= 0) and np.all(gen[:, r:] < 32 * EPS * norm2(M)[:, None])


@pytest.mark.parametrize("n", [3, 8])
def test_scale_and_non_finite_entries(n):
    M = families(n, 4, seed=n)["spd"]
    # Entries near the overflow and underflow limits: no intermediate overflows (t is formed
    # without τ², the skip test without a_pp·a_qq).
    for scale in (1e-200, 1e200):
        got = np.asarray(_eigvalsh(jnp.asarray(scale * M)))
        assert np.max(np.abs(got - np.linalg.eigvalsh(scale * M)) / norm2(scale * M)[:, None]) < 32 * EPS
    # A non-finite entry gives non-finite eigenvalues (water-filling then reports NaN, which the
    # measures turn into an error naming the state), never finite ones.
    for bad in (np.nan, np.inf, -np.inf):
        B = M.copy()
        B[0, 0, 0] = B[1, 0, n - 1] = B[1, n - 1, 0] = B[2, 1, 2] = B[2, 2, 1] = B[3, n - 1, n - 1] = bad
        assert not np.any(np.all(np.isfinite(np.asarray(_eigvalsh(jnp.asarray(B)))), axis=-1)), bad


# ---------------------------------------------------------------- identities

@pytest.mark.parametrize("n", SIZES)
def test_eigenvectors_reconstruct_the_matrix(n):
    for name, M in families(n, COUNT, seed=n).items():
        w, V = (np.asarray(a) for a in _eigh(jnp.asarray(M)))
        # Orthogonal to rounding (the accumulated rotations), and M = V diag(w) Vᵀ to a few ε‖M‖.
        assert np.max(np.abs(np.swapaxes(V, 1, 2) @ V - np.eye(n))) < 32 * EPS, name
        rebuilt = V @ (w[..., None] * np.swapaxes(V, 1, 2))
        assert np.max(np.abs(rebuilt - M) / norm2(M)[:, None, None]) < 32 * EPS, name


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_psd_square_root(n):
    fam = families(max(n, 3), COUNT, seed=n)
    for name in ("spd", "rank1", "rank2", "repeated", "identity-like", "graded", "scaled"):
        M = fam[name][:, :n, :n]  # a leading block of a PSD matrix is PSD
        X = np.asarray(_sqrt(jnp.asarray(M)))
        np.testing.assert_array_equal(X, np.swapaxes(X, 1, 2))
        assert np.all(np.linalg.eigvalsh(X) > -32 * EPS * np.sqrt(norm2(M))[:, None]), name
        # X² = M up to rounding of size ε‖M‖ per product (and the clipped, rounding-size
        # negative eigenvalues of a singular M).
        assert np.max(np.abs(X @ X - M) / norm2(M)[:, None, None]) < 64 * EPS, name


@pytest.mark.parametrize("n", SIZES)
def test_cholesky_and_forward_substitution(n):
    rng = np.random.default_rng(40 + n)
    A = rng.normal(size=(50, n, n))
    N = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(n)
    L = np.asarray(jax.jit(_symeig.cholesky)(jnp.asarray(N)))
    ref = np.linalg.cholesky(N)
    # Cholesky is backward stable with the same error bound as LAPACK's potrf; both factors
    # of these condition numbers (≤ 1e4) agree to 1e-12 relative.
    np.testing.assert_allclose(L, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert np.all(np.triu(L, 1) == 0)
    B = rng.normal(size=(50, n, 3))
    X = np.asarray(jax.jit(_symeig.solve_lower)(jnp.asarray(L), jnp.asarray(B)))
    np.testing.assert_allclose(L @ X, B, rtol=0, atol=1e-12 * np.max(np.abs(B)))
    X = np.asarray(jax.jit(_symeig.solve_spd)(jnp.asarray(N), jnp.asarray(B)))
    np.testing.assert_allclose(X, np.linalg.solve(N, B), rtol=0, atol=1e-11 * np.max(np.abs(np.linalg.solve(N, B))))


# ---------------------------------------------------------------- batching

@pytest.mark.parametrize("n", [4, pytest.param(7, marks=pytest.mark.slow)])  # the others: -m slow
def test_batched_vmapped_and_single_calls_agree(n):
    M = jnp.asarray(families(n, 12, seed=50 + n)["spd"])
    batched = np.asarray(_eigvalsh(M))
    mapped = np.asarray(jax.jit(jax.vmap(_symeig.eigvalsh))(M))
    nested = np.asarray(jax.jit(jax.vmap(jax.vmap(_symeig.eigvalsh)))(M.reshape(3, 4, n, n))).reshape(12, n)
    single = np.stack([np.asarray(_eigvalsh(m)) for m in M[:3]])
    # The same elementwise operations per matrix whichever way they are batched: equal to
    # rounding (XLA may fuse a batch differently, so not asserted bitwise).
    for got in (mapped, nested):
        np.testing.assert_allclose(got, batched, rtol=0, atol=4 * EPS * float(np.max(norm2(np.asarray(M)))))
    np.testing.assert_allclose(single, batched[:3], rtol=0, atol=4 * EPS * float(np.max(norm2(np.asarray(M)))))
    S, N = M, M[::-1] + 0.1 * jnp.eye(n)[None]
    gen = np.asarray(jax.jit(jax.vmap(generalized_eigvals))(S, N))
    ref = np.asarray(_generalized(S, N))
    np.testing.assert_allclose(gen, ref, rtol=0, atol=64 * EPS * np.max(ref))


# ---------------------------------------------------------------- derivatives

def _lapack_generalized(S, N):
    """The LAPACK path of `generalized_eigvals` (the library's path for n > 8), largest first."""
    L = jnp.linalg.cholesky(N)
    X = jax.scipy.linalg.solve_triangular(L, S, lower=True)
    Sw = jax.scipy.linalg.solve_triangular(L, X.T, lower=True)
    return jnp.maximum(jnp.linalg.eigvalsh(0.5 * (Sw + Sw.T))[::-1], 0.0)


@pytest.mark.parametrize("n", [pytest.param(3, marks=pytest.mark.slow), 4, pytest.param(6, marks=pytest.mark.slow), pytest.param(8, marks=pytest.mark.slow)])  # the others: -m slow
def test_gradients_match_lapack(n):
    rng = np.random.default_rng(60 + n)
    A, B = rng.normal(size=(2, n, n))
    M = jnp.asarray(A @ A.T)  # distinct eigenvalues (random): the derivative exists
    N = jnp.asarray(B @ B.T + 0.1 * np.eye(n))
    c = jnp.asarray(rng.normal(size=n))
    # Not symmetric in its eigenvalues, so the sorting matters: a wrong eigenvector pairing fails.
    weigh = lambda w: jnp.sum(c * jnp.log1p(jnp.abs(w)))
    got = jax.jit(jax.grad(lambda M: weigh(symmetric_eigvals(M))))(M)
    ref = jax.jit(jax.grad(lambda M: weigh(jnp.linalg.eigvalsh(M))))(M)
    # Both are v vᵀ products of eigenvectors accurate to ε·‖M‖/gap; the gaps here are ≥ 1e-3‖M‖.
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * float(jnp.max(jnp.abs(ref))))
    got = jax.jit(jax.grad(lambda S, N: weigh(generalized_eigvals(S, N)), argnums=(0, 1)))(M, N)
    ref = jax.jit(jax.grad(lambda S, N: weigh(_lapack_generalized(S, N)), argnums=(0, 1)))(M, N)
    for g, r in zip(got, ref):
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-10 * float(jnp.max(jnp.abs(r))))


@pytest.mark.parametrize("n", [pytest.param(3, marks=pytest.mark.slow), 4, pytest.param(8, marks=pytest.mark.slow)])  # the others: -m slow
def test_gradients_at_repeated_and_zero_eigenvalues(n):
    # Symmetric functions of the eigenvalues are smooth even where eigenvalues coincide:
    # ∇ Σλ_i = I and ∇ Σλ_i² = 2M exactly, whatever eigenvectors the solver picked.
    rng = np.random.default_rng(70 + n)
    x = rng.normal(size=(n, 1))
    g1 = jax.jit(jax.grad(lambda M: jnp.sum(symmetric_eigvals(M))))
    g2 = jax.jit(jax.grad(lambda M: jnp.sum(symmetric_eigvals(M) ** 2)))
    gc = jax.jit(jax.grad(lambda M: capacity_from_gains(generalized_eigvals(M, jnp.eye(n) + 0.1 * M), 40.0)))
    for M in (jnp.eye(n), jnp.zeros((n, n)), jnp.asarray(x @ x.T), jnp.asarray(np.diag([2.0] * (n - 1) + [0.0]))):
        np.testing.assert_allclose(g1(M), np.eye(n), rtol=0, atol=16 * EPS)
        np.testing.assert_allclose(g2(M), 2 * M, rtol=0, atol=16 * EPS * (1 + float(jnp.max(jnp.abs(M)))))
        # And the capacity's gradient (as the "gradient" controller takes it) is finite.
        assert np.all(np.isfinite(gc(M)))


@pytest.mark.parametrize("n", [pytest.param(2, marks=pytest.mark.slow), 3, pytest.param(6, marks=pytest.mark.slow)])  # the others: -m slow
def test_square_root_derivative(n):
    rng = np.random.default_rng(80 + n)
    A, E = rng.normal(size=(2, n, n))
    dM = jnp.asarray(E + E.T)
    for M in (jnp.asarray(A @ A.T + 0.1 * np.eye(n)), 0.3 * jnp.eye(n)):
        X, dX = jax.jvp(_symeig.psd_sqrt, (M,), (dM,))
        # The derivative of X with X² = M solves the Sylvester equation X dX + dX X = dM.
        np.testing.assert_allclose(X @ dX + dX @ X, dM, rtol=0, atol=64 * EPS * float(jnp.max(jnp.abs(dM))))
    # At M = q·I (repeated eigenvalues, where V is arbitrary): dX = dM / (2√q), finite.
    _, dX = jax.jvp(_symeig.psd_sqrt, (0.3 * jnp.eye(n),), (dM,))
    np.testing.assert_allclose(dX, dM / (2 * np.sqrt(0.3)), rtol=1e-14, atol=1e-15)


# ---------------------------------------------------------------- the measures

@pytest.fixture(scope="module")
def double_pendulum():
    return emp.discretize(emp.systems.double_pendulum(), dt=0.1)


DP_STATES = np.array([[0.0, 0.0, 0.0, 0.0], [np.pi, 0.0, 0.0, 0.0], [0.4, -1.1, 0.3, 2.0],
                      [2.5, 1.0, -1.5, 0.5], [np.pi - 1e-3, 1e-3, 0.0, 0.0]])
R_COLOURED4 = np.array([[1.0, 0.2, 0.0, 0.1], [0.2, 0.5, 0.1, 0.0], [0.0, 0.1, 2.0, 0.3],
                        [0.1, 0.0, 0.3, 0.8]])


def test_double_pendulum_program_calls_no_lapack(double_pendulum):
    dsys = double_pendulum
    assert dsys.observed_dim == 4  # full state observed: the 4 × 4 generalized eigenproblem
    x = jnp.zeros((2, 4))
    for kw in ({}, {"process_noise": 0.3}, {"process_noise": np.array([[0.3]]), "obs_noise": R_COLOURED4}):
        fn = jax.jit(jax.vmap(lambda x: emp.empowerment(dsys, x, T_e=5, power=40.0, **kw)))  # noqa: B023
        assert not devices.calls_lapack(fn, x), kw
        assert devices.devices_for(fn, x) == jax.local_devices()
    # Nor does its gradient (the controllers' "gradient" rule).
    grad = jax.jit(jax.vmap(jax.grad(lambda x: emp.empowerment(dsys, x, T_e=5, power=40.0))))
    assert not devices.calls_lapack(grad, x)
    # The LAPACK path is still found (the check is not vacuous).
    assert devices.calls_lapack(jax.jit(jax.vmap(lambda x: jnp.linalg.eigvalsh(jnp.outer(x, x)))), x)


def _reference_empowerment(dsys, x, T_e, R, Q, P):
    """Empowerment C^{T_e,T_e,0} from the library's Gramians and LAPACK generalized eigenvalues."""
    Ga, Gw = emp.final_state_gramians(dsys, x, T_e, T_e, Q)
    C = jnp.asarray(dsys.observation, dtype=float)
    N = R if Gw is None else R + C @ Gw @ C.T
    return capacity_from_gains(_lapack_generalized(C @ Ga @ C.T, N), P)


@pytest.mark.parametrize("noise", ["white", pytest.param("coloured+Q", marks=pytest.mark.slow)])
def test_double_pendulum_empowerment_matches_the_lapack_path(double_pendulum, noise):
    dsys = double_pendulum
    R, Q = (np.eye(4), None) if noise == "white" else (R_COLOURED4, np.array([[0.3]]))
    fn = jax.jit(jax.vmap(lambda x: emp.empowerment(dsys, x, T_e=5, power=40.0, obs_noise=R,
                                                    process_noise=0.0 if Q is None else Q)))
    ref_fn = jax.jit(jax.vmap(lambda x: _reference_empowerment(dsys, x, 5, jnp.asarray(R), Q, 40.0)))
    got, ref = np.asarray(fn(jnp.asarray(DP_STATES))), np.asarray(ref_fn(jnp.asarray(DP_STATES)))
    # Same Gramians, two eigensolvers each within a few ε of the exact gains; the capacity
    # (a sum of ½ ln(ν g_i)) inherits ~1e-15 relative: 1e-12 is loose but catches any change
    # of meaning (a lost channel, a wrong whitening) by orders of magnitude.
    np.testing.assert_allclose(got, ref, rtol=1e-12)


T_E = 6
R_COLOURED3 = np.array([[0.5, 0.2, 0.0], [0.2, 0.3, 0.05], [0.0, 0.05, 0.4]])
Q_COLOURED = np.array([[0.4, 0.1], [0.1, 0.2]])


@pytest.fixture(scope="module")
def coloured_case():
    # d_x = d_y = 3, d_a = d_w = 2 (noise gain h ≠ g), Euler steps (quick to compile): every
    # small problem of a measure is in pure JAX here: the 3 × 3 Gramian eigenproblem, the
    # 2 × 2 root of Q and, for the "middle" window, the 6 × 6 information matrix (d_a·T_a = 6).
    dsys = emp.discretize(make_nonlinear_system(seed=0), 0.05, method="euler")
    x0 = np.array([0.5, -0.3, 0.9])
    return dsys, x0, explicit_linearization(dsys, x0, T_E)


@pytest.mark.slow  # 9 s; the gradients of the solver itself are checked above
def test_measure_gradient_matches_the_lapack_path(coloured_case):
    dsys, x0, _ = coloured_case
    states = jnp.asarray(x0 + np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [-1.0, 0.5, 2.0]]))
    T_e = 3  # a short horizon: the reverse-mode programs compile in a few seconds
    got = jax.jit(jax.vmap(jax.grad(lambda x: emp.empowerment(
        dsys, x, T_e=T_e, power=1.7, obs_noise=R_COLOURED3, process_noise=Q_COLOURED))))(states)
    ref = jax.jit(jax.vmap(jax.grad(lambda x: _reference_empowerment(
        dsys, x, T_e, jnp.asarray(R_COLOURED3), jnp.asarray(Q_COLOURED), 1.7))))(states)
    got, ref = np.asarray(got), np.asarray(ref)
    assert np.all(np.isfinite(got))
    # Both differentiate the same Gramians; the eigenvalue derivatives v_iᵀ dM v_i use
    # eigenvectors accurate to ε‖M‖/gap: 1e-9 of the gradient's largest entry.
    assert np.all(np.abs(got - ref) <= 1e-9 * np.max(np.abs(ref), axis=1, keepdims=True))


@pytest.mark.parametrize("window,method", [((T_E, 0), "gramian"), ((3, 1), "information"),
                                           ((2, T_E - 2), "information")])
def test_coloured_noise_measures_compile_and_match_the_explicit_channel(coloured_case, window, method):
    dsys, x0, (_, As, Bs, Ws) = coloured_case
    T_a, dT = window
    F, Sigma = explicit_channel(As, Bs, Ws, T_E, T_a, dT, np.eye(3), R_COLOURED3, Q_COLOURED)
    ref = explicit_gains(F, Sigma)  # NumPy's Cholesky and SVD of the big matrices
    got = np.sort(np.asarray(emp.channel_gains(dsys, jnp.asarray(x0), T_e=T_E, T_a=T_a, delta_T=dT,
                                               obs_noise=R_COLOURED3, process_noise=Q_COLOURED,
                                               method=method)))[::-1]
    k = min(got.size, ref.size)
    # As tests/test_measures_truths.py: the recursions and the big matrices' factorizations
    # agree to ~1e-15 of the largest gain; 1e-10 relative leaves room for Σ's conditioning.
    np.testing.assert_allclose(got[:k], ref[:k], rtol=1e-10, atol=1e-12 * ref[0])
