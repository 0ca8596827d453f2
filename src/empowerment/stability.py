r"""Can a measure-driven controller hold an equilibrium? Its closed loop, linearized.

Near an equilibrium $x^\star$ where the decision rule is smooth, the controller is a feedback
$a(x)$ with $a(x^\star) = a^\star$, and one decision step of the closed loop is
$x \mapsto \Phi(x, a(x))$, with $\Phi$ the true plant's step over the decision step. Its
Jacobian

$$J_{\mathrm{cl}} = \frac{\partial\Phi}{\partial x} + \frac{\partial\Phi}{\partial a}\,K,
\qquad K = \frac{\partial a}{\partial x}\Big|_{x^\star},$$

decides it: the spectral radius $\rho(J_{\mathrm{cl}}) < 1$ and the controller holds $x^\star$
from small offsets; $\rho > 1$ and it cannot hold it from any offset, however small (the offset
grows by $\rho$ per decision step, an e-folding time of $\Delta t_{\mathrm{dec}}/\ln\rho$). The
open loop ($a \equiv a^\star$) is $\partial\Phi/\partial x$ alone.

How $K$ is found, by rule (all by automatic differentiation, in float64):

- "parabola" (the paper's rule): differentiate the rule itself, through the lookahead rollout,
  the measure and the parabola's vertex (where the three scores are not concave the rule takes
  the best of them, a piecewise-constant choice: the gain is then 0 and $\rho$ the open loop's);
- "gradient": the rule ascends the score to its local maximum $a(x)$, so
  $K = -S_{aa}^{-1}S_{ax}$ (implicit function theorem on $\partial_a S = 0$), at the maximum
  found from the rule's own answer by Newton steps;
- "plan": likewise at the converged optimal plan, $\partial u^\star/\partial x =
  -H_{uu}^{-1}H_{ux}$ over the plan components not held at the bound, and $K$ its first
  segment's rows; the Hessian of the planner's objective is `Planner.derivatives`' (the
  rollout's second derivatives by forward mode, the measure's curvature by central
  differences of its exact gradient, about 1e-8 relative: second-order autodiff through the
  measure took over 5 minutes to compile for the cart-pole);
- "grid" is piecewise constant ($K = 0$ almost everywhere): refused.

Coordinates the task marks free at the goal (the cart position) are left out of the
eigenvalues: nothing depends on them, so they add an eigenvalue 1 that says nothing about
holding the pole. A coordinate that nothing depends on and that the feedback ignores (the
cart's velocity under a measure that observes only the pole) keeps an eigenvalue exactly 1:
such *marginal* modes (within `MARGINAL` of 1) are counted, and `holds` asks whether the others
decay, $\rho_{\mathrm{coupled}} < 1$.
"""

from __future__ import annotations

import functools
import itertools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError
from .controller import Controller, default_controller
from .discretize import discretize
from .planner import held_at_bound
from .rules import Gradient, Grid, Parabola, Plan, Rule, Trajectory
from .systems import ControlSystem, require_task

__all__ = ["Stability", "closed_loop_stability", "feedback", "plant_step", "stability_sweep"]

#: Eigenvalues this close to 1 are marginal, decoupled modes (see the module docstring).
MARGINAL = 1e-9
#: Newton steps that polish the "gradient" rule's answer into the score's local maximum.
MAXIMIZER_STEPS = 20
#: Extra projected Newton iterations that converge the plan before it is differentiated.
PLAN_POLISH_ITERATIONS = 40
#: The seed of a noisy lookahead's key: with common random numbers the rule is a fixed function of x.
NOISE_SEED = 0


class Stability(NamedTuple):
    r"""The linearized closed loop at an equilibrium (see the module docstring).

    - `spectral_radius`: $\rho(J_{\mathrm{cl}})$ per decision step (< 1: it holds).
    - `eigenvalues`: of $J_{\mathrm{cl}}$ (complex, over the coordinates that are not free).
    - `gain`: $K = \partial a/\partial x$, (d_a, d_x) [action unit per state unit].
    - `open_loop_spectral_radius`, `open_loop_eigenvalues`: the same with $a \equiv a^\star$.
    - `at`: $x^\star$ (d_x,); `action`: $a^\star$ (d_a,);
    - `residual`: $|\Phi(x^\star, a^\star) - x^\star|$ (0 at an equilibrium of the closed loop);
    - `decision_dt`: the decision step [s]; `rule`: the decision rule.
    - `marginal`: how many eigenvalues are 1 to within `MARGINAL` (decoupled modes);
      `coupled_spectral_radius`: $\rho$ of the others (what `holds` tests).
    """

    spectral_radius: float
    eigenvalues: np.ndarray
    gain: np.ndarray
    open_loop_spectral_radius: float
    open_loop_eigenvalues: np.ndarray
    at: np.ndarray
    action: np.ndarray
    residual: float
    decision_dt: float
    rule: str

    @property
    def marginal(self) -> int:
        return int(np.sum(np.abs(np.asarray(self.eigenvalues) - 1.0) < MARGINAL))

    @property
    def coupled_spectral_radius(self) -> float:
        rest = np.asarray(self.eigenvalues)[np.abs(np.asarray(self.eigenvalues) - 1.0) >= MARGINAL]
        return float(np.max(np.abs(rest))) if rest.size else 0.0

    @property
    def holds(self) -> bool:
        """Whether the controller holds `at` from small offsets (the coupled modes decay)."""
        return bool(self.coupled_spectral_radius < 1.0)

    @property
    def growth_per_s(self) -> float:
        r"""$\ln\rho_{\mathrm{coupled}}/\Delta t_{\mathrm{dec}}$ [1/s]: the rate small offsets grow (> 0)
        or decay (< 0)."""
        return float(np.log(self.coupled_spectral_radius) / self.decision_dt)

    def to_dict(self) -> dict[str, Any]:
        """The report as plain JSON-able numbers (complex eigenvalues as [re, im] pairs)."""
        def pairs(z):
            return [[float(v.real), float(v.imag)] for v in np.asarray(z)]

        return {"spectral_radius": float(self.spectral_radius), "eigenvalues": pairs(self.eigenvalues),
                "gain": np.asarray(self.gain).tolist(),
                "open_loop_spectral_radius": float(self.open_loop_spectral_radius),
                "open_loop_eigenvalues": pairs(self.open_loop_eigenvalues),
                "at": np.asarray(self.at).tolist(), "action": np.asarray(self.action).tolist(),
                "residual": float(self.residual), "decision_dt_s": float(self.decision_dt), "rule": self.rule,
                "marginal": self.marginal, "coupled_spectral_radius": self.coupled_spectral_radius,
                "holds": self.holds, "growth_per_s": self.growth_per_s}


def feedback(system: ControlSystem, controller: Controller, score: Callable[[jax.Array], jax.Array] | None = None
             ) -> tuple[Callable[[jax.Array], jax.Array], Callable[[jax.Array], jax.Array]]:
    r"""The controller's smooth feedback $x \mapsto a(x)$ and its gain function $x \mapsto K(x)$.

    **Arguments:**

    - `system`: the JAX model (a `ControlSystem`).
    - `controller`: its `Controller` (rule `Parabola`, `Gradient` or `Plan`; `Grid` is refused).
    - `score`: the state function the rule maximizes [nats] (default: the controller's measure
      bound to `system`).

    **Returns:** `(action, gain)`: `action(x)` (d_a,) [action unit] and `gain(x)` (d_a, d_x)
    $= \partial a/\partial x$ [action unit per state unit], pure JAX."""
    score = controller.measure.bind(system) if score is None else score
    controller.rule.check(system)
    return rule_feedback(controller.rule, system, score)


@functools.singledispatch
def rule_feedback(rule: Rule, system: ControlSystem, score: Callable) -> tuple[Callable, Callable]:
    """`feedback` for one rule type (register a new rule with `@rule_feedback.register`)."""
    raise EmpowermentError(f"the stability analysis has no linearization of rule {rule.name!r}")


@rule_feedback.register
def _(rule: Trajectory, system, score):
    raise EmpowermentError("rule 'trajectory' re-solves its plan with IPOPT iterations, which have no closed-form "
                           "linearization; its hold is a rolling-window maximum of the summed measure: analyse the "
                           "receding-horizon planner instead (--rule plan)")


@rule_feedback.register
def _(rule: Grid, system, score):
    raise EmpowermentError("rule 'grid' is piecewise constant (its gain is zero almost everywhere); "
                           "the stability analysis needs rule 'parabola', 'gradient' or 'plan'")


@rule_feedback.register
def _(rule: Parabola, system, score):
    policy, key = rule.policy(system, score), jax.random.PRNGKey(NOISE_SEED)

    def action(x):
        return policy(x, key)[0]

    return _shared(jax.jacfwd(lambda x: (action(x),) * 2, has_aux=True), lambda x: action(x))


@rule_feedback.register
def _(rule: Gradient, system, score):
    bound = float(system.action_bound)
    policy = rule.policy(system, score)
    value, key = rule.candidate_value(system, score), jax.random.PRNGKey(NOISE_SEED)

    def s(x, a):
        return value(x, a, key)

    def newton(x, a):
        g, H = jax.grad(s, 1)(x, a), jax.hessian(s, 1)(x, a)
        return jnp.clip(a - jnp.linalg.solve(H, g), -bound, bound)

    def action(x):
        a = policy(x, key)[0]
        for _ in range(MAXIMIZER_STEPS):
            a = newton(x, a)
        return a

    def both(x):
        a = action(x)
        grad_a = jax.grad(s, 1)
        return _implicit_gain(grad_a(x, a), jax.jacfwd(grad_a, 1)(x, a), jax.jacfwd(grad_a, 0)(x, a), a, bound), a

    return _shared(both, action)


@rule_feedback.register
def _(rule: Plan, system, score):
    bound = float(system.action_bound)
    planner = rule.planner(system, score)

    def both(x):
        # The plan (`initial`, then polished), its derivatives and the gain in one loop: the
        # program holds one copy of the Newton step and of the measure's derivatives.
        u, g, H = planner.polish(x, PLAN_POLISH_ITERATIONS)
        n = u.size
        return _implicit_gain(g, H[:n, :n], H[:n, n:], u.reshape(n), bound)[: u.shape[1]], u[0]

    return _shared(both, lambda x: both(x)[1])


def _shared(both, action):
    """`(action, gain)` of a rule whose gain and action come from one computation, `both(x) ->
    (gain, action)`: `gain.both` is it, for `_linearized` to trace the rule once, not twice."""
    def gain(x):
        return both(x)[0]

    gain.both = both
    return action, gain


def _implicit_gain(g, H_uu, H_ux, u, bound):
    r"""$\partial u^\star/\partial x = -H_{uu}^{-1}H_{ux}$ over the components of the maximizer
    `u` not held at the bound (those held have zero gain), from the gradient `g` and the
    Hessian blocks at the maximizer."""
    free = ~held_at_bound(u, g, bound)
    M = jnp.where(free[:, None] & free[None, :], H_uu, 0.0) - jnp.diag(jnp.where(free, 0.0, 1.0))
    return jnp.where(free[:, None], -jnp.linalg.solve(M, jnp.where(free[:, None], H_ux, 0.0)), 0.0)


def plant_step(system: ControlSystem, controller: Controller) -> Callable[[jax.Array, jax.Array], jax.Array]:
    """The true plant's noise-free step over one decision step, `step(x, a) -> x'`.

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `controller`: the `Controller` whose `plant` (decision step [s], integrator, substeps) it
      integrates.

    **Returns:** the pure JAX function `step(x, a) -> x'`: the state after one decision step of
    `controller.decision_dt` seconds with the action `a` (d_a,) held."""
    p = controller.plant
    # One sub-step, looped: the same arithmetic as the episodes' unrolled sub-steps, but its
    # Jacobian compiles in a second rather than ~20 s (the cart-pole's 10 unrolled RK4 steps).
    sub = discretize(system, dt=p.decision_dt / p.sim_substeps, method=p.sim_integrator)
    noise = jnp.zeros(system.noise_dim)

    def step(x, a):
        return jax.lax.fori_loop(0, p.sim_substeps, lambda i, y: sub.step(y, a, noise, sub.params), x)

    return step


#: The largest relative residual of an equilibrium (`equilibrium_residual`): a state within about
#: 1e-5·max(1, |x|) of one, i.e. agreeing with it to some 5 significant digits (π written as
#: 3.14159 is 2.7e-6 off, a relative residual of 8e-7). The round-off of an exact equilibrium
#: (sin(π) = 1.2e-16) is ten orders below; a point that is no equilibrium (the pendulum at 1 rad:
#: 1.5) is five above.
EQUILIBRIUM_RTOL = 1e-5


def equilibrium_residual(system: ControlSystem, x: ArrayLike) -> tuple[float, float]:
    r"""How far `x` is from an equilibrium of the free dynamics $\dot x = f(x)$ (zero action):
    `(|f(x)|, r)` with the relative residual

    $$r = \frac{|f(x)|}{\lVert \partial f/\partial x\rVert_2 \, \max(1, |x|)},$$

    to first order the distance $|\delta|$ to the nearest equilibrium ($f(x) \approx J\delta$)
    relative to the state's size (a lower bound on it: $|J\delta| \le \lVert J\rVert|\delta|$).
    r = 0 where f vanishes, inf where f does not but J does, and a non-finite f (dynamics that
    overflow at x) gives r = inf."""
    x = jnp.asarray(x, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # a norm that overflows is inf, said below
        f = np.asarray(system.drift(x, system.params), dtype=float)
        size = float(np.linalg.norm(f))
        if not np.isfinite(size):
            return size, float("inf")
        if size == 0:
            return 0.0, 0.0
        J = np.asarray(jax.jacfwd(lambda y: system.drift(y, system.params))(x), dtype=float)
        scale = float(np.linalg.norm(J, 2)) * max(1.0, float(np.linalg.norm(x))) if np.all(np.isfinite(J)) else 0.0
    return size, size / scale if np.isfinite(scale) and scale > 0 else float("inf")


def require_equilibrium(system: ControlSystem, x: ArrayLike, name: str = "at") -> None:
    """Refuse a state `x` (parameter `name`) that is not an equilibrium of `system`'s free
    dynamics to the relative residual `EQUILIBRIUM_RTOL` (`equilibrium_residual`): the
    linearized closed loop's ρ says whether small offsets from an equilibrium decay, and means
    nothing at a point the system leaves by itself."""
    size, r = equilibrium_residual(system, x)
    if not r <= EQUILIBRIUM_RTOL:
        state = ", ".join(f"{v:g}" for v in np.asarray(x, dtype=float))
        why = "|f(x)| is not finite: the dynamics overflow there" if not np.isfinite(size) else \
            f"|f(x)| = {size:.3g}, relative residual {r:.3g} > {EQUILIBRIUM_RTOL:g}"
        raise EmpowermentError(f"{name} = ({state}) is not an equilibrium of {system.name} ({why}); the stability "
                               "analysis linearizes at an equilibrium, where the free dynamics vanish (default: the "
                               "task's goal)")


def closed_loop_stability(system: ControlSystem, controller: Controller | None = None, at: ArrayLike | None = None,
                          score: Callable[[jax.Array], jax.Array] | None = None) -> Stability:
    r"""The linearized closed loop of `controller` on `system` at the equilibrium `at`.

    **Arguments:**

    - `system`: a `ControlSystem` (the JAX model, which is also the plant).
    - `controller`: the `Controller` (default: `default_controller(system)`); rule
      "parabola", "gradient" or "plan".
    - `at`: the equilibrium $x^\star$ (d_x,) in the system's units (default: the task's goal,
      upright); one that is not an equilibrium of the free dynamics (`require_equilibrium`)
      is refused.
    - `score`: the state function the rule maximizes [nats] (default: the controller's measure;
      a test may give a closed-form one).

    **Returns:** a `Stability` report (`.to_dict()` for JSON).

    **Example:**

        from empowerment.control import default_controller

        pend = emp.systems.pendulum()
        # The default controller with a short lookahead and coarse steps (quick to compile).
        controller = default_controller(pend, horizon=0.2, lookahead=0.1, lookahead_dt=0.1, decision_dt=0.1,
                                        sim_substeps=1)
        r = emp.closed_loop_stability(pend, controller)
        r.spectral_radius < 1 < r.open_loop_spectral_radius     # True: it holds upright; open loop falls
    """
    if not isinstance(system, ControlSystem):
        raise EmpowermentError("the stability analysis needs a continuous-time ControlSystem (a JAX model)")
    controller = default_controller(system) if controller is None else controller
    task = system.task
    if at is None:
        at = require_task(system, "the default equilibrium (--at)").goal
    x_star = _checks.state_vector(at, system.state_dim, "at")
    require_equilibrium(system, x_star)
    kept = np.arange(system.state_dim) if task is None else task.kept
    action, gain_fn = feedback(system, controller, score=score)
    step = plant_step(system, controller)
    run = jax.jit(lambda x: _linearized(step, action, gain_fn, x))
    a_star, K, A, B, residual = (np.asarray(v) for v in run(jnp.asarray(x_star, dtype=float)))
    closed, open_ = (A + B @ K)[np.ix_(kept, kept)], A[np.ix_(kept, kept)]
    eig_cl, eig_ol = np.linalg.eigvals(closed), np.linalg.eigvals(open_)
    return Stability(float(np.max(np.abs(eig_cl))), eig_cl, K, float(np.max(np.abs(eig_ol))), eig_ol,
                     np.asarray(x_star, float), a_star, float(residual), controller.decision_dt,
                     controller.rule.name)


def _linearized(step, action, gain_fn, x):
    both = getattr(gain_fn, "both", None)  # the rule's action and gain traced once (`_shared`)
    K, a = both(x) if both is not None else (gain_fn(x), action(x))
    A, B = jax.jacfwd(step, (0, 1))(x, a)
    residual = jnp.linalg.norm(step(x, a) - x)
    return a, K, A, B, residual


def stability_sweep(system: ControlSystem, controller: Controller | None = None, at: ArrayLike | None = None,
                    **grid: Any) -> list[dict[str, Any]]:
    r"""`closed_loop_stability` over every combination of controller settings in `grid`.

    Each structural setting is its own compiled program, so the combinations run one after the
    other.

    **Arguments:**

    - `system`: the `ControlSystem` (the JAX model, which is also the plant).
    - `controller`: the `Controller` the settings change (default: `default_controller(system)`).
    - `at`: the equilibrium $x^\star$ (d_x,) (default: the task's goal, upright).
    - `**grid`: flat `Controller.with_settings` names mapped to lists of values (a single value
      is a list of one), e.g. `horizon=[0.5, 1.0], power=[1, 40]` [each setting's own units:
      s, (action unit)² s, ...]; at least one.

    **Returns:** one dict per combination, in `itertools.product` order: the settings,
    `spectral_radius`, `coupled_spectral_radius`, `open_loop_spectral_radius` (per decision
    step), `holds` and `growth_per_s` [1/s].

    **Example:**

        from empowerment.control import default_controller

        pend = emp.systems.pendulum()
        controller = default_controller(pend, horizon=0.2, lookahead=0.1, lookahead_dt=0.1, decision_dt=0.1,
                                        sim_substeps=1)
        rows = emp.stability_sweep(pend, controller, power=[10.0, 40.0])
        [(row["power"], row["holds"]) for row in rows]
    """
    controller = default_controller(system) if controller is None else controller
    if not grid:
        raise EmpowermentError("stability_sweep needs at least one setting to sweep, e.g. horizon=[0.5, 1.0]")
    names = list(grid)
    rows = []
    for values in itertools.product(*(grid[n] if isinstance(grid[n], (list, tuple)) else [grid[n]] for n in names)):
        setting = dict(zip(names, values))
        r = closed_loop_stability(system, controller.with_settings(**setting), at=at)
        rows.append({**setting, "spectral_radius": r.spectral_radius,
                     "coupled_spectral_radius": r.coupled_spectral_radius,
                     "open_loop_spectral_radius": r.open_loop_spectral_radius, "holds": r.holds,
                     "growth_per_s": r.growth_per_s})
    return rows
