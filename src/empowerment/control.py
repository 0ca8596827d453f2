r"""The greedy empowerment-maximizing controller (the paper's eq. EmpOptAction) and episodes.

At every decision step the controller scores candidate actions by the expected measure of the
state they lead to,

$$a^* = \arg\max_{a\in\mathcal A}\ \mathbb E_\eta\,\mathcal C\big(x(t + \Delta t')\big),$$

where $x(t+\Delta t')$ is the state reached by holding $a$ for the lookahead $\Delta t'$ from
the current state, with process noise $\eta$ sampled `noise_samples` times (seeded), and then
applies $a^*$ to the true simulation for one decision step. Candidate rules:

* "grid" — `n_candidates` evenly spaced actions over the box $[-b, b]^{d_a}$ (per axis);
* "parabola" — the authors' rule: score $-b, 0, b$, take the vertex of the parabola through
  the three scores, clipped to $[-b, b]$ (the best of the three if the parabola is convex);
* "gradient" — start from the best grid candidate and take `gradient_steps` projected,
  normalized ascent steps on the differentiable score.

A whole episode is one `lax.scan`; `run_episodes` vmaps over initial states and seeds.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from . import catch as _catch
from .catch import CATCHES
from ._checks import EmpowermentError
from .discretize import INTEGRATORS, discretize
from .measures import MEASURES, generalized_empowerment, named_window
from .systems._base import ControlSystem

RULES = ("grid", "parabola", "gradient")
EPISODE_UNROLL = 4  # decision steps per loop iteration of an episode, for d_x <= 2


def episode_unroll(state_dim: int) -> int:
    """Decision steps per loop iteration. Unrolling cuts loop overhead (the pendulum's 30 s
    episode needs it to stay under 0.3 s) but XLA's compile time grows faster than the body:
    for the 4-D double pendulum, unroll 4 compiled in 239 s against 44 s for unroll 1 (same
    loaded 2-core machine) while running only 1.35x faster. So 4-D and larger systems run
    one decision per iteration."""
    return EPISODE_UNROLL if state_dim <= 2 else 1


@dataclasses.dataclass(frozen=True)
class Controller:
    r"""Every choice of the empowerment-maximizing controller, with defaults that work for
    the pendulum (see each system's `default_controller`).

    **Measure:** `measure` ("empowerment", "kicked-cef", "controlled-lyapunov"), `horizon`
    t_e [s], `dt` Δt of its discretization [s], `integrator` of the measure's model, `power`
    P, `obs_noise` (variance), `process_noise` (intensity Q, used both in the measure and in
    the expectation over η), `observation` (None: the system's own).

    **Decision:** `lookahead` Δt' [s] a candidate is held before scoring, `lookahead_dt` the
    step of that rollout [s], `rule`, `n_candidates` (grid and gradient start),
    `gradient_steps`, `noise_samples` M and `lookahead_noise`, the Wiener intensity of the
    noise η sampled in the lookahead rollouts (0: a deterministic rollout, and M is moot).

    **True simulation:** `decision_dt` [s] between decisions, `sim_integrator`,
    `sim_substeps` per decision step, `sim_noise` (Wiener intensity of the true plant's
    process noise; 0 for deterministic).

    **Optional extension, not the paper's rule:** `catch` None (default: the greedy rule alone)
    or "lqr": the "LQR catch" of `empowerment.catch` — once the state enters the estimated
    region of attraction $\delta x^\top S\,\delta x < c$ of a clipped LQR about upright
    (`catch_level` c; None: the calibrated `catch.CATCH_LEVELS` of the built-in system), the
    clipped LQR acts instead of the greedy rule (same bound), until $V > $ `catch_release` × c.
    """

    measure: str = "empowerment"
    horizon: float = 0.5
    dt: float = 0.1
    integrator: str = "rk4"
    power: float = 40.0
    obs_noise: float = 1.0
    process_noise: float = 1.0
    observation: tuple[int, ...] | None = None
    lookahead: float = 0.4
    lookahead_dt: float = 0.01
    rule: str = "parabola"
    n_candidates: int = 3
    gradient_steps: int = 5
    noise_samples: int = 1
    lookahead_noise: float = 0.0
    decision_dt: float = 0.01
    sim_integrator: str = "rk4"
    sim_substeps: int = 10
    sim_noise: float = 0.0
    catch: str | None = None
    catch_level: float | None = None
    catch_release: float = 10.0

    def __post_init__(self):
        _checks.choice("measure", self.measure, MEASURES)
        _checks.choice("rule", self.rule, RULES)
        _checks.choice("integrator", self.integrator, INTEGRATORS)
        _checks.choice("sim_integrator", self.sim_integrator, INTEGRATORS)
        if self.catch not in CATCHES:
            raise EmpowermentError(f"catch must be one of {CATCHES}, got {self.catch!r}")
        if self.catch_level is not None:
            _checks.positive_float("catch_level", self.catch_level)
        if not (isinstance(self.catch_release, (int, float)) and self.catch_release >= 1.0):
            raise EmpowermentError(f"catch_release must be a number >= 1, got {self.catch_release!r}")
        for name in ("horizon", "dt", "lookahead_dt", "decision_dt"):
            _checks.positive_float(name, getattr(self, name))
        for name in ("power", "process_noise", "sim_noise", "lookahead", "lookahead_noise"):
            _checks.nonnegative_float(name, getattr(self, name))
        _checks.positive_float("obs_noise", self.obs_noise)
        for name, lo in (("n_candidates", 2), ("noise_samples", 1), ("sim_substeps", 1), ("gradient_steps", 0)):
            _checks.step_count(name, getattr(self, name), lo)
        if self.rule == "parabola" and self.n_candidates != 3:
            raise EmpowermentError("rule='parabola' uses exactly 3 candidates; set n_candidates=3")
        _checks.steps_from_seconds("horizon", self.horizon, self.dt)
        if self.lookahead > 0:
            _checks.steps_from_seconds("lookahead", self.lookahead, self.lookahead_dt)

    def replace(self, **changes) -> "Controller":
        return dataclasses.replace(self, **changes)

    def settings(self) -> dict:
        """The settings as a plain dict (for JSON output)."""
        return dataclasses.asdict(self)


class Episode(NamedTuple):
    """One episode: `times` (n+1,) [s], `states` (n+1, d_x), `actions` (n, d_a) applied over
    each decision step, `scores` (n,) the best candidate's expected measure [nats]
    (for "gradient", that of the final action)."""

    times: jax.Array
    states: jax.Array
    actions: jax.Array
    scores: jax.Array


def _candidate_grid(bound: float, n: int, action_dim: int):
    axis = jnp.linspace(-bound, bound, n)
    mesh = jnp.meshgrid(*([axis] * action_dim), indexing="ij")
    return jnp.stack([m.ravel() for m in mesh], axis=-1)


def make_policy(system: ControlSystem, controller: Controller):
    """The decision rule as a pure function `policy(x, key) -> (action, score)`."""
    if not isinstance(system, ControlSystem):
        raise EmpowermentError("the controller needs a continuous-time ControlSystem (it discretizes it twice: "
                               "for the measure and for the true simulation)")
    c = controller
    bound = system.action_bound
    if bound is None:
        raise EmpowermentError(f"system {system.name!r} has no action_bound; the controller needs a bounded action box")
    model_sys = system if c.observation is None else system.replace(observation=c.observation)
    model = discretize(model_sys, dt=c.dt, method=c.integrator)
    T_e = _checks.steps_from_seconds("horizon", c.horizon, c.dt)
    T_a, delta_T = named_window(c.measure, T_e)
    rollout = discretize(system, dt=c.lookahead_dt, method="rk4")
    n_look = 0 if c.lookahead == 0 else _checks.steps_from_seconds("lookahead", c.lookahead, c.lookahead_dt)
    dw = system.noise_dim
    noise_scale = np.sqrt(c.lookahead_noise / c.lookahead_dt)

    def measure(x):
        return generalized_empowerment(model, x, T_e=T_e, T_a=T_a, delta_T=delta_T, power=c.power,
                                       obs_noise=c.obs_noise, process_noise=c.process_noise)

    def reached(x, a, key):
        # Hold `a` for the lookahead with the sampled process noise.
        if n_look == 0:
            return x
        if c.lookahead_noise == 0:
            return jax.lax.scan(lambda y, _: (rollout.step(y, a, jnp.zeros(dw), rollout.params), None),
                                x, None, length=n_look)[0]
        w = noise_scale * jax.random.normal(key, (n_look, dw))

        def body(y, wk):
            return rollout.step(y, a, wk, rollout.params), None

        y, _ = jax.lax.scan(body, x, w, unroll=min(n_look, 10))
        return y

    def score(x, a, key):
        if c.lookahead_noise == 0:  # deterministic rollout: one sample, no random numbers
            return measure(reached(x, a, key))
        keys = jax.random.split(key, c.noise_samples)
        return jnp.mean(jax.vmap(lambda k: measure(reached(x, a, k)))(keys))

    grid = _candidate_grid(bound, c.n_candidates, system.action_dim)

    def policy(x, key):
        # Common random numbers: every candidate sees the same noise samples.
        scores = jax.vmap(lambda a: score(x, a, key))(grid)
        best = jnp.argmax(scores)
        if c.rule == "grid":
            return grid[best], scores[best]
        if c.rule == "parabola":
            s_lo, s_mid, s_hi = scores[0], scores[1], scores[2]
            curvature = s_lo - 2.0 * s_mid + s_hi
            vertex = bound * 0.5 * (s_lo - s_hi) / jnp.where(curvature < 0, curvature, -1.0)
            a = jnp.where(curvature < 0, jnp.clip(vertex, -bound, bound), grid[best, 0])
            return a[None], scores[best]
        # gradient ascent from the best grid point, step halving each iteration
        a = grid[best]
        grad_fn = jax.grad(lambda a: score(x, a, key))
        step = bound / (c.n_candidates - 1)
        for i in range(c.gradient_steps):
            g = grad_fn(a)
            a = jnp.clip(a + step * 0.5**i * g / (jnp.linalg.norm(g) + 1e-30), -bound, bound)
        return a, score(x, a, key)

    return policy


def run_episode(system: ControlSystem, x0, controller: Controller = Controller(), duration: float = 30.0,
                seed: int | jax.Array = 0) -> Episode:
    """Simulate one episode of `duration` seconds from `x0`, compiled as one `lax.scan`.

    `seed` seeds both the expectation's noise samples and the true plant's noise."""
    x0 = _checks.state_vector(x0, system.state_dim, "x0")
    n = _checks.steps_from_seconds("duration", duration, controller.decision_dt)
    key = jax.random.PRNGKey(seed) if np.ndim(seed) == 0 and not isinstance(seed, jax.Array) else seed
    return _episode_jit(system, x0, key, controller=controller, n=n)


def run_episodes(system: ControlSystem, x0s, seeds, controller: Controller = Controller(),
                 duration: float = 30.0) -> Episode:
    """Many episodes in one compiled call: vmap over initial states (k, d_x) and seeds (k,)."""
    x0s = jnp.asarray(x0s, dtype=float)
    if x0s.ndim != 2 or x0s.shape[1] != system.state_dim:
        raise EmpowermentError(f"x0s must have shape (k, {system.state_dim}), got {x0s.shape}")
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds))
    if keys.shape[0] != x0s.shape[0]:
        raise EmpowermentError(f"need one seed per initial state: {keys.shape[0]} seeds for {x0s.shape[0]} states")
    n = _checks.steps_from_seconds("duration", duration, controller.decision_dt)
    # Episodes are independent: split them evenly over the local devices (one per core with
    # `use_cpu_cores`), dispatch asynchronously, and gather.
    devices = jax.local_devices()
    observed = system.observed_dim if controller.observation is None else len(controller.observation)
    if observed > 2:  # the measure's eigenvalues come from LAPACK: one device (see landscape.calls_lapack)
        devices = devices[:1]
    parts = np.array_split(np.arange(x0s.shape[0]), min(len(devices), x0s.shape[0]))
    # Slice on the host: indexing a device array would queue behind the first device's work.
    x0s_host, keys_host = np.asarray(x0s), np.asarray(keys)
    outs = [_episodes_jit(system, jax.device_put(x0s_host[idx], dev), jax.device_put(keys_host[idx], dev),
                          controller=controller, n=n) for idx, dev in zip(parts, devices)]
    if len(outs) == 1:
        return outs[0]
    return jax.tree_util.tree_map(lambda *leaves: jnp.concatenate([np.asarray(v) for v in leaves]), *outs)


def _episode(system, x0, key, *, controller, n):
    # `system` is a traced pytree argument: one compiled program serves every system with the
    # same functions and shapes, whatever its parameter values.
    c = controller
    policy = make_policy(system, c)
    plant = discretize(system, dt=c.decision_dt, method=c.sim_integrator, substeps=c.sim_substeps)
    plant_noise = np.sqrt(c.sim_noise / c.decision_dt)
    noisy_plant = c.sim_noise > 0
    unroll = episode_unroll(system.state_dim)

    def decide_and_step(x, k, catch_to=None):
        k_policy, k_plant = jax.random.split(k) if noisy_plant else (k, None)
        a, s = policy(x, k_policy)
        if catch_to is not None:
            a = catch_to(a)
        if noisy_plant:
            w = plant_noise * jax.random.normal(k_plant, (system.noise_dim,))
        else:
            w = jnp.zeros(system.noise_dim, dtype=x.dtype)
        return plant.step(x, a, w, plant.params), a, s

    keys = jax.random.split(key, n)
    if c.catch is None:  # the paper's rule alone
        def body(x, k):
            xn, a, s = decide_and_step(x, k)
            return xn, (xn, a, s)

        _, (xs, actions, scores) = jax.lax.scan(body, x0, keys, unroll=unroll)
    else:  # the optional LQR catch (not the paper's rule): the latch rides in the carry
        catch_action, catch_value, level = _catch.make_catch(system, c.decision_dt, c.catch_level)

        def body_catch(carry, k):
            x, caught = carry
            caught = _catch.latch(caught, catch_value(x), level, c.catch_release)
            xn, a, s = decide_and_step(x, k, lambda a_greedy: jnp.where(caught, catch_action(x), a_greedy))
            return (xn, caught), (xn, a, s)

        _, (xs, actions, scores) = jax.lax.scan(body_catch, (x0, jnp.asarray(False)), keys, unroll=unroll)
    times = jnp.arange(n + 1) * c.decision_dt
    return Episode(times, jnp.concatenate([x0[None], xs]), actions, scores)


_episode_jit = jax.jit(_episode, static_argnames=("controller", "n"))
def _episodes(system, x0s, keys, *, controller, n):
    return jax.vmap(lambda x0, key: _episode(system, x0, key, controller=controller, n=n))(x0s, keys)


_episodes_jit = jax.jit(_episodes, static_argnames=("controller", "n"))


# ------------------------------------------------------------------------------- metrics

def wrap_angle(theta):
    """Angle wrapped to (−π, π]."""
    return jnp.pi - jnp.mod(jnp.pi - theta, 2 * jnp.pi)


def upright_error(system_name: str, states):
    """Distance from upright [rad] for the built-in systems (max over links)."""
    s = jnp.asarray(states)
    if system_name == "pendulum":
        return jnp.abs(wrap_angle(s[..., 0]))
    if system_name == "double-pendulum":
        return jnp.maximum(jnp.abs(wrap_angle(s[..., 0])), jnp.abs(wrap_angle(s[..., 0] + s[..., 1])))
    if system_name == "cart-pole":
        return jnp.abs(wrap_angle(s[..., 1]))
    raise EmpowermentError(f"no goal region defined for system {system_name!r}")


GOAL_TOLERANCE = {"pendulum": 0.2, "double-pendulum": 0.3, "cart-pole": 0.3}


def episode_metrics(episode: Episode, in_goal, dt: float, last_s: float = 5.0) -> dict:
    """Metrics of one episode as plain numbers.

    - `reached_at_s`: the time from which the state stays in the goal for good (None if it is
      not in the goal at the end);
    - `held_s`: the longest continuous time in the goal region;
    - `mean_abs_action_last_5s`: mean |a| over the last `last_s` seconds;
    - `action_energy`: $\\int|a|^2dt$ over the episode.

    `in_goal` is a boolean array over the episode's states."""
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


# ------------------------------------------------------------------------------- defaults

#: The state "hanging at rest" of each built-in system (the start of every swing-up).
HANGING = {"pendulum": (np.pi, 0.0), "double-pendulum": (np.pi, 0.0, 0.0, 0.0), "cart-pole": (0.0, np.pi, 0.0, 0.0)}

#: Controller settings that work for each built-in system (measured in the README's table).
DEFAULT_CONTROLLERS = {
    "pendulum": Controller(),
    # Cart-pole: measured from HANGING at rest, 30 s, deterministic plant: upright (< 0.3 rad) from
    # 16.54 s and held to the end (13.46 s), cart excursion 1.53 m. With sim_noise=1e-3, seeds 0-3:
    # reached 15.5-17.8 s, held 12.2-14.5 s, excursion 1.2-7.2 m. (Observing the full state, or
    # lookahead 0.2 s, stalls at a ~1.2 rad swing; empowerment/kicked-cef stay at rest.)
    "cart-pole": Controller(measure="controlled-lyapunov", horizon=1.0, observation=(1, 3), lookahead=0.1,
                            process_noise=0.1),
    # Double pendulum: no entry. No setting tried reached upright and held it (best: 0.036 rad for
    # 0.16 s); from 0.005 rad off upright the greedy rule falls in ~2.2 s in every setting tried.
    # The optional LQR catch (catch="lqr", an extension, not the paper's rule) did not help either:
    # its region (V < 51.2) is never entered; closest swing-up (controlled-lyapunov, t_e 1 s,
    # observing the angles, lookahead 0.1-0.15 s, Q = 0.1) passes at V = 5.8 c (0.007-0.07 rad
    # from upright, but too fast): 0 of 8 episodes caught.
}


def default_controller(system_name: str, **changes) -> Controller:
    """The built-in defaults for `system_name` (the pendulum's for unknown systems), with `changes`."""
    return DEFAULT_CONTROLLERS.get(system_name, Controller()).replace(**changes)


def summarize(system: ControlSystem, episode: Episode, controller: Controller) -> dict:
    """`episode_metrics` with the built-in goal region of `system` (upright within
    `GOAL_TOLERANCE`), plus the goal's definition."""
    if system.name not in GOAL_TOLERANCE:
        raise EmpowermentError(f"no goal region defined for system {system.name!r}")
    tol = GOAL_TOLERANCE[system.name]
    err = np.asarray(upright_error(system.name, episode.states))
    out = episode_metrics(episode, err < tol, controller.decision_dt)
    out["goal"] = f"upright within {tol} rad"
    if system.name == "cart-pole":
        out["cart_excursion_m"] = float(np.max(np.abs(np.asarray(episode.states)[:, 0])))
    return out
