r"""Gymnasium envs as they are configured: the model of an env instance (the matching model,
else a black box of the env's own simulator) and the env itself as the plant of `control.run`.

**Which model** (`env_system(env, backend=...)`). By default ("auto"): the record's matching
model (`adapters.gym`) when `model_mismatch(env)` finds nothing, built from the instance's own
parameters; else, for a Gymnasium MuJoCo env, its own `MjModel` in C MuJoCo
(`gym_mujoco.model_system`, checked to step as the env does); else a `BlackBoxSystem` that
steps a private copy (`copy.deepcopy(env.unwrapped)`) of the env's own simulator: set the
state, take `steps` env steps of the env's `dt`, read the state back. `backend="mjx"` gives a
MuJoCo env's model through MJX (a pure-JAX `DiscreteSystem`), `"black-box"` always the env's
own step. The state is the simulator's: classic control's `unwrapped.state`, MuJoCo's
`unwrapped.state_vector()` = (qpos, qvel), set by `unwrapped.set_state(qpos, qvel)`; an env
with neither is refused. A black box's actions are continuous: a record's env maps them as its
record does (Acrobot: the nearest available torque), another env needs one symmetric `Box`
bound ±b (a MuJoCo env's black box passes them in float64, as MuJoCo's `ctrl` is). Its
finite-difference step is float32's ε^{1/3} for a float32 state. Its controller settings: the
record's (if any) with the env's `dt` [s] as decision step, measure step and lookahead step
(the measure is linearized in the env's own steps).

**The plant** (`host_plant`) is the env instance itself, stepped through its whole wrapper
stack (`env.step`: its time limit, its observation wrappers, its checker); the state is read
back from the simulator after each step. The episode ends at the end of the first step that
returns `terminated` or `truncated` (Gymnasium's contract: an env is reset before it is stepped
again), or at `duration`, whichever comes first; the summary reports the time of each flag's
first step (`terminated_at_s`, `truncated_at_s`, or None) and the env's time limit
(`time_limit_s`, `max_episode_steps` × dt); `run_controller`'s default duration is that limit.
`host_plant(..., until_done=False)` steps on through the flags for the whole duration.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError, whole_steps
from ..control import (
    Controller,
    Episode,
    HostPlant,
    default_controller,
    make_policy,
    run,
)
from ..measure_spec import DEFAULT_HORIZON_S, DEFAULT_HORIZON_STEPS, MeasureSpec
from ..systems import BlackBoxSystem, ControlSystem, DiscreteSystem
from . import gym as _records

#: The models `env_system` can give (its `backend` argument).
BACKENDS = ("auto", "mujoco", "mjx", "black-box")


def as_env(env: Any, env_kwargs: dict[str, Any]) -> tuple[Any, bool]:
    """The env instance and whether we made it (and so close it).

    **Arguments:**

    - `env`: a Gymnasium env (used as it is) or an env id (`gymnasium.make(id, **env_kwargs)`,
      with or without the `gym:` prefix).
    - `env_kwargs`: constructor keywords, with an id only.

    **Returns:** `(env, owned)`."""
    if isinstance(env, str):
        gym, env_id = _records.gymnasium_module(), env.removeprefix("gym:")
        try:
            return gym.make(env_id, **env_kwargs), True
        except (gym.error.Error, TypeError, ValueError) as exc:  # no such id, a malformed one, bad keywords
            detail = " ".join(str(exc).split())
            raise EmpowermentError(f"Gymnasium environment {env_id!r} cannot be made: {detail}") from None
    if env_kwargs:
        raise EmpowermentError(f"env_kwargs go with an env id, not with an env instance (got {sorted(env_kwargs)}); "
                               "the instance's own parameters are used")
    if not (hasattr(env, "unwrapped") and callable(getattr(env, "step", None))):
        raise EmpowermentError(f"env must be a Gymnasium env or an env id, got {type(env).__name__}")
    return env, False


def env_name(env: Any) -> str:
    """The env's id (its spec's), else its unwrapped class name."""
    spec = getattr(env, "spec", None) or getattr(env.unwrapped, "spec", None)
    return spec.id if spec is not None else type(env.unwrapped).__name__


def is_mujoco(u) -> bool:
    """Whether unwrapped env `u` is a Gymnasium MuJoCo env (its state set by `set_state`)."""
    return callable(getattr(u, "set_state", None)) and callable(getattr(u, "state_vector", None))


def read_state(u) -> np.ndarray:
    """The simulator state of an unwrapped env (float64): classic control's `state`, MuJoCo's
    `state_vector()` (qpos, qvel)."""
    return np.array(u.state_vector() if is_mujoco(u) else u.state, dtype=float)


def write_state(u, x: ArrayLike) -> None:
    """Set the simulator state of an unwrapped env (classic control: `state`, in its own
    dtype; MuJoCo: `set_state(qpos, qvel)`)."""
    x = np.asarray(x, dtype=float)
    if is_mujoco(u):
        nq = u.model.nq
        u.set_state(x[:nq], x[nq:])
        return
    old = getattr(u, "state", None)
    u.state = x.astype(np.asarray(old).dtype if old is not None else float, copy=True)


def settable_copy(env: Any):
    """A private copy of `env.unwrapped` whose state can be set (reset once if it has none
    yet); refuses an env whose simulator state cannot be set, in one line."""
    sim = copy.deepcopy(env.unwrapped)
    if not is_mujoco(sim) and getattr(sim, "state", None) is None:
        sim.reset(seed=0)
    if not is_mujoco(sim) and getattr(sim, "state", None) is None:
        raise EmpowermentError(
            f"cannot set the simulator state of {env_name(env)}: its unwrapped env {type(sim).__name__} has neither "
            "a `state` attribute (classic control) nor set_state(qpos, qvel) (MuJoCo), so it can be neither modelled "
            "nor stepped as a black box")
    return sim


def env_dt(env: Any) -> float:
    """The env's time step [s]: `unwrapped.dt`, else CartPole's `tau`; refused when it has none."""
    u = env.unwrapped
    for name in ("dt", "tau"):
        if isinstance(getattr(u, name, None), (int, float)):
            return float(getattr(u, name))
    raise EmpowermentError(f"{env_name(env)} has no time step: its unwrapped env has no `dt` (or `tau`) in seconds")


def action_map(env: Any) -> tuple[Callable, Callable, float]:
    """How a continuous action (d_a,) drives the env: `(to_env(u, a), applied(u, a), bound)`,
    from the env's record, else from one symmetric `Box` action space ±bound."""
    record = _records.find_record(env)
    if record is not None:
        return record.to_env, record.applied, float(record.build(env.unwrapped).action_bound)
    space = env.action_space
    low, high = (np.asarray(getattr(space, k, np.nan), dtype=float) for k in ("low", "high"))
    if getattr(space, "shape", None) is None or len(space.shape) != 1 or not np.all(np.isfinite(high)) \
            or np.any(high != high.flat[0]) or np.any(low != -high):
        raise EmpowermentError(f"{env_name(env)}'s action space {space} is not one symmetric Box bound ±b; a black box "
                               "needs continuous actions in [-b, b]^d")
    bound, dtype = float(high.flat[0]), space.dtype
    return (lambda u, a: np.asarray(a, dtype=dtype)), (lambda u, a: np.clip(a, -bound, bound)), bound


def env_settings(env: Any) -> dict[str, Any]:
    """The default controller settings for an env instance: its record's with the env's `dt`
    as the decision step; for a black box also as the measure's and the lookahead's step, and
    (an env with no record) the horizon of `measure_spec.default_horizon` for that step."""
    record, dt = _records.find_record(env), env_dt(env)
    base = {} if record is None else record.settings_for(env.unwrapped)
    if record is not None and record.mismatch(env.unwrapped) is None:
        return base
    own = {"decision_dt": dt, "dt": dt, "lookahead_dt": dt}
    if record is None:  # the measure's horizon as `empowerment value`'s default for this step
        own["horizon"] = DEFAULT_HORIZON_S if whole_steps(DEFAULT_HORIZON_S, dt) else DEFAULT_HORIZON_STEPS * dt
    return {**base, **own}


def black_box(env: Any, *, steps: int = 1) -> BlackBoxSystem:
    """The env's own simulator as a `BlackBoxSystem` (module docstring), on a private copy.

    **Arguments:**

    - `env`: a Gymnasium env instance (wrapped or not); its unwrapped simulator is copied.
    - `steps`: env steps per black-box step (default 1): `dt` = steps × the env's dt [s].

    **Returns:** the `BlackBoxSystem` in the simulator's state coordinates, with the record's
    task (its controller: `env_settings`) for a record's env, else none."""
    sim = settable_copy(env)
    to_env, _, bound = action_map(env)
    if is_mujoco(sim):  # MuJoCo's ctrl is float64: a float32 action would round the difference steps
        def to_env(u, a):
            return np.asarray(a, dtype=float)
    x0 = read_state(sim)
    record = _records.find_record(env)

    def step(x, a):
        write_state(sim, x)
        for _ in range(steps):
            sim.step(to_env(sim, np.asarray(a, dtype=float)))
        return read_state(sim)

    single = not is_mujoco(sim) and np.asarray(sim.state).dtype == np.float32
    task = None
    if record is not None:
        task = record.build(env.unwrapped).task.replace(controller=env_settings(env), catch=None)
    extra = {"fd_step": float(np.finfo(np.float32).eps ** (1 / 3))} if single else {}
    return BlackBoxSystem(step, state_dim=x0.size, action_dim=1 if record else env.action_space.shape[0],
                          dt=steps * env_dt(env), action_bound=bound, name=f"gym:{env_name(env)}", task=task,
                          description=f"Gymnasium {env_name(env)} as a black box of its own simulator", **extra)


def _resolve(env: Any, backend: str = "auto") -> tuple[str, Any]:
    """`(kind, system)`: which model of the env `backend` gives (module docstring) and the
    system, kind one of "matching", "mujoco", "mjx", "black-box"."""
    from . import gym_mujoco

    if backend not in BACKENDS:
        raise EmpowermentError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    record, u = _records.find_record(env), env.unwrapped
    if backend == "auto" and record is not None and record.mismatch(u) is None:
        return "matching", _records.matching_model(env)
    if backend in ("mujoco", "mjx") and not gym_mujoco.is_mujoco_env(u):
        raise EmpowermentError(f"backend={backend!r} needs a Gymnasium MuJoCo env; {env_name(env)} "
                               f"({type(u).__name__}) is not one")
    if backend != "black-box" and gym_mujoco.is_mujoco_env(u):
        kind = "mjx" if backend == "mjx" else "mujoco"
        problem = gym_mujoco.step_mismatch(env, gym_mujoco.model_system(env))  # MJX's step is C's (gym_mujoco)
        if problem is None:
            return kind, gym_mujoco.model_system(env, backend=kind)
        if backend != "auto":
            raise EmpowermentError(f"{env_name(env)}: {problem}; use backend='black-box' (the env's own step)")
    return "black-box", black_box(env)


def env_system(env: Any, *, backend: str = "auto",
               **env_kwargs: Any) -> ControlSystem | BlackBoxSystem | DiscreteSystem:
    """The model of an env as it is configured (module docstring).

    **Arguments:**

    - `env`: a Gymnasium env instance or an env id (made with `env_kwargs`).
    - `backend`: "auto" (default: the matching model when the env's parameters are ones it
      represents (`model_mismatch`), else a Gymnasium MuJoCo env's own model in C MuJoCo, else
      the env's own step as a black box), "mujoco" or "mjx" (a MuJoCo env's model in C MuJoCo
      or MJX, `gym_mujoco.model_system`; refused when it does not step as the env does) or
      "black-box" (the env's own step, always).
    - `**env_kwargs`: constructor keywords, with an id only.

    **Returns:** the `ControlSystem`, `BlackBoxSystem` or (MJX) `DiscreteSystem` in the env's
    state coordinates."""
    env, owned = as_env(env, env_kwargs)
    try:
        return _resolve(env, backend)[1]
    finally:
        if owned:
            env.close()


def measure_function(env: Any, spec: MeasureSpec | None = None, *, backend: str = "auto",
                     **changes: Any) -> Callable[[ArrayLike], Any]:
    """The one-state measure `x -> measure [nats]` of `spec` on `env_system(env)`, x in the
    env's state coordinates (jitted on a matching model).

    **Arguments:**

    - `env`: a Gymnasium env instance or an env id.
    - `spec`: the `MeasureSpec` (default None: the measure of the env's default controller).
    - `backend`: which model of the env (`env_system`; default "auto").
    - `**changes`: `MeasureSpec` fields changed on it (e.g. `measure="kicked-cef"`).

    **Returns:** the one-state function, (d_x,) → the measure (a scalar)."""
    env, owned = as_env(env, {})
    try:
        system = env_system(env, backend=backend)
        settings = {} if system.task is not None else env_settings(env)
    finally:
        if owned:
            env.close()
    spec = default_controller(system, **settings).measure if spec is None else spec
    bound = spec.replace(**changes).bind(system)
    if isinstance(system, BlackBoxSystem):
        return lambda x: bound(np.asarray(x, dtype=float))  # an integer state is a float one
    measure = jax.jit(bound)
    return lambda x: measure(jnp.asarray(x, dtype=float))


def time_limit_steps(env: Any) -> int | None:
    """The `max_episode_steps` of the env's `TimeLimit` wrapper, or None without one."""
    while env is not None and hasattr(env, "env"):
        if type(env).__name__ == "TimeLimit":
            return int(env._max_episode_steps)
        env = env.env
    return None


def _flags_metrics(record, flags: dict, limit_s: float | None) -> Callable[[Episode], dict]:
    def metrics(episode):
        own = {} if record is None or record.metrics is None else record.metrics(episode)
        return {**own, "terminated_at_s": flags["terminated"], "truncated_at_s": flags["truncated"],
                "time_limit_s": limit_s}
    return metrics


def _policy(env: Any, kind: str, system, controller: Controller, applied: Callable) -> Callable:
    """The decision rule on the env's model (`_resolve`'s `kind`, `system`): compiled on a
    matching or MJX model, `host_policy` on a black box (measure and rollout black boxes of the
    controller's steps, from the env's MuJoCo model or its own step)."""
    from ..host_control import host_policy
    from . import gym_mujoco

    u = env.unwrapped
    if isinstance(system, BlackBoxSystem):
        dt = env_dt(env)
        counts = {}
        for name, seconds in (("dt", controller.measure.dt), ("lookahead_dt", controller.rule.lookahead_dt)):
            counts[name] = whole_steps(seconds, dt)
            if counts[name] is None:
                raise EmpowermentError(f"{name} = {seconds} s must be a whole number of the env's steps ({dt} s) "
                                       "on a black-box env")

        def of_steps(n):
            return gym_mujoco.model_system(env, steps=n) if kind == "mujoco" else black_box(env, steps=n)

        raw = host_policy(of_steps(int(counts["dt"])), controller, rollout=of_steps(int(counts["lookahead_dt"])))
    else:
        raw = jax.jit(make_policy(system, controller))

    def policy(x, key):
        a, s = raw(x, key)
        return applied(u, np.asarray(a, dtype=float)), s

    return policy


def host_plant(env: Any, controller: Controller, *, backend: str = "auto", until_done: bool = True,
               **env_kwargs: Any) -> HostPlant:
    """The Gymnasium env itself, as it is configured, as the plant of `control.run` (module
    docstring).

    **Arguments:**

    - `env`: a Gymnasium env instance (wrappers and time limit included; not closed after the
      episode), or an env id made with `gymnasium.make(env_id, **env_kwargs)` (closed after it).
    - `controller`: the `Controller`; its `decision_dt` must be the env's `dt` [s], with no
      catch and `sim_noise` 0 (the env is the plant).
    - `backend`: the model the rule scores its candidates on (`env_system`; default "auto").
    - `until_done`: end the episode at the first `terminated` or `truncated` (default True), or
      step on through them for the whole duration (False).
    - `**env_kwargs`: constructor keywords, with an id only (e.g. `g=5.0`).

    **Returns:** the `HostPlant`: `reset(x0, seed)` resets the env with `seed` and sets its
    simulator state to `x0`; each decision steps the whole env once."""
    env, owned = as_env(env, env_kwargs)
    try:
        name = env_name(env)
        if controller.catch is not None:
            raise EmpowermentError("the LQR catch runs in compiled episodes of built-in systems only, not on a "
                                   "Gymnasium plant; leave catch unset")
        if controller.plant.sim_noise > 0:
            raise EmpowermentError(f"sim_noise must be 0 for {name}: the environment itself is the plant and adds "
                                   "no noise of ours (its own noise settings are its own)")
        record, u = _records.find_record(env), env.unwrapped
        kind, system = _resolve(env, backend)
        to_env, applied, _ = action_map(env)
        policy = _policy(env, kind, system, controller, applied)
        steps, dt = time_limit_steps(env), env_dt(env)
    except BaseException:
        if owned:
            env.close()
        raise
    flags, count = {"terminated": None, "truncated": None}, [0]

    def step(x, a):
        _, _, terminated, truncated, _ = env.step(to_env(u, a))
        count[0] += 1
        for key, flag in (("terminated", terminated), ("truncated", truncated)):
            if flag and flags[key] is None:
                flags[key] = round(count[0] * dt, 9)
        return read_state(u)

    def reset(x0, seed):
        env.reset(seed=seed)
        write_state(u, x0)
        flags.update(terminated=None, truncated=None)
        count[0] = 0

    def done():
        return until_done and (flags["terminated"] is not None or flags["truncated"] is not None)

    start = None if system.task is not None else tuple(read_state(settable_copy(env)).tolist())
    info = {"env_id": name, "model": kind, "mismatch": None if record is None else record.mismatch(u), "dt_s": dt}
    return HostPlant(system=system, policy=policy, step=step, decision_dt=dt, reset=reset,
                     metrics=_flags_metrics(record, flags, None if steps is None else round(steps * dt, 9)),
                     info=info, close=env.close if owned else None, controller=controller, start=start, done=done)


def run_controller(env: Any, *, changes: dict[str, Any] | None = None, duration: float | None = None,
                   seed: int = 0, x0: ArrayLike | None = None, backend: str = "auto", until_done: bool = True,
                   **env_kwargs: Any) -> tuple[Episode, dict[str, Any]]:
    """Run the greedy empowerment controller on a Gymnasium env as it is configured:
    `control.run(host_plant(env, controller), ...)` with the env's default controller
    (`env_settings`, its model's task) and `changes`.

    **Arguments:**

    - `env`: a Gymnasium env instance or an env id (made with `env_kwargs`).
    - `changes`: flat `Controller.with_settings` names and values (default None: none).
    - `duration`: the episode's length [s] (default None: the env's time limit, else its
      record's 30 s, else 30 s).
    - `seed`: the env's reset seed and the noise samples' (default 0).
    - `x0`: the initial state in the env's coordinates (default: the task's start, hanging at
      rest; without a task the state of the env's reset with seed 0).
    - `backend`: the model the rule scores on (`env_system`; default "auto").
    - `until_done`: end at the first `terminated`/`truncated` (default True; `host_plant`).
    - `**env_kwargs`: constructor keywords, with an id only (e.g. `g=5.0`).

    **Returns:** `(episode, summary)` as `control.run`; the episode holds the env's states
    (shorter than `duration` when the env ended it)."""
    env, owned = as_env(env, env_kwargs)
    try:
        system = env_system(env, backend=backend)
        base = {} if system.task is not None else env_settings(env)
        controller = default_controller(system, **{**base, **(changes or {})})
        if duration is None:
            steps, record = time_limit_steps(env), _records.find_record(env)
            duration = steps * env_dt(env) if steps is not None else (30.0 if record is None else record.duration)
        return run(host_plant(env, controller, backend=backend, until_done=until_done), x0=x0, duration=duration,
                   seed=seed)
    finally:
        if owned:
            env.close()
