r"""The "LQR catch": an optional extension of the greedy controller, **not the paper's rule**.

The paper's greedy rule (eq. EmpOptAction) swings the double pendulum near upright but cannot
balance it with $|a| \le 1$. With `Controller(catch=LQRCatch())` the greedy rule still does the
swing-up; once the state enters an estimate of the region of attraction of a clipped LQR around
upright, the clipped LQR $a = \mathrm{clip}(-K\,\delta x, -b, b)$ takes over (same bound $b$).

**Design** (`lqr`): linearize the continuous system at the upright equilibrium,
$A = \partial_x f(x^\star)$ (`jax.jacfwd`), $B = g(x^\star)$; discretize it exactly with the
action held over one decision step $\Delta t$ (zero-order hold, matrix exponential of
$\begin{pmatrix}A & B\\ 0 & 0\end{pmatrix}\Delta t$); solve the discrete algebraic Riccati
equation

$$S = Q + A_d^\top S A_d - A_d^\top S B_d (R + B_d^\top S B_d)^{-1} B_d^\top S A_d$$

by the structure-preserving doubling algorithm (`solve_dare`; quadratic convergence, pure JAX so
system parameters may be traced), and take $K = (R + B_d^\top S B_d)^{-1} B_d^\top S A_d$.
Defaults $Q = I$, $R = I$. The equilibrium $x^\star$ is the goal of the system's `Task`; the
deviation $\delta x = x - x^\star$ has its angles wrapped to $(-\pi, \pi]$, and coordinates
that are free (the cart position) are dropped from the design (`Task.deviation`).

**Region** (`estimate_level`): the level set $V(\delta x) = \delta x^\top S\,\delta x < c$ of the
LQR cost-to-go. $c$ is found by simulating the clipped LQR on the true plant (the controller's
integrator and substeps) from states on rays: `n_directions` directions uniform on the unit
ellipsoid $\delta x^\top S\,\delta x = 1$, each scaled to a geometric grid of levels; a run is
*held* if after `duration` seconds $|\delta x|_\infty < 10^{-3}$ and no angle ever left
`angle_limit` (1 rad) of upright, i.e. it neither fell nor turned over. Per direction the
first level that is not held bounds the region; $c$ = `safety` × the smallest such level over
all directions (levels 2^(k/4) apart, `safety` 0.8). Each built-in's task holds the value at
its default parameters (bound 1, $\Delta t$ = 0.01 s, RK4 × 10) as a `CatchCalibration`, from
`python -m empowerment.catch`; for other systems or parameters pass `LQRCatch(level=...)`.

**Latch:** the switch has hysteresis: the catch engages when $V < c$ and lets go (back to the
greedy rule) only when $V > $ `release` × $c$, so the actions do not chatter at the boundary
of the level set, where the clipped LQR may transiently raise $V$.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._checks import EmpowermentError, positive_float
from .discretize import discretize
from .systems import ControlSystem, Task, require_task


class Catch(abc.ABC):
    """A controller part that may take over from the decision rule (abstract): `bind` gives the
    pure functions a compiled episode runs (`BoundCatch`: the latch and the action)."""

    @abc.abstractmethod
    def bind(self, system: ControlSystem, decision_dt: float, *, check_params: bool = True) -> BoundCatch:
        """The catch for `system` at decision step `decision_dt` [s], as pure functions.
        `check_params=False` skips what needs the parameters' values (inside a compiled episode,
        where they are traced: the episode binds once with the check before it compiles)."""

    def settings(self) -> dict[str, Any]:
        """The catch's kind and settings, for JSON."""
        return {"kind": type(self).__name__, **dataclasses.asdict(self)}


@dataclasses.dataclass(frozen=True)
class LQRCatch(Catch):
    """The optional LQR catch as a controller part: `Controller(catch=LQRCatch())`.

    **Arguments:**

    - `level`: c of the region V < c (dimensionless, V = δxᵀSδx); None (default): the
      calibrated level of the system's task (refused outside its calibration: another decision
      step, bound or parameters).
    - `release`: the latch lets go when V > `release` × c (≥ 1; default 10)."""

    level: float | None = None
    release: float = 10.0

    def __post_init__(self):
        if self.level is not None:
            object.__setattr__(self, "level", positive_float("catch level", self.level))
        if isinstance(self.release, bool) or not isinstance(self.release, (int, float)) or not self.release >= 1.0:
            raise EmpowermentError(f"catch release must be a number >= 1, got {self.release!r}")

    def bind(self, system: ControlSystem, decision_dt: float, *, check_params: bool = True) -> BoundCatch:
        """The catch for `system` at decision step `decision_dt` [s], as pure functions (see
        `Catch.bind`)."""
        action, value, level = make_catch(system, decision_dt, self.level, check_params=check_params)
        return BoundCatch(action, value, level, float(self.release))


class BoundCatch(NamedTuple):
    """The catch bound to a system: `action(x)` (the clipped LQR, (d_a,) [action unit]),
    `value(x)` = δxᵀSδx (dimensionless), the `level` c and the `release` factor."""

    action: Callable
    value: Callable
    level: float
    release: float

    def update(self, caught: ArrayLike, x: jax.Array) -> jax.Array:
        """The latch after seeing state `x` (see `latch`)."""
        return latch(caught, self.value(x), self.level, self.release)


def _calibrated_level(system: ControlSystem, dt: float, check_params: bool) -> float:
    """The level of the system's `task.catch` calibration, refused where it does not apply:
    another decision step or action bound, or (with `check_params`) other parameters."""
    cal = require_task(system, "the LQR catch").catch
    if cal is None:
        raise EmpowermentError(f"no calibrated catch level for {system.name!r}; pass LQRCatch(level=...) "
                               "(see empowerment.catch.estimate_level)")
    same = abs(dt - cal.decision_dt) < 1e-12 and system.action_bound == cal.action_bound
    if same and check_params:
        leaves = [float(v) for v in jax.tree_util.tree_leaves(system.params)]
        same = leaves == list(cal.params)
    if not same:
        raise EmpowermentError(
            f"the catch level of {system.name!r} was calibrated at decision_dt = {cal.decision_dt} s, "
            f"action bound {cal.action_bound} and the default parameters; for other settings pass "
            "LQRCatch(level=...) (see empowerment.catch.estimate_level)")
    return cal.level


class LQR(NamedTuple):
    """A discrete LQR about an equilibrium, in the reduced coordinates (free ones dropped):
    gain `K` (d_a × d_r), cost-to-go `S` (d_r × d_r), and the linearization `A`, `B`
    (continuous) and `Ad`, `Bd` (held over `dt`)."""

    K: jax.Array
    S: jax.Array
    A: jax.Array
    B: jax.Array
    Ad: jax.Array
    Bd: jax.Array


def solve_dare(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, iterations: int = 40) -> jax.Array:
    r"""The stabilizing solution $S$ of the discrete algebraic Riccati equation
    $S = Q + A^\top S A - A^\top S B (R + B^\top S B)^{-1} B^\top S A$.

    Structure-preserving doubling (Chu, Fan, Lin & Wang, *Int. J. Control* 77, 2004):
    $A_0 = A$, $G_0 = BR^{-1}B^\top$, $H_0 = Q$,
    $W = (I + G_k H_k)^{-1}$, $A_{k+1} = A_k W A_k$, $G_{k+1} = G_k + A_k W G_k A_k^\top$,
    $H_{k+1} = H_k + A_k^\top H_k W A_k$; $H_k \to S$ quadratically ($k$ doublings cover
    $2^k$ Riccati steps). Needs $(A, B)$ stabilizable and $(A, Q^{1/2})$ detectable. Pure JAX, a
    fixed number of `iterations` (40 covers 10¹² Riccati steps), so it traces, vmaps and differentiates.

    **Arguments:**

    - `A`: the (n, n) discrete state matrix.
    - `B`: the (n, m) discrete input matrix.
    - `Q`: the (n, n) state cost, symmetric positive semi-definite.
    - `R`: the (m, m) input cost, symmetric positive definite.
    - `iterations`: the number of doublings (default 40).

    **Returns:** $S$, (n, n), symmetric: the cost-to-go $\delta x^\top S\,\delta x$.
    """
    A, B, Q, R = (jnp.asarray(m, dtype=jnp.result_type(float)) for m in (A, B, Q, R))
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    G = B @ jnp.linalg.solve(R, B.T)

    def body(_, carry):
        Ak, Gk, Hk = carry
        W = jnp.linalg.inv(eye + Gk @ Hk)
        An = Ak @ W @ Ak
        Gn = Gk + Ak @ W @ Gk @ Ak.T
        Hn = Hk + Ak.T @ Hk @ W @ Ak
        return An, 0.5 * (Gn + Gn.T), 0.5 * (Hn + Hn.T)

    _, _, S = jax.lax.fori_loop(0, iterations, body, (A, G, Q))
    return S


def discretize_linear(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[jax.Array, jax.Array]:
    r"""$A_d = e^{A\Delta t}$, $B_d = \int_0^{\Delta t} e^{As}ds\,B$ (the action held over the step).

    **Arguments:**

    - `A`: the (n, n) continuous state matrix [1/s].
    - `B`: the (n, m) continuous input matrix.
    - `dt`: the step $\Delta t$ [s].

    **Returns:** `(A_d, B_d)`, (n, n) and (n, m), by one matrix exponential."""
    n, m = B.shape
    M = jnp.zeros((n + m, n + m), dtype=jnp.result_type(float)).at[:n, :n].set(A).at[:n, n:].set(B)
    E = jax.scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def lqr(system: ControlSystem, dt: float, Q: ArrayLike | None = None, R: ArrayLike | None = None,
        task: Task | None = None) -> LQR:
    """The discrete LQR of `system` about its task's goal equilibrium, for actions held over
    `dt` seconds (see the module docstring).

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `dt`: the decision step the action is held over [s].
    - `Q`: the state cost, (d_r, d_r) in the reduced coordinates (free ones dropped); None
      (default) for the identity.
    - `R`: the action cost, (d_a, d_a); None (default) for the identity.
    - `task`: the `Task` whose goal is the equilibrium; None (default) for `system.task`.

    **Returns:** an `LQR` (gain, cost-to-go and the linearization)."""
    task = require_task(system, "the LQR catch") if task is None else task
    kept = task.kept
    x_star = jnp.asarray(task.goal, dtype=jnp.result_type(float))
    A = jax.jacfwd(lambda x: system.drift(x, system.params))(x_star)[np.ix_(kept, kept)]
    B = jnp.asarray(system.gain(x_star, system.params))[kept]
    Q = jnp.eye(len(kept)) if Q is None else jnp.asarray(Q, dtype=float)
    R = jnp.eye(system.action_dim) if R is None else jnp.asarray(R, dtype=float)
    Ad, Bd = discretize_linear(A, B, dt)
    S = solve_dare(Ad, Bd, Q, R)
    K = jnp.linalg.solve(R + Bd.T @ S @ Bd, Bd.T @ S @ Ad)
    return LQR(K, S, A, B, Ad, Bd)


def make_catch(system: ControlSystem, dt: float, level: float | None = None, *,
               check_params: bool = True) -> tuple[Callable[[jax.Array], jax.Array], Callable[[jax.Array], jax.Array],
                                                    float]:
    """The catch as pure functions.

    **Arguments:**

    - `system`: the `ControlSystem` (with a `Task`).
    - `dt`: the decision step [s].
    - `level`: c; None (default) for the task's calibrated level (refused outside its
      calibration).
    - `check_params`: whether the calibration's parameters are compared with the system's
      (default True; False where they are traced, e.g. inside a compiled episode).

    **Returns:** `(action, value, level)`: `action(x) = clip(-K δx, -b, b)` (d_a,) [action
    unit], `value(x) = δxᵀ S δx` (dimensionless) and the level c of the region."""
    task = require_task(system, "the LQR catch")
    if level is None:
        level = _calibrated_level(system, dt, check_params)
    design = lqr(system, dt, task=task)
    bound = system.action_bound

    def value(x):
        d = task.deviation(x)
        return d @ design.S @ d

    def action(x):
        return jnp.clip(-design.K @ task.deviation(x), -bound, bound)

    return action, value, float(level)


def latch(caught: ArrayLike, value: ArrayLike, level: float, release: float) -> jax.Array:
    """The hysteresis switch: engage when `value < level`, let go when `value > release * level`.

    **Arguments:**

    - `caught`: whether the catch was engaged (a boolean).
    - `value`: V at the current state.
    - `level`: c.
    - `release`: the release factor (≥ 1).

    **Returns:** whether the catch is engaged now (a boolean array)."""
    return jnp.where(caught, value <= release * level, value < level)


def catch_mask(system: ControlSystem, catch: Catch | None, decision_dt: float, states: ArrayLike) -> jax.Array:
    """Replays the latch of `catch` over an episode's `states`.

    **Arguments:**

    - `system`: the `ControlSystem` the episode ran on.
    - `catch`: its controller's `catch`; None replays the default `LQRCatch()`.
    - `decision_dt`: its decision step [s].
    - `states`: the episode's states, (n+1, d_x).

    **Returns:** a boolean array (n+1,): True where the decision at that state was the
    catch's (the last state's entry is where the next decision would be)."""
    bound = (LQRCatch() if catch is None else catch).bind(system, decision_dt)

    def body(caught, x):
        c = bound.update(caught, x)
        return c, c

    return jax.lax.scan(body, jnp.asarray(False), jnp.asarray(states))[1]


# ------------------------------------------------------------------------------- region

def simulate_lqr(system: ControlSystem, x0s: ArrayLike, dt: float = 0.01, duration: float = 10.0,
                 sim_integrator: str = "rk4", sim_substeps: int = 10,
                 angle_limit: float = 1.0) -> tuple[jax.Array, jax.Array]:
    """Clipped LQR alone from each state in `x0s` on the true plant.

    **Arguments:**

    - `system`: the `ControlSystem` (with a `Task`).
    - `x0s`: the initial states, (k, d_x).
    - `dt`: the decision step [s] (default 0.01).
    - `duration`: the time simulated [s] (default 10).
    - `sim_integrator`: "rk4" (default) or "euler".
    - `sim_substeps`: integration steps per decision step (default 10).
    - `angle_limit`: the largest angle from upright a held run may reach [rad] (default 1).

    **Returns:** `(held (k,), max_value_ratio (k,))`: held = after `duration`,
    $|\\delta x|_\\infty < 10^{-3}$ and no angle ever beyond `angle_limit` of upright (no fall, no
    full turn); the ratio is max_t V(x_t) / V(x_0)."""
    n = int(round(duration / dt))
    return _simulate_jit(system, jnp.asarray(x0s, dtype=float), dt=float(dt), n=n, sim_integrator=sim_integrator,
                         sim_substeps=int(sim_substeps), angle_limit=float(angle_limit))


def _simulate(system, x0s, *, dt, n, sim_integrator, sim_substeps, angle_limit):
    task = require_task(system, "the LQR catch")
    design = lqr(system, dt, task=task)
    plant = discretize(system, dt=dt, method=sim_integrator, substeps=sim_substeps)
    bound = system.action_bound
    angle_pos = np.array([list(task.kept).index(i) for i in task.angles], dtype=int)

    def one(x0):
        def body(carry, _):
            x, vmax, amax = carry
            a = jnp.clip(-design.K @ task.deviation(x), -bound, bound)
            xn = plant.step(x, a, jnp.zeros(plant.noise_dim), plant.params)
            dn = task.deviation(xn)
            return (xn, jnp.maximum(vmax, dn @ design.S @ dn), jnp.maximum(amax, jnp.max(jnp.abs(dn[angle_pos])))), None

        d0 = task.deviation(x0)
        v0 = d0 @ design.S @ d0
        (xT, vmax, amax), _ = jax.lax.scan(body, (x0, v0, jnp.max(jnp.abs(d0[angle_pos]))), None, length=n)
        held = (jnp.max(jnp.abs(task.deviation(xT))) < 1e-3) & (amax < angle_limit)
        return held, vmax / v0

    return jax.vmap(one)(x0s)


_simulate_jit = jax.jit(_simulate, static_argnames=("dt", "n", "sim_integrator", "sim_substeps", "angle_limit"))


def ray_states(system: ControlSystem, dt: float, n_directions: int, seed: int = 0) -> np.ndarray:
    """`n_directions` deviations uniform in direction on the ellipsoid δxᵀSδx = 1, as full states.

    **Arguments:**

    - `system`: the `ControlSystem` (with a `Task`).
    - `dt`: the decision step of the LQR design [s].
    - `n_directions`: the number of rays.
    - `seed`: the NumPy random seed (default 0).

    **Returns:** the states (n_directions, d_x), the free coordinates at the equilibrium's
    value."""
    task = require_task(system, "the LQR catch")
    S = np.asarray(lqr(system, dt, task=task).S)
    u = np.random.default_rng(seed).normal(size=(n_directions, S.shape[0]))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    d = np.linalg.solve(np.linalg.cholesky(S).T, u.T).T  # dᵀ S d = |u|² = 1
    x = np.tile(np.asarray(task.goal, dtype=float), (n_directions, 1))
    x[:, task.kept] += d
    return x


def estimate_level(system: ControlSystem, dt: float = 0.01, n_directions: int = 64, levels: ArrayLike | None = None,
                   duration: float = 10.0, safety: float = 0.8, seed: int = 0, angle_limit: float = 1.0,
                   **sim: Any) -> tuple[float, dict[str, Any]]:
    """The level c of the catch region V < c (see the module docstring): `safety` × the smallest
    level, over `n_directions` rays, at which the clipped LQR first fails to hold.

    **Arguments:**

    - `system`: the `ControlSystem` (with a `Task`).
    - `dt`: the decision step [s] (default 0.01).
    - `n_directions`: the number of rays (default 64).
    - `levels`: the increasing grid of levels tried on every ray (default: 2^(k/4),
      k = -24..40).
    - `duration`: the time each run is simulated [s] (default 10).
    - `safety`: the factor on the smallest failing level (default 0.8).
    - `seed`: the seed of the rays' directions (default 0).
    - `angle_limit`: the largest angle from upright a held run may reach [rad] (default 1).
    - `**sim`: `sim_integrator`, `sim_substeps` of `simulate_lqr`.

    **Returns:** `(c, info)` with `info` = dict(first_fail (per ray), max_value_ratio among held
    runs)."""
    levels = np.exp2(np.arange(-24, 41) / 4.0) if levels is None else np.asarray(levels, dtype=float)
    x_star = np.asarray(require_task(system, "the LQR catch").goal, dtype=float)
    rays = ray_states(system, dt, n_directions, seed) - x_star
    x0s = x_star + (np.sqrt(levels)[None, :, None] * rays[:, None, :]).reshape(-1, system.state_dim)
    held, ratio = (np.asarray(v).reshape(n_directions, len(levels))
                   for v in simulate_lqr(system, x0s, dt, duration, angle_limit=angle_limit, **sim))
    first_fail = np.array([levels[np.argmin(h)] if not h.all() else np.inf for h in held])
    if np.all(np.isinf(first_fail)):
        raise EmpowermentError("every level held; extend `levels`")
    below = levels[None, :] < first_fail.min()
    return safety * float(first_fail.min()), {"first_fail": first_fail,
                                               "max_value_ratio": float(np.max(ratio[held & below]))}


if __name__ == "__main__":  # recompute the built-ins' calibrated levels (their tasks' `catch`)
    jax.config.update("jax_enable_x64", True)
    from . import systems

    for name in (n for n in systems.names() if getattr(systems.get(n).task, "catch", None) is not None):
        c, info = estimate_level(systems.get(name))
        print(f"{name}: c = {c:.6g} (first failing level over rays: min {np.min(info['first_fail']):.4g}, "
              f"median {np.median(info['first_fail']):.4g}); max V(t)/V(0) among held runs below it "
              f"{info['max_value_ratio']:.3g}", flush=True)
