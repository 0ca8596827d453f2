r"""Decision rules: how a controller turns the measure into an action, one frozen class per rule.

Every rule is a `Rule`: it owns its settings, their validation, what it needs of a system and
its decision step, and `decider(system, score)`, the pure JAX pair
`(init(x0) -> memory, decide(x, key, memory) -> (action, score, memory))` a compiled episode
runs. A new rule is one more subclass; nothing else in the library looks a rule up by name.

**The paper's greedy rules** (`Greedy`: eq. EmpOptAction). Each candidate action $a$ is held
for the lookahead $\Delta t'$ and the state reached is scored by the measure,
$a^* = \arg\max_a \mathbb E_\eta\,\mathcal C(x(t + \Delta t'))$, the expectation over
`noise_samples` draws of the lookahead noise η, the same draws for every candidate (common
random numbers). They differ in how the scores become the action:

- `Grid`: the best of `n_candidates` per axis over $[-b, b]^{d_a}$;
- `Parabola` (the rule of the authors' script, $d_a = 1$): the vertex
  $a = b\,(s_- - s_+)/(2(s_- - 2s_0 + s_+))$ of the parabola through the scores of
  $-b, 0, b$, clipped to $[-b, b]$, or the best of the three when it is not concave;
- `Gradient`: the best grid candidate, then `gradient_steps` normalized ascent steps on the
  differentiable score (step halving), inside the box.

**An extension, not the paper's rule**: `Plan`, the receding-horizon planner of
`empowerment.planner`, maximizes the measure summed along a plan of K segments of τ seconds
(no reward) and decides once per segment, so its decision step is τ. `Trajectory` sums it over a
window of tens of seconds (IPOPT) and re-solves from the measured state, on the host
(`compiled` False; `empowerment.tracking`). Any rule runs on the host: `Rule.host_policy`.

`RULES` maps each rule's name (the CLI's `--rule`) to its class; `FLAT_NAMES` lists the flat
setting names (`Controller.with_settings`) of each.
"""

from __future__ import annotations

import abc
import dataclasses
from types import ModuleType
from typing import Any, Callable, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError
from .discretize import discretize
from .measures import MEASURES
from .planner import Planner, make_planner
from .systems import BlackBoxSystem, ControlSystem, DiscreteBase, DiscreteSystem
from .tracking import TRAJECTORY_WARM_STARTS, HostDecider, Tracker, greedy_warm_policy

__all__ = ["FLAT_NAMES", "PLAN_OBJECTIVES", "RULES", "TRAJECTORY_WARM_STARTS", "Gradient", "Greedy", "Grid",
           "Parabola", "Plan", "Rule", "Trajectory", "candidate_grid", "flat_names", "lookahead_draws",
           "require_bound", "rule_class"]

Score = Callable[[jax.Array], jax.Array]
PLAN_OBJECTIVES = ("sum", "end")


def require_bound(system: ControlSystem | DiscreteBase) -> float:
    """`system.action_bound` $b$, or an error: the candidates span $[-b, b]^{d_a}$.

    **Arguments:**

    - `system`: any system; its `action_bound` is read.

    **Returns:** $b$ as a float [action unit]; raises `EmpowermentError` when it is None."""
    if system.action_bound is None:
        raise EmpowermentError(f"system {system.name!r} has no action_bound; the controller needs a bounded "
                               "action box")
    return float(system.action_bound)


def candidate_grid(bound: float, n: int, action_dim: int) -> jax.Array:
    """The candidate actions: `n` evenly spaced values per axis over $[-b, b]^{d_a}$.

    **Arguments:**

    - `bound`: $b$, the action bound [action unit].
    - `n`: the number of values per axis (≥ 2 for a grid that reaches both bounds).
    - `action_dim`: $d_a$, the number of action axes.

    **Returns:** the candidates, shape (n^{d_a}, d_a) [action unit], the last axis varying
    fastest."""
    axis = jnp.linspace(-bound, bound, n)
    mesh = jnp.meshgrid(*([axis] * action_dim), indexing="ij")
    return jnp.stack([m.ravel() for m in mesh], axis=-1)


class Rule(abc.ABC):
    """A decision rule (abstract). Concrete rules are frozen dataclasses and final.

    `name` is the rule's name (the CLI's `--rule`); `flat` maps the flat setting names of
    `Controller.with_settings` to the rule's fields where they differ (the planner's
    `plan_horizon` is `Plan.horizon`)."""

    name: ClassVar[str]
    #: Whether the rule is pure JAX (`decider`) and runs inside a compiled episode; a rule that
    #: runs on the host (`Trajectory`: IPOPT) has `host_policy` instead.
    compiled: ClassVar[bool] = True
    flat: ClassVar[dict[str, str]] = {}
    lookahead_dt: float

    @abc.abstractmethod
    def decider(self, system: ControlSystem, score: Score) -> tuple[Callable, Callable]:
        """`(init(x0) -> memory, decide(x, key, memory) -> (action, score, memory))` on the JAX
        model `system`, scoring states by `score` [nats]; pure JAX."""

    def host_policy(self, system: ControlSystem, score: Score, *, progress: bool = False) -> Callable:
        """The rule as a host decision rule for one episode: `policy(x, key) -> (action, score)`,
        with `policy.reset(seed)` before the episode; for a compiled rule, `decider` jitted with
        its memory kept between calls (`HostDecider`). `progress` is for rules that report
        their own long steps."""
        init, decide = self.decider(system, score)
        return HostDecider(init, decide)

    def check(self, system: ControlSystem | DiscreteBase) -> None:
        """Refuse a system this rule cannot serve (raises `EmpowermentError`)."""

    def decision_step(self) -> float | None:
        """The decision step [s] this rule fixes (None: the plant's own)."""
        return None

    def segment_source(self) -> str:
        """Where a fixed decision step comes from, in flat names (for messages)."""
        return ""

    def episode_unroll(self, state_dim: int) -> int:
        """Decision steps per loop iteration of a compiled episode. Unrolling cuts loop overhead
        (the pendulum's 30 s episode needs it to stay under 0.3 s) but XLA's compile time grows
        faster than the body: for the 4-D double pendulum, unroll 4 compiled in 239 s against
        44 s for unroll 1 while running only 1.35x faster. So systems of more than 2 states run
        one decision per iteration."""
        return 4 if state_dim <= 2 else 1

    def replace(self, **changes: Any) -> Rule:
        """A copy with fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def settings(self) -> dict[str, Any]:
        """The rule and its settings by their flat names, for JSON."""
        back = {field: name for name, field in self.flat.items()}
        return {"rule": self.name, **{back.get(k, k): v for k, v in dataclasses.asdict(self).items()}}


@dataclasses.dataclass(frozen=True)
class Greedy(Rule):
    r"""The paper's greedy rules (abstract): score each candidate held for the lookahead.

    **Arguments:**

    - `lookahead`: $\Delta t'$ [s], how long a candidate is held before its state is scored
      (0: the current state, and every candidate scores the same).
    - `lookahead_dt`: the step of that rollout [s] (RK4 on a JAX model).
    - `noise_samples`: M, draws of the lookahead noise averaged per candidate (the same draws
      for every candidate: common random numbers).
    - `lookahead_noise`: Wiener intensity of the noise η in the lookahead rollouts
      [(action unit)²/s]; 0: deterministic rollouts (M is moot)."""

    lookahead: float = 0.4
    lookahead_dt: float = 0.01
    noise_samples: int = 1
    lookahead_noise: float = 0.0

    def __post_init__(self):
        _checks.step_count("noise_samples", self.noise_samples, 1)
        _checks.nonnegative_float("lookahead", self.lookahead)
        _checks.positive_float("lookahead_dt", self.lookahead_dt)
        _checks.nonnegative_float("lookahead_noise", self.lookahead_noise)
        if self.lookahead > 0:
            _checks.steps_from_seconds("lookahead", self.lookahead, self.lookahead_dt)

    @property
    @abc.abstractmethod
    def candidates_per_axis(self) -> int:
        """Candidates per action axis, evenly over $[-b, b]$."""

    @abc.abstractmethod
    def choose(self, candidates: ArrayLike, scores: ArrayLike, bound: float,
               xp: ModuleType = jnp) -> tuple[ArrayLike, ArrayLike]:
        """The action (d_a,) and the best candidate's score from the candidates (k, d_a) and
        their scores (k,) [nats]; `xp` is `jax.numpy` (compiled) or `numpy` (host)."""

    def refine(self, value: Callable, x: jax.Array, key: jax.Array, a: jax.Array, bound: float) -> jax.Array:
        """The chosen action improved on the differentiable `value(x, a, key)` (default: as is)."""
        return a

    def lookahead_steps(self, dt: float | None = None) -> int:
        """Steps of the lookahead rollout, of `dt` seconds (default `lookahead_dt`)."""
        if self.lookahead == 0:
            return 0
        return _checks.steps_from_seconds("lookahead", self.lookahead, self.lookahead_dt if dt is None else dt)

    @property
    def noisy(self) -> bool:
        """Whether the lookahead rollouts are noisy (then M draws are averaged)."""
        return self.lookahead_noise > 0

    def candidate_value(self, system: ControlSystem, score: Score) -> Callable:
        r"""The expected score of holding a candidate, `value(x, a, key)` [nats], pure JAX: `a`
        held for the lookahead with RK4 steps of `lookahead_dt` (with the lookahead noise drawn
        from `key` by `lookahead_draws`), the state reached scored by `score` (a map: its own steps)."""
        if not isinstance(system, (ControlSystem, DiscreteSystem)):
            raise EmpowermentError("the controller needs a JAX model: a ControlSystem or a DiscreteSystem")
        if isinstance(system, DiscreteSystem):
            _checks.same_step("lookahead_dt", self.lookahead_dt, system.dt, system.name, " (a map's own steps)")
        rollout = system if isinstance(system, DiscreteSystem) else discretize(system, dt=self.lookahead_dt)
        n_look, dw = self.lookahead_steps(), system.noise_dim

        def reached(x, a, w):
            if n_look == 0:
                return x
            if w is None:
                return jax.lax.scan(lambda y, _: (rollout.step(y, a, jnp.zeros(dw), rollout.params), None),
                                    x, None, length=n_look)[0]
            return jax.lax.scan(lambda y, wk: (rollout.step(y, a, wk, rollout.params), None), x, w,
                                unroll=min(n_look, 10))[0]

        def value(x, a, key):
            if not self.noisy or n_look == 0:  # deterministic rollout: one sample, no random numbers
                return score(reached(x, a, None))
            draws = lookahead_draws(self, key, n_look, dw, self.lookahead_dt)
            return jnp.mean(jax.vmap(lambda w: score(reached(x, a, w)))(draws))

        return value

    def policy(self, system: ControlSystem, score: Score) -> Callable:
        """`policy(x, key) -> (action, score)` on the JAX model, pure JAX: every candidate
        scored by `candidate_value` (common random numbers), `choose`, then `refine`."""
        self.check(system)
        value = self.candidate_value(system, score)
        bound = require_bound(system)
        grid = candidate_grid(bound, self.candidates_per_axis, system.action_dim)

        def policy(x, key):
            scores = jax.vmap(lambda a: value(x, a, key))(grid)
            a, s = self.choose(grid, scores, bound)
            return self.refine(value, x, key, a, bound), s

        return policy

    def decider(self, system: ControlSystem, score: Score) -> tuple[Callable, Callable]:
        policy = self.policy(system, score)
        return (lambda x0: ()), (lambda x, key, memory: (*policy(x, key), memory))


def lookahead_draws(rule: Greedy, key: jax.Array, n_steps: int, dim: int, dt: float) -> jax.Array:
    r"""The lookahead noise of one decision, shared by every candidate (common random numbers):
    M paths of `n_steps` steps, $w_k \sim \mathcal N(0, q/\Delta t)$ per component (a Wiener
    increment over the step divided by the step, held like the action).

    **Arguments:**

    - `rule`: the greedy rule: M = `rule.noise_samples`, $q$ = `rule.lookahead_noise`
      [(action unit)²/s].
    - `key`: the decision's `jax.random` key.
    - `n_steps`: the lookahead's steps.
    - `dim`: the noise's components (the system's `noise_dim`, or its action's for a black box).
    - `dt`: $\Delta t$, the rollout's step [s].

    **Returns:** (M, n_steps, dim) [action unit]; path m is drawn from the m-th key of
    `jax.random.split(key, M)`."""
    keys = jax.random.split(key, rule.noise_samples)
    scale = np.sqrt(rule.lookahead_noise / dt)
    return jax.vmap(lambda k: scale * jax.random.normal(k, (n_steps, dim)))(keys)


@dataclasses.dataclass(frozen=True)
class Grid(Greedy):
    r"""The paper's greedy rule on a grid: the best of the candidates, evenly over $[-b, b]^{d_a}$.

    **Arguments:**

    - `n_candidates`: candidates per action axis (≥ 2; default 3).
    - `lookahead`, `lookahead_dt`, `noise_samples`, `lookahead_noise`: as `Greedy`'s (the
      lookahead $\Delta t'$ [s], its RK4 step [s], M draws, the noise intensity
      [(action unit)²/s])."""

    name: ClassVar[str] = "grid"
    n_candidates: int = 3

    def __post_init__(self):
        super().__post_init__()
        _checks.step_count("n_candidates", self.n_candidates, 2)

    @property
    def candidates_per_axis(self) -> int:
        return self.n_candidates

    def choose(self, candidates, scores, bound, xp=jnp):
        return _best(candidates, scores, xp)


def _best(candidates, scores, xp):
    best = xp.argmax(scores)
    return candidates[best], scores[best]


@dataclasses.dataclass(frozen=True)
class Parabola(Greedy):
    r"""The rule of the authors' script: the clipped vertex of the parabola through the scores of
    $-b, 0, b$ (exactly 3 candidates; a one-dimensional action).

    **Arguments:**

    - `lookahead`, `lookahead_dt`, `noise_samples`, `lookahead_noise`: as `Greedy`'s (the
      lookahead $\Delta t'$ [s] (default 0.4), its RK4 step [s] (0.01), M draws (1), the noise
      intensity [(action unit)²/s] (0))."""

    name: ClassVar[str] = "parabola"

    @property
    def candidates_per_axis(self) -> int:
        return 3

    def check(self, system):
        if system.action_dim != 1:
            raise EmpowermentError(f"rule='parabola' needs a one-dimensional action (action_dim = "
                                   f"{system.action_dim}); use rule='grid'")

    def choose(self, candidates, scores, bound, xp=jnp):
        best = xp.argmax(scores)
        s_lo, s_mid, s_hi = scores[0], scores[1], scores[2]
        curvature = s_lo - 2.0 * s_mid + s_hi
        vertex = bound * 0.5 * (s_lo - s_hi) / xp.where(curvature < 0, curvature, -1.0)
        a = xp.where(curvature < 0, xp.clip(vertex, -bound, bound), candidates[best, 0])
        return xp.reshape(a, (1,)), scores[best]


@dataclasses.dataclass(frozen=True)
class Gradient(Greedy):
    """The best grid candidate (as `Grid`), then projected, normalized ascent steps on the
    differentiable score, the first of one grid spacing, each next one half as long. Needs a
    differentiable model (not a black box).

    **Arguments:**

    - `n_candidates`: candidates per action axis of the starting grid (≥ 2; default 3).
    - `gradient_steps`: the ascent steps (≥ 0; default 5).
    - `lookahead`, `lookahead_dt`, `noise_samples`, `lookahead_noise`: as `Greedy`'s."""

    name: ClassVar[str] = "gradient"
    n_candidates: int = 3
    gradient_steps: int = 5

    def __post_init__(self):
        super().__post_init__()
        _checks.step_count("n_candidates", self.n_candidates, 2)
        _checks.step_count("gradient_steps", self.gradient_steps, 0)

    @property
    def candidates_per_axis(self) -> int:
        return self.n_candidates

    def choose(self, candidates, scores, bound, xp=jnp):
        return _best(candidates, scores, xp)

    def check(self, system):
        if isinstance(system, BlackBoxSystem):
            raise EmpowermentError("rule='gradient' needs a differentiable score; a BlackBoxSystem is not "
                                   "differentiable: use rule='parabola' or 'grid'")

    def refine(self, value, x, key, a, bound):
        grad_fn = jax.grad(lambda a: value(x, a, key))
        step = bound / (self.n_candidates - 1)
        for i in range(self.gradient_steps):
            g = grad_fn(a)
            a = jnp.clip(a + step * 0.5**i * g / (jnp.linalg.norm(g) + 1e-30), -bound, bound)
        return a

    def policy(self, system, score):
        value = self.candidate_value(system, score)
        greedy = super().policy(system, score)

        def policy(x, key):  # the score of the final action, not of the grid point
            a, _ = greedy(x, key)
            return a, value(x, a, key)

        return policy


@dataclasses.dataclass(frozen=True)
class Plan(Rule):
    r"""The receding-horizon planner (an extension, not the paper's rule; see
    `empowerment.planner`): it maximizes the measure summed along a plan of K piecewise-constant
    action segments of τ = `horizon/segments` seconds, with no reward, and decides once per
    segment (the decision step is τ). The flat names of `Controller.with_settings` are in
    brackets.

    **Arguments:**

    - `horizon`: the horizon $K\tau$ [s] (`plan_horizon`, default 2).
    - `segments`: K (`plan_segments`, default 20).
    - `objective`: "sum" (the measure summed over the segment ends) or "end" (the last only)
      (`plan_objective`).
    - `iterations`: projected Newton iterations per decision, from the shifted plan
      (`plan_iterations`, default 4).
    - `start_iterations`: iterations of each of the first decision's starts −b, 0, +b
      (`plan_start_iterations`, default 20).
    - `lookahead_dt`: the rollout's RK4 step [s] (default 0.01); τ must be a whole number of it."""

    name: ClassVar[str] = "plan"
    flat: ClassVar[dict[str, str]] = {"plan_horizon": "horizon", "plan_segments": "segments",
                                      "plan_objective": "objective", "plan_iterations": "iterations",
                                      "plan_start_iterations": "start_iterations"}
    horizon: float = 2.0
    segments: int = 20
    objective: str = "sum"
    iterations: int = 4
    start_iterations: int = 20
    lookahead_dt: float = 0.01

    def __post_init__(self):
        _checks.positive_float("plan_horizon", self.horizon)
        _checks.step_count("plan_segments", self.segments, 1)
        _checks.choice("plan_objective", self.objective, PLAN_OBJECTIVES)
        _checks.step_count("plan_iterations", self.iterations, 1)
        _checks.step_count("plan_start_iterations", self.start_iterations, 1)
        _checks.positive_float("lookahead_dt", self.lookahead_dt)
        self.segment_steps()

    @property
    def segment_s(self) -> float:
        """τ = `horizon/segments` [s], one segment and one decision step."""
        return self.horizon / self.segments

    def segment_steps(self) -> int:
        """Rollout steps of `lookahead_dt` per segment."""
        return _checks.steps_from_seconds("plan segment (plan_horizon/plan_segments)", self.segment_s,
                                          self.lookahead_dt)

    def decision_step(self) -> float:
        return self.segment_s

    def segment_source(self) -> str:
        return f"plan_horizon/plan_segments = {self.horizon:g}/{self.segments}"

    def episode_unroll(self, state_dim: int) -> int:
        return 1

    def check(self, system):
        if not isinstance(system, ControlSystem):
            raise EmpowermentError("rule='plan' needs a continuous-time ControlSystem to roll its plans out; on a "
                                   "simulator that steps itself use rule='parabola' or 'grid'")

    def planner(self, system: ControlSystem, score: Score) -> Planner:
        """The `planner.Planner` of this rule on `system`, maximizing `score` summed (or at the end)."""
        self.check(system)
        return make_planner(system, score, bound=require_bound(system), segments=self.segments,
                            segment_steps=self.segment_steps(), rollout_dt=self.lookahead_dt,
                            objective=self.objective, iterations=self.iterations,
                            start_iterations=self.start_iterations)

    def decider(self, system, score):
        planner = self.planner(system, score)
        return planner.initial, (lambda x, key, plan: planner.decide(x, plan))


@dataclasses.dataclass(frozen=True)
class Trajectory(Rule):
    r"""The whole-trajectory maximizer as a decision rule (an extension, not the paper's rule;
    `empowerment.trajectory` for the maths, `empowerment.tracking` for the execution). At the
    first decision it maximizes the measure summed every τ seconds over a window of $W$ seconds,
    $J = \sum_k \mathcal C^{T_e,T_a,\Delta T}(x_k)$, by IPOPT (the `plan` extra: CasADi); it then
    follows the plan one segment per decision and every `track_every` seconds re-solves the
    window from the measured state (a rolling window). **No reward**: the objective is the
    measure alone, the constraints the dynamics, $|a| \le b$ and the measured start. It runs on
    the host (each solve is a call to IPOPT), not inside a compiled episode; `control.run` does
    that for a `ControlSystem`. The flat names of `Controller.with_settings` are in brackets.

    **Arguments:**

    - `window`: $W$ [s], the plan's window (`plan_window`, default 45: the double pendulum's
      swing-up takes about 38-43 s).
    - `segment`: τ [s], each action is held this long and the measure summed every τ; the
      decision step (`trajectory_segment`, default 0.05).
    - `substeps`: RK4 steps per segment of the plan's model (`trajectory_substeps`, default 5).
    - `warm`: the first plan's warm start (`trajectory_warm`): "greedy" (default: the paper's
      greedy rule, parabola or grid, rolled out on the model over the window, as Fig. 4's
      traversal) or "pumping" (random square waves $\pm b$ drawn from the episode's seed).
    - `iterations`: IPOPT iterations of the first plan (`trajectory_iterations`, 300).
    - `track_every`: seconds between re-solves (default 0.5, whole segments; 0: open loop).
    - `track_iterations`: IPOPT iterations per re-solve (`track_iterations`, default 5).
    - `warm_measure`: the measure the greedy warm start climbs (`trajectory_warm_measure`; None,
      the default: the controller's own). Only the initial guess changes; the plan maximizes the
      controller's measure. E.g. "controlled-lyapunov" for the cart-pole with empowerment, whose
      greedy rule does not leave hanging.
    - `lookahead`: the greedy warm start's lookahead $\Delta t'$ [s] (default 0.1);
    - `lookahead_dt`: its decision step [s] (default 0.01), 10 RK4 steps per decision."""

    name: ClassVar[str] = "trajectory"
    compiled: ClassVar[bool] = False
    flat: ClassVar[dict[str, str]] = {"plan_window": "window", "trajectory_segment": "segment",
                                      "trajectory_substeps": "substeps", "trajectory_warm": "warm",
                                      "trajectory_iterations": "iterations",
                                      "trajectory_warm_measure": "warm_measure"}
    window: float = 45.0
    segment: float = 0.05
    substeps: int = 5
    warm: str = "greedy"
    iterations: int = 300
    track_every: float = 0.5
    track_iterations: int = 5
    warm_measure: str | None = None
    lookahead: float = 0.1
    lookahead_dt: float = 0.01

    def __post_init__(self):
        _checks.steps_from_seconds("plan_window", _checks.positive_float("plan_window", self.window),
                                   _checks.positive_float("trajectory_segment", self.segment))
        _checks.step_count("trajectory_substeps", self.substeps, 1)
        _checks.choice("trajectory_warm", self.warm, TRAJECTORY_WARM_STARTS)
        _checks.step_count("trajectory_iterations", self.iterations, 0)
        _checks.nonnegative_float("track_every", self.track_every)
        if self.track_every > 0:
            _checks.steps_from_seconds("track_every", self.track_every, self.segment)
        _checks.step_count("track_iterations", self.track_iterations, 1)
        if self.warm_measure is not None:
            _checks.choice("trajectory_warm_measure", self.warm_measure, MEASURES)
        self.warm_rule(1)

    def warm_rule(self, action_dim: int) -> Greedy:
        """The greedy rule of the warm start: parabola for a 1-D action, else grid."""
        return (Parabola if action_dim == 1 else Grid)(lookahead=self.lookahead, lookahead_dt=self.lookahead_dt)

    def decision_step(self) -> float:
        return self.segment

    def segment_source(self) -> str:
        return "trajectory_segment"

    def check(self, system):
        if not isinstance(system, ControlSystem):
            raise EmpowermentError("rule='trajectory' needs a continuous-time ControlSystem (a JAX model) to make its "
                                   "plans on; on a simulator that steps itself use rule='parabola' or 'grid'")
        require_bound(system)

    def decider(self, system, score):
        raise EmpowermentError("rule='trajectory' solves its plans with IPOPT on the host, not inside a compiled "
                               "episode: run it with empowerment.control.run, or use Trajectory.host_policy")

    def host_policy(self, system: ControlSystem, score: Score, *, progress: bool = False) -> Callable:
        """A fresh `tracking.Tracker` for one episode on the model `system`: `policy(x, key) ->
        (action, score)`, called once per segment, stateful (`policy.reset(seed)` first)."""
        self.check(system)
        warm_policy = None if self.warm != "greedy" else greedy_warm_policy(
            self.warm_rule(system.action_dim), system, score, self.warm_measure)
        every = self.track_every and _checks.steps_from_seconds("track_every", self.track_every, self.segment)
        return Tracker(system, score, segments=_checks.steps_from_seconds("plan_window", self.window, self.segment),
                       segment_s=self.segment, substeps=self.substeps, bound=require_bound(system), warm=self.warm,
                       warm_policy=warm_policy, warm_dt=self.lookahead_dt, warm_substeps=10,
                       plan_iterations=self.iterations, track_every=every, track_iterations=self.track_iterations,
                       progress=progress)


#: Each rule's class by its name (the CLI's `--rule`).
RULES_BY_NAME: dict[str, type[Rule]] = {cls.name: cls for cls in (Grid, Parabola, Gradient, Plan, Trajectory)}
RULES = tuple(RULES_BY_NAME)


def flat_names(cls: type[Rule]) -> tuple[str, ...]:
    """The flat setting names of `cls`, any `Rule` subclass (**Arguments:** `cls`).

    **Returns:** one name per field, as `Controller.with_settings` takes them (`cls.flat`)."""
    back = {field: name for name, field in cls.flat.items()}
    return tuple(back.get(f.name, f.name) for f in dataclasses.fields(cls))


#: The flat setting names (`Controller.with_settings`) of each rule.
FLAT_NAMES: dict[str, tuple[str, ...]] = {name: flat_names(cls) for name, cls in RULES_BY_NAME.items()}


def rule_class(name: str) -> type[Rule]:
    """The rule class of a name.

    **Arguments:**

    - `name`: "grid", "parabola", "gradient", "plan" or "trajectory" (`RULES`).

    **Returns:** the `Rule` subclass."""
    _checks.choice("rule", name, RULES)
    return RULES_BY_NAME[name]


def build_rule(current: Rule, name: str | None, flat: dict[str, Any]) -> Rule:
    """`current` changed by flat settings: the rule `name` (None: the same rule), its fields
    from `flat` (flat names), the rest carried over from `current` where the new rule has them.
    A setting the resulting rule does not have is refused, naming the rules that have it."""
    cls = type(current) if name is None else rule_class(name)
    own = flat_names(cls)  # a user's own Rule subclass too
    for key in flat:
        if key not in own:
            owners = [n for n, names in FLAT_NAMES.items() if key in names]
            if not owners:
                raise EmpowermentError(f"unknown controller setting {key!r}; the settings of rule {cls.name!r}: "
                                       f"{', '.join(own)} (and the measure's and the plant's)")
            raise EmpowermentError(f"{key} is a setting of rule {' or '.join(map(repr, owners))}, not of "
                                   f"rule {cls.name!r}; its settings: {', '.join(own)}")
    carried = {k: v for k, v in current.settings().items() if k in own}
    fields = {cls.flat.get(k, k): v for k, v in {**carried, **flat}.items()}
    return cls(**fields)
