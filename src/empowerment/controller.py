r"""The empowerment-maximizing controller as small frozen objects, and what every episode shares.

A `Controller` is composed of

* `measure`: the `MeasureSpec` the candidates are scored by (`DEFAULT_MEASURE` by default:
  empowerment, $t_e$ = 0.5 s at $\Delta t$ = 0.1 s, P = 40 (N·m)² s, unit observation noise and
  Q = 1 (N·m)²/s: the authors' script's numbers read in the library's units, about 10× the
  script's power and process noise; `SCRIPT_MEASURE` is the script's own channel, converted by
  `measure_spec.from_script_units`);
* `decision`: the `Decision` rule (candidates, lookahead $\Delta t'$, noise samples);
* `plant`: the `SimulatedPlant` a compiled episode integrates (decision step, integrator,
  plant noise); a simulator that steps itself (`control.HostPlant`) replaces it;
* `catch`: None (the paper's rule alone) or an optional catch such as
  `empowerment.catch.LQRCatch` (an extension, not the paper's rule).

The decision rule (the paper's eq. EmpOptAction) scores each candidate action $a$ by the
measure of the state reached by holding it for the lookahead $\Delta t'$,
$a^* = \arg\max_a \mathbb E_\eta\,\mathcal C(x(t + \Delta t'))$, and `select` turns the
scores into the action: "grid" takes the best candidate of `n_candidates` per axis over
$[-b, b]^{d_a}$; "parabola" (the rule of the authors' script) the clipped vertex of the
parabola through the scores of $-b, 0, b$ (the best of the three if it is convex); "gradient"
starts from the best grid candidate and ascends the differentiable score. `select` is the one
selection function of compiled and host episodes alike.

Rule "plan" is not the paper's: the receding-horizon planner of `empowerment.planner` maximizes
the measure summed along a plan of K segments (no reward) and decides once per segment.
"""

from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError
from .discretize import INTEGRATORS
from .measure_spec import MeasureSpec
from .planner import check_plan_decision
from .systems import ControlSystem, DiscreteBase

RULES = ("grid", "parabola", "gradient", "plan")
PLAN_OBJECTIVES = ("sum", "end")


@dataclasses.dataclass(frozen=True)
class Decision:
    r"""How candidate actions are proposed, scored and chosen.

    **Arguments:**

    - `rule`: "grid", "parabola" (exactly 3 candidates, $d_a = 1$), "gradient" (the paper's
      rule and its variants) or "plan" (the receding-horizon planner of `empowerment.planner`,
      an extension: it maximizes the measure summed along a plan, with no reward).
    - `n_candidates`: candidates per action axis, evenly over $[-b, b]$ (grid and gradient
      start).
    - `gradient_steps`: projected, normalized ascent steps of "gradient" (step halving).
    - `lookahead`: $\Delta t'$ [s], how long a candidate is held before its state is scored
      (0: the current state, and every candidate scores the same).
    - `lookahead_dt`: the step of that rollout [s] (RK4 on a JAX model).
    - `noise_samples`: M, draws of the lookahead noise averaged per candidate (the same draws
      for every candidate: common random numbers).
    - `lookahead_noise`: Wiener intensity of the noise η in the lookahead rollouts
      [(action unit)²/s]; 0: deterministic rollouts (M is moot).
    - `plan_horizon`: the planner's horizon $K\tau$ [s]; the segment $\tau$ is the decision
      step.
    - `plan_segments`: K, the plan's piecewise-constant action segments.
    - `plan_objective`: "sum" (the measure summed over the segment ends) or "end" (the last only).
    - `plan_iterations`: projected Newton iterations per decision (from the shifted plan).
    - `plan_start_iterations`: iterations of each of the first decision's starts (−b, 0, +b).
    """

    rule: str = "parabola"
    n_candidates: int = 3
    gradient_steps: int = 5
    lookahead: float = 0.4
    lookahead_dt: float = 0.01
    noise_samples: int = 1
    lookahead_noise: float = 0.0
    plan_horizon: float = 2.0
    plan_segments: int = 20
    plan_objective: str = "sum"
    plan_iterations: int = 4
    plan_start_iterations: int = 20

    def __post_init__(self):
        _checks.choice("rule", self.rule, RULES)
        _checks.step_count("n_candidates", self.n_candidates, 2)
        _checks.step_count("gradient_steps", self.gradient_steps, 0)
        _checks.step_count("noise_samples", self.noise_samples, 1)
        _checks.nonnegative_float("lookahead", self.lookahead)
        _checks.positive_float("lookahead_dt", self.lookahead_dt)
        _checks.nonnegative_float("lookahead_noise", self.lookahead_noise)
        if self.rule == "parabola" and self.n_candidates != 3:
            raise EmpowermentError("rule='parabola' uses exactly 3 candidates; set n_candidates=3")
        if self.lookahead > 0:
            _checks.steps_from_seconds("lookahead", self.lookahead, self.lookahead_dt)
        _checks.positive_float("plan_horizon", self.plan_horizon)
        _checks.step_count("plan_segments", self.plan_segments, 1)
        _checks.choice("plan_objective", self.plan_objective, PLAN_OBJECTIVES)
        _checks.step_count("plan_iterations", self.plan_iterations, 1)
        _checks.step_count("plan_start_iterations", self.plan_start_iterations, 1)
        if self.rule == "plan":
            self.segment_steps()
            if self.lookahead_noise > 0:
                raise EmpowermentError("rule='plan' rolls its plans out without noise; set lookahead_noise=0")

    def segment_steps(self) -> int:
        """Rollout steps of `lookahead_dt` per plan segment of `plan_horizon/plan_segments` s."""
        return _checks.steps_from_seconds("plan segment (plan_horizon/plan_segments)",
                                          self.plan_horizon / self.plan_segments, self.lookahead_dt)

    def lookahead_steps(self, dt: float | None = None) -> int:
        """Steps of the lookahead rollout, of `dt` seconds (default `lookahead_dt`)."""
        if self.lookahead == 0:
            return 0
        return _checks.steps_from_seconds("lookahead", self.lookahead, self.lookahead_dt if dt is None else dt)


@dataclasses.dataclass(frozen=True)
class SimulatedPlant:
    r"""The true plant of a compiled episode: the system itself, integrated with
    `sim_integrator` ("rk4" or "euler") in `sim_substeps` equal steps per decision step of
    `decision_dt` seconds, the chosen action held over it, with Wiener process noise of
    intensity `sim_noise` [(action unit)²/s] entering like the action (0: deterministic).

    **Arguments:**

    - `decision_dt`: the decision step [s] (default 0.01): how long each chosen action is held.
    - `sim_integrator`: "rk4" (default) or "euler".
    - `sim_substeps`: equal integration steps per decision step (default 10).
    - `sim_noise`: the plant's Wiener noise intensity [(action unit)²/s] (default 0)."""

    decision_dt: float = 0.01
    sim_integrator: str = "rk4"
    sim_substeps: int = 10
    sim_noise: float = 0.0

    def __post_init__(self):
        _checks.positive_float("decision_dt", self.decision_dt)
        _checks.choice("sim_integrator", self.sim_integrator, INTEGRATORS)
        _checks.step_count("sim_substeps", self.sim_substeps, 1)
        _checks.nonnegative_float("sim_noise", self.sim_noise)


#: The library's default measure: empowerment, t_e = 0.5 s at Δt = 0.1 s (T_e = 5), P = 40 (N·m)² s,
#: observation-noise variance 1, Q = 1 (N·m)²/s. These are the authors' script's numbers read in the
#: library's units: in the script's units (Σa_k² over the 5 steps, noise variance per step) they are
#: Σa² ≤ 400 and a process-noise variance 10 per step, about 10× the script's power and process noise.
DEFAULT_MEASURE = MeasureSpec(measure="empowerment", horizon=0.5, dt=0.1, power=40.0, obs_noise=1.0,
                              process_noise=1.0)

#: The authors' script's channel in the library's units: P = 4 (N·m)² s and Q = 0.1 (N·m)²/s, which
#: are the script's Σa_k² ≤ 40 over its 5 steps and process-noise variance 1 per step at Δt = 0.1 s
#: (`measure_spec.from_script_units(power_sum=40, noise_variance=1, dt=0.1)`); otherwise as
#: `DEFAULT_MEASURE` (the script's observation-noise variance 1 is the same number in both units).
SCRIPT_MEASURE = DEFAULT_MEASURE.replace(power=4.0, process_noise=0.1)

_PARTS = {"measure": MeasureSpec, "decision": Decision, "plant": SimulatedPlant}


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller, composed of small frozen parts (see the module docstring).

    **Arguments:**

    - `measure`: the `MeasureSpec` the candidates are scored by (its `dt` must be set; default
      `DEFAULT_MEASURE`).
    - `decision`: the `Decision` rule (default `Decision()`).
    - `plant`: the `SimulatedPlant` of compiled episodes (default `SimulatedPlant()`).
    - `catch`: None (default: the paper's rule alone) or an optional catch such as
      `catch.LQRCatch()`.

    `with_settings` changes fields by their flat names."""

    measure: MeasureSpec = DEFAULT_MEASURE
    decision: Decision = Decision()
    plant: SimulatedPlant = SimulatedPlant()
    catch: Any = None

    def __post_init__(self):
        for name, cls in _PARTS.items():
            if not isinstance(getattr(self, name), cls):
                raise EmpowermentError(f"Controller {name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if self.catch is not None and not callable(getattr(self.catch, "bind", None)):
            raise EmpowermentError(f"catch must be None or a catch object such as empowerment.catch.LQRCatch(), "
                                   f"got {self.catch!r}")
        if self.measure.dt is None:
            raise EmpowermentError("the controller's measure needs its step: MeasureSpec(dt=...)")
        if self.decision.rule == "plan":
            check_plan_decision(self.decision, self.plant.decision_dt)

    @classmethod
    def from_settings(cls, **settings: Any) -> Controller:
        """`Controller().with_settings(**settings)`."""
        return cls().with_settings(**settings)

    def with_settings(self, **settings: Any) -> Controller:
        """A copy with fields changed by their flat names: any field of `MeasureSpec`
        (`measure="kicked-cef"`, `horizon`, `dt`, `power`, ...), of `Decision` (`lookahead`,
        `rule`, ...) or of `SimulatedPlant` (`decision_dt`, `sim_noise`, ...), or a whole part
        (`measure=MeasureSpec(...)`, `decision=...`, `plant=...`, `catch=...`).

        With rule "plan" and no `decision_dt` given, the decision step becomes the plan's
        segment τ = `plan_horizon/plan_segments` and `sim_substeps` keeps the plant's
        integration step (τ must be a whole number of it)."""
        parts = {name: {} for name in _PARTS}
        whole = {}
        for key, value in settings.items():
            if key in _PARTS and isinstance(value, _PARTS[key]) or key == "catch":
                whole[key] = value
                continue
            owner = next((n for n, cls in _PARTS.items() if key in {f.name for f in dataclasses.fields(cls)}), None)
            if owner is None:
                allowed = sorted({f.name for cls in _PARTS.values() for f in dataclasses.fields(cls)} | {"catch"})
                raise EmpowermentError(f"unknown controller setting {key!r}; allowed: {', '.join(allowed)}")
            parts[owner][key] = value
        changed = {name: (whole[name] if name in whole else getattr(self, name)) for name in (*_PARTS, "catch")}
        for name, fields in parts.items():
            if fields and name != "plant":
                changed[name] = dataclasses.replace(changed[name], **fields)
        plant = parts["plant"]
        if changed["decision"].rule == "plan" and "decision_dt" not in plant and "plant" not in whole:
            old = changed["plant"]
            tau = changed["decision"].plan_horizon / changed["decision"].plan_segments
            h = old.decision_dt / old.sim_substeps
            plant = {"decision_dt": tau, "sim_substeps": _checks.steps_from_seconds(
                "plan segment (the plant's integration step must divide it)", tau, h), **plant}
        if plant:
            changed["plant"] = dataclasses.replace(changed["plant"], **plant)
        return Controller(**changed)

    @property
    def decision_dt(self) -> float:
        """The time between decisions [s] (the simulated plant's step)."""
        return self.plant.decision_dt

    def settings(self) -> dict[str, Any]:
        """Every setting as a plain nested dict (for JSON output)."""
        out = {name: dataclasses.asdict(getattr(self, name)) for name in _PARTS}
        catch = self.catch
        out["catch"] = None if catch is None else {
            "kind": type(catch).__name__, **(dataclasses.asdict(catch) if dataclasses.is_dataclass(catch) else {})}
        return out


def default_controller(system: ControlSystem | DiscreteBase | None = None, **changes: Any) -> Controller:
    """The controller that works for `system`: its task's `controller` settings over the
    library's defaults, then `changes`.

    **Arguments:**

    - `system`: any system, or None; its `task.controller` settings are used (none for None or
      a system without a task: the library's defaults alone).
    - `**changes`: flat `Controller.with_settings` names and values, e.g. `horizon=1.0` [s],
      `rule="grid"`, applied last.

    **Returns:** the `Controller`."""
    task = getattr(system, "task", None)
    base = {} if task is None else task.controller_settings
    return Controller().with_settings(**{**base, **changes})


# ------------------------------------------------------------------------------- selection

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


def select(rule: str, candidates: ArrayLike, scores: ArrayLike, bound: float,
           xp: ModuleType = jnp) -> tuple[ArrayLike, ArrayLike]:
    r"""The action and its score from the candidates' scores (pure; compiled and host episodes).

    "grid" and "gradient" (its starting point) take the best candidate; "parabola" the vertex
    $a = b\,(s_- - s_+)/(2(s_- - 2s_0 + s_+))$ of the parabola through the scores of $-b, 0, b$,
    clipped to $[-b, b]$, or the best of the three when the parabola is not concave.

    **Arguments:**

    - `rule`: "grid", "parabola" or "gradient".
    - `candidates`: (k, d_a) from `candidate_grid` [action unit].
    - `scores`: (k,) their expected measures [nats].
    - `bound`: $b$ [action unit].
    - `xp`: the array namespace (`jax.numpy` in compiled episodes, `numpy` on the host, where
      the arithmetic then stays in the scores' own precision).

    **Returns:** `(action, score)`: the action (d_a,) [action unit] and the best candidate's
    score [nats], as arrays of `xp`."""
    best = xp.argmax(scores)
    if rule != "parabola":
        return candidates[best], scores[best]
    s_lo, s_mid, s_hi = scores[0], scores[1], scores[2]
    curvature = s_lo - 2.0 * s_mid + s_hi
    vertex = bound * 0.5 * (s_lo - s_hi) / xp.where(curvature < 0, curvature, -1.0)
    a = xp.where(curvature < 0, xp.clip(vertex, -bound, bound), candidates[best, 0])
    return xp.reshape(a, (1,)), scores[best]


def require_bound(system: ControlSystem | DiscreteBase) -> float:
    """`system.action_bound` $b$, or an error: the candidates span $[-b, b]^{d_a}$.

    **Arguments:**

    - `system`: any system; its `action_bound` is read.

    **Returns:** $b$ as a float [action unit]; raises `EmpowermentError` when it is None."""
    if system.action_bound is None:
        raise EmpowermentError(f"system {system.name!r} has no action_bound; the controller needs a bounded "
                               "action box")
    return float(system.action_bound)


# ------------------------------------------------------------------------------- episodes

class Episode(NamedTuple):
    """One episode: `times` (n+1,) [s], `states` (n+1, d_x), `actions` (n, d_a) applied over
    each decision step, `scores` (n,) the best candidate's expected measure [nats]
    (for "gradient", that of the final action; for "plan", the plan's objective $J$, the
    measure summed over its segment ends)."""

    times: jax.Array
    states: jax.Array
    actions: jax.Array
    scores: jax.Array


def episode_metrics(episode: Episode, in_goal: ArrayLike, dt: float, last_s: float = 5.0) -> dict[str, float | None]:
    """Metrics of one episode as plain numbers.

    - `reached_at_s`: the time from which the state stays in the goal for good (None if it is
      not in the goal at the end);
    - `held_s`: the longest continuous time in the goal region;
    - `mean_abs_action_last_5s`: mean |a| over the last `last_s` seconds;
    - `action_energy`: $\\int|a|^2dt$ over the episode.

    **Arguments:**

    - `episode`: an `Episode`.
    - `in_goal`: a boolean array over its states (n+1,).
    - `dt`: the decision step [s].
    - `last_s`: the final window of the mean |a| [s] (default 5).

    **Returns:** the dict of the four metrics above (times in s, actions in the action unit,
    the energy in (action unit)² s)."""
    inside = np.asarray(in_goal, dtype=bool)
    actions = np.asarray(episode.actions)
    times = np.asarray(episode.times)
    n_last = max(1, int(round(last_s / dt)))
    longest, run = 0, 0
    for v in inside:
        run = run + 1 if v else 0
        longest = max(longest, run)
    if inside[-1]:
        outside = np.flatnonzero(~inside)
        first = 0 if outside.size == 0 else outside[-1] + 1
        reached = float(times[first])
    else:
        reached = None
    return {
        "reached_at_s": reached,
        "held_s": float(max(longest - 1, 0) * dt),
        "mean_abs_action_last_5s": float(np.mean(np.abs(actions[-n_last:]))),
        "action_energy": float(np.sum(actions**2) * dt),
    }


def summarize(system: ControlSystem | DiscreteBase, episode: Episode, controller: Controller) -> dict[str, Any]:
    """`episode_metrics` of `episode` with the goal region of the task of `system` (distance
    from the goal below its tolerance), the closest approach to the goal [rad] and when, and
    the task's excursions.

    **Arguments:**

    - `system`: the system the episode ran on; its `task` (or None) gives the goal.
    - `episode`: the `Episode`.
    - `controller`: the `Controller` it ran with (its decision step [s] is used).

    **Returns:** a dict of plain numbers: the `episode_metrics`, `goal` (a description, or None
    for a system without a task: never reached), `closest_to_upright_rad`, `closest_at_s` and
    each of the task's excursions (the largest |x_i| over the episode, in the state's units)."""
    task = getattr(system, "task", None)
    states = np.asarray(episode.states)
    if task is None:
        out = episode_metrics(episode, np.zeros(len(states), bool), controller.decision_dt)
        out["goal"] = None
        return out
    err = np.asarray(task.distance(states))
    out = episode_metrics(episode, err < task.goal_tolerance, controller.decision_dt)
    out["goal"] = f"upright within {task.goal_tolerance} rad"
    out["closest_to_upright_rad"] = float(np.min(err))
    out["closest_at_s"] = float(np.asarray(episode.times)[int(np.argmin(err))])
    for name, i in task.excursions:
        out[name] = float(np.max(np.abs(states[:, i])))
    for key in ("reached_at_s", "held_s", "closest_at_s"):  # 3.3, not 3.3000000000000003
        if out.get(key) is not None:
            out[key] = round(out[key], 9)
    return out
