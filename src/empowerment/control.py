r"""Running the empowerment-maximizing controller: the decision rule on a JAX model, compiled
episodes, and `run`, the one function that runs an episode on any plant.

The controller's parts (`Controller`, `Decision`, `SimulatedPlant`), the selection rule and
the episode metrics live in `empowerment.controller` and are re-exported here. Two kinds of
plant:

* a `ControlSystem`: the whole episode, plant and controller, is one compiled `lax.scan`
  (`run_episode`; `run_episodes` vmaps over initial states and seeds);
* a `HostPlant`: a simulator that steps itself on the host (Gymnasium, MuJoCo, any
  black box), one decision at a time (`host_control.run_host_episode`).

`run(plant, controller)` takes either and returns the episode and the same summary.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks, sharding
from ._checks import EmpowermentError
from ._version import __version__
from .controller import (
    RULES,
    Controller,
    Episode,
    SimulatedPlant,
    angle_limit,
    default_controller,
    episode_metrics,
    first_unplaceable,
    summarize,
)
from .devices import devices_for
from .discretize import discretize
from .host_control import run_host_episode
from .progress import Progress
from .rules import Gradient, Greedy, Grid, Parabola, Plan, Rule, candidate_grid
from .systems import ControlSystem, wrap_angle

__all__ = ["RULES", "Controller", "Episode", "Gradient", "Grid", "HostPlant", "Parabola", "Plan", "Rule",
           "SimulatedPlant", "candidate_grid", "default_controller", "episode_metrics", "make_candidate_score",
           "make_decider", "make_policy", "run", "run_episode", "run_episodes", "summarize", "wrap_angle"]


def make_candidate_score(system: ControlSystem, controller: Controller,
                         score: Callable[[jax.Array], jax.Array] | None = None
                         ) -> Callable[[jax.Array, jax.Array, jax.Array], jax.Array]:
    r"""The expected score of holding a candidate action, `value(x, a, key)` [nats] (pure JAX):
    `rules.Greedy.candidate_value` of the controller's greedy rule.

    The candidate $a$ (d_a,) is held for the lookahead $\Delta t'$ with RK4 steps of
    `lookahead_dt` (with sampled noise η when `lookahead_noise` > 0: `noise_samples` draws from
    `key`, the same for every candidate), and the state reached is scored by `score` (default:
    `controller.measure` bound to `system`; any smooth $x \mapsto$ scalar, e.g. a closed form in
    a test).

    **Arguments:**

    - `system`: the JAX model (a `ControlSystem`).
    - `controller`: the `Controller`, with a greedy rule (`Grid`, `Parabola`, `Gradient`).
    - `score`: the state function scored [nats], as above; None for the controller's measure.

    **Returns:** the pure function `value(x, a, key)`: the state (d_x,), the candidate action
    (d_a,) [action unit] and a `jax.random` key give the expected score (a scalar) [nats]."""
    rule = _greedy(controller)
    return rule.candidate_value(system, controller.measure.bind(system) if score is None else score)


def make_policy(system: ControlSystem, controller: Controller, score: Callable[[jax.Array], jax.Array] | None = None
                ) -> Callable[[jax.Array, jax.Array], tuple[jax.Array, jax.Array]]:
    r"""The decision rule of `controller` on the JAX model `system` as a pure function
    `policy(x, key) -> (action, score)` (`rules.Greedy.policy`).

    Each candidate is scored by `make_candidate_score` (held for the lookahead, the state
    reached scored by `controller.measure`, or by `score` if given) and the rule chooses the
    action; `Gradient` then ascends the score by autodiff. `Plan` keeps a plan from one
    decision to the next, so it is not a function of the state alone: see `make_decider`.

    **Arguments:**

    - `system`: the JAX model (a `ControlSystem`).
    - `controller`: the `Controller` (rule `Grid`, `Parabola` or `Gradient`).
    - `score`: the state function the candidates are scored by [nats] (default: the
      controller's measure).

    **Returns:** the pure function `policy(x, key) -> (action, score)`: the action (d_a,)
    [action unit] and its expected score [nats] at the state `x` (d_x,), with the lookahead
    noise drawn from the `jax.random` key `key`."""
    rule = _greedy(controller)
    return rule.policy(system, controller.measure.bind(system) if score is None else score)


def _greedy(controller: Controller) -> Greedy:
    if not isinstance(controller.rule, Greedy):
        raise EmpowermentError(f"rule={controller.rule.name!r} keeps a plan between decisions, so it is not a policy "
                               "of the state alone: run it with empowerment.control.run on a JAX model (a "
                               "ControlSystem); a simulator that steps itself takes rule='parabola' or 'grid'")
    return controller.rule


def make_decider(system: ControlSystem, controller: Controller) -> tuple[
        Callable[[jax.Array], Any], Callable[[jax.Array, jax.Array, Any], tuple[jax.Array, jax.Array, Any]]]:
    r"""The decision rule of `controller` on `system` with its memory, as two pure functions
    `(init(x0) -> memory, decide(x, key, memory) -> (action, score, memory))`
    (`rules.Rule.decider`).

    For `Plan` the memory is the plan (K, d_a) (`init` solves the first one with restarts,
    `decide` refines and shifts it; the score is the plan's objective $J$ [nats], see
    `empowerment.planner`); for the paper's greedy rules it is empty and `decide` is
    `make_policy`.

    **Arguments:**

    - `system`: the JAX model (a `ControlSystem`).
    - `controller`: the `Controller`.

    **Returns:** `(init, decide)`, both pure JAX: `init(x0)` gives the first memory, and
    `decide(x, key, memory)` the action (d_a,) [action unit], its score [nats] and the next
    memory."""
    controller.rule.check(system)
    return controller.rule.decider(system, controller.measure.bind(system))


# ------------------------------------------------------------------------------- compiled episodes

def _key(seed):
    """A key from a seed in [0, 2³² − 1] (or a given key, unchanged)."""
    if isinstance(seed, jax.Array):  # a key, or a (possibly traced) integer seed
        if seed.ndim > 0 or jax.dtypes.issubdtype(seed.dtype, jax.dtypes.prng_key):
            return seed
        return jax.random.PRNGKey(seed)
    return jax.random.PRNGKey(_checks.seed("seed", seed))


def run_episode(system: ControlSystem, x0: ArrayLike | None = None, controller: Controller | None = None,
                duration: float = 30.0, seed: int | jax.Array = 0) -> Episode:
    """Simulate one episode of `system`, compiled as one `lax.scan`.

    **Arguments:**

    - `system`: the `ControlSystem`: the model the controller scores on and the plant.
    - `x0`: the initial state (d_x,) in the system's units (default: the task's start).
    - `controller`: the `Controller` (default: `default_controller(system)`).
    - `duration`: the episode's length [s], a whole number of decision steps (default 30).
    - `seed`: an integer in [0, 2³² − 1] or a `jax.random` key; it seeds both the
      expectation's noise samples and the true plant's noise.

    **Returns:** the `Episode`: times (n+1,) [s], states (n+1, d_x), actions (n, d_a) and
    scores (n,) [nats]."""
    controller = default_controller(system) if controller is None else controller
    x0 = _start(system, x0)
    n = _checks.steps_from_seconds("duration", duration, controller.decision_dt)
    _check_catch(system, controller)
    _check_plant_noise(system, x0, controller.plant)
    return _episode_jit(system, x0, _key(seed), controller=controller, n=n)


def run_episodes(system: ControlSystem, x0s: ArrayLike, seeds: ArrayLike, controller: Controller | None = None,
                 duration: float = 30.0, *, across_processes: bool = False) -> Episode:
    """Many episodes of `system` in one compiled SPMD call (vmapped), sharded over the devices
    `devices.devices_for` allows (`sharding.map_rows`).

    **Arguments:**

    - `system`: the `ControlSystem`.
    - `x0s`: the initial states, (k, d_x).
    - `seeds`: one integer seed in [0, 2³² − 1] per episode, (k,).
    - `controller`: the `Controller` (default: `default_controller(system)`).
    - `duration`: each episode's length [s] (default 30).
    - `across_processes`: under JAX's distributed runtime, shard over the devices of every
      process (`sharding.global_mesh`): each process passes its own starts and seeds (as many
      in every process) and gets its own episodes (default False: this process's devices).

    **Returns:** an `Episode` whose arrays have a leading axis of k: times (k, n+1) [s],
    states (k, n+1, d_x), actions (k, n, d_a), scores (k, n) [nats]."""
    controller = default_controller(system) if controller is None else controller
    x0s = jnp.asarray(x0s, dtype=float)
    if x0s.ndim != 2 or x0s.shape[1] != system.state_dim:
        raise EmpowermentError(f"x0s must have shape (k, {system.state_dim}), got {x0s.shape}")
    seeds = np.asarray(seeds)
    if seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer) or seeds.size and (
            seeds.min() < 0 or seeds.max() > _checks.SEED_MAX):
        raise EmpowermentError(f"seeds must be a 1-D array of integers in [0, {_checks.SEED_MAX}], got "
                               f"{seeds.dtype} of shape {seeds.shape}")
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds))
    if keys.shape[0] != x0s.shape[0]:
        raise EmpowermentError(f"need one seed per initial state: {keys.shape[0]} seeds for {x0s.shape[0]} states")
    n = _checks.steps_from_seconds("duration", duration, controller.decision_dt)
    _check_catch(system, controller)
    devices = _episode_devices(_program_key(system), _CarriedSystem(system), controller, n)
    mesh = sharding.global_mesh(per_process=len(devices)) if across_processes else sharding.local_mesh(devices)
    # One SPMD program over the mesh (sharding.map_rows); the system is shared, not batched.
    return sharding.map_rows(_episode, [np.asarray(x0s), np.asarray(keys)], mesh, shared=(system,),
                             controller=controller, n=n)


def _program_key(system) -> tuple:
    """What an episode's compiled program depends on in `system`: its functions (the pytree
    structure) and the shapes and dtypes of its leaves, not their values."""
    leaves = tuple((np.shape(leaf), str(jnp.result_type(leaf))) for leaf in jax.tree_util.tree_leaves(system))
    return jax.tree_util.tree_structure(system), leaves


class _CarriedSystem:
    """A system handed through `_episode_devices`'s cache without being part of its key (every
    instance compares equal): the key is the program, `_program_key(system)`."""

    def __init__(self, system):
        self.system = system

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, _CarriedSystem)


@functools.lru_cache(maxsize=32)
def _episode_devices(program: tuple, carried: _CarriedSystem, controller: Controller, n: int) -> list:
    """`devices_for` the batched episode, decided once per compiled program (lowering an
    episode costs a trace): keyed by `program` (`_program_key`), the controller and the length."""
    system = carried.system
    one = jnp.zeros((1, system.state_dim))
    return devices_for(_episodes_jit, system, one, jax.vmap(jax.random.PRNGKey)(jnp.zeros(1, int)),
                       controller=controller, n=n)


def _check_catch(system, controller):
    """Bind the catch eagerly, so a calibration that does not apply (other parameters, bound or
    decision step) is refused before compiling (inside the episode the parameters are traced)."""
    if controller.catch is not None:
        controller.catch.bind(system, controller.decision_dt)


def _episode(system, x0, key, *, controller, n):
    # `system` is a traced pytree argument: one compiled program serves every system with the
    # same functions and shapes, whatever its parameter values.
    c, p = controller, controller.plant
    init, decide = make_decider(system, c)
    plant = discretize(system, dt=p.decision_dt, method=p.sim_integrator, substeps=p.sim_substeps)
    plant_noise = np.sqrt(p.sim_noise / p.decision_dt)
    noisy_plant = p.sim_noise > 0
    unroll = c.rule.episode_unroll(system.state_dim)
    # The parameters are traced here; `_check_catch` compared them before compiling.
    catch = None if c.catch is None else c.catch.bind(system, p.decision_dt, check_params=False)

    def body(carry, k):
        x, caught, memory = carry
        k_policy, k_plant = jax.random.split(k) if noisy_plant else (k, None)
        a, s, memory = decide(x, k_policy, memory)
        if catch is not None:  # the optional catch (not the paper's rule): the latch rides in the carry
            caught = catch.update(caught, x)
            a = jnp.where(caught, catch.action(x), a)
        if noisy_plant:
            w = plant_noise * jax.random.normal(k_plant, (system.noise_dim,))
        else:
            w = jnp.zeros(system.noise_dim, dtype=x.dtype)
        xn = plant.step(x, a, w, plant.params)
        return (xn, caught, memory), (xn, a, s)

    keys = jax.random.split(key, n)
    carry = (x0, jnp.asarray(False), init(x0))
    _, (xs, actions, scores) = jax.lax.scan(body, carry, keys, unroll=unroll)
    times = jnp.arange(n + 1) * p.decision_dt
    return Episode(times, jnp.concatenate([x0[None], xs]), actions, scores)


_episode_jit = jax.jit(_episode, static_argnames=("controller", "n"))


def _episodes(system, x0s, keys, *, controller, n):
    return jax.vmap(lambda x0, key: _episode(system, x0, key, controller=controller, n=n))(x0s, keys)


_episodes_jit = jax.jit(_episodes, static_argnames=("controller", "n"))


# ------------------------------------------------------------------------------- any plant

@dataclasses.dataclass(frozen=True)
class HostPlant:
    r"""A plant that steps itself on the host, as `run` needs it (built by
    `adapters.gym.host_plant`, `adapters.mujoco.host_plant`, or by hand).

    **Arguments:**

    - `system`: the plant's state coordinates (names, units) and `Task` (start, goal).
    - `policy`: the decision rule `policy(x, key) -> (a, score)` (e.g. `make_policy(model,
      controller)` jitted, or `host_control.host_policy(black_box, controller)`).
    - `step(x, a) -> x'`: one decision step of `decision_dt` seconds.
    - `decision_dt`: the plant's decision step [s]; the controller's must equal it.
    - `reset(x0, seed)`: puts the plant in state `x0` before the episode (optional).
    - `metrics(episode) -> dict`: the plant's own summary numbers (optional).
    - `info`: a description of the plant for the summary (JSON-able).
    - `close()`: releases the simulator after the episode (optional).
    - `controller`: the `Controller` the policy was built for, if any: `run` uses it by
      default and refuses another.
    - `start`: the default start for a system without a task (e.g. a MuJoCo model's
      `qpos0` at rest), or None.
    - `done() -> bool`: whether the plant has ended its episode (e.g. a Gymnasium env's
      `terminated` or `truncated`), asked after each step: the episode stops there, shorter
      than `duration` (optional: never).

    (The callables: `step`, `reset`, `metrics`, `close`, `done`.)
    """

    system: object
    policy: Callable
    step: Callable
    decision_dt: float
    reset: Callable | None = None
    metrics: Callable | None = None
    info: dict = dataclasses.field(default_factory=dict)
    close: Callable | None = None
    controller: Controller | None = None
    start: tuple | None = None
    done: Callable | None = None


def _start(system, x0, default=None):
    """The episode's start: `x0`, else the task's start (or `default`), refused when not finite
    or when a link angle is beyond `controller.angle_limit` (no goal could be told apart)."""
    if x0 is None:
        task = system.task
        if task is None and default is None:
            raise EmpowermentError(f"give x0 for {system.name!r}: it has no task, so no start state")
        x0 = task.start if task is not None else default
    x0 = _checks.state_vector(x0, system.state_dim, "x0")
    task = getattr(system, "task", None)
    if task is not None and _checks.is_concrete(x0) and first_unplaceable(task, x0[None]) is not None:
        raise EmpowermentError(f"x0 = {np.asarray(x0).tolist()} has a link angle beyond {angle_limit(task):.3g} rad, "
                               f"where float64 cannot place it within the goal tolerance {task.goal_tolerance} rad")
    return x0


def _check_plant_noise(system: ControlSystem, x0, plant) -> None:
    r"""Refuse a plant noise that alone swamps the state: one decision step of noise
    $w \sim \mathcal N(0, q/\Delta t)$ held for Δt moves the state by about
    $\lVert h(x_0)\rVert_2\sqrt{q\,\Delta t}$; beyond $\max(1, |x_0|)/\varepsilon$ (4.5·10¹⁵ for
    a state of order 1) no digit of the state survives the first step."""
    if plant.sim_noise == 0 or not _checks.is_concrete(x0):
        return
    h = (system.noise_gain or system.gain)(jnp.asarray(x0), system.params)
    kick = float(np.linalg.norm(np.asarray(h, float), 2)) * np.sqrt(plant.sim_noise * plant.decision_dt)
    limit = max(1.0, float(np.linalg.norm(np.asarray(x0, float)))) / np.finfo(float).eps
    if not kick <= limit:
        raise EmpowermentError(f"sim_noise = {plant.sim_noise:g} moves the state by about {kick:.3g} per decision step "
                               f"of {plant.decision_dt:g} s, beyond {limit:.3g} (|x0|/ε) where no digit of the state "
                               "survives; give a plant noise that leaves the state something to say")


def _host_controller(plant: HostPlant, controller: Controller | None) -> Controller:
    """The controller of a host episode: the plant's own unless another is given (refused if
    the plant's policy was built for a different one), at the plant's decision step."""
    if controller is None:
        controller = plant.controller if plant.controller is not None else default_controller(plant.system)
    elif plant.controller is not None and controller != plant.controller:
        raise EmpowermentError("this host plant's policy was built for another controller; build the plant with "
                               "the controller you run (e.g. adapters.gym.host_plant(env_id, controller))")
    _checks.same_step("decision_dt", controller.decision_dt, plant.decision_dt, f"the plant {plant.system.name!r}")
    return controller


def run(plant: ControlSystem | HostPlant, controller: Controller | None = None, *, x0: ArrayLike | None = None,
        duration: float = 30.0, seed: int = 0, progress: bool = False) -> tuple[Episode, dict[str, Any]]:
    """Run one episode of `controller` on `plant`.

    **Arguments:**

    - `plant`: a `ControlSystem` (the episode is compiled) or a `HostPlant`.
    - `controller`: the `Controller` (default: the host plant's own, else `default_controller`
      of the plant's system).
    - `x0`: the initial state (d_x,) (default: the task's start, or a host plant's `start`).
    - `duration`: the episode's length [s] (default 30).
    - `seed`: seeds the noise samples and a noisy plant (an integer in [0, 2³² − 1]).
    - `progress`: a bar on stderr over a host plant's decisions (default False); a compiled
      episode is one program and shows none.

    **Returns:** `(episode, summary)`: the `Episode` and a dict of `summarize`'s metrics plus
    `system`, `x0`, `duration_s`, `seed`, `wall_s` (the whole call, compilation included),
    `settings`, `version`, and a host plant's `compile_s` (its policy's first call),
    `ended_at_s` (the episode's last time: `duration`, or earlier where the plant's `done`
    ended it), `info` and own metrics."""

    host = isinstance(plant, HostPlant)
    if not host and hasattr(plant, "unwrapped") and hasattr(plant, "step"):  # a Gymnasium env, as configured
        raise EmpowermentError("run needs a ControlSystem or a HostPlant; for a Gymnasium env give "
                               "run(empowerment.adapters.gym.host_plant(env, controller)), which steps the "
                               "env as it is configured (its parameters, wrappers and time limit)")
    if not host and not isinstance(plant, ControlSystem):
        raise EmpowermentError(f"run needs a ControlSystem or a HostPlant, got {type(plant).__name__}")
    system = plant.system if host else plant
    start = time.perf_counter()
    if host:
        try:  # the simulator is released whatever goes wrong, bad arguments included
            controller = _host_controller(plant, controller)
            duration = _checks.positive_float("duration", duration)
            x = np.asarray(_start(system, x0, plant.start), dtype=float)
            if plant.reset is not None:
                plant.reset(x, seed)
            t0 = time.perf_counter()
            jax.block_until_ready(plant.policy(x, jax.random.PRNGKey(0)))
            compile_s = time.perf_counter() - t0
            bar = Progress(f"{system.name} episode", unit="decision", enabled=progress)
            episode = run_host_episode(plant.step, plant.policy, x, decision_dt=plant.decision_dt,
                                       duration=duration, seed=seed, progress=bar, done=plant.done)
            bar.close()
        finally:
            if plant.close is not None:
                plant.close()
    else:
        controller = default_controller(system) if controller is None else controller
        duration = _checks.positive_float("duration", duration)
        x = _start(system, x0)
        if controller.rule.compiled:
            episode = run_episode(system, x, controller, duration=duration, seed=seed)
            jax.block_until_ready(episode)
        else:
            episode, policy = simulated_host_episode(system, x, controller, duration=duration, seed=seed,
                                                     progress=progress)
            host_report = getattr(policy, "report", dict)()
    wall = time.perf_counter() - start
    summary = summarize(system, episode, controller)
    summary.update({"system": system.name, "x0": np.asarray(x, dtype=float).tolist(), "duration_s": duration,
                    "seed": seed, "wall_s": wall, "settings": controller.settings(),
                    "version": __version__})
    if host:
        summary.update(compile_s=round(compile_s, 3), ended_at_s=float(episode.times[-1]), info=plant.info,
                       **({} if plant.metrics is None else plant.metrics(episode)))
    elif not controller.rule.compiled:
        summary.update(host_report)
    return episode, summary


def simulated_host_episode(system: ControlSystem, x0: ArrayLike, controller: Controller, *, duration: float,
                           seed: int = 0, progress: bool = False) -> tuple[Episode, Callable]:
    r"""One episode of a rule that runs on the host (`rule.compiled` False, e.g.
    `rules.Trajectory`) on the simulated plant `controller.plant` of `system`: the loop
    "observe, decide, step" in Python (`host_control.run_host_episode`), the plant one jitted
    step of `decision_dt` seconds with its noise $w \sim \mathcal N(0, q/\Delta t)$ per decision
    step (drawn from `seed`, independent of the policy's keys). The optional catch is refused.

    **Arguments:**

    - `system`: the `ControlSystem` (the model the rule plans on and the plant).
    - `x0`: the start (d_x,).
    - `controller`: the `Controller`.
    - `duration`: the episode's length [s], a whole number of decision steps.
    - `seed`: the seed of the policy's keys and the plant's noise.
    - `progress`: bars on stderr (the rule's own long steps and the decisions).

    **Returns:** `(episode, policy)`: the `Episode` (NumPy arrays) and the policy it ran (its
    `report()`, where it has one, gives the rule's own figures)."""
    if controller.catch is not None:
        raise EmpowermentError(f"rule={controller.rule.name!r} runs on the host: the catch (compiled episodes only) "
                               "cannot be combined with it")
    controller.rule.check(system)
    p = controller.plant
    _check_plant_noise(system, x0, p)
    plant = discretize(system, dt=p.decision_dt, method=p.sim_integrator, substeps=p.sim_substeps)
    step = jax.jit(lambda x, a, w: plant.step(x, a, w, plant.params))
    scale = np.sqrt(p.sim_noise / p.decision_dt)
    plant_keys = iter(jax.random.split(jax.random.fold_in(jax.random.PRNGKey(_checks.seed("seed", seed)), 1),
                                       _checks.steps_from_seconds("duration", duration, p.decision_dt)))

    def plant_step(x, a):
        w = scale * jax.random.normal(next(plant_keys), (system.noise_dim,)) if p.sim_noise > 0 else \
            jnp.zeros(system.noise_dim)
        return step(jnp.asarray(x), jnp.asarray(a), w)

    policy = controller.rule.host_policy(system, controller.measure.bind(system), progress=progress)
    policy.reset(seed)
    bar = Progress(f"{system.name} episode", unit="decision", enabled=progress)
    episode = run_host_episode(plant_step, policy, x0, decision_dt=p.decision_dt, duration=duration, seed=seed,
                               progress=bar)
    bar.close()
    return episode, policy
