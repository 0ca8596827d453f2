r"""The reward-free receding-horizon planner: maximize the measure along a plan of actions.

At each decision the planner chooses a plan $u = (u_0, \dots, u_{K-1})$ of $K$
piecewise-constant action segments of $\tau$ seconds each (a horizon of $K\tau$), inside the
action box $|u_{k,i}| \le b$, that maximizes

$$J(x, u) = \sum_{k=1}^{K} w_k\,\mathcal C\big(x_k(x, u)\big), \qquad
w_k = 1 \text{ ("sum") or } w_k = [k = K] \text{ ("end")},$$

where $x_k$ is the state reached from $x$ after $k$ segments (RK4 steps of `lookahead_dt`
seconds on the JAX model) and $\mathcal C$ the controller's measure. The first segment's
action is applied for one decision step ($\tau$ seconds: the planner decides once per
segment), and the next plan starts from this one shifted by one segment.

**No reward.** The objective is the measure alone: no distance to upright, no energy term, no
knowledge of the goal. The task's goal is used only to report an episode.

**Solver.** Projected modified Newton on the box (Bertsekas' two-metric projection), compiled:

- the gradient is exact, $\nabla_u J = \sum_k w_k S_k^\top \nabla\mathcal C(x_k)$ with the
  rollout sensitivities $S_k = \partial x_k/\partial u$ (forward mode);
- the curvature is the measure's, $H = \sum_k w_k S_k^\top \nabla^2\mathcal C(x_k)\,S_k$, with
  $\nabla^2\mathcal C$ by central differences of the exact gradient (the
  rollout's own curvature is left out: it vanishes at an equilibrium, where the dynamics are
  linear to first order, and the line search keeps every step an ascent elsewhere);
- components at (or within a small margin of) the bound whose gradient points outward are
  held; on the others the Newton step uses $H$ with its eigenvalues replaced by
  $-\max(|\lambda|, \epsilon)$ (an ascent direction even where $J$ is not concave);
- the next plan is the best of fixed fractions of the projected Newton step and of the
  projected Cauchy step along the gradient, all tried at once (0 included, so no iteration
  lowers $J$).

The first decision starts from the constant plans $-b$, $0$ and $+b$ and keeps the best; later
decisions refine the shifted previous plan only (the warm start). Sampling methods are not
offered: near upright the objective is flat to the fifth digit and sampling cannot resolve it.
"""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from .discretize import discretize
from .systems import ControlSystem, DiscreteSystem

__all__ = ["Planner", "gradient_and_curvature", "held_at_bound", "make_planner", "segment_ends"]

#: Fractions of the projected Newton step tried in parallel at each iteration.
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.1, 0.03, 0.0)
#: Fractions of the projected Cauchy (gradient) step tried beside them: they make progress where
#: the clipped Newton step does not (a bound about to be hit).
GRADIENT_FRACTIONS = (1.0, 0.5, 0.25, 0.1)
#: Components within this fraction of the bound (or of the gradient step) are held if pushed out.
ACTIVE_MARGIN = 1e-2
#: The central-difference step of the measure's curvature (states of order 1: truncation ~1e-8,
#: rounding ~1e-12 relative).
CURVATURE_STEP = 1e-4
#: Eigenvalues of the curvature are kept at least this fraction of the largest in magnitude.
EIGEN_FLOOR = 1e-6


class Planner(NamedTuple):
    """The planner of one system and controller, as pure functions (see the module docstring).

    - `initial(x)`: the first plan (K, d_a), the best of the solves from the constant plans
      $-b$, $0$ and $+b$.
    - `decide(x, plan) -> (action, objective, next_plan)`: refines `plan` at `x`, returns its
      first action (d_a,), the objective $J$ [nats, summed over the segment ends] and the plan
      shifted by one segment for the next decision.
    - `objective(x, plan)`: $J(x, u)$.
    - `solve(x, plan, iterations)`: `iterations` projected Newton steps from `plan`.
    - `derivatives(x, plan) -> (g, H)`: the gradient (n,) of $J$ in the plan's n = K d_a
      components and the Hessian (n + d_x, n + d_x) of $J$ in (plan, state): the rollout's
      second derivatives by forward mode, the measure's curvature by central differences of its
      exact gradient (for the stability analysis).
    - `segments`, `segment_s`: K and τ [s].
    - `polish(x, more) -> (u, g, H)`: `initial(x)` refined by `more` iterations, with
      `derivatives(x, u)` at the result: one loop whose body is the three starts' Newton step
      (after `start_iterations` all three continue from the best), so the compiled program holds
      one copy of the step and of the measure's derivatives, not one per stage.
    """

    initial: object
    decide: object
    objective: object
    solve: object
    derivatives: object
    segments: int
    segment_s: float
    polish: object = None


def held_at_bound(u: ArrayLike, g: ArrayLike, bound: ArrayLike, margin: ArrayLike = 0.0) -> jax.Array:
    r"""Which components of a box-constrained maximizer are held: within `margin` of the bound
    $\pm b$ with the gradient `g` pointing out of the box.

    **Arguments:**

    - `u`: the point (n,) [action unit].
    - `g`: the objective's gradient there (n,).
    - `bound`: $b$ [action unit].
    - `margin`: the ε of an ε-active set [action unit] (0, the default: exactly at the bound).

    **Returns:** a boolean array (n,), True where the component is held."""
    return ((u >= bound - margin) & (g > 0)) | ((u <= -bound + margin) & (g < 0))


def segment_ends(rollout: DiscreteSystem, x: jax.Array, plan: jax.Array, steps_per_segment: int) -> jax.Array:
    r"""The states $x_1..x_K$ reached from `x` by holding each row of `plan` for
    `steps_per_segment` steps of the discrete `rollout` (no noise).

    **Arguments:**

    - `rollout`: the `DiscreteSystem` stepped.
    - `x`: the state (d_x,) the plan starts from.
    - `plan`: (K, d_a) actions [action unit], one row per segment.
    - `steps_per_segment`: steps of `rollout.dt` seconds per segment.

    **Returns:** the states at the segment ends, (K, d_x)."""
    noise = jnp.zeros(rollout.noise_dim, dtype=jnp.result_type(x, float))

    def segment(y, a):
        y = jax.lax.scan(lambda z, _: (rollout.step(z, a, noise, rollout.params), None), y, None,
                         length=steps_per_segment)[0]
        return y, y

    return jax.lax.scan(segment, x, plan)[1]


def gradient_and_curvature(score: Callable[[jax.Array], jax.Array],
                           step: float = CURVATURE_STEP) -> Callable[[jax.Array], tuple[jax.Array, jax.Array]]:
    r"""$x \mapsto (\nabla s(x), \widehat{\nabla^2 s}(x))$: the exact gradient (forward mode) and
    the Hessian by central differences of it, $(\nabla s(x + h e_j) - \nabla s(x - h e_j))/2h$,
    symmetrized. The curvature is only the Newton metric (the optimum is where the exact
    gradient vanishes), and differencing compiles in a fraction of the time of second-order
    autodiff through the measure's eigenvalues (7 s against 30 s for the double pendulum).

    **Arguments:**

    - `score`: a scalar function of a state (d_x,).
    - `step`: $h$, the difference step [state units] (default `CURVATURE_STEP`).

    **Returns:** the function `x -> (gradient (d_x,), Hessian (d_x, d_x))`, pure JAX."""
    grad = jax.jacfwd(score)

    def both(x):
        E = step * jnp.eye(x.shape[0], dtype=x.dtype)
        G = jax.vmap(grad)(jnp.concatenate([x[None] + E, x[None] - E, x[None]]))
        n = x.shape[0]
        H = (G[:n] - G[n:2 * n]) / (2 * step)
        return G[-1], 0.5 * (H + H.T)

    return both


def projected_trials(u: jax.Array, g: jax.Array, H: jax.Array, bound: float) -> jax.Array:
    r"""The trial points of one projected Newton iteration from the plan `u` (n,), with the
    objective's gradient `g` (n,) and curvature `H` (n, n) there, inside the box $\pm b$:

    - the Cauchy step along the gradient (exact on the local quadratic model when H < 0);
    - an ε-active set (Bertsekas): near a bound, with the gradient pointing out, a component is
      held;
    - on the free components the Newton step with $H$'s eigenvalues replaced by
      $-\max(|\lambda|, \epsilon)$ (an ascent direction even where the objective is not concave);
    - `STEP_FRACTIONS` of the Newton step and `GRADIENT_FRACTIONS` of the Cauchy step, clipped
      to the box.

    **Returns:** the trials, (len(STEP_FRACTIONS) + len(GRADIENT_FRACTIONS), n) [action unit]."""
    curvature = g @ H @ g
    cauchy = jnp.where(curvature < 0, (g @ g) / jnp.where(curvature < 0, -curvature, 1.0),
                       bound / (jnp.max(jnp.abs(g)) + 1e-300))
    eps = jnp.minimum(ACTIVE_MARGIN * bound, jnp.max(jnp.abs(u - jnp.clip(u + cauchy * g, -bound, bound))))
    free = ~held_at_bound(u, g, bound, eps)
    M = jnp.where(free[:, None] & free[None, :], H, 0.0)
    lam, V = jnp.linalg.eigh(0.5 * (M + M.T))
    floor = EIGEN_FLOOR * jnp.max(jnp.abs(lam)) + 1e-300
    lam = -jnp.maximum(jnp.abs(lam), floor)
    g_free = jnp.where(free, g, 0.0)
    newton = jnp.where(free, -(V @ ((V.T @ g_free) / lam)), 0.0)
    steps = jnp.concatenate([jnp.asarray(STEP_FRACTIONS)[:, None] * newton[None, :],
                             jnp.asarray(GRADIENT_FRACTIONS)[:, None] * (cauchy * g)[None, :]])
    return jnp.clip(u[None, :] + steps, -bound, bound)


def make_planner(system: ControlSystem, score: Callable[[jax.Array], jax.Array], *, bound: float, segments: int,
                 segment_steps: int, rollout_dt: float, objective: str = "sum", iterations: int = 4,
                 start_iterations: int = 20) -> Planner:
    r"""The planner on the JAX model `system` (a `ControlSystem`), maximizing `score` along
    its plans (`rules.Plan.planner` builds it from a rule's settings).

    **Arguments:**

    - `system`: the model the plans are rolled out on.
    - `score`: the state function maximized [nats] (the controller's measure bound to
      `system`; any smooth $x \mapsto$ scalar for tests).
    - `bound`: $b$, the action box $|u_{k,i}| \le b$ [action unit].
    - `segments`: K, the plan's segments.
    - `segment_steps`: rollout steps per segment; τ = `segment_steps` × `rollout_dt` [s].
    - `rollout_dt`: the rollout's RK4 step [s].
    - `objective`: "sum" ($w_k = 1$) or "end" ($w_k = [k = K]$).
    - `iterations`: projected Newton iterations per decision (from the shifted plan).
    - `start_iterations`: iterations of each of the first decision's starts (−b, 0, +b).

    **Returns:** a `Planner`."""
    rollout = discretize(system, dt=rollout_dt, method="rk4")
    K, d_a, d_x, m = segments, system.action_dim, system.state_dim, segment_steps
    n, tau = K * d_a, m * rollout_dt
    weights = jnp.ones(K) if objective == "sum" else jnp.zeros(K).at[-1].set(1.0)
    score_derivatives = jax.vmap(gradient_and_curvature(score))

    def ends(x, u):
        return segment_ends(rollout, x, u, m)

    def ends_z(z):  # of z = (plan (n,), state (d_x,))
        return ends(z[n:], z[:n].reshape(K, d_a))

    def objective(x, u):
        return jnp.sum(weights * jax.vmap(score)(ends(x, u)))

    contract = functools.partial(_contract, weights)

    def newton_from(x, u, g, H):  # the best trial of one projected Newton iteration, and its objective
        trials = projected_trials(u.reshape(n), g, H, bound).reshape(-1, K, d_a)
        values = jax.vmap(lambda v: objective(x, v))(trials)
        values = jnp.where(jnp.isfinite(values), values, -jnp.inf)
        best = jnp.argmax(values)
        return trials[best], values[best]

    def newton_step(x, u):
        S, X = jax.jacfwd(lambda v: (ends(x, v),) * 2, has_aux=True)(u)  # one rollout for both
        return newton_from(x, u, *contract(S.reshape(K, d_x, n), *score_derivatives(X)))

    def solve(x, u, iterations: int):
        u = jnp.clip(jnp.asarray(u, dtype=jnp.result_type(x, float)), -bound, bound)
        # A loop, not unrolled: one copy of the Newton step in the program. Each iteration returns
        # its plan's objective: the first value is a placeholder (no copy of the measure) then.
        first = objective(x, u) if iterations == 0 else jnp.zeros((), u.dtype)
        return jax.lax.fori_loop(0, iterations, lambda i, uv: newton_step(x, uv[0]), (u, first))

    def starts(x):
        return jnp.stack([jnp.full((K, d_a), c, dtype=jnp.result_type(x, float)) for c in (-bound, 0.0, bound)])

    def initial(x):
        plans, values = jax.vmap(lambda u: solve(x, u, start_iterations))(starts(x))
        return plans[jnp.argmax(values)]

    def decide(x, u):
        u, value = solve(x, u, iterations)
        shifted = jnp.concatenate([u[1:], u[-1:]], axis=0)
        return u[0], value, shifted

    finish = functools.partial(_finish, weights, ends_z, n)
    def sensitivities(x, u):  # S (K, d_x, n + d_x) = dx_k/dz and the ends x_k
        return jax.jacfwd(lambda z: (ends_z(z),) * 2, has_aux=True)(jnp.concatenate([u.reshape(n), x]))

    def derivatives(x, u):
        S, X = sensitivities(x, u)
        return finish(x, u, S, *score_derivatives(X))

    def polish(x, more: int):
        return _polish(x, more, starts(x), start_iterations, n, sensitivities, score_derivatives, contract,
                       newton_from, finish)

    return Planner(initial, decide, objective, solve, derivatives, K, tau, polish)


def _polish(x, more, U0, start_iterations, n, sensitivities, score_derivatives, contract, newton_from, finish):
    """`Planner.polish`, from `make_planner`'s pieces: the starts `U0` (3, K, d_a) iterated
    together, the best of them continued after `start_iterations`, one iteration more than the
    plan needs (its derivatives are those of the last plan), then `finish` at the plan."""
    def one(u):  # the derivatives at u (in plan and state) and u's Newton iterate
        S, X = sensitivities(x, u)
        g_c, H_c = score_derivatives(X)
        return newton_from(x, u, *contract(S[..., :n], g_c, H_c)), (S, g_c, H_c)

    def body(i, carry):
        (U, V), D = jax.vmap(one)(carry[0])
        U = jnp.where(i == start_iterations - 1, jnp.broadcast_to(U[jnp.argmax(V)], U.shape), U)
        return U, carry[0], D

    c, d = U0.shape[0], x.shape[0]  # the derivatives' shapes, zeros (tracing `one` for them costs as much as the loop)
    D0 = (jnp.zeros((c, U0.shape[1], d, n + d), U0.dtype), jnp.zeros((c, U0.shape[1], d), U0.dtype),
          jnp.zeros((c, U0.shape[1], d, d), U0.dtype))
    _, U, (S, g_c, H_c) = jax.lax.fori_loop(0, start_iterations + more + 1, body, (U0, U0, D0))
    return (U[0], *finish(x, U[0], S[0], g_c[0], H_c[0]))


def _contract(weights, S, g_c, H_c):
    """The chain rule through the rollout: the objective's gradient and Gauss-Newton curvature
    from the sensitivities S (K, d_x, n) and the measure's gradients and curvatures at the ends."""
    return jnp.einsum("k,kin,ki->n", weights, S, g_c), jnp.einsum("k,kin,kij,kjm->nm", weights, S, H_c, S)


def _finish(weights, ends_z, n, x, u, S, g_c, H_c):
    """`Planner.derivatives` from the sensitivities S (K, d_x, n + d_x) in z = (plan, state) and
    the measure's gradients and curvatures at the ends; the rollout's second derivatives by
    forward over forward (reverse mode through the fast `sincos` recursed without end while
    tracing, in `_fastmath`'s custom_vmap, and the rollout is a small part of the program)."""
    z = jnp.concatenate([u.reshape(n), x])
    g, H = _contract(weights, S, g_c, H_c)
    D2 = jax.jacfwd(jax.jacfwd(ends_z))(z)
    H = H + jnp.einsum("k,ki,kinm->nm", weights, g_c, D2)
    return g[:n], 0.5 * (H + H.T)
