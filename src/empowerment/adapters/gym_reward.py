r"""Empowerment as an intrinsic reward of Gymnasium envs: `EmpowermentReward`,
`VectorEmpowermentReward`, and the registered `empowerment/ENV` ids.

The measure is of the **simulator's** state (`gym_plant.read_state(env.unwrapped)`), on the
model of the env as it is configured (`gym_plant.env_system`: the matching model built from the
env's own parameters, else a black box), so observation wrappers underneath
(`NormalizeObservation`, `TransformObservation`, `FrameStackObservation`) change neither the
state nor the reward. The vector wrapper reads every sub-env's parameters and state
(`get_attr`), one model per distinct set of parameters, and puts its values in
`infos["empowerment"]` with Gymnasium's mask `infos["_empowerment"]` (all True).

`AsyncVectorEnv` runs its sub-envs in other processes; those that build a measure (the
registered `empowerment/ENV` ids) run JAX there and must be started with
`vector_kwargs={"context": "spawn"}` (or "forkserver"): a process forked from one where JAX
runs can deadlock, so a forked one is refused in one line. The vector wrapper itself computes
in the main process and works over any context.

Importing `adapters.gym` registers the ids (`adapters.gym.register_envs`); Gymnasium 1.x has no plugin
entry points, so `gymnasium.make("empowerment.adapters.gym:empowerment/Pendulum-v1")` (the
"module:id" form) imports and registers them in one call, e.g. in a spawned process.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import EmpowermentError
from ..measure_spec import MeasureSpec
from ..systems import ControlSystem
from . import gym as _records
from . import gym_plant

#: The process that imported this module (a forked child has another id and the parent's JAX).
_IMPORTED_IN = os.getpid()


def _finite_scale(scale) -> float:
    value = float(scale)
    if not np.isfinite(value):
        raise EmpowermentError(f"scale must be finite, got {scale!r}")
    return value


def make_reward_wrapper(gym):
    """The `EmpowermentReward` class (a `gymnasium.Wrapper`), built once on first access."""
    class EmpowermentReward(gym.Wrapper, gym.utils.RecordConstructorArgs):
        """Exposes the measure of the environment's current simulator state as an intrinsic
        reward.

        After every `reset` and `step`, the measure (the env's default controller's by default;
        any `MeasureSpec` via `spec`, or its fields as keyword `changes`, e.g.
        `measure="kicked-cef"`) of the simulator's state (`env.unwrapped`, float64) on the model
        of the env as configured is put in `info["empowerment"]` [nats]; with `scale` ≠ 0,
        `step` adds `scale * value` to the reward, and with `env_reward=False` the reward is
        `scale * value` alone (the intrinsic reward only; a `Monitor` underneath still records
        the env's own return). Observation wrappers underneath do not change it.
        `from_observation=True` reads the state from the observation instead
        (`state_from_observation`, the records' envs without observation wrappers only).
        """

        def __init__(self, env, scale: float = 0.0, spec: MeasureSpec | None = None, from_observation: bool = False,
                     env_reward: bool = True, **changes):
            # Recorded so that `env.spec` can recreate the wrapped env (gymnasium's check_env does).
            gym.utils.RecordConstructorArgs.__init__(self, scale=scale, spec=spec, from_observation=from_observation,
                                                     env_reward=env_reward, **changes)
            gym.Wrapper.__init__(self, env)
            self.scale = _finite_scale(scale)
            self.env_reward = bool(env_reward)
            self.from_observation = bool(from_observation)
            self.env_id = _records.env_record(env).env_id if self.from_observation else gym_plant.env_name(env)
            self._measure = gym_plant.measure_function(env, spec, **changes)

        def _value(self, obs) -> float:
            x = (_records.state_from_observation(self.env_id, obs) if self.from_observation
                 else gym_plant.read_state(self.env.unwrapped))
            return float(self._measure(x))

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            info = dict(info)
            info["empowerment"] = self._value(obs)
            return obs, info

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            value = self._value(obs)
            info = dict(info)
            info["empowerment"] = value
            if not self.env_reward:
                reward = self.scale * value
            elif self.scale != 0.0:
                reward = float(reward) + self.scale * value
            return obs, reward, terminated, truncated, info

    return EmpowermentReward


def _parameter_key(unwrapped) -> tuple:
    """What makes two sub-envs' models equal: a record's class and parameters; else the
    object itself (no sharing)."""
    record = _records.find_record(unwrapped)
    if record is None:
        return (id(unwrapped),)
    return (type(unwrapped).__qualname__,) + tuple(repr(getattr(unwrapped, n)) for n in record.params)


def _host_loop(f):
    """A one-state measure over a batch of states, one at a time (a black box's)."""
    return lambda xs: np.array([float(f(np.asarray(x))) for x in xs])


def _group_measures(unwrapped: tuple, spec, changes) -> list[tuple[np.ndarray, Any]]:
    """One measure per distinct set of sub-env parameters: `[(indices, f)]`, f vmapped over
    the group's states on a matching model, a host loop on a black box."""
    groups: dict[tuple, list[int]] = {}
    for i, u in enumerate(unwrapped):
        groups.setdefault(_parameter_key(u), []).append(i)
    out = []
    for indices in groups.values():
        u = unwrapped[indices[0]]
        system = gym_plant.env_system(u)
        f = gym_plant.measure_function(u, spec, **changes)
        if isinstance(system, ControlSystem):
            f = jax.jit(jax.vmap(f))
        else:
            f = _host_loop(f)
        out.append((np.asarray(indices), f))
    return out


def make_vector_reward_wrapper(gym):
    """The `VectorEmpowermentReward` class (a `gymnasium.vector.VectorWrapper`)."""
    class VectorEmpowermentReward(gym.vector.VectorWrapper):
        """`EmpowermentReward` for a vector env (`gymnasium.make_vec`, sync or async): the
        measure of every sub-env's simulator state on its own model (its own parameters; one
        compiled, vmapped call per distinct set), `infos["empowerment"]` (n_envs,) [nats] with
        the mask `infos["_empowerment"]`, and with `scale` ≠ 0 the rewards plus
        `scale * values` (`env_reward=False`: `scale * values` alone)."""

        def __init__(self, env, scale: float = 0.0, spec: MeasureSpec | None = None, env_reward: bool = True,
                     **changes):
            super().__init__(env)
            self.scale = _finite_scale(scale)
            self.env_reward = bool(env_reward)
            self._units = tuple(env.get_attr("unwrapped"))  # copies for an AsyncVectorEnv
            self._mujoco = [gym_plant.is_mujoco(u) for u in self._units]
            self._groups = _group_measures(self._units, spec, changes)

        def _states(self) -> np.ndarray:
            if any(self._mujoco):
                return np.stack([np.asarray(v, dtype=float) for v in self.env.get_attr("state_vector")])
            return np.stack([np.asarray(v, dtype=float) for v in self.env.get_attr("state")])

        def _values(self) -> np.ndarray:
            xs = self._states()
            values = np.empty(len(xs))
            for indices, f in self._groups:
                values[indices] = np.asarray(f(jnp.asarray(xs[indices])))
            return values

        def _with_values(self, infos) -> dict:
            infos = dict(infos)
            infos["empowerment"] = self._values()
            infos["_empowerment"] = np.ones(self.num_envs, dtype=bool)
            return infos

        def reset(self, **kwargs):
            obs, infos = self.env.reset(**kwargs)
            return obs, self._with_values(infos)

        def step(self, actions):
            obs, rewards, terminations, truncations, infos = self.env.step(actions)
            infos = self._with_values(infos)
            if not self.env_reward:
                rewards = self.scale * infos["empowerment"]
            elif self.scale != 0.0:
                rewards = np.asarray(rewards, dtype=float) + self.scale * infos["empowerment"]
            return obs, rewards, terminations, truncations, infos

    return VectorEmpowermentReward


def intrinsic_env(base_id: str, scale: float = 1.0, spec: MeasureSpec | None = None, from_observation: bool = False,
                  measure_changes: dict | None = None, **env_kwargs):
    """The entry point of the registered `empowerment/ENV` ids: the env `base_id` made with
    `env_kwargs` (its own parameters), unwrapped, with `EmpowermentReward`; refused in a
    process forked from one that had imported JAX (module docstring)."""
    if os.getpid() != _IMPORTED_IN:
        raise EmpowermentError("empowerment/ envs cannot run in a forked process (JAX was started before the fork "
                               "and may deadlock): use vector_kwargs={'context': 'spawn'} with AsyncVectorEnv")
    gym = _records.gymnasium_module()
    base = gym.make(base_id, **env_kwargs).unwrapped  # gymnasium.make adds the usual wrappers around this
    return _records.EmpowermentReward(base, scale=scale, spec=spec, from_observation=from_observation,
                                      **(measure_changes or {}))


def __getattr__(name):
    # `env.spec` names a wrapper by its class's module (gymnasium recreates wrapped envs from it).
    if name in ("EmpowermentReward", "VectorEmpowermentReward"):
        return _records.wrapper_class(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
