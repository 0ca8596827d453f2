r"""Gymnasium MuJoCo envs (`InvertedPendulum-v5`, `InvertedDoublePendulum-v5`, `Reacher-v5`,
`Hopper-v5`, ...) as their own MuJoCo model: the C black box or MJX, checked against the env.

A `gymnasium.envs.mujoco.MujocoEnv` steps its simulator by `do_simulation(action, frame_skip)`:
`data.ctrl = action`, then `frame_skip` calls of `mj_step` (MuJoCo clamps `ctrl` to each
actuator's `ctrlrange`); its state is `state_vector()` = (qpos, qvel), set by
`set_state(qpos, qvel)`, and its `dt` is `frame_skip` × `model.opt.timestep` [s]. That is
exactly one step of `adapters.mujoco.mujoco_system(model, frame_skip=frame_skip)` (C MuJoCo,
centered finite-difference Jacobians) and of `adapters.mjx.mjx_system(model, frame_skip=...)`
(MJX: the step traced by JAX, exact Jacobians by autodiff, vmapped landscapes, compiled
episodes), so `model_system` builds either from a copy of **the env's own** `MjModel`, as the
env was configured (`xml_file`, `frame_skip` and the other constructor keywords are already in
it), in the same (qpos, qvel) coordinates.

**Checked, not assumed.** An env class may do more than `do_simulation` in its `step` (scale
or filter the action, perturb the state). `step_mismatch` steps a private copy of the env
(`gym_plant.black_box`) and the model from the same states (the env's start and one moved by
0.1 in every coordinate) with the same action (half the bound in every component), and
compares the next states: they must agree to `CHECK_RTOL` relative to the state's scale. C
MuJoCo agrees with the env to rounding. The check is made with the C model for MJX too: MJX's
float64 step equals C's `mj_step` to rounding (`tests/test_mjx.py`), and checking MJX itself
would compile its step (about a minute on a 2-core CPU) before anything else. When they do not
agree, `gym_plant.env_system` uses the env's own step as the black box instead (or refuses
`backend="mujoco"`/`"mjx"`).

Models with ball or free joints (quaternion `qpos`, e.g. `Ant-v5`, `Humanoid-v5`) have a
tangent space smaller than the state: the C black box handles them (`adapters.mujoco`), MJX
refuses them.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from .._checks import EmpowermentError
from ..systems import BlackBoxSystem, DiscreteSystem

#: Next-state agreement required between the env's step and its model's, relative to
#: max(1, |x'|): far above rounding (1e-16) and MJX's contact-free float64 step, far below any
#: change of dynamics (a scaled action or another timestep moves x' by ≥ 1e-4).
CHECK_RTOL = 1e-8
BACKENDS = ("mujoco", "mjx")


def is_mujoco_env(unwrapped: Any) -> bool:
    """Whether an unwrapped env is one of Gymnasium's `MujocoEnv`s (checked by class, without
    importing Gymnasium's MuJoCo module)."""
    return any(c.__name__ == "MujocoEnv" and c.__module__.startswith("gymnasium.envs.mujoco")
               for c in type(unwrapped).__mro__)


def env_model(env: Any) -> tuple[Any, int]:
    """A copy of the env's own `MjModel` and its `frame_skip`.

    **Arguments:**

    - `env`: a Gymnasium MuJoCo env (wrapped or not).

    **Returns:** `(model, frame_skip)`; the copy is the env's model as configured, private to
    the system built from it (later changes to the env's model do not reach it)."""
    u = env.unwrapped
    if not is_mujoco_env(u):
        raise EmpowermentError(f"{type(u).__name__} is not a Gymnasium MujocoEnv, so it has no MuJoCo model to use")
    return copy.deepcopy(u.model), int(u.frame_skip)


def model_system(env: Any, *, backend: str = "mujoco", steps: int = 1, name: str | None = None
                 ) -> BlackBoxSystem | DiscreteSystem:
    """The MuJoCo model of a Gymnasium MuJoCo env as a system of `steps` env steps.

    **Arguments:**

    - `env`: a Gymnasium MuJoCo env (wrapped or not).
    - `backend`: "mujoco" (default; C MuJoCo, `adapters.mujoco.mujoco_system`) or "mjx"
      (`adapters.mjx.mjx_system`).
    - `steps`: env steps per step of the system: `frame_skip` = steps × the env's.
    - `name`: the system's name (default "gym:ENV_ID", "mjx:gym:ENV_ID" for MJX).

    **Returns:** the system (state (qpos, qvel), action = ctrl, `dt` = steps × the env's dt
    [s]); not yet checked against the env (`step_mismatch`)."""
    from .gym_plant import env_name

    if backend not in BACKENDS:
        raise EmpowermentError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    model, frame_skip = env_model(env)
    label = f"gym:{env_name(env)}"
    if backend == "mjx":
        from .mjx import mjx_system

        return mjx_system(model, frame_skip=frame_skip * int(steps), name=name or f"mjx:{label}")
    from .mujoco import mujoco_system

    return mujoco_system(model, frame_skip=frame_skip * int(steps), name=name or label)


def _check_states(env: Any) -> list[np.ndarray]:
    from .gym_plant import read_state, settable_copy

    x0 = read_state(settable_copy(env))
    return [x0, x0 + 0.1]


def step_mismatch(env: Any, system: BlackBoxSystem | DiscreteSystem) -> str | None:
    """Why `system` does not step as the env does (module docstring), or None when it does.

    **Arguments:**

    - `env`: the Gymnasium MuJoCo env.
    - `system`: its `model_system` of one env step.

    **Returns:** None, or one sentence with the largest relative difference of the next
    states."""
    from .gym_plant import black_box

    own = black_box(env)
    bound = system.action_bound if system.action_bound is not None else 1.0
    a = np.full(system.action_dim, 0.5 * bound)
    worst = 0.0
    for x in _check_states(env):
        x_env = np.asarray(own.step(x, a), dtype=float)
        step = system if isinstance(system, DiscreteSystem) else system.step
        x_model = np.asarray(step(x, a), dtype=float)
        worst = max(worst, float(np.max(np.abs(x_model - x_env) / np.maximum(1.0, np.abs(x_env)))))
    if worst <= CHECK_RTOL:
        return None
    return (f"one step of its MuJoCo model differs from the env's own step by {worst:.2g} (relative; allowed "
            f"{CHECK_RTOL:g}), so its step does more than frame_skip mj_step calls with ctrl = action")
