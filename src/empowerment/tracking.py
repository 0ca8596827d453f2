r"""Rules executed on the host: a whole-trajectory plan (plan once, then re-solve a rolling
window), and any compiled rule as a stateful host policy (`HostDecider`).

A plan of tens of seconds cannot be followed open loop: the double pendulum's swing is
chaotic, and a defect of 1e-6 grows to order 1 within about 20 s (`empowerment.trajectory`).
`Tracker` is the decision rule `rules.Trajectory` runs on the host:

1. **Plan** (first decision, at the measured start $\hat x_0$): maximize
   $J = \sum_{k=1}^{N} \mathcal C^{T_e,T_a,\Delta T}(x_k)$ over a window of $W = N\tau$ seconds
   (`trajectory.build`, IPOPT), warm-started from the paper's greedy rule rolled out on the model
   over the window ("greedy", Fig. 4's traversal) or from a random pumping sequence ("pumping":
   square waves $\pm b$ with half-periods uniform in 0.3-1.5 s, drawn from the episode's seed).
2. **Follow** the plan's actions, one per segment of τ seconds (the decision step).
3. **Track**: every `track_every` seconds, re-solve the same window of $W$ seconds from the
   *measured* state (a rolling window: its end moves with the clock), warm-started from the rest
   of the current plan followed by its last state held with $a = 0$, for `track_iterations`
   IPOPT iterations with a small initial barrier ($\mu_0 = 10^{-4}$) and bound push, so a warm
   start at the bound stays there. The same compiled `Problem` serves every solve.

**No reward anywhere:** every solve maximizes the measure summed along the window, subject to
the dynamics, $|a| \le b$ and the measured start; no target, no distance to upright, no energy.
Once the plan has arrived at a maximum of the measure (upright for the double pendulum), the
rolling window's optimum is to stay there, so the same rule holds what it reached.

The model the plans are made on is the `ControlSystem` the rule is given; the plant can be that
system (simulated with noise) or anything that reports states in its coordinates.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks, _ipopt, trajectory
from .discretize import discretize
from .measure_spec import BoundMeasure
from .progress import Progress
from .systems import ControlSystem

__all__ = ["TRACK_OPTIONS", "TRAJECTORY_WARM_STARTS", "HostDecider", "Tracker", "greedy_rollout", "greedy_warm_policy", "pumping_actions", "reused", "shifted_plan"]

#: The first plan's warm starts: the greedy rule rolled out on the model, or random pumping.
TRAJECTORY_WARM_STARTS = ("greedy", "pumping")

#: IPOPT options of a tracking re-solve from a warm start: a small initial barrier parameter and
#: bound push keep the warm start (bang-bang actions at ±b included) where it is.
TRACK_OPTIONS = {"mu_init": 1e-4, "bound_push": 1e-8, "bound_frac": 1e-8}


def pumping_actions(segments: int, segment_s: float, bound: float, action_dim: int, seed: int) -> np.ndarray:
    r"""A random pumping sequence: square waves $\pm b$ (independent per action axis) whose
    half-periods are uniform in 0.3-1.5 s, drawn from `seed` (NumPy's PCG64).

    **Arguments:**

    - `segments`: N, the number of segments.
    - `segment_s`: τ [s], one segment.
    - `bound`: b [action unit].
    - `action_dim`: d_a.
    - `seed`: the seed (a non-negative integer).

    **Returns:** (N, d_a) actions, each ±b."""
    rng = np.random.default_rng(seed)
    out = np.empty((segments, action_dim))
    for i in range(action_dim):
        t, sign, k = 0.0, rng.choice((-1.0, 1.0)), 0
        while k < segments:
            t += rng.uniform(0.3, 1.5)
            end = min(segments, max(k + 1, int(round(t / segment_s))))
            out[k:end, i] = sign * bound
            k, sign = end, -sign
    return out


def shifted_plan(states: np.ndarray, actions: np.ndarray, done: int) -> tuple[np.ndarray, np.ndarray]:
    r"""The warm start of a re-solve `done` segments after a plan was made: the plan's states
    $x_{done+1}..x_N$ and actions $a_{done}..a_{N-1}$, then its last state held with $a = 0$ to
    keep the window's length.

    **Arguments:**

    - `states`: the plan's $x_0..x_N$, (N+1, d_x).
    - `actions`: the plan's $a_0..a_{N-1}$, (N, d_a).
    - `done`: segments executed since (0 ≤ done ≤ N).

    **Returns:** `(states (N, d_x), actions (N, d_a))`, the guess of $x_1..x_N$ and the actions."""
    n = actions.shape[0]
    st = np.concatenate([states[done + 1:], np.repeat(states[-1:], done, axis=0)])
    ac = np.concatenate([actions[done:], np.zeros((done, actions.shape[1]))])
    return st[:n], ac[:n]


class HostDecider:
    """A pure `(init, decide)` pair (`Rule.decider`) as a stateful host policy: `reset(seed)`,
    then `policy(x, key) -> (action, score)` once per decision, the memory kept in between."""

    def __init__(self, init: Callable, decide: Callable):
        self._init, self._decide = jax.jit(init), jax.jit(decide)
        self.memory = None

    def reset(self, seed: int) -> None:
        """Forget the memory; the next call starts it from the state it is given."""
        self.memory = None

    def __call__(self, x: ArrayLike, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jnp.asarray(x, dtype=float)
        if self.memory is None:
            self.memory = self._init(x)
        a, s, self.memory = self._decide(x, key, self.memory)
        return a, s


class Tracker:
    r"""The host decision rule of `rules.Trajectory` (module docstring): `tracker(x, key) ->
    (action, score)`, one call per segment of τ seconds, stateful (call `reset` before an episode;
    a `Tracker` is made fresh for each episode by `rules.Trajectory.host_policy`).

    **Arguments:**

    - `system`: the `ControlSystem` the plans are made on.
    - `score`: the measure $x \mapsto \mathcal C(x)$ [nats], pure JAX and differentiable.
    - `segments`, `segment_s`, `substeps`, `bound`: N, τ [s], RK4 steps per segment, b.
    - `warm`: "greedy" or "pumping" (the first plan's warm start).
    - `warm_policy`: for "greedy": `policy(x, key) -> (a, score)`, the greedy rule on the model,
      run every `warm_dt` seconds with the plant's RK4 of `warm_substeps` steps.
    - `warm_dt`, `warm_substeps`: that rollout's decision step [s] and RK4 steps per decision.
    - `plan_iterations`: IPOPT iterations of the first plan.
    - `track_every`: segments between re-solves (0: never, the plan is followed open loop).
    - `track_iterations`: IPOPT iterations of each re-solve.
    - `progress`: show the first plan's iterations on stderr.

    After an episode, `log` lists each solve: `(t [s], iterations, J [nats], constraint
    violation, wall [s])`; `plan_s` is the first plan's wall time (compilation included)."""

    def __init__(self, system: ControlSystem, score: Callable, *, segments: int, segment_s: float, substeps: int,
                 bound: float, warm: str, warm_policy: Callable | None, warm_dt: float, warm_substeps: int,
                 plan_iterations: int, track_every: int, track_iterations: int, progress: bool = False):
        _ipopt.casadi()  # the plan extra, named before any work
        self.system, self.score = system, score
        self.problem = reused(("problem", system, score, segments, segment_s, substeps, bound),
                               lambda: trajectory.build(system, score, segments=segments, segment_s=segment_s,
                                                        substeps=substeps, bound=bound))
        self.warm, self.warm_policy = warm, warm_policy
        self.warm_dt, self.warm_substeps = warm_dt, warm_substeps
        self.plan_iterations, self.track_every, self.track_iterations = plan_iterations, track_every, track_iterations
        self.progress = progress
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Forget the plan; the next call plans from the state it is given (`seed` draws a
        pumping warm start)."""
        self.seed, self.plan, self.done, self.elapsed, self.log, self.plan_s = int(seed), None, 0, 0, [], 0.0

    def _warm_start(self, x0: np.ndarray, note: Callable[[str], None]) -> tuple[np.ndarray | None, np.ndarray]:
        p = self.problem
        if self.warm == "pumping":
            return None, pumping_actions(p.segments, p.segment_s, p.bound, p.action_dim, self.seed)
        note(f"warm start: the greedy rule rolled out for {p.segments * p.segment_s:g} s on the model "
             "(compiling it first)")
        bar = Progress("trajectory warm start (greedy rule)", unit="segment", enabled=self.progress)
        out = greedy_rollout(self.system, self.warm_policy, x0, segments=p.segments, segment_s=p.segment_s,
                             decision_dt=self.warm_dt, substeps=self.warm_substeps, progress=bar)
        bar.close()
        return out

    def _solve(self, x: np.ndarray, states, actions, iterations: int, options: dict, callback=None):
        res = self.problem.solve(x, warm_states=states, warm_actions=actions, max_iter=iterations,
                                 ipopt_options=options, callback=callback)
        self.log.append((self.elapsed * self.problem.segment_s, res.iterations, res.objective,
                         res.constraint_violation, res.solve_s))
        self.plan, self.done = res, 0
        return res

    def _first_plan(self, x: np.ndarray) -> None:
        start = time.perf_counter()
        bar = Progress("trajectory plan (IPOPT)", unit="iteration", enabled=self.progress)
        states, actions = self._warm_start(x, lambda text: bar.resume(0, self.plan_iterations, text))
        p = self.problem
        bar.resume(0, self.plan_iterations, f"maximizing the measure summed over {p.segments} segments of "
                                            f"{p.segment_s:g} s (the first solve compiles its derivatives)")
        self._solve(x, states, actions, self.plan_iterations, {},
                    callback=lambda k, J, s, a: bar(min(k, self.plan_iterations), self.plan_iterations))
        bar.close()
        self.plan_s = time.perf_counter() - start
        self.first_status = self.plan.status

    def __call__(self, x: np.ndarray, key: jax.Array) -> tuple[np.ndarray, float]:
        x = np.asarray(x, float)
        if self.plan is None:
            self._first_plan(x)
        elif self.track_every and self.done >= self.track_every:
            states, actions = shifted_plan(self.plan.states, self.plan.actions, self.done)
            self._solve(x, states, actions, self.track_iterations, TRACK_OPTIONS)
        k = min(self.done, self.plan.actions.shape[0] - 1)
        self.done += 1
        self.elapsed += 1
        return self.plan.actions[k], float(self.plan.scores[k])

    def report(self) -> dict:
        """The episode's solver figures (plain numbers, for the summary): the first plan's
        `plan_s` (wall, compilation included), `plan_iterations`, `plan_objective` $J$ [nats],
        `plan_status` and `plan_constraint_violation`; the re-solves' count `track_solves` and
        their mean and largest wall time `track_mean_s`, `track_max_s` [s]."""
        if not self.log:
            return {}
        track = [entry[4] for entry in self.log[1:]]
        first = self.log[0]
        return {"plan_s": round(self.plan_s, 3), "plan_iterations": first[1], "plan_objective": first[2],
                "plan_status": self.first_status, "plan_constraint_violation": first[3],
                "track_solves": len(track), "track_mean_s": round(float(np.mean(track)), 4) if track else None,
                "track_max_s": round(float(np.max(track)), 4) if track else None}


def greedy_rollout(system: ControlSystem, policy: Callable, x0: np.ndarray, *, segments: int, segment_s: float,
                   decision_dt: float, substeps: int, progress: Callable[[int, int], None] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    r"""The greedy rule `policy` rolled out on the model for Nτ seconds from `x0` (deciding every
    `decision_dt` seconds, RK4 of `substeps` steps per decision, no noise), read at the segment
    boundaries: the states $x_1..x_N$ and each segment's mean action (a warm start).

    `progress(done, total)` is called after each segment (optional).

    **Returns:** `(states (N, d_x), actions (N, d_a))`."""
    per = _checks.steps_from_seconds("segment_s", segment_s, decision_dt)
    decide_and_step = reused(("greedy", system, policy, decision_dt, substeps),
                              lambda: _decide_and_step(system, policy, decision_dt, substeps))

    x, key = jax.numpy.asarray(x0, float), jax.random.PRNGKey(0)
    states, actions = [], []
    for k in range(segments):
        acc = 0.0
        for _ in range(per):
            a, x = decide_and_step(x, key)
            acc = acc + a
        states.append(x)
        actions.append(acc / per)
        if progress is not None:
            progress(k + 1, segments)
    return np.asarray(jax.device_get(states)), np.asarray(jax.device_get(actions))


def greedy_warm_policy(rule, system: ControlSystem, score: Callable, measure: str | None = None) -> Callable:
    """`rule.policy(system, score)` (a greedy rule), reused across episodes (`reused`); with
    `measure`, the score's measure replaced by that one (the warm start may climb another
    measure than the plan maximizes; `score` must then be a `BoundMeasure`)."""
    if measure is not None:
        if not isinstance(score, BoundMeasure):
            raise _checks.EmpowermentError("trajectory_warm_measure needs the score as a MeasureSpec bound to the "
                                           "system (MeasureSpec(...).bind(system)), to replace its measure")
        score = score.spec.replace(measure=measure).bind(system)
    return reused(("policy", system, score, rule), lambda: rule.policy(system, score))


def _decide_and_step(system: ControlSystem, policy: Callable, decision_dt: float, substeps: int) -> Callable:
    model = discretize(system, dt=decision_dt, method="rk4", substeps=substeps)
    zero = np.zeros(model.noise_dim)

    @jax.jit
    def decide_and_step(x, key):
        a, _ = policy(x, key)
        return a, model.step(x, a, zero, model.params)

    return decide_and_step


_REUSED: dict = {}


def reused(key: tuple, make: Callable):
    """`make()` once per key (the last 4 kept): a `Problem`, a greedy policy or its compiled
    rollout serves every episode of the same system, measure and settings, so a second episode
    compiles nothing. `key[1]` is the system, compared by identity (the cache holds it, so its id
    is not reused while cached); the other entries by equality."""
    tag = tuple(id(k) if isinstance(k, ControlSystem) else k for k in key)
    hit = _REUSED.get(tag)
    if hit is None or hit[0] is not key[1]:
        hit = _REUSED[tag] = (key[1], make())
        while len(_REUSED) > 4:
            _REUSED.pop(next(iter(_REUSED)))
    return hit[1]
