"""Property-based tests (hypothesis) of the Gaussian-channel capacity in `empowerment.capacity`.

Properties, each over random gains, matrices and powers:

- water-filling: the powers are >= 0 and sum to P; the capacity is >= 0;
- C(P) is non-decreasing and concave in P (checked on sorted triples of powers);
- C is invariant under orthogonal transforms of the actions (F -> F V) and of the outputs
  (F -> U F with identity noise; F -> U F, N -> U N U^T with a noise covariance N);
- a block-diagonal channel is water-filling over the concatenated gains of its blocks, beats
  every split p, P - p of the power between the blocks, and equals the split that the joint
  water-filling chooses.

The references are NumPy (SVD, QR, Cholesky), never the library's own whitening.

Tolerances. All of them are float64 rounding bounds, eps = 2.2e-16, with generous constant
factors (64) so that they do not depend on the order of summation or on XLA's fusion:

- `wf_tol(C, n)`: the rounding of water-filling itself on n channels. Each active power is
  formed as (P + E_k - k e_i)/k from terms no larger than k·P (all active e_i <= P), so it is
  off by about k·eps·P; C moves by dC/dσ_i = 1/(2ν) <= k/(2P) per unit of power, so by at
  most about k³·eps in all, whatever the scale of P and of the gains; each ½·log1p term adds a
  relative eps. Hence 64·eps·(n⁴ + n·C) (n⁴ for headroom over k³).
- `svd_tol(s_max, P, n, cond)`: gains that come from an SVD. Singular values computed by a
  backward-stable SVD (of a product F·V, or of a whitened L⁻¹F) are off by about
  n·eps·cond·s_max, and by the envelope theorem dC/ds_i = s_i σ_i/(1 + s_i²σ_i) <= ½√σ_i, so
  |ΔC| <= ½ Σ √σ_i · δs <= ½ √(nP) · δs (Cauchy-Schwarz with Σσ_i = P). `cond` is 1 for
  orthogonal transforms without noise and the condition number of N otherwise (N and
  U N Uᵀ differ by rounding of relative size eps, which moves N⁻¹ by cond(N)·eps).

These are bounds, not estimates: over 600-1500 examples per property the largest error seen
was 0.2% of its tolerance. They still catch real mistakes: water-filling with the plain
ν − 1/g_i powers fails the sum-to-P property (gains 1e-6, P = 1e-6), an equal split of the
power fails the block-diagonal one, and whitening with L⁻ᵀ instead of L⁻¹ fails the
noise-rotation one.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import empowerment as emp
from empowerment.capacity import capacity_from_gains, gaussian_channel_capacity, water_filling

EPS = np.finfo(np.float64).eps

# A few fixed shapes: each jitted function below compiles once per shape, so every example
# after the first costs microseconds.
N_GAINS = 5
F_SHAPE = (3, 4)  # more actions than outputs: one direction of actions is wasted
F1_SHAPE, F2_SHAPE = (2, 2), (2, 3)  # the blocks of the block-diagonal channel

_wf = jax.jit(water_filling)
_cap_gains = jax.jit(lambda g, p: capacity_from_gains(g, p))
_cap_F = jax.jit(lambda F, p: gaussian_channel_capacity(F, p))
_cap_FN = jax.jit(lambda F, p, N: gaussian_channel_capacity(F, p, N))

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def wf_tol(C, n):
    """Rounding of water-filling over n channels at capacity C (module docstring)."""
    return 64 * EPS * (n**4 + n * abs(C))


def svd_tol(s_max, P, n, cond=1.0):
    """Capacity change from SVD rounding of the gains (module docstring)."""
    return 64 * EPS * n * cond * s_max * np.sqrt(n * P) * 0.5


# ------------------------------------------------------------------------------ strategies

def log_uniform(lo_exp, hi_exp):
    """10^u with u uniform in [lo_exp, hi_exp]: every scale equally likely, no subnormals."""
    return st.floats(lo_exp, hi_exp, allow_nan=False, allow_infinity=False).map(lambda e: float(10.0**e))


# Gains 1e-6..1e6 with some exact zeros (a zero gain is a direction the action cannot reach).
gain = st.one_of(log_uniform(-6, 6), log_uniform(-6, 6), log_uniform(-6, 6), st.just(0.0))
gains_st = st.lists(gain, min_size=N_GAINS, max_size=N_GAINS).map(np.array)
power_st = log_uniform(-6, 6)
powers3_st = st.lists(power_st, min_size=3, max_size=3).map(sorted)


def matrix(shape):
    """A matrix with entries in [-1, 1] times a scale 1e-3..1e3 (gains up to ~1e6·n).

    Subnormal entries are left out: XLA's CPU kernels flush them to zero, NumPy does not, and the
    difference (~1e-308) says nothing about the properties."""
    unit = hnp.arrays(np.float64, shape, elements=st.floats(-1, 1, allow_subnormal=False))
    return st.tuples(unit, log_uniform(-3, 3)).map(lambda t: t[0] * t[1])


def orthogonal(n):
    """A Haar-random orthogonal n x n matrix (QR of a Gaussian matrix, signs fixed), from a seed."""

    def make(seed):
        q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
        return q * np.sign(np.diag(r))

    return st.integers(0, 2**32 - 1).map(make)


def covariance(n):
    """A positive-definite N = A Aᵀ + δ I with entries of A in [-2, 2] and δ in [0.1, 10]."""

    def make(t):
        A, delta = t
        return A @ A.T + delta * np.eye(n)

    return st.tuples(hnp.arrays(np.float64, (n, n), elements=st.floats(-2, 2, allow_subnormal=False)),
                     st.floats(0.1, 10)).map(make)


def np_gains(F, N=None):
    """Own gains: squared singular values of L⁻¹F (N = LLᵀ), largest first."""
    if N is not None:
        F = sla.solve_triangular(np.linalg.cholesky(N), F, lower=True)
    return np.linalg.svd(F, compute_uv=False) ** 2


# ------------------------------------------------------------------------------ water-filling

@SETTINGS
@given(gains_st, power_st)
# P·g down to 1e-12 (the plain ν − 1/g form loses every digit there), equal gains, one channel.
@example(np.array([1e6, 1e-6, 1e-6, 0.0, 0.0]), 1e-6)
@example(np.array([1e-6, 1e-6, 1e-6, 1e-6, 1e-6]), 1e-6)
@example(np.array([3.0, 3.0, 3.0, 3.0, 3.0]), 1e6)
@example(np.array([0.0, 0.0, 0.0, 0.0, 1e6]), 1e6)
def test_water_filling_powers_are_nonnegative_and_sum_to_P(g, P):
    wf = _wf(jnp.asarray(g), P)
    p = np.asarray(wf.powers)
    assert np.all(p >= 0)  # exact: negatives are clipped in the source, no tolerance needed
    assert np.all(p[g == 0] == 0)  # a zero gain never gets power
    if np.any(g > 0):
        # Each active power is off by ~k·eps·P (module docstring), the sum of n of them by
        # ~n²·eps·P: 64·n²·eps relative is a bound with headroom.
        assert abs(p.sum() - P) <= 64 * N_GAINS**2 * EPS * P
    else:
        assert np.all(p == 0)  # no channel at all: nothing to spend the power on
    C = float(wf.capacity)
    assert C >= 0  # exact: a sum of log1p of non-negative numbers
    # The capacity is the objective at the returned powers (same formula, NumPy's rounding).
    assert C == pytest.approx(0.5 * np.sum(np.log1p(g * p)), rel=64 * N_GAINS * EPS, abs=wf_tol(0, N_GAINS))


@SETTINGS
@given(gains_st, powers3_st)
# Powers straddling the points where the 2nd..5th channels become active (1/g_j − 1/g_1 summed).
@example(np.array([1.0, 0.5, 0.25, 0.125, 0.0]), [0.999999, 1.0, 1.000001])
@example(np.array([1e6, 1e-6, 1e-6, 1e-6, 1e-6]), [1e-6, 1e6, 1e6])
def test_capacity_is_nonnegative_nondecreasing_and_concave_in_P(g, powers):
    P1, P2, P3 = powers
    C1, C2, C3 = (float(_cap_gains(jnp.asarray(g), P)) for P in powers)
    assert min(C1, C2, C3) >= 0  # exact, see above
    # Monotone: C(P2) >= C(P1) up to the rounding of the two evaluations.
    assert C2 >= C1 - wf_tol(C2, N_GAINS)
    assert C3 >= C2 - wf_tol(C3, N_GAINS)
    # Concave: C(P2) lies above the chord from (P1, C1) to (P3, C3). λ = (P3 - P2)/(P3 - P1) is
    # formed in float64 (relative error eps, moving the chord by eps·|C3 - C1|).
    if P3 > P1:
        lam = (P3 - P2) / (P3 - P1)
        chord = lam * C1 + (1 - lam) * C3
        assert C2 >= chord - wf_tol(C3, N_GAINS) - 4 * EPS * abs(C3 - C1)
    # Midpoint form of the same inequality.
    Cm = float(_cap_gains(jnp.asarray(g), 0.5 * (P1 + P3)))
    assert Cm >= 0.5 * (C1 + C3) - wf_tol(C3, N_GAINS)


@FEW
@given(matrix(F_SHAPE), powers3_st)
def test_matrix_channel_capacity_is_nondecreasing_and_concave_in_P(F, powers):
    # The same F each time: the SVD is the same, only the water-filling rounding differs.
    P1, P2, P3 = powers
    n = min(F_SHAPE)
    C1, C2, C3 = (float(_cap_F(jnp.asarray(F), P)) for P in powers)
    assert min(C1, C2, C3) >= 0
    assert C2 >= C1 - wf_tol(C2, n) and C3 >= C2 - wf_tol(C3, n)
    if P3 > P1:
        lam = (P3 - P2) / (P3 - P1)
        assert C2 >= lam * C1 + (1 - lam) * C3 - wf_tol(C3, n) - 4 * EPS * abs(C3 - C1)


# ------------------------------------------------------------------------------ invariances

@FEW
@given(matrix(F_SHAPE), orthogonal(F_SHAPE[1]), orthogonal(F_SHAPE[0]), power_st)
def test_capacity_is_invariant_under_orthogonal_transforms_of_actions_and_outputs(F, V, U, P):
    n = min(F_SHAPE)
    C = float(_cap_F(jnp.asarray(F), P))
    s_max = np.linalg.norm(F, 2)
    # F V and U F are formed in float64 here (relative error ~n·eps of |F|), then the SVD adds
    # its own ~n·eps·s_max: both are in svd_tol; wf_tol covers the two water-fillings.
    tol = svd_tol(s_max, P, n) + wf_tol(C, n)
    assert float(_cap_F(jnp.asarray(F @ V), P)) == pytest.approx(C, abs=tol)
    assert float(_cap_F(jnp.asarray(U @ F), P)) == pytest.approx(C, abs=tol)
    assert float(_cap_F(jnp.asarray(U @ F @ V), P)) == pytest.approx(C, abs=2 * tol)
    # And the library's value is NumPy's gains water-filled (the same rounding budget).
    assert float(_cap_gains(jnp.asarray(np_gains(F)), P)) == pytest.approx(C, abs=tol)


@FEW
@given(matrix(F_SHAPE), covariance(F_SHAPE[0]), orthogonal(F_SHAPE[1]), orthogonal(F_SHAPE[0]), power_st)
def test_capacity_with_noise_is_invariant_under_rotating_outputs_and_noise_together(F, N, V, U, P):
    # y = F a + n, n ~ N(0, N): rotating y by U gives U F a + U n, U n ~ N(0, U N Uᵀ), the same
    # channel. Rotating the actions by V changes nothing either.
    n = min(F_SHAPE)
    C = float(_cap_FN(jnp.asarray(F), P, jnp.asarray(N)))
    cond = np.linalg.cond(N)
    L = np.linalg.cholesky(N)
    s_max = np.linalg.norm(sla.solve_triangular(L, F, lower=True), 2)  # of the whitened channel
    tol = svd_tol(s_max, P, n, cond) + wf_tol(C, n)
    UNU = U @ N @ U.T
    UNU = 0.5 * (UNU + UNU.T)  # symmetric to the last bit, as a covariance is
    assert float(_cap_FN(jnp.asarray(U @ F), P, jnp.asarray(UNU))) == pytest.approx(C, abs=tol)
    assert float(_cap_FN(jnp.asarray(F @ V), P, jnp.asarray(N))) == pytest.approx(C, abs=tol)
    assert float(_cap_FN(jnp.asarray(U @ F @ V), P, jnp.asarray(UNU))) == pytest.approx(C, abs=2 * tol)
    assert float(_cap_gains(jnp.asarray(np_gains(F, N)), P)) == pytest.approx(C, abs=tol)


# ------------------------------------------------------------------------------ block-diagonal channels

@FEW
@given(matrix(F1_SHAPE), matrix(F2_SHAPE), power_st, st.floats(0, 1))
def test_block_diagonal_channel_is_water_filling_over_the_blocks(F1, F2, P, frac):
    F = sla.block_diag(F1, F2)
    g1, g2 = np_gains(F1), np_gains(F2)
    n1, n2 = g1.size, g2.size
    n = n1 + n2
    C = float(_cap_F(jnp.asarray(F), P))
    s_max = max(np.linalg.norm(F1, 2), np.linalg.norm(F2, 2))
    tol = svd_tol(s_max, P, n) + wf_tol(C, n)
    # 1. The block channel's capacity is the water-filling of the blocks' gains together.
    joint = _wf(jnp.asarray(np.concatenate([g1, g2])), P)
    assert float(joint.capacity) == pytest.approx(C, abs=tol)
    # 2. No split of the power between the blocks does better: C(P) >= C1(p) + C2(P - p).
    p = frac * P
    C1 = float(_cap_F(jnp.asarray(F1), p))
    C2 = float(_cap_F(jnp.asarray(F2), P - p))
    assert C1 + C2 <= C + 2 * tol
    # 3. Equality at the split the joint water-filling chooses: block 1 gets the powers of its
    # own channels. That split is a sum of powers, off by ~n·eps·P; near the optimum both
    # blocks' slopes dC_i/dp equal 1/(2ν) <= n/(2P), so C1 + C2 moves by ~n²·eps, inside wf_tol.
    p_star = float(np.sum(np.asarray(joint.powers)[:n1]))
    p_star = min(max(p_star, 0.0), P)
    C1s = float(_cap_F(jnp.asarray(F1), p_star))
    C2s = float(_cap_F(jnp.asarray(F2), P - p_star))
    assert C1s + C2s == pytest.approx(C, abs=3 * tol)


# ------------------------------------------------------------------------------ fixed cases

def test_all_zero_gains_give_zero_capacity_and_no_power():
    # The powers sum to P only when some channel exists; with none there is nothing to fill.
    wf = water_filling(jnp.zeros(N_GAINS), 3.0)
    assert float(wf.capacity) == 0.0 and np.all(np.asarray(wf.powers) == 0.0) and int(wf.active) == 0


def test_bits_are_nats_over_ln2():
    g = jnp.asarray([2.0, 0.5, 0.0])
    assert float(capacity_from_gains(g, 1.5, units="bits")) == pytest.approx(
        float(capacity_from_gains(g, 1.5)) / np.log(2.0), rel=4 * EPS)
    assert emp.capacity_from_gains is capacity_from_gains
