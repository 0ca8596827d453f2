r"""The empowerment-maximizing controller as small frozen objects, and what every episode shares.

A `Controller` is composed of

* `measure`: the `MeasureSpec` the candidates are scored by (`DEFAULT_MEASURE` by default:
  empowerment, $t_e$ = 0.5 s at $\Delta t$ = 0.1 s, P = 40 (N·m)² s, unit observation noise and
  Q = 1 (N·m)²/s: the authors' script's numbers read in the library's units, about 10× the
  script's power and process noise; `SCRIPT_MEASURE` is the script's own channel, converted by
  `measure_spec.from_script_units`);
* `rule`: the decision rule, a `rules.Rule` (`Parabola()` by default: the paper's greedy rule
  as the authors' script runs it; `Grid`, `Gradient`, or the receding-horizon `Plan`);
* `plant`: the `SimulatedPlant` a compiled episode integrates (decision step, integrator,
  plant noise); a simulator that steps itself (`control.HostPlant`) replaces it;
* `catch`: None (the paper's rule alone) or a `catch.Catch` such as `catch.LQRCatch` (an
  extension, not the paper's rule).

`Controller.with_settings` changes any of them by flat names (`horizon=1.0`, `rule="grid"`,
`n_candidates=5`, `plan_segments=10`, `sim_noise=0.01`, ...), the names of the CLI's flags.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError
from ._version import __version__
from .catch import Catch
from .discretize import INTEGRATORS
from .landscape import cf_global_attributes, flat_attributes, require_xarray
from .measure_spec import MeasureSpec
from .rules import (
    FLAT_NAMES,
    PLAN_OBJECTIVES,
    RULES,
    Parabola,
    Rule,
    build_rule,
    candidate_grid,
    flat_names,
    require_bound,
)
from .systems import ControlSystem, DiscreteBase

__all__ = ["DEFAULT_MEASURE", "PLAN_OBJECTIVES", "RULES", "SCRIPT_MEASURE", "Controller", "Episode",
           "SimulatedPlant", "candidate_grid", "default_controller", "episode_dataset", "episode_metrics", "require_bound",
           "summarize"]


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

    @property
    def integration_step(self) -> float:
        """h = `decision_dt/sim_substeps` [s], the plant's integration step."""
        return self.decision_dt / self.sim_substeps

    def at_decision_step(self, decision_dt: float) -> SimulatedPlant:
        """This plant deciding every `decision_dt` seconds with the same integration step h
        (`decision_dt` must be a whole number of h)."""
        substeps = _checks.steps_from_seconds("decision step (the plant's integration step must divide it)",
                                              decision_dt, self.integration_step)
        return dataclasses.replace(self, decision_dt=decision_dt, sim_substeps=substeps)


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

_MEASURE_NAMES = frozenset(f.name for f in dataclasses.fields(MeasureSpec))
_PLANT_NAMES = frozenset(f.name for f in dataclasses.fields(SimulatedPlant))
_WHOLE = {"measure": MeasureSpec, "rule": Rule, "plant": SimulatedPlant}


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller, composed of small frozen parts (see the module docstring).

    **Arguments:**

    - `measure`: the `MeasureSpec` the candidates are scored by (its `dt` must be set; default
      `DEFAULT_MEASURE`).
    - `rule`: the decision `rules.Rule` (default `rules.Parabola()`).
    - `plant`: the `SimulatedPlant` of compiled episodes (default `SimulatedPlant()`).
    - `catch`: None (default: the paper's rule alone) or a `catch.Catch` such as
      `catch.LQRCatch()`.

    `with_settings` changes fields by their flat names."""

    measure: MeasureSpec = DEFAULT_MEASURE
    rule: Rule = Parabola()
    plant: SimulatedPlant = SimulatedPlant()
    catch: Catch | None = None

    def __post_init__(self):
        for name, cls in _WHOLE.items():
            if not isinstance(getattr(self, name), cls):
                raise EmpowermentError(f"Controller {name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if self.catch is not None and not isinstance(self.catch, Catch):
            raise EmpowermentError(f"catch must be None or a catch object such as empowerment.catch.LQRCatch(), "
                                   f"got {self.catch!r}")
        if self.measure.dt is None:
            raise EmpowermentError("the controller's measure needs its step: MeasureSpec(dt=...)")
        fixed = self.rule.decision_step()
        if fixed is not None and not np.isclose(fixed, self.plant.decision_dt, rtol=1e-9, atol=0):
            raise EmpowermentError(
                f"rule={self.rule.name!r} decides once per segment: decision_dt must equal its segment "
                f"{self.rule.segment_source()} = {fixed:g} s, got decision_dt = {self.plant.decision_dt:g} s")

    @classmethod
    def from_settings(cls, **settings: Any) -> Controller:
        """`Controller().with_settings(**settings)`."""
        return cls().with_settings(**settings)

    def with_settings(self, **settings: Any) -> Controller:
        """A copy with fields changed by their flat names: any field of `MeasureSpec`
        (`measure="kicked-cef"`, `horizon`, `dt`, `power`, ...), `rule` (a name: "grid",
        "parabola", "gradient", "plan", "trajectory") and the rule's settings (`lookahead`, `n_candidates`,
        `plan_segments`, ...; `rules.FLAT_NAMES`), any field of `SimulatedPlant`
        (`decision_dt`, `sim_noise`, ...), or a whole part (`measure=MeasureSpec(...)`,
        `rule=rules.Grid(...)`, `plant=...`, `catch=...`).

        Changing the rule keeps the settings the new rule shares with the old one. A rule that
        fixes its decision step (`Plan`: τ = `plan_horizon/plan_segments`; `Trajectory`:
        `trajectory_segment`) sets the plant's
        `decision_dt` to it unless one is given, with the plant's integration step kept (τ must
        be a whole number of it)."""
        whole = {k: v for k, v in settings.items()
                 if k == "catch" or k in _WHOLE and isinstance(v, _WHOLE[k]) and not isinstance(v, str)}
        flat = {k: v for k, v in settings.items() if k not in whole}
        measure = {k: v for k, v in flat.items() if k in _MEASURE_NAMES}
        plant = {k: v for k, v in flat.items() if k in _PLANT_NAMES}
        rule_settings = {k: v for k, v in flat.items() if k not in measure and k not in plant and k != "rule"}
        changed = {name: whole.get(name, getattr(self, name)) for name in (*_WHOLE, "catch")}
        if measure:
            changed["measure"] = changed["measure"].replace(**measure)
        if "rule" in flat or rule_settings:
            changed["rule"] = build_rule(changed["rule"], flat.get("rule"), rule_settings)
        if plant:
            changed["plant"] = dataclasses.replace(changed["plant"], **plant)
        fixed = changed["rule"].decision_step()
        if fixed is not None and "decision_dt" not in plant and "plant" not in whole:
            changed["plant"] = changed["plant"].at_decision_step(fixed)
        return Controller(**changed)

    @property
    def decision_dt(self) -> float:
        """The time between decisions [s] (the simulated plant's step)."""
        return self.plant.decision_dt

    def settings(self) -> dict[str, Any]:
        """Every setting as a plain nested dict (for JSON output): `measure`, `decision` (the
        rule's name and settings), `plant` and `catch`."""
        out = {"measure": dataclasses.asdict(self.measure), "decision": self.rule.settings(),
               "plant": dataclasses.asdict(self.plant)}
        out["catch"] = None if self.catch is None else self.catch.settings()
        return out


def default_controller(system: ControlSystem | DiscreteBase | None = None, **changes: Any) -> Controller:
    """The controller that works for `system`: its task's `controller` settings over the
    library's defaults, then `changes`.

    **Arguments:**

    - `system`: any system, or None; its `task.controller` settings are used (none for None or
      a system without a task: the library's defaults alone).
    - `**changes`: flat `Controller.with_settings` names and values, e.g. `horizon=1.0` [s],
      `rule="grid"`, applied last. A task's setting of its own rule (the cart-pole's
      `lookahead`) is left out when `changes` choose a rule that does not have it.

    **Returns:** the `Controller`."""
    task = None if system is None else system.task
    base = {} if task is None else task.controller_settings
    if "rule" in changes:
        others = {k for k in base if k not in _MEASURE_NAMES | _PLANT_NAMES | {"rule", "catch"}}
        base = {k: v for k, v in base.items() if k not in others or k in _rule_names(changes["rule"])}
    return Controller().with_settings(**{**base, **changes})


def _rule_names(rule: Any) -> tuple[str, ...]:
    if isinstance(rule, Rule):  # a user's own Rule subclass too
        return flat_names(type(rule))
    return FLAT_NAMES.get(rule, ())


# ------------------------------------------------------------------------------- episodes

class Episode(NamedTuple):
    """One episode: `times` (n+1,) [s], `states` (n+1, d_x), `actions` (n, d_a) applied over
    each decision step, `scores` (n,) the best candidate's expected measure [nats]
    (for "gradient", that of the final action; for "plan", the plan's objective $J$, the
    measure summed over its segment ends; for "trajectory", the measure at the state the plan
    reaches at the segment's end)."""

    times: jax.Array
    states: jax.Array
    actions: jax.Array
    scores: jax.Array

    def to_xarray(self, system: ControlSystem | DiscreteBase | None = None, *, settings: dict | None = None,
                  summary: dict | None = None) -> Any:
        """This episode as a labelled `xarray.Dataset`: what `empowerment control --out DIR`
        writes in `episode.nc` (`episode_dataset`; needs the `plots` extra).

        **Arguments:**

        - `system`: the system it ran on, for the state names and units, the action unit and
          the name (None: states `x0`, `x1`, ... and actions without units).
        - `settings`: the run's settings, one attribute each (nested keys joined by "_"); the
          CLI writes `{"controller": result["settings"], "x0": ..., "duration_s": ...,
          "seed": ...}` from `control.run`'s result.
        - `summary`: metrics (e.g. `control.run`'s result or `summarize`), as attributes
          `summary_<key>`.

        **Returns:** the Dataset: dims `time` (n+1,) and `step` (n,), both coordinates [s]; one
        variable per state component, named and in units as the system's; `action` (or
        `action_0`, `action_1`, ... for several) [action unit] and `score` [nats] over the
        steps; global attributes: the CF ones, `system`, `library`, `library_version`, the
        settings and the summary. The values are the episode's, bit for bit.

        **Example:**

            from empowerment import control
            episode, result = control.run(emp.systems.pendulum(), duration=0.05)
            ds = episode.to_xarray(emp.systems.pendulum(), summary=result)
            ds["theta"].attrs["units"]       # 'rad'
        """
        return episode_dataset(self, system, settings=settings, summary=summary)


def episode_dataset(episode: Episode, system: ControlSystem | DiscreteBase | None = None, *,
                    settings: dict | None = None, summary: dict | None = None) -> Any:
    """The labelled `xarray.Dataset` of one `Episode` (`Episode.to_xarray`, and `episode.nc`
    of the CLI): dims `time` and `step` [s], units in attrs, settings and `summary_*` metrics
    as global attributes (`landscape.flat_attributes`, after the CF ones).

    **Arguments:**

    - `episode`: one episode (`states` (n+1, d_x); a batch is refused: index it first).
    - `system`: the system for names and units (None: `x0`, `x1`, ..., no units).
    - `settings`, `summary`: dicts of attributes (None: none).

    **Returns:** the Dataset described at `Episode.to_xarray`."""
    xr = require_xarray()
    t, s, a = (np.asarray(f) for f in (episode.times, episode.states, episode.actions))
    if s.ndim != 2 or a.ndim != 2:
        raise EmpowermentError(f"to_xarray labels one episode (states (n+1, d_x)), got states of shape {s.shape}: "
                               "index a batch of episodes first")
    name, names, units, action_units = _labels(system, s.shape[1])
    data = {n: ("time", s[:, i], {"units": u or "1"}) for i, (n, u) in enumerate(zip(names, units))}
    for j in range(a.shape[1]):
        data[f"action_{j}" if a.shape[1] > 1 else "action"] = ("step", a[:, j], {"units": action_units or "1",
                                                                               "long_name": "action held over the step"})
    data["score"] = ("step", np.asarray(episode.scores), {"units": "1", "information_unit": "nats",
                                                          "long_name": "best candidate's expected measure [nats]"})
    ds = xr.Dataset(data, coords={"time": ("time", t, {"units": "s", "long_name": "time since the episode's start",
                                                       "axis": "T"}),
                                  "step": ("step", t[:-1], {"units": "s", "long_name": "start of the decision step"})})
    ds.attrs.update({**cf_global_attributes(f"episode of {name}"), "system": name,
                     "library": "empowerment", "library_version": __version__,
                     **flat_attributes(settings or {}), **flat_attributes(summary or {}, "summary_")})
    return ds


def _labels(system, state_dim: int) -> tuple[str, tuple, tuple, str]:
    """(name, state names, state units, action units) of `system`; for None: "none", `x0`,
    `x1`, ... (the systems' default names) and no units."""
    if system is None:
        return "none", tuple(f"x{i}" for i in range(state_dim)), ("",) * state_dim, ""
    return system.name, tuple(system.state_names), tuple(system.state_units), system.action_units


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


def angle_limit(task) -> float:
    r"""The largest |link angle| [rad] that float64 places within the task's goal tolerance:
    tol/ε (9·10¹⁴ rad for 0.2 rad). Beyond it the spacing of floats exceeds the tolerance, the
    wrap to (-π, π] is rounding noise, and a "reached" would be chance."""
    return task.goal_tolerance / np.finfo(float).eps


def first_unplaceable(task, states: ArrayLike) -> int | None:
    """The index of the first of `states` (..., d_x) with a link angle beyond `angle_limit`
    (or not finite), or None."""
    with np.errstate(over="ignore", invalid="ignore"):
        angles = np.abs((np.asarray(states, float) - np.asarray(task.goal, float)) @ np.asarray(task.link_angles,
                                                                                                  float).T)
    far = ~np.all(angles <= angle_limit(task), axis=-1).reshape(-1)
    return int(np.argmax(far)) if far.any() else None


def _require_meaningful_states(system: ControlSystem | DiscreteBase, episode: Episode) -> None:
    """Refuse to summarize an episode whose states say nothing: a NaN or ±inf state (the
    dynamics overflowed), or, with a task, a link angle beyond `angle_limit`. The error gives
    the first such time [s]."""
    states = np.asarray(episode.states, dtype=float)
    times = np.asarray(episode.times)
    bad = ~np.all(np.isfinite(states), axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        raise EmpowermentError(f"the episode's state is not finite from t = {float(times[k]):.6g} s (step {k}): the "
                               "dynamics overflowed, so nothing is reported; lower the noise (sim_noise) or start "
                               "closer (x0)")
    k = None if system.task is None else first_unplaceable(system.task, states)
    if k is not None:
        raise EmpowermentError(f"the episode's state at t = {float(times[k]):.6g} s ({states[k].tolist()}) has a link "
                               f"angle beyond {angle_limit(system.task):.3g} rad, where float64 cannot place it within "
                               f"the goal tolerance {system.task.goal_tolerance} rad: the plant blew up, so nothing is "
                               "reported; lower the noise (sim_noise) or start closer (x0)")


def summarize(system: ControlSystem | DiscreteBase, episode: Episode, controller: Controller) -> dict[str, Any]:
    """`episode_metrics` of `episode` with the goal region of the task of `system` (distance
    from the goal below its tolerance), the closest approach to the goal [rad] and when, and
    the task's excursions.

    **Arguments:**

    - `system`: the system the episode ran on; its `task` (or None) gives the goal.
    - `episode`: the `Episode`.
    - `controller`: the `Controller` it ran with (its decision step [s] is used).

    An episode whose states are not finite, or too large to place within the goal tolerance,
    is refused (`first_unplaceable`): it has no reached or held time to report.

    **Returns:** a dict of plain numbers: the `episode_metrics`, `goal` (a description, or None
    for a system without a task: never reached), `closest_to_upright_rad`, `closest_at_s` and
    each of the task's excursions (the largest |x_i| over the episode, in the state's units)."""
    task = system.task
    states = np.asarray(episode.states)
    _require_meaningful_states(system, episode)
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
