r"""Is the linear response right? The true nonlinear channel, estimated by nested Monte Carlo.

Every measure of the library is the capacity of the **linear-response** channel
$y = \mathcal F\tilde a + \tilde\eta$ (`measures`). This module drives the **true nonlinear**
discretized system with that channel's optimal input and estimates the mutual information
between the action sequence and the noisy observations it produces, so that a user can see how
far the linear value is to be trusted at a given state and power.

**The input.** Whitening by the linear channel's noise covariance $\Sigma$ ($\Sigma = LL^\top$)
and a thin SVD $L^{-1}\mathcal F = U\,\mathrm{diag}(s)\,V^\top$ give the gains $\rho_i = s_i^2$
and the water-filling powers $\sigma_i$ (`capacity.water_filling`). The optimal input is the
Gaussian $\tilde a = V\,\mathrm{diag}(\sqrt{\sigma})\,z$, $z \sim \mathcal N(0, I)$, in the
power-normalized action-sequence space ($\tilde a_k = a_k\sqrt{\Delta t}$, so
$\mathbb E\sum_k|\tilde a_k|^2 = P$). Its mutual information through the linear channel is the
capacity $C_{\rm lin}$ itself.

**The nonlinear channel.** The action sequence $a_k = \tilde a_k/\sqrt{\Delta t}$ (for
$k < T_a$, zero after) drives `model.step` from $x_0$, with process noise
$w_k = \tilde w_k/\sqrt{\Delta t}$, $\tilde w_k \sim \mathcal N(0, Q)$ where Q > 0; the observed
steps $s = T_a+\Delta T .. T_e$ give $y_s = C x_s + \nu_s$, $\nu_s \sim \mathcal N(0, R)$.
No action bound is applied: this is the channel the linear response describes.

**The estimator.** Draw $n$ inputs $a_1..a_n$ and their outputs $y_1..y_n$. Without process
noise $p(y \mid a) = \mathcal N(y; \mu(a), I\otimes R)$ exactly; with it, $p(y\mid a)$ is the
average of that Gaussian over $K$ independent noise paths (`noise_paths`). Then

$$\hat I_{\uparrow} = \frac1n\sum_i\Big[\ln p(y_i\mid a_i)
  - \ln\frac{1}{n-1}\sum_{j\ne i} p(y_i \mid a_j)\Big],\qquad
\hat I_{\downarrow} = \frac1n\sum_i\Big[\ln p(y_i\mid a_i)
  - \ln\frac{1}{n}\sum_{j} p(y_i \mid a_j)\Big].$$

$\hat I_\uparrow$ is the nested estimator with independent inner samples (the
$a_j$, $j \ne i$, are independent of $(a_i, y_i)$): by Jensen's inequality on the inner log it
over-estimates $I$ in expectation, with a bias that falls as $1/(n-1)$ once
$n \gg e^{I}$. $\hat I_\downarrow$ (the same sum with $j = i$ included, the contrastive bound)
under-estimates it in expectation and never exceeds $\ln n$. Without process noise the
truth lies between their expectations, so `nonlinear − lower` bounds the bias. With process
noise the conditional is itself a nested estimate ($\ln$ of a $K$-average, biased low by
$O(1/K)$), and the bracket is approximate.

The standard error comes from `batches` independent batches of $n$ = `samples`/`batches`
inputs each: the standard deviation of the batch means of $\hat I_\uparrow$ over
$\sqrt{\text{batches}}$ (a 95 % interval is $\pm t_{0.975,\,B-1}$ standard errors).

With Gaussian inputs $I(A;Y)$ is a lower bound on the nonlinear channel's capacity (a better
input could do more), so a nonlinear estimate close to $C_{\rm lin}$ says the linear value is
right, and one far below it says the linear response over-states what the actions can do.
Values are in nats unless the spec says bits.
"""

from __future__ import annotations

import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import solve_triangular
from jax.typing import ArrayLike
from jax.scipy.special import logsumexp

from . import _checks
from ._checks import EmpowermentError
from .capacity import to_units, water_filling
from .measure_spec import MeasureSpec
from .systems import BlackBoxSystem, ControlSystem, DiscreteSystem

#: Defaults of `nonlinear_channel`: 4096 input samples in 8 independent batches of 512.
DEFAULT_SAMPLES = 4096
DEFAULT_BATCHES = 8
DEFAULT_NOISE_PATHS = 16


class ChannelCheck(NamedTuple):
    """The linear-response capacity beside the nonlinear channel's estimate (`units` each).

    - `linear`: $C_{\\rm lin}$, the measure's value (the capacity of the linear response).
    - `nonlinear`: $\\hat I_\\uparrow$, the nested Monte Carlo estimate of $I(A;Y)$ of the
      nonlinear system driven by the linear channel's optimal Gaussian input.
    - `lower`: $\\hat I_\\downarrow$, the contrastive estimate (biased low; `nonlinear − lower`
      bounds the estimator's bias without process noise).
    - `stderr`: the standard error of `nonlinear` over independent batches.
    - `relative_gap`: (nonlinear − linear)/linear.
    - `samples`, `batches`, `noise_paths`: the sample counts used ($n$ per batch =
      samples/batches; `noise_paths` is 1 without process noise).
    - `units`: "nats" or "bits".
    - `wall_s`: seconds of the call, compilation included.
    """

    linear: float
    nonlinear: float
    lower: float
    stderr: float
    relative_gap: float
    samples: int
    batches: int
    noise_paths: int
    units: str
    wall_s: float

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (for JSON)."""
        return self._asdict()


# ------------------------------------------------------------------------------ the pieces

def observation_map(model: DiscreteSystem, T_e: int, T_a: int,
                    delta_T: int) -> Callable[[jax.Array, jax.Array, jax.Array], jax.Array]:
    r"""The nonlinear map $(x_0, \tilde a, \tilde w) \mapsto (C x_s)_{s = T_a+\Delta T}^{T_e}$.

    **Arguments:**

    - `model`: the `DiscreteSystem` stepped (its `observation` is C).
    - `T_e`, `T_a`, `delta_T`: the window in steps.

    **Returns:** a function of `x0` (d_x,), `a_tilde` (T_a, d_a) power-normalized actions
    ($a_k = \tilde a_k/\sqrt{\Delta t}$) and `w_tilde` (T_e, d_w) process-noise inputs
    ($w_k = \tilde w_k/\sqrt{\Delta t}$), giving the noise-free observations, shape
    (T_e − T_a − ΔT + 1, d_y), in time order. Its Jacobian in `a_tilde` at zero is the
    sensitivity matrix of the linear response (eq. LinRespMat, rows in time order)."""
    C = jnp.asarray(model.observation, dtype=float)
    scale = 1.0 / np.sqrt(model.dt)
    first = T_a + delta_T

    def observe(x0, a_tilde, w_tilde):
        a = jnp.zeros((T_e, model.action_dim), a_tilde.dtype).at[:T_a].set(a_tilde) * scale

        def body(x, aw):
            x_next = model.step(x, aw[0], aw[1], model.params)
            return x_next, C @ x_next

        _, ys = jax.lax.scan(body, x0, (a, w_tilde * scale))
        return ys[first - 1:]

    return observe


def _whiten_blocks(L_R, v):
    """Whiten stacked observations (..., n_obs, d_y) by the observation noise's Cholesky L_R."""
    return jnp.einsum("ij,...sj->...si", jnp.linalg.inv(L_R), v)


def optimal_input(F: ArrayLike, Sigma: ArrayLike, power: ArrayLike) -> tuple[jax.Array, jax.Array, jax.Array]:
    r"""The linear channel's capacity-achieving Gaussian input.

    **Arguments:**

    - `F`: (D, n_in) the sensitivity matrix ($y = F\tilde a + \eta$).
    - `Sigma`: (D, D) the noise covariance of $\eta$, positive definite.
    - `power`: the budget P [(action unit)² s].

    **Returns:** `(capacity, directions, scales)`: the capacity in nats, the right singular
    vectors $V$ of $L^{-1}F$ as rows (r, n_in), and $\sqrt{\sigma_i}$ (r,), so that
    $\tilde a = (\sqrt\sigma \odot z) V$ with $z \sim \mathcal N(0, I_r)$."""
    L = jnp.linalg.cholesky(Sigma)
    Fw = solve_triangular(L, F, lower=True)
    _, s, Vt = jnp.linalg.svd(Fw, full_matrices=False)
    wf = water_filling(s**2, power)
    return wf.capacity, Vt, jnp.sqrt(wf.powers)


def _log_mean_exp(v, axis, mask=None):
    if mask is None:
        return logsumexp(v, axis=axis) - jnp.log(v.shape[axis])
    count = jnp.sum(mask, axis=axis)
    return logsumexp(jnp.where(mask, v, -jnp.inf), axis=axis) - jnp.log(count)


def channel_estimate(model: DiscreteSystem, x0: ArrayLike, key: jax.Array, *, T_e: int, T_a: int, delta_T: int,
                     power: ArrayLike, R: ArrayLike, Q: ArrayLike | None = None, per_batch: int, batches: int,
                     noise_paths: int = 1) -> tuple[jax.Array, jax.Array, jax.Array]:
    r"""The linear capacity and the nonlinear estimates at one state, in nats: a pure function
    (jit, vmap over `x0` and `key`).

    **Arguments:**

    - `model`: the `DiscreteSystem`.
    - `x0`: the state (d_x,).
    - `key`: a `jax.random` key.
    - `T_e`, `T_a`, `delta_T`: the window in steps (static).
    - `power`: P [(action unit)² s].
    - `R`: (d_y, d_y) observation-noise covariance, positive definite [(observation unit)²].
    - `Q`: (d_w, d_w) process-noise Wiener intensity [(action unit)²/s], or None for none
      (static).
    - `per_batch`: n ≥ 2, inputs per batch (static).
    - `batches`: the number of independent batches, ≥ 2 (static).
    - `noise_paths`: K, process-noise paths per input in $p(y\mid a)$ (with Q; static).

    **Returns:** `(linear, upper, lower)`: $C_{\rm lin}$ and the per-batch $\hat I_\uparrow$ and
    $\hat I_\downarrow$, shape (batches,)."""
    observe = observation_map(model, T_e, T_a, delta_T)
    d_a, d_w = model.action_dim, model.noise_dim
    n_obs, d_y = T_e - T_a - delta_T + 1, model.observed_dim
    n_in, D = T_a * d_a, n_obs * d_y
    dtype = jnp.result_type(x0, float)
    zero_a, zero_w = jnp.zeros((T_a, d_a), dtype), jnp.zeros((T_e, d_w), dtype)
    L_R = jnp.linalg.cholesky(jnp.asarray(R, dtype))

    def flat_in_a(a):
        return observe(x0, a.reshape(T_a, d_a), zero_w).ravel()

    F = (jax.jacrev if D < n_in else jax.jacfwd)(flat_in_a)(jnp.zeros(n_in, dtype))
    Sigma = jnp.kron(jnp.eye(n_obs, dtype=dtype), R)
    if Q is not None:
        Psi = jax.jacfwd(lambda w: observe(x0, zero_a, w.reshape(T_e, d_w)).ravel())(jnp.zeros(T_e * d_w, dtype))
        Sigma = Sigma + Psi @ jnp.kron(jnp.eye(T_e, dtype=dtype), Q) @ Psi.T
    linear, directions, scales = optimal_input(F, Sigma, power)
    centre = _whiten_blocks(L_R, observe(x0, zero_a, zero_w)).reshape(D)
    L_Q = None if Q is None else jnp.linalg.cholesky(jnp.asarray(Q, dtype))
    K = 1 if Q is None else noise_paths
    n = per_batch

    def rollouts(a_tilde, w_tilde):
        m = jax.vmap(observe, in_axes=(None, 0, 0))(x0, a_tilde, w_tilde)
        return _whiten_blocks(L_R, m).reshape(a_tilde.shape[0], D) - centre[None, :]

    def noise(k, count):
        if L_Q is None:
            return jnp.zeros((count, T_e, d_w), dtype)
        return jax.random.normal(k, (count, T_e, d_w), dtype) @ L_Q.T

    def batch(k):
        k_in, k_obs, k_gen, k_paths = jax.random.split(k, 4)
        z = jax.random.normal(k_in, (n, scales.shape[0]), dtype)
        a = ((z * scales[None, :]) @ directions).reshape(n, T_a, d_a)
        generated = rollouts(a, noise(k_gen, n))
        u = generated + jax.random.normal(k_obs, (n, D), dtype)  # the whitened outputs y_i
        if L_Q is None:
            means = generated[:, None]  # (n, 1, D): p(y | a_j) is this one Gaussian
        else:
            a_paths = jnp.repeat(a, K, axis=0)
            means = rollouts(a_paths, noise(k_paths, n * K)).reshape(n, K, D)
        flat = means.reshape(n * K, D)
        # -½|u_i - m_jk|² by one matrix product; the centring keeps the norms small.
        sq = (jnp.sum(u**2, 1)[:, None] + jnp.sum(flat**2, 1)[None, :] - 2.0 * u @ flat.T)
        log_k = (-0.5 * jnp.maximum(sq, 0.0)).reshape(n, n, K)
        log_p = _log_mean_exp(log_k, axis=2)  # ln p(y_i | a_j) up to one shared constant
        conditional = jnp.diagonal(log_p)
        off = ~jnp.eye(n, dtype=bool)
        upper = jnp.mean(conditional - _log_mean_exp(log_p, axis=1, mask=off))
        lower = jnp.mean(conditional - _log_mean_exp(log_p, axis=1))
        return upper, lower

    upper, lower = jax.lax.map(batch, jax.random.split(key, batches))
    return linear, upper, lower


_estimate_jit = jax.jit(channel_estimate, static_argnames=("T_e", "T_a", "delta_T", "per_batch",
                                                           "batches", "noise_paths"))


# ------------------------------------------------------------------------------ the public check

def _model_and_window(system, spec: MeasureSpec):
    if isinstance(system, BlackBoxSystem):
        raise EmpowermentError("the nonlinear channel check needs a JAX model (a ControlSystem or DiscreteSystem): "
                               "it drives the system with thousands of action sequences in one compiled call; "
                               f"{system.name} is a BlackBoxSystem")
    model = spec.model(system)
    return model, spec.window(model.dt)


def _sample_counts(samples, batches, noise_paths, with_process_noise):
    samples = _checks.step_count("samples", samples, 4)
    batches = _checks.step_count("batches", batches, 2)
    if samples // batches < 2:
        raise EmpowermentError(f"samples must be at least 2 per batch: {samples} samples in {batches} batches")
    noise_paths = _checks.step_count("noise_paths", noise_paths, 1)
    return samples // batches, batches, noise_paths if with_process_noise else 1


def _batch_bytes(per_batch: int, noise_paths: int, T_e: int, state_dim: int, observed: int) -> int:
    r"""About how many bytes one batch of `channel_estimate` holds at once (float64): the
    $n \times nK$ squared distances and their log-densities ($2n^2K$ numbers; K = 1 without
    process noise), the $nK$ noise means of D = `observed` numbers and the $nK$ rollouts of
    T_e states of `state_dim`. The batches run one after the other, so this is the peak."""
    n, K = per_batch, noise_paths
    return 8 * (2 * n * n * K + n * K * (observed + (T_e + 1) * state_dim))


def _fits_in_memory(samples: int, n: int, batches: int, K: int, T_e: int, model, D: int) -> None:
    """Refuse sample counts whose batch would not fit in half the available memory, before
    anything is traced (a count of 10^20 once failed inside JAX's shapes, one of 10^11 paths
    ran out of device memory after 14 s)."""
    need = _batch_bytes(n, K, T_e, model.state_dim, D) + 32 * batches  # and a key and two estimates per batch
    free = _checks.available_memory()
    if free is not None and need > free / 2:
        raise EmpowermentError(
            f"samples = {samples} in {batches} batches with noise_paths = {K} needs about {need / 2**30:.3g} "
            f"GiB per batch ({n} samples per batch: n²·K = {n * n * K:.3g} log-densities), more than half the "
            f"{free / 2**30:.3g} GiB available; lower samples (or raise batches) or noise_paths")


def _noises(model, spec: MeasureSpec):
    R, _ = _checks.covariance("obs_noise", spec.obs_noise, model.observed_dim, allow_zero=False,
                              scalar_meaning="observation-noise variance")
    Q, q_zero = _checks.covariance("process_noise", spec.process_noise, model.noise_dim, allow_zero=True,
                                   scalar_meaning="process-noise intensity")
    return jnp.asarray(R, float), None if q_zero else jnp.asarray(Q, float)


def nonlinear_channel(system: ControlSystem | DiscreteSystem, x: ArrayLike, spec: MeasureSpec | None = None, *,
                      samples: int = DEFAULT_SAMPLES, batches: int = DEFAULT_BATCHES,
                      noise_paths: int = DEFAULT_NOISE_PATHS, seed: int = 0) -> ChannelCheck:
    r"""The measure's linear-response value beside the nonlinear channel's, at one state.

    **Arguments:**

    - `system`: a `ControlSystem` or `DiscreteSystem` (JAX; a black box is refused).
    - `x`: the state (d_x,) in the system's units.
    - `spec`: the `MeasureSpec` (measure, window, Δt, integrator, P, noises, observation, units);
      default `MeasureSpec()`.
    - `samples`: N, the input sequences drawn in all (default 4096), split into `batches`
      independent batches of n = N/batches; each input's $p(y)$ is averaged over the n − 1
      others of its batch.
    - `batches`: the number of independent batches (default 8, ≥ 2); their spread gives the
      standard error.
    - `noise_paths`: K, process-noise paths averaged in $p(y\mid a)$ when the spec has process
      noise (default 16; unused without).
    - `seed`: the random seed, an integer in [0, 2³² − 1].

    **Returns:** a `ChannelCheck` (see the module docstring for the estimator and its bias).

    **Example:**

        spec = emp.MeasureSpec(horizon=0.3, dt=0.1, integrator="euler", power=10.0)
        check = emp.nonlinear_channel(emp.systems.pendulum(), [0.0, 0.0], spec, samples=256, batches=4)
        check.linear, check.nonlinear, check.stderr      # [nats]; close: the linear response holds
    """
    start = time.perf_counter()
    spec = MeasureSpec() if spec is None else spec
    if not isinstance(spec, MeasureSpec):
        raise EmpowermentError(f"spec must be a MeasureSpec, got {type(spec).__name__}")
    if spec.power <= 0:
        raise EmpowermentError("power must be > 0 for the nonlinear check (at P = 0 both channels carry nothing)")
    model, (T_e, T_a, delta_T) = _model_and_window(system, spec)
    x = _checks.state_vector(x, model.state_dim)
    R, Q = _noises(model, spec)
    n, batches, noise_paths = _sample_counts(samples, batches, noise_paths, Q is not None)
    _fits_in_memory(samples, n, batches, noise_paths, T_e, model, (T_e - T_a - delta_T + 1) * model.observed_dim)
    key = jax.random.PRNGKey(_checks.seed("seed", seed))
    linear, upper, lower = _estimate_jit(model, jnp.asarray(x, float), key, T_e=T_e, T_a=T_a, delta_T=delta_T,
                                         power=spec.power, R=R, Q=Q, per_batch=n, batches=batches,
                                         noise_paths=noise_paths)
    upper, lower = np.asarray(upper), np.asarray(lower)
    if not (np.isfinite(float(linear)) and np.all(np.isfinite(upper)) and np.all(np.isfinite(lower))):
        raise EmpowermentError(f"the nonlinear channel check is not finite at state {np.asarray(x).tolist()}: the "
                               "driven trajectories left the model's range; lower the power or shorten the horizon")
    linear, nonlinear = float(linear), float(upper.mean())
    convert = lambda v: float(to_units(v, spec.units))  # noqa: E731
    return ChannelCheck(
        linear=convert(linear), nonlinear=convert(nonlinear), lower=convert(lower.mean()),
        stderr=convert(upper.std(ddof=1) / np.sqrt(batches)),
        relative_gap=(nonlinear - linear) / linear if linear > 0 else float("nan"),
        samples=n * batches, batches=batches, noise_paths=noise_paths, units=spec.units,
        wall_s=time.perf_counter() - start)


def relative_gap_function(system: ControlSystem | DiscreteSystem, spec: MeasureSpec, *, samples: int = 512,
                          batches: int = 4, noise_paths: int = DEFAULT_NOISE_PATHS,
                          seed: int = 0) -> Callable[[jax.Array], jax.Array]:
    r"""$x \mapsto (\hat I_\uparrow - C_{\rm lin})/C_{\rm lin}$ as one pure, vmappable function,
    for `landscape` (every state uses the same random numbers: common random numbers make
    neighbouring states' gaps comparable).

    **Arguments:**

    - `system`: a `ControlSystem` or `DiscreteSystem` (JAX).
    - `spec`: the `MeasureSpec`; its `power` must be > 0.
    - `samples`: input sequences per state (default 512: a grid of states at modest cost).
    - `batches`: the batches they are split into (default 4).
    - `noise_paths`: K, process-noise paths in $p(y\mid a)$ (with process noise).
    - `seed`: the random seed, an integer in [0, 2³² − 1], shared by every state.

    **Returns:** a function of one state (d_x,) giving the relative gap (a scalar,
    dimensionless: 0 where the linear response is exact).

    **Example:**

        spec = emp.MeasureSpec(horizon=0.3, dt=0.1, power=10.0)
        gap = emp.relative_gap_function(emp.systems.pendulum(), spec, samples=64, batches=2)
        emp.landscape(gap, emp.state_grid({0: np.linspace(-np.pi, np.pi, 3)}, [0.0, 0.0]))  # (3,)
    """
    if spec.power <= 0:
        raise EmpowermentError("power must be > 0 for the nonlinear check (at P = 0 both channels carry nothing)")
    model, (T_e, T_a, delta_T) = _model_and_window(system, spec)
    R, Q = _noises(model, spec)
    n, batches, noise_paths = _sample_counts(samples, batches, noise_paths, Q is not None)
    _fits_in_memory(samples, n, batches, noise_paths, T_e, model, (T_e - T_a - delta_T + 1) * model.observed_dim)
    key = jax.random.PRNGKey(_checks.seed("seed", seed))

    def gap(x):
        linear, upper, _ = channel_estimate(model, x, key, T_e=T_e, T_a=T_a, delta_T=delta_T, power=spec.power,
                                            R=R, Q=Q, per_batch=n, batches=batches, noise_paths=noise_paths)
        return (jnp.mean(upper) - linear) / linear

    return gap
