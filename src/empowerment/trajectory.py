r"""The reward-free whole-trajectory maximizer: the measure summed along a long horizon.

The greedy rule scores one step ahead and the receding-horizon planner (`empowerment.planner`)
2 s ahead; both are local, and hanging is a local maximum of their objectives. This module
maximizes the measure along the **whole** trajectory,

$$\max_{a_0..a_{N-1},\;x_1..x_N}\; J = \sum_{k=1}^{N} w_k\,\mathcal C^{T_e,T_a,\Delta T}(x_k)
\quad\text{subject to}\quad x_{k+1} = \Phi(x_k, a_k),\;\; |a_{k,i}| \le b,\;\; x_0 = \hat x_0,$$

where $\mathcal C^{T_e,T_a,\Delta T}$ is the measure [nats] (any one-state function `score(x)`,
typically `MeasureSpec(...).bind(system)`: empowerment, the kicked CEF or the controlled
Lyapunov measure, with $T_e$ the horizon, $T_a$ the action steps, $\Delta T$ the delay and $P$
the power in the paper's notation), $w_k$ the weights (1 by default: the plain sum),
$a_k$ the action held over segment $k$ of $\tau$ seconds (piecewise constant), and
$\Phi(x, a)$ the state after $\tau$ seconds from $x$ under $a$: `substeps` classical RK4 steps of
$\tau/m$ seconds of the system's $\dot x = f(x) + g(x)a$ (no noise). $\hat x_0$ is the measured
start. $J$ is reported in nats (the units of `score`), summed, not averaged.

**No reward.** The objective is the measure alone, and the constraints are only the dynamics,
the action bound and the start. There is no target state, no distance to upright, no energy
term, no end constraint; the system's `Task` (its goal) is never read.

**Method: direct multiple shooting.** The states at the segment boundaries $x_1..x_N$ are
decision variables beside the actions, tied by the continuity constraints
$c_k = \Phi(x_k, a_k) - x_{k+1} = 0$ ($k = 0..N-1$, $x_0$ fixed). The variables are ordered
$z = (a_0, x_1, a_1, x_2, \dots, a_{N-1}, x_N)$, so the constraint Jacobian is block-banded:
$c_k$ depends on $x_k$ (block $\partial\Phi/\partial x$, for $k \ge 1$), $a_k$
($\partial\Phi/\partial a$) and $x_{k+1}$ ($-I$). The NLP is solved by IPOPT (interior point,
through CasADi, whose wheel bundles it) with

- the objective and its exact gradient from JAX (`jax.value_and_grad`, jit-compiled, the measure
  vmapped over the N states);
- the constraints and their exact sparse Jacobian from JAX (`jax.vmap(jax.jacfwd(Φ))` over the
  N segments, the sparsity given to IPOPT);
- the Hessian of the Lagrangian by IPOPT's limited-memory quasi-Newton (L-BFGS) update.

Both enter CasADi as `casadi.Callback`s that provide their Jacobians. CasADi is imported only
when a problem is solved (`pip install empowerment[plan]`); the rest of the library, and the
pure-JAX pieces of a `Problem` (objective, gradient, constraints, Jacobian), do not need it.

**What it does on the double pendulum** (`bench/bench_trajectory.py`, numbers in
`bench/results/trajectory/NOTES.md`): with the controlled Lyapunov measure (t_e = 1 s,
Δt = 0.1 s, P = 40, Q = 0.1, the angles observed) summed every 0.05 s over 45 s from hanging at
rest, warm-started from the greedy traversal or from a feasible swing-up, the maximizer's answer
swings up and stays within 0.3 rad of upright to the end of the horizon. Hanging at rest is a
stationary point of $J$ (a zero warm start never leaves it), and which measure is summed decides
whether a swing-up is worth it at all (`bench/measure_map.py`). A plan of tens of seconds is not
executable open loop: the swing is chaotic and a 1e-6 defect grows to order 1 within about 20 s,
so a plan must be tracked by re-solving from the measured state (`Problem.solve` with the plan as
warm start).

**Reference (reward-based, not the library's method).** `minimum_effort` solves the same
multiple-shooting problem with the reward-based objective $\min \sum_k |a_k|^2\tau
= \int |a|^2\,dt$ and the end state fixed, $x_N = x^\star$: it shows that a trajectory is
physically possible within the bound (e.g. a held swing-up) and gives a feasible warm start. It
is labelled as such wherever it is used.

**Example:**

    import empowerment as emp
    from empowerment import trajectory
    dp = emp.systems.double_pendulum()
    score = emp.MeasureSpec("controlled-lyapunov", horizon=1.0, dt=0.1, power=40.0,
                            process_noise=0.1, observation=(0, 1)).bind(dp)
    res = trajectory.maximize(dp, score, dp.task.start, segments=900, segment_s=0.05,
                              substeps=5, warm_states=..., warm_actions=..., max_iter=400)
    res.objective, res.states[-1], res.status
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks, _ipopt
from ._checks import EmpowermentError
from .discretize import discretize
from .systems import ControlSystem

__all__ = ["Problem", "TrajectoryResult", "build", "maximize", "minimum_effort", "replay", "rollout"]

#: IPOPT settings the solver always uses (the caller's `ipopt_options` override them).
IPOPT_DEFAULTS = {"hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes"}


class TrajectoryResult(NamedTuple):
    r"""The answer of one solve.

    - `times`: (N+1,) segment boundaries $k\tau$ [s].
    - `states`: (N+1, d_x) $x_0..x_N$, the start included (the NLP's variables: continuity holds
      to `constraint_violation`).
    - `actions`: (N, d_a) $a_0..a_{N-1}$, each held over its segment [action unit].
    - `objective`: $J$, the weighted sum of `score` at $x_1..x_N$ [nats] (for `minimum_effort`,
      $\int|a|^2dt$ [(action unit)² s]).
    - `scores`: (N,) `score(x_k)`, $k = 1..N$ [nats] (for `minimum_effort`: NaN, not computed).
    - `iterations`: IPOPT's iteration count.
    - `status`: IPOPT's return status (e.g. "Solve_Succeeded", "Maximum_Iterations_Exceeded").
    - `success`: IPOPT reports convergence to `tol` (or to its acceptable level).
    - `solve_s`: wall time of the solve [s] (compilation included on a problem's first solve).
    - `constraint_violation`: $\max_k |\Phi(x_k, a_k) - x_{k+1}|_\infty$ at the answer [state
      units], evaluated by JAX, not taken from IPOPT.
    - `history`: (iterations + 1,) $J$ at each IPOPT iterate, the warm start first (iterates
      need not be feasible: continuity holds only at convergence).
    """

    times: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    objective: float
    scores: np.ndarray
    iterations: int
    status: str
    success: bool
    solve_s: float
    constraint_violation: float
    history: np.ndarray


def rollout(system: ControlSystem, x0: ArrayLike, actions: ArrayLike, *, segment_s: float,
            substeps: int = 1) -> np.ndarray:
    r"""The states $x_0..x_N$ reached from `x0` by holding each row of `actions` for
    `segment_s` seconds, integrated by `substeps` RK4 steps per segment (no noise): the
    single-shooting trajectory of an action sequence.

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `x0`: the start (d_x,).
    - `actions`: (N, d_a) [action unit], one row per segment.
    - `segment_s`: τ [s].
    - `substeps`: RK4 steps per segment (step τ/substeps).

    **Returns:** (N+1, d_x) states, `x0` first."""
    step = _segment_map(system, segment_s, substeps)
    x0 = jnp.asarray(x0, dtype=float)
    acts = jnp.asarray(actions, dtype=float).reshape(-1, system.action_dim)

    def body(x, a):
        y = step(x, a)
        return y, y

    _, xs = jax.jit(lambda x, u: jax.lax.scan(body, x, u))(x0, acts)
    return np.concatenate([np.asarray(x0)[None], np.asarray(xs)])


def replay(system: ControlSystem, x0: ArrayLike, actions: ArrayLike, *, segment_s: float,
           dt: float = 1e-3) -> np.ndarray:
    r"""Replay a plan open loop on a fine RK4 of step `dt` (the check that a plan is
    dynamically consistent, independent of the solver's own `substeps`).

    **Arguments:**

    - `system`, `x0`, `actions`, `segment_s`: as in `rollout`.
    - `dt`: the fine step [s] (default 1 ms); `segment_s/dt` must be a whole number.

    **Returns:** (N+1, d_x) states at the segment boundaries."""
    m = _checks.steps_from_seconds("segment_s", segment_s, dt)
    return rollout(system, x0, actions, segment_s=segment_s, substeps=m)


def _segment_map(system: ControlSystem, segment_s: float, substeps: int) -> Callable:
    """Φ(x, a): `substeps` RK4 steps of segment_s/substeps seconds, action held, no noise."""
    if not isinstance(system, ControlSystem):
        raise EmpowermentError(f"the trajectory maximizer needs a ControlSystem (a JAX model), got "
                               f"{type(system).__name__}")
    model = discretize(system, dt=_checks.positive_float("segment_s", segment_s), method="rk4",
                       substeps=_checks.step_count("substeps", substeps, 1))
    noise = jnp.zeros(model.noise_dim)

    def phi(x, a):
        return model.step(x, a, noise.astype(jnp.result_type(x, float)), model.params)

    return phi


class Problem:
    r"""One multiple-shooting NLP, built once and solved from any start (see the module
    docstring); `build` makes it. The compiled JAX functions and the CasADi solver are reused by
    every `solve`, so re-solving from a new measured state (tracking) costs no compilation.

    Attributes: `segments` N, `segment_s` τ [s], `substeps`, `bound` b, `state_dim`,
    `action_dim`, `n` (variables), `m` (constraints), `jacobian_sparsity` (rows, cols) of the
    constraint Jacobian's nonzeros.

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `kind`: "measure" (maximize the weighted sum of `score`) or "effort" (minimize
      $\int|a|^2dt$, the reward-based reference).
    - `score`: the measure [nats] for "measure", else None.
    - `weights`: $w_k$ (N,) for "measure", else None.
    - `segments`, `segment_s`, `substeps`, `bound`: N, τ [s], RK4 steps per segment, b.
    - `end_state`: a fixed $x_N$ (d_x,) or None (the reward-free problem has none).

    The NLP's pieces, as functions of the flat variables z (n,) and the start x0 (d_x,), for
    tests and for other solvers: `objective(z)` (the value IPOPT minimizes, $-J$ or the effort),
    `gradient(z)`, `constraints(z, x0)` (m,), `jacobian_values(z, x0)` (the nonzeros, in the
    order of `jacobian_sparsity`), `pack(states, actions)` and `unpack(z) -> (states (N, d_x),
    actions (N, d_a))`.
    """

    def __init__(self, system: ControlSystem, kind: str, score: Callable | None, weights: np.ndarray | None, *,
                 segments: int, segment_s: float, substeps: int, bound: float, end_state: np.ndarray | None):
        _checks.choice("kind", kind, ("measure", "effort"))
        self.system = system
        self.kind = kind
        self.segments = N = _checks.step_count("segments", segments, 1)
        self.segment_s = float(segment_s)
        self.substeps = int(substeps)
        self.bound = _checks.positive_float("bound", bound)
        self.state_dim = dx = system.state_dim
        self.action_dim = da = system.action_dim
        self.n = N * (dx + da)
        self.m = N * dx
        self.end_state = end_state
        phi = _segment_map(system, segment_s, substeps)
        self._phi = phi
        blk = da + dx
        a_idx = (np.arange(N)[:, None] * blk + np.arange(da)[None, :])             # (N, da)
        x_idx = (np.arange(N)[:, None] * blk + da + np.arange(dx)[None, :])        # x_1..x_N: (N, dx)
        self._a_idx, self._x_idx = a_idx, x_idx

        def unpack(z):
            return z[x_idx], z[a_idx]

        self._unpack = unpack

        if kind == "measure":
            w = jnp.asarray(weights, dtype=float)

            def value(z):
                states, _ = unpack(z)
                s = jax.vmap(score)(states)
                return -jnp.sum(w * s), s
        else:  # minimum effort: the reward-based reference
            tau = self.segment_s

            def value(z):
                _, actions = unpack(z)
                return tau * jnp.sum(actions ** 2), jnp.full((N,), jnp.nan)

        self._value = jax.jit(value)
        self._value_and_grad = jax.jit(jax.value_and_grad(lambda z: value(z)[0]))

        def constraints(z, x0):
            states, actions = unpack(z)
            prev = jnp.concatenate([x0[None], states[:-1]])
            return (jax.vmap(phi)(prev, actions) - states).reshape(-1)

        jac_blocks = jax.vmap(jax.jacfwd(phi, argnums=(0, 1)))

        def jacobian_values(z, x0):
            states, actions = unpack(z)
            prev = jnp.concatenate([x0[None], states[:-1]])
            A, B = jac_blocks(prev, actions)                     # (N, dx, dx), (N, dx, da)
            eye = -jnp.broadcast_to(jnp.eye(dx, dtype=z.dtype), (N, dx, dx))
            return jnp.concatenate([A[1:].reshape(-1), B.reshape(-1), eye.reshape(-1)])

        self._constraints = jax.jit(constraints)
        self._jacobian_values = jax.jit(jacobian_values)
        # The nonzeros, in the order jacobian_values returns them: ∂c_k/∂x_k (k ≥ 1), ∂c_k/∂a_k, -I.
        rows_c = np.arange(N)[:, None] * dx + np.arange(dx)[None, :]              # (N, dx)
        r_A = np.broadcast_to(rows_c[1:, :, None], (N - 1, dx, dx))
        c_A = np.broadcast_to(x_idx[:-1, None, :], (N - 1, dx, dx))
        r_B = np.broadcast_to(rows_c[:, :, None], (N, dx, da))
        c_B = np.broadcast_to(a_idx[:, None, :], (N, dx, da))
        r_I = np.broadcast_to(rows_c[:, :, None], (N, dx, dx))
        c_I = np.broadcast_to(x_idx[:, None, :], (N, dx, dx))
        rows = np.concatenate([r_A.ravel(), r_B.ravel(), r_I.ravel()])
        cols = np.concatenate([c_A.ravel(), c_B.ravel(), c_I.ravel()])
        keep = np.concatenate([np.ones(r_A.size + r_B.size, bool), np.eye(dx, dtype=bool)[None].repeat(N, 0).ravel()])
        self._keep = keep                                          # the -I blocks' zeros are dropped
        self.jacobian_sparsity = (rows[keep], cols[keep])
        self._solver = None
        self._x0 = None
        self._callback = None

    # ------------------------------------------------------------------ the NLP's pieces

    def pack(self, states: ArrayLike, actions: ArrayLike) -> np.ndarray:
        """The flat variables z (n,) of `states` $x_1..x_N$ (N, d_x) and `actions` (N, d_a)."""
        z = np.empty(self.n)
        z[self._x_idx] = np.asarray(states, float).reshape(self.segments, self.state_dim)
        z[self._a_idx] = np.asarray(actions, float).reshape(self.segments, self.action_dim)
        return z

    def unpack(self, z: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """`(states (N, d_x), actions (N, d_a))` of the flat variables z."""
        z = np.asarray(z, float)
        return z[self._x_idx], z[self._a_idx]

    def objective(self, z: ArrayLike) -> float:
        """The value IPOPT minimizes at z: $-J$ [nats] (or $\\int|a|^2dt$ for `minimum_effort`)."""
        return float(self._value(jnp.asarray(z, float))[0])

    def gradient(self, z: ArrayLike) -> np.ndarray:
        """The exact gradient (n,) of `objective` at z."""
        return np.asarray(self._value_and_grad(jnp.asarray(z, float))[1])

    def constraints(self, z: ArrayLike, x0: ArrayLike) -> np.ndarray:
        """The continuity defects $c_k = \\Phi(x_k, a_k) - x_{k+1}$, stacked (m,)."""
        return np.asarray(self._constraints(jnp.asarray(z, float), jnp.asarray(x0, float)))

    def jacobian_values(self, z: ArrayLike, x0: ArrayLike) -> np.ndarray:
        """The nonzeros of $\\partial c/\\partial z$ in the order of `jacobian_sparsity`."""
        return np.asarray(self._jacobian_values(jnp.asarray(z, float), jnp.asarray(x0, float)))[self._keep]

    def jacobian(self, z: ArrayLike, x0: ArrayLike) -> np.ndarray:
        """$\\partial c/\\partial z$ as a dense (m, n) array (for tests; IPOPT gets the sparse one)."""
        J = np.zeros((self.m, self.n))
        r, c = self.jacobian_sparsity
        J[r, c] = self.jacobian_values(z, x0)
        return J

    # ------------------------------------------------------------------ IPOPT through CasADi

    def _build_solver(self, ipopt_options: dict):
        cache = {}

        def gradient(z):  # IPOPT asks for the gradient at the point whose value it just had
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = np.asarray(self._value_and_grad(jnp.asarray(z))[1])
            return cache[key]

        def on_iteration(f, z):
            iteration = len(self._history)
            self._history.append(f)
            if self._callback is None:
                return False
            states, actions = self.unpack(z)
            return bool(self._callback(iteration, self._report(f), states, actions))

        self._history = []
        self._solver = _ipopt.Solver(self.n, self.m, self.jacobian_sparsity, self.objective, gradient,
                                     lambda z: self.constraints(z, self._x0),
                                     lambda z: self.jacobian_values(z, self._x0),
                                     {**IPOPT_DEFAULTS, **ipopt_options}, on_iteration)

    def nlp_functions(self, x0: ArrayLike) -> dict:
        """The NLP as IPOPT sees it, as CasADi functions of z (n,) with the start `x0`: "f" (the
        value minimized), "grad_f" (1, n), "g" (m,) and "jac_g" (m, n), sparse; for tests and
        debugging (the callbacks are the solver's own)."""
        ca = _ipopt.casadi()
        if self._solver is None:
            self._build_solver({})
            self._options_key = None
        self._x0 = jnp.asarray(np.asarray(x0, float).reshape(-1))
        f_cb, g_cb = self._solver.functions
        z = ca.MX.sym("z", self.n)
        f, g = f_cb(z), g_cb(z)
        return {"f": ca.Function("f", [z], [f]), "grad_f": ca.Function("grad_f", [z], [ca.jacobian(f, z)]),
                "g": ca.Function("g", [z], [g]), "jac_g": ca.Function("jac_g", [z], [ca.jacobian(g, z)])}

    def _report(self, f: float) -> float:
        return -f if self.kind == "measure" else f

    def solve(self, x0: ArrayLike, *, warm_states: ArrayLike | None = None, warm_actions: ArrayLike | None = None,
              max_iter: int = 500, tol: float = 1e-8, max_wall_s: float | None = None,
              ipopt_options: dict | None = None, callback: Callable | None = None) -> TrajectoryResult:
        r"""Solve from the start `x0`.

        **Arguments:**

        - `x0`: the measured start $\hat x_0$ (d_x,).
        - `warm_states`: the initial guess of $x_1..x_N$, (N, d_x) or (N+1, d_x) (the first row,
          $x_0$, then dropped); None: the `rollout` of `warm_actions` from `x0` (a consistent
          single-shooting guess).
        - `warm_actions`: the initial guess of the actions (N, d_a), clipped to the bound; None:
          zeros.
        - `max_iter`: IPOPT's iteration limit.
        - `tol`: IPOPT's convergence tolerance (`tol`; its `constr_viol_tol` is min(tol·100,
          1e-4) unless given in `ipopt_options`).
        - `max_wall_s`: IPOPT's wall-time limit [s] (None: none).
        - `ipopt_options`: further IPOPT options by name (they override `IPOPT_DEFAULTS`; a
          change of options rebuilds the solver). Re-solving from an answer (polishing, or
          tracking from a measured state): `{"mu_init": 1e-4}` keeps IPOPT's barrier from
          pushing the warm start back into the interior. IPOPT's own barrier strategy
          (monotone) did better on the double pendulum than `mu_strategy="adaptive"`.
        - `callback`: `callback(iteration, J, states (N, d_x), actions (N, d_a))` after each
          IPOPT iteration (J in nats, or the effort); a true return value stops the solve.

        **Returns:** a `TrajectoryResult`."""
        _ipopt.casadi()  # before any work: a missing extra is named at once
        N, dx, da = self.segments, self.state_dim, self.action_dim
        x0 = np.asarray(x0, float).reshape(-1)
        if x0.shape != (dx,) or not np.all(np.isfinite(x0)):
            raise EmpowermentError(f"x0 must be {dx} finite numbers, got {x0!r}")
        if warm_actions is None:
            actions = np.zeros((N, da))
        else:
            actions = np.asarray(warm_actions, float)
            if actions.size != N * da:
                raise EmpowermentError(f"warm_actions must have shape ({N}, {da}), got {actions.shape}")
            actions = np.clip(actions.reshape(N, da), -self.bound, self.bound)
        if warm_states is None:
            states = rollout(self.system, x0, actions, segment_s=self.segment_s, substeps=self.substeps)[1:]
        else:
            states = np.asarray(warm_states, float)
            if states.ndim != 2 or states.shape[1] != dx or states.shape[0] not in (N, N + 1):
                raise EmpowermentError(f"warm_states must have shape ({N}, {dx}) or ({N + 1}, {dx}), got "
                                       f"{states.shape}")
            states = states[-N:]
        options = {"max_iter": _checks.step_count("max_iter", max_iter, 0),
                   "tol": _checks.positive_float("tol", tol),
                   "constr_viol_tol": min(100 * tol, 1e-4)}
        if max_wall_s is not None:
            options["max_wall_time"] = _checks.positive_float("max_wall_s", max_wall_s)
        options.update(ipopt_options or {})
        key = tuple(sorted((k, repr(v)) for k, v in options.items()))
        if self._solver is None or key != getattr(self, "_options_key", None):
            self._build_solver(options)
            self._options_key = key
        self._callback = callback
        self._x0 = jnp.asarray(x0)
        self._history.clear()
        lbx = np.full(self.n, -np.inf)
        ubx = np.full(self.n, np.inf)
        lbx[self._a_idx], ubx[self._a_idx] = -self.bound, self.bound
        if self.end_state is not None:
            lbx[self._x_idx[-1]] = ubx[self._x_idx[-1]] = self.end_state
        z0 = self.pack(states, actions)
        start = time.perf_counter()
        z, stats = self._solver.solve(z0, lbx, ubx)
        solve_s = time.perf_counter() - start
        st, ac = self.unpack(z)
        value, scores = self._value(jnp.asarray(z))
        violation = float(np.max(np.abs(self.constraints(z, x0))))
        status = str(stats.get("return_status", "unknown"))
        return TrajectoryResult(
            times=np.arange(N + 1) * self.segment_s, states=np.concatenate([x0[None], st]), actions=ac,
            objective=self._report(float(value)), scores=np.asarray(scores), iterations=int(stats.get("iter_count", -1)),
            status=status, success=bool(stats.get("success", False)), solve_s=solve_s,
            constraint_violation=violation,
            history=np.array([self._report(f) for f in self._history]))


def build(system: ControlSystem, score: Callable[[jax.Array], jax.Array], *, segments: int, segment_s: float,
          substeps: int = 1, bound: float | None = None, weights: ArrayLike | None = None) -> Problem:
    r"""The reward-free multiple-shooting problem $\max J = \sum_k w_k\,\mathcal C(x_k)$ (module
    docstring), built once for many solves (the JAX functions compile on the first solve).

    **Arguments:**

    - `system`: the `ControlSystem` (JAX model) the plan is made on.
    - `score`: the measure $x \mapsto \mathcal C(x)$ [nats], a pure-JAX function of one state
      (e.g. `MeasureSpec(...).bind(system)`); it must be differentiable.
    - `segments`: N, the number of segments (the horizon is Nτ).
    - `segment_s`: τ [s], how long each action is held; the measure is summed every τ.
    - `substeps`: RK4 steps per segment (default 1; step τ/substeps).
    - `bound`: b, $|a_i| \le b$ [action unit] (default: the system's `action_bound`).
    - `weights`: $w_k$, (N,) (default: ones, the plain sum).

    **Returns:** a `Problem`; `Problem.solve(x0, ...)` gives a `TrajectoryResult`."""
    if not callable(score):
        raise EmpowermentError(f"score must be a function of one state (e.g. MeasureSpec(...).bind(system)), got "
                               f"{type(score).__name__}")
    bound = _bound(system, bound)
    N = _checks.step_count("segments", segments, 1)
    w = np.ones(N) if weights is None else np.asarray(weights, float)
    if w.shape != (N,) or not np.all(np.isfinite(w)):
        raise EmpowermentError(f"weights must be {N} finite numbers (one per segment end), got shape {w.shape}")
    return Problem(system, "measure", score, w, segments=N, segment_s=segment_s, substeps=substeps, bound=bound,
                   end_state=None)


def maximize(system: ControlSystem, score: Callable[[jax.Array], jax.Array], x0: ArrayLike, *, segments: int,
             segment_s: float, substeps: int = 1, bound: float | None = None, weights: ArrayLike | None = None,
             warm_states: ArrayLike | None = None, warm_actions: ArrayLike | None = None, max_iter: int = 500,
             tol: float = 1e-8, max_wall_s: float | None = None, ipopt_options: dict | None = None,
             callback: Callable | None = None) -> TrajectoryResult:
    r"""Maximize the measure summed along the whole trajectory from `x0`, reward-free:
    `build(system, score, ...).solve(x0, ...)` (module docstring for the maths). The objective is
    the measure alone (no target, no distance to upright, no energy term); the constraints are
    the dynamics, $|a| \le b$ and the start.

    **Arguments:**

    - `system`: the `ControlSystem` (JAX model) the plan is made on.
    - `score`: the measure $x \mapsto \mathcal C(x)$ [nats], pure JAX and differentiable (e.g.
      `MeasureSpec(...).bind(system)`).
    - `x0`: the measured start $\hat x_0$ (d_x,).
    - `segments`: N; the horizon is Nτ.
    - `segment_s`: τ [s]: each action is held this long and the measure is summed every τ.
    - `substeps`: RK4 steps per segment (default 1).
    - `bound`: b, $|a_i| \le b$ [action unit] (default: the system's `action_bound`).
    - `weights`: $w_k$ (N,) (default ones: the plain sum).
    - `warm_states`, `warm_actions`: the initial guess (see `Problem.solve`; default: zero
      actions and their rollout, which from an equilibrium is a stationary point).
    - `max_iter`: IPOPT's iteration limit (default 500).
    - `tol`: IPOPT's tolerance (default 1e-8).
    - `max_wall_s`: IPOPT's wall-time limit [s] (default none).
    - `ipopt_options`: further IPOPT options by name.
    - `callback`: `callback(iteration, J, states, actions)` after each IPOPT iteration; a true
      return stops the solve.

    **Returns:** a `TrajectoryResult` (`objective` $J$ in nats, `states` $x_0..x_N$, `actions`,
    IPOPT's `iterations` and `status`, `solve_s` with compilation, `constraint_violation`).

    **Example:**

        from empowerment import trajectory
        lin = emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((1, 1)), params=None,
                                state_dim=1, action_dim=1, action_bound=1.0)
        res = trajectory.maximize(lin, lambda x: -jnp.sum((x - 0.5) ** 2), jnp.zeros(1), segments=10,
                                  segment_s=0.1, max_iter=100)
        res.actions[:, 0], res.objective     # full push at first, then holds x near 0.5
    """
    problem = build(system, score, segments=segments, segment_s=segment_s, substeps=substeps, bound=bound,
                    weights=weights)
    return problem.solve(x0, warm_states=warm_states, warm_actions=warm_actions, max_iter=max_iter, tol=tol,
                         max_wall_s=max_wall_s, ipopt_options=ipopt_options, callback=callback)


def minimum_effort(system: ControlSystem, x0: ArrayLike, end_state: ArrayLike, *, segments: int, segment_s: float,
                   substeps: int = 1, bound: float | None = None, warm_states: ArrayLike | None = None,
                   warm_actions: ArrayLike | None = None, max_iter: int = 3000, tol: float = 1e-8,
                   max_wall_s: float | None = None, ipopt_options: dict | None = None,
                   callback: Callable | None = None) -> TrajectoryResult:
    r"""**Reward-based reference, not the library's method:** the least-effort trajectory from
    `x0` to `end_state` in Nτ seconds,

    $$\min \sum_{k=0}^{N-1} |a_k|^2\tau = \int_0^{N\tau} |a|^2\,dt \quad\text{s.t.}\quad
    x_{k+1} = \Phi(x_k, a_k),\; |a_{k,i}| \le b,\; x_N = x^\star,$$

    by the same multiple shooting and IPOPT as `maximize`. It shows whether a manoeuvre (a held
    swing-up: upright at rest at the end) is possible within the bound, and gives a feasible
    trajectory to compare the reward-free one with; the smallest feasible Nτ bounds the minimum
    manoeuvre time from above.

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `x0`: the start (d_x,).
    - `end_state`: $x^\star$ (d_x,), fixed at $t = N\tau$ (angles as windings: θ = 2π is one
      turn, a different variable value from upright's 0).
    - `segments`, `segment_s`, `substeps`, `bound`: N, τ [s], RK4 steps per segment, b, as in
      `maximize`.
    - `warm_states`, `warm_actions`: the initial guess, as in `Problem.solve`.
    - `max_iter`: IPOPT's iteration limit (default 3000).
    - `tol`: IPOPT's tolerance (default 1e-8).
    - `max_wall_s`: IPOPT's wall-time limit [s].
    - `ipopt_options`: further IPOPT options by name.
    - `callback`: as in `maximize` (J is then the effort).

    **Returns:** a `TrajectoryResult` whose `objective` is $\int|a|^2dt$ [(action unit)² s] and
    whose `scores` are NaN."""
    bound = _bound(system, bound)
    end = np.asarray(end_state, float).reshape(-1)
    if end.shape != (system.state_dim,) or not np.all(np.isfinite(end)):
        raise EmpowermentError(f"end_state must be {system.state_dim} finite numbers, got {end_state!r}")
    problem = Problem(system, "effort", None, None, segments=segments, segment_s=segment_s, substeps=substeps,
                      bound=bound, end_state=end)
    return problem.solve(x0, warm_states=warm_states, warm_actions=warm_actions, max_iter=max_iter, tol=tol,
                         max_wall_s=max_wall_s, ipopt_options=ipopt_options, callback=callback)


def _bound(system: Any, bound: float | None) -> float:
    if bound is None:
        bound = getattr(system, "action_bound", None)
        if bound is None:
            raise EmpowermentError("bound: the system has no action_bound; give bound (|a| <= bound) explicitly")
    b = np.asarray(bound, float)
    if b.ndim != 0:
        if np.ptp(b) != 0:
            raise EmpowermentError(f"bound must be one number (the same for every action component), got {bound!r}")
        b = b.ravel()[0]
    return _checks.positive_float("bound", float(b))
