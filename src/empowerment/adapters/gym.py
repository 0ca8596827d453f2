r"""Gymnasium adapter: the empowerment controller on Gymnasium's own `Pendulum-v1` and
`Acrobot-v1`, and a wrapper that exposes empowerment as an intrinsic reward.

The environment steps itself (its integrator, its clipping, its discrete actions); the
controller scores its candidates on a *matching model*: a continuous-time `ControlSystem` in
the environment's own state coordinates, with parameters read from the environment
(`matching_model`). The tests compare the model's vector field with the environment's at
thousands of random states and actions, and one full environment step with the model stepped
the environment's way.

**Pendulum-v1** (`gymnasium.envs.classic_control.PendulumEnv`), state $(\theta, \dot\theta)$ =
`env.unwrapped.state`, θ from the **upright** vertical (θ = 0 upright, not wrapped by the env),
a uniform rod of mass m and length ℓ pivoted at one end (inertia mℓ²/3, gravity torque
mgℓ/2 sin θ):

$$\ddot\theta = \frac{3g}{2\ell}\sin\theta + \frac{3}{m\ell^2}u,\qquad |u| \le u_{\max}$$

The env steps it by semi-implicit Euler with `dt`: $\dot\theta' = \mathrm{clip}(\dot\theta +
\ddot\theta\,dt, \pm v_{\max})$, $\theta' = \theta + \dot\theta'\,dt$, with u clipped to
±`max_torque`. Defaults g = 10, m = 1, ℓ = 1, u_max = 2 N·m (against 5 N·m of gravity torque
at the horizontal), v_max = 8 rad/s, dt = 0.05 s. The model is our built-in
`systems.pendulum` (same angle convention, $\ddot\theta = (g'/\ell')\sin\theta + u/(m'\ell'^2)$)
with the equivalent point-mass parameters $\ell' = 2\ell/3$, $m' = 3m/4$, $g' = g$
($g'/\ell' = 3g/2\ell$, $m'\ell'^2 = m\ell^2/3$), action bound u_max. The velocity clip is not
modelled (a swing from hanging reaches ≈ 7.7 rad/s at the default parameters, below 8).

**Acrobot-v1** (`AcrobotEnv`), state $(\theta_1, \theta_2, \dot\theta_1, \dot\theta_2)$ =
`env.unwrapped.state`, θ₁ of link 1 from **hanging down** (θ = 0 hanging; tip height
$-\cos\theta_1 - \cos(\theta_1+\theta_2)$), θ₂ relative to link 1. The dynamics are the book
equations (`book_or_nips = "book"`; "nips" is refused), which our `systems.double_pendulum`
implements with θ₁ from the **upright** vertical: the model is that system evaluated at
$(\theta_1 - \pi, \theta_2, \dot\theta_1, \dot\theta_2)$ (a shift that leaves the velocities,
the vector field and the gain unchanged), with m₁, m₂ = `LINK_MASS_1/2`, ℓ₁, ℓ₂ =
`LINK_LENGTH_1/2`, ℓ_c1, ℓ_c2 = `LINK_COM_POS_1/2`, I₁ = I₂ = `LINK_MOI`, g = 9.8 (hard-coded in
the env). The env takes one RK4 step of `dt` = 0.2 s per action, wraps both angles to [−π, π]
and clips the velocities to ±4π, ±9π; actions are indices into `AVAIL_TORQUE` = (−1, 0, +1)
N·m, so a continuous action is applied as the nearest available torque (`torque_index`).
The env terminates when the tip height exceeds 1 (`run_controller` keeps stepping and reports
when that first happened).

Each matching model carries its `Task` in the env's coordinates (`system.task`): start
hanging at rest, goal upright (pendulum |θ| < 0.2 rad; acrobot both links within 0.3 rad,
$|\theta_1 - \pi|$ and $|\theta_1 + \theta_2 - \pi|$ wrapped), and the controller settings found
by experiment for the env (`decision_dt` is the env's `dt`).

**One record per env.** Everything the adapter knows about an env is its `EnvRecord` in
`ENVS`, the one place that says which envs are supported (as `systems/` gives each built-in a
`Task`): the built-in its model is and how to build that model from the env's parameters, the
shift between the two coordinates, how the observation determines the state, the default
decision step, episode length and controller settings, how a continuous action becomes the
env's, and the env's own summary numbers. The functions below look the record up once and read
its fields; adding an env is adding a record.

**The env as it is configured.** A model is built from the env instance itself
(`env.unwrapped`'s parameters: `gymnasium.make("Pendulum-v1", g=5.0)` gives a g = 5 model), never
from a fresh env of the same id. The built-in model is used only when the env's parameters are
ones it represents (`model_mismatch` checks them: the exact env class, Pendulum's `max_speed`,
Acrobot's book dynamics, no torque noise, its velocity limits); any other env whose simulator
state can be set is a black box (`adapters.gym_plant`). The env steps itself as configured,
wrappers and time limit included (`gym_plant.host_plant`); measures read the simulator's state,
never the observation (`gym_reward`).

gymnasium is an optional extra (`pip install 'empowerment[gym]'`), imported only when a
function here runs; `EmpowermentReward` and `VectorEmpowermentReward` (for `gymnasium.make_vec`)
are created on first access (`adapters.gym_reward`), and importing this module registers the
intrinsic-reward envs (`adapters.gym_envs`).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError
from ..controller import Episode
from ..systems import ControlSystem, DoublePendulumParams, double_pendulum, pendulum
from ..systems.double_pendulum import drift as book_drift
from ..systems.double_pendulum import gain as book_gain
from ..systems.double_pendulum import links as book_links
from . import require


@dataclasses.dataclass(frozen=True)
class EnvRecord:
    r"""What the adapter knows about one supported Gymnasium env (see the module docstring).

    **Arguments:**

    - `env_id`: the env's Gymnasium id (e.g. "Pendulum-v1").
    - `builtin`: the name of the built-in system in `empowerment.systems` that the matching
      model is, in the built-in's coordinates (e.g. "double_pendulum").
    - `build(unwrapped) -> ControlSystem`: the matching model in the env's coordinates, its
      parameters read from `env.unwrapped`, with the task's start, goal and drawing in the env's
      coordinates (`matching_model` sets the record's controller settings on its task); raises
      `EmpowermentError` for an env variant it has no model for.
    - `shift`: env state − `shift` = the built-in's state, (d_x,) [rad, rad/s].
    - `obs_width`: the number of components of one observation.
    - `state_from_obs(obs) -> state`: the env's state (..., d_x) from observations
      (..., `obs_width`) [float64].
    - `decision_dt`: the env's default `dt`, the controller's decision step [s].
    - `duration`: the default episode length of `run_controller` [s].
    - `controller`: the other controller settings found for the env, as flat
      `Controller.with_settings` keywords (a mapping; stored as a tuple of pairs).
    - `applied(unwrapped, a) -> a'`: the action the env really applies for the model's action
      `a` (d_a,), in the model's units (what an episode records).
    - `to_env(unwrapped, a) -> action`: the env's own action for `a` (for `env.unwrapped.step`).
    - `env_class`: the env's class, "module:Class" (an instance of it, or of a subclass, is
      this env; only the class itself has the matching model).
    - `mismatch(unwrapped) -> str | None`: the first parameter of the env that the model cannot
      represent, as "name=value (why)", or None when the model matches.
    - `params`: the names of the env's parameters that the model is built from (`unwrapped`
      attributes; equal values give an equal model).
    - `metrics(episode) -> dict`: the env's own summary numbers of an episode (its termination,
      its goal), or None.
    """

    env_id: str
    builtin: str
    build: Callable[[Any], ControlSystem]
    shift: tuple[float, ...]
    obs_width: int
    state_from_obs: Callable[[np.ndarray], np.ndarray]
    decision_dt: float
    duration: float
    controller: tuple[tuple[str, Any], ...]
    applied: Callable[[Any, np.ndarray], np.ndarray]
    to_env: Callable[[Any, np.ndarray], Any]
    env_class: str = ""
    mismatch: Callable[[Any], str | None] = lambda u: None
    params: tuple[str, ...] = ()
    metrics: Callable[[Episode], dict] | None = None

    def __post_init__(self):
        object.__setattr__(self, "shift", tuple(float(v) for v in self.shift))
        object.__setattr__(self, "controller", tuple(dict(self.controller).items()))

    @property
    def controller_settings(self) -> dict[str, Any]:
        """The default controller settings: `decision_dt` and `controller`, as a fresh dict."""
        return {"decision_dt": self.decision_dt, **dict(self.controller)}

    def settings_for(self, unwrapped) -> dict[str, Any]:
        """The controller settings for one env instance: `controller_settings` with its own
        `dt` [s] as the decision step."""
        return {**self.controller_settings, "decision_dt": float(unwrapped.dt)}

    def is_instance(self, unwrapped) -> bool:
        """Whether `unwrapped` is this env (an instance of `env_class` or of a subclass)."""
        module, _, name = self.env_class.partition(":")
        mod = sys.modules.get(module)  # a class never imported has no instances
        return mod is not None and isinstance(unwrapped, getattr(mod, name))


# ------------------------------------------------------------------ Pendulum-v1

def _pendulum_model(u) -> ControlSystem:
    m, l, g = float(u.m), float(u.l), float(u.g)
    builtin = pendulum(m=0.75 * m, l=2.0 * l / 3.0, g=g, action_bound=float(u.max_torque))
    return builtin.replace(
        name="gym:Pendulum-v1",
        description=f"Gymnasium Pendulum-v1 (uniform rod m={m}, l={l}, g={g}) as the point-mass pendulum "
                    f"m'=3m/4, l'=2l/3; theta from upright",
    )


def _exact_class(u, name: str) -> str | None:
    if type(u).__name__ != name:
        return f"class={type(u).__qualname__} (a subclass of {name}; its physics may differ from the model's)"
    return None


def _pendulum_mismatch(u) -> str | None:
    if (reason := _exact_class(u, "PendulumEnv")) is not None:
        return reason
    if float(u.max_speed) != 8.0:
        return (f"max_speed={u.max_speed} (the model does not clip the velocity; it was checked against the "
                "env's default clip of 8 rad/s, which a swing-up does not reach)")
    return None


def _pendulum_state(o: np.ndarray) -> np.ndarray:
    # (cos θ, sin θ, θ̇)
    return np.stack([np.arctan2(o[..., 1], o[..., 0]), o[..., 2]], axis=-1)


def _continuous_action(u, a):
    return a


def _torque_array(u, a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).reshape(1)


# ------------------------------------------------------------------ Acrobot-v1

#: The env's θ₁ is from hanging; the built-in double pendulum's from upright.
_ACROBOT_SHIFT = (np.pi, 0.0, 0.0, 0.0)


def _acrobot_drift(x, p):
    return book_drift(x - jnp.array(_ACROBOT_SHIFT, dtype=x.dtype), p)


def _acrobot_gain(x, p):
    return book_gain(x - jnp.array(_ACROBOT_SHIFT, dtype=x.dtype), p)


def _acrobot_links(x, params=None):
    return book_links(np.asarray(x) - np.asarray(_ACROBOT_SHIFT), params)


def _acrobot_mismatch(u) -> str | None:
    if (reason := _exact_class(u, "AcrobotEnv")) is not None:
        return reason
    if u.book_or_nips != "book":
        return f"book_or_nips={u.book_or_nips!r} (the model has the book dynamics only)"
    if float(u.torque_noise_max) != 0.0:
        return f"torque_noise_max={u.torque_noise_max} (the model has no torque noise)"
    for name, default in (("MAX_VEL_1", 4 * np.pi), ("MAX_VEL_2", 9 * np.pi)):
        if float(getattr(u, name)) != default:
            return f"{name}={getattr(u, name)} (the model does not clip the velocities; checked at the default)"
    return None


def _acrobot_model(u) -> ControlSystem:
    params = DoublePendulumParams(
        m1=float(u.LINK_MASS_1), m2=float(u.LINK_MASS_2), l1=float(u.LINK_LENGTH_1), l2=float(u.LINK_LENGTH_2),
        lc1=float(u.LINK_COM_POS_1), lc2=float(u.LINK_COM_POS_2), I1=float(u.LINK_MOI), I2=float(u.LINK_MOI),
        g=9.8)  # g is hard-coded in AcrobotEnv._dsdt
    task = double_pendulum().task.replace(start=(0.0, 0.0, 0.0, 0.0), goal=_ACROBOT_SHIFT, links=_acrobot_links)
    return ControlSystem(
        drift=_acrobot_drift, gain=_acrobot_gain, params=params, state_dim=4, action_dim=1,
        action_bound=float(np.max(np.abs(u.AVAIL_TORQUE))), name="gym:Acrobot-v1",
        state_names=("theta1", "theta2", "theta1_dot", "theta2_dot"), state_units=("rad", "rad", "rad/s", "rad/s"),
        action_units="N m", task=task,
        description="Gymnasium Acrobot-v1 (book dynamics), theta1 from hanging, theta2 relative to link 1: "
                    "the built-in double pendulum at theta1 - pi",
    )


def _acrobot_state(o: np.ndarray) -> np.ndarray:
    # (cos θ₁, sin θ₁, cos θ₂, sin θ₂, θ̇₁, θ̇₂)
    return np.stack([np.arctan2(o[..., 1], o[..., 0]), np.arctan2(o[..., 3], o[..., 2]), o[..., 4], o[..., 5]],
                    axis=-1)


def _nearest_torque(u, a) -> np.ndarray:
    torques = np.asarray(u.AVAIL_TORQUE, dtype=float)
    return np.array([torques[torque_index(torques, np.asarray(a)[0])]])


def _torque_index_action(u, a) -> int:
    return torque_index(u.AVAIL_TORQUE, a[0])


def _acrobot_metrics(episode) -> dict:
    """When the env's own termination condition (tip height > 1 m) first held."""
    states = np.asarray(episode.states)
    tip = -np.cos(states[:, 0]) - np.cos(states[:, 0] + states[:, 1])
    hit = np.flatnonzero(tip > 1.0)
    return {"goal": "upright within 0.3 rad (both links)",
            "env_terminated_at_s": None if hit.size == 0 else round(float(np.asarray(episode.times)[hit[0]]), 9),
            "max_tip_height_m": float(np.max(tip))}


# ------------------------------------------------------------------ the supported envs

#: Every supported env's record, by env id: the one place that says which envs are supported.
ENVS: dict[str, EnvRecord] = {record.env_id: record for record in (
    # Pendulum-v1, from hanging at rest, 30 s: upright (< 0.2 rad) for good from 3.30 s with
    # empowerment, kicked CEF and controlled Lyapunov alike (mean |a| over the last 5 s < 1e-13);
    # 16/16 starts perturbed by ±0.3 reach it within 3.6 s. The pendulum's defaults (t_e = 0.5 s,
    # lookahead 0.4 s) never get above 1.15 rad here; t_e ≤ 0.3 s with lookahead 0.1-0.4 s all
    # work, and t_e = 0.5 s works with P ≤ 10 and lookahead 0.2 s.
    EnvRecord(env_id="Pendulum-v1", builtin="pendulum", build=_pendulum_model, shift=(0.0, 0.0), obs_width=3,
              state_from_obs=_pendulum_state, decision_dt=0.05, duration=30.0,
              controller={"horizon": 0.2, "lookahead": 0.2}, applied=_continuous_action, to_env=_torque_array,
              env_class="gymnasium.envs.classic_control.pendulum:PendulumEnv", mismatch=_pendulum_mismatch,
              params=("g", "m", "l", "max_torque", "dt", "max_speed")),
    # Acrobot-v1: not solved. Torques are the env's {-1, 0, +1}, so "grid" over exactly those.
    # From hanging at rest, 30 s: closest approach 0.69 rad from upright, env termination
    # (tip height > 1) first at 28.4 s; in 60 s: closest 0.038 rad (at 54.8 s), in the goal for
    # at most 0.2 s at a time. Kicked CEF and controlled Lyapunov with these settings never leave
    # rest, nor does empowerment with t_e = 1.5 or 2.5 s. From 6 starts within ±0.1 of hanging
    # (the env's own reset range), 5 met the env's termination within 30 s (closest 0.42-1.49 rad).
    EnvRecord(env_id="Acrobot-v1", builtin="double_pendulum", build=_acrobot_model, shift=_ACROBOT_SHIFT,
              obs_width=6, state_from_obs=_acrobot_state, decision_dt=0.2, duration=30.0,
              controller={"rule": "grid", "horizon": 2.0, "lookahead": 0.4}, applied=_nearest_torque,
              to_env=_torque_index_action, env_class="gymnasium.envs.classic_control.acrobot:AcrobotEnv",
              mismatch=_acrobot_mismatch, metrics=_acrobot_metrics,
              params=("LINK_MASS_1", "LINK_MASS_2", "LINK_LENGTH_1", "LINK_LENGTH_2", "LINK_COM_POS_1",
                      "LINK_COM_POS_2", "LINK_MOI", "AVAIL_TORQUE", "dt", "book_or_nips", "torque_noise_max",
                      "MAX_VEL_1", "MAX_VEL_2")),
)}

SUPPORTED_ENVS = tuple(ENVS)

#: The default controller settings of each env's matching model (its task's), as dicts.
PENDULUM_CONTROLLER = ENVS["Pendulum-v1"].controller_settings
ACROBOT_CONTROLLER = ENVS["Acrobot-v1"].controller_settings


def gymnasium_module() -> Any:
    """The `gymnasium` package, imported when first asked for.

    **Returns:** the module; raises `EmpowermentError` naming the extra `gym` when it is missing."""
    return require("gymnasium", "gym")


_gym = gymnasium_module


def env_id_of(env: Any) -> str:
    """The env id of a Gymnasium env; refuses unsupported ones.

    **Arguments:**

    - `env`: a Gymnasium env (wrapped or not) or an id string (with or without the `gym:`
      prefix).

    **Returns:** the id, one of `SUPPORTED_ENVS` ("Pendulum-v1", "Acrobot-v1"); raises
    `EmpowermentError` for another env."""
    if isinstance(env, str):
        env_id = env
    else:
        spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
        env_id = getattr(spec, "id", None)
        if env_id is None:
            raise EmpowermentError(f"cannot tell which environment {env!r} is (it has no spec.id); "
                                   f"supported: {', '.join(SUPPORTED_ENVS)}")
    env_id = env_id.removeprefix("gym:")
    if env_id not in ENVS:
        raise EmpowermentError(f"no matching model for Gymnasium environment {env_id!r}; "
                               f"supported: {', '.join(SUPPORTED_ENVS)}")
    return env_id


def find_record(env: Any) -> EnvRecord | None:
    """The record of an env instance, or None for an env the adapter has no record of.

    **Arguments:**

    - `env`: a Gymnasium env (wrapped or not): found by its unwrapped class (an instance of a
      record's `env_class` or of a subclass), else by its `spec.id`.

    **Returns:** the `EnvRecord`, or None."""
    unwrapped = getattr(env, "unwrapped", env)
    for record in ENVS.values():
        if record.is_instance(unwrapped):
            return record
    spec = getattr(env, "spec", None) or getattr(unwrapped, "spec", None)
    return ENVS.get(getattr(spec, "id", None))


def env_record(env: Any) -> EnvRecord:
    """The record of a supported Gymnasium env.

    **Arguments:**

    - `env`: a Gymnasium env (wrapped or not) or an id string (with or without the `gym:`
      prefix).

    **Returns:** its `EnvRecord` from `ENVS`; raises `EmpowermentError` naming the supported ids
    for another env."""
    if not isinstance(env, str) and (record := find_record(env)) is not None:
        return record
    return ENVS[env_id_of(env)]


def model_mismatch(env: Any) -> str | None:
    """Why the built-in matching model does not represent this env instance, or None.

    **Arguments:**

    - `env`: a Gymnasium env instance (wrapped or not) with a record (`env_record`).

    **Returns:** the first parameter the model cannot represent, "name=value (why)", or None
    when the model matches (its parameters are then read from the env)."""
    return env_record(env).mismatch(env.unwrapped)


def matching_model(env: Any, **env_kwargs: Any) -> ControlSystem:
    """The continuous-time model of `env` in the env's own state coordinates, with the env's
    parameters and its `Task` (see the module docstring).

    **Arguments:**

    - `env`: a Gymnasium env instance (its own parameters are read: `env.unwrapped`), or an env
      id, made with `gymnasium.make(env_id, **env_kwargs)`.
    - `**env_kwargs`: the env's constructor keywords, with an id only (e.g. `g=5.0`).

    **Returns:** the `ControlSystem`: for Pendulum-v1 the built-in pendulum with the equivalent
    point-mass parameters, for Acrobot-v1 the book double pendulum at θ₁ − π; torque actions
    [N·m] bounded by the env's; its task's controller has the env's `dt` as decision step.
    Raises `EmpowermentError` naming the parameter when the env has one the model cannot
    represent (`model_mismatch`; `gym_plant.env_system` then gives a black box)."""
    if isinstance(env, str):
        made = _gym().make(env_id_of(env), **env_kwargs)
        try:
            return matching_model(made)
        finally:
            made.close()
    if env_kwargs:
        raise EmpowermentError(f"env_kwargs go with an env id, not with an env instance (got {sorted(env_kwargs)}); "
                               "the instance's own parameters are used")
    record = env_record(env)
    unwrapped = env.unwrapped
    reason = record.mismatch(unwrapped)
    if reason is not None:
        raise EmpowermentError(f"{record.env_id} with {reason} has no matching model; "
                               "adapters.gym_plant.env_system(env) makes it a black box")
    model = record.build(unwrapped)
    return model.replace(task=model.task.replace(controller=record.settings_for(unwrapped), catch=None))


def to_builtin(env_id: str, states: ArrayLike) -> np.ndarray:
    """States in the env's coordinates → the coordinates of the matching built-in system
    (the pendulum, the double pendulum).

    **Arguments:**

    - `env_id`: "Pendulum-v1" or "Acrobot-v1" (or a `gym:` id).
    - `states`: states (..., d_x) in the env's coordinates [rad, rad/s].

    **Returns:** the states in the built-in's coordinates, same shape: θ₁ − π for Acrobot-v1,
    unchanged for Pendulum-v1."""
    return np.asarray(states, dtype=float) - np.asarray(env_record(env_id).shift)


def torque_index(torques: ArrayLike, a: float) -> int:
    """The index of the available torque nearest to `a` (Acrobot's discrete actions).

    **Arguments:**

    - `torques`: the available torques [N·m] (Acrobot-v1's `AVAIL_TORQUE`).
    - `a`: the continuous action [N·m].

    **Returns:** the index into `torques` (the first of two equally near)."""
    return int(np.argmin(np.abs(np.asarray(torques, dtype=float) - float(a))))


def state_from_observation(env_id: str, obs: ArrayLike) -> np.ndarray:
    r"""The env's state from its observation, for the envs whose observation determines it:
    Pendulum-v1's $(\cos\theta, \sin\theta, \dot\theta)$ and Acrobot-v1's
    $(\cos\theta_1, \sin\theta_1, \cos\theta_2, \sin\theta_2, \dot\theta_1, \dot\theta_2)$.

    **Arguments:**

    - `env_id`: "Pendulum-v1" or "Acrobot-v1" (or a `gym:` id).
    - `obs`: one observation, or a batch (..., n_obs) from a vector env.

    **Returns:** the state (..., d_x) in the env's coordinates, angles in (−π, π] (the measures
    are 2π-periodic in them), in float64: exact up to the observation's own float32 rounding."""
    record = env_record(env_id)
    o = np.asarray(obs, dtype=float)
    if o.shape[-1:] != (record.obs_width,):
        raise EmpowermentError(f"an observation of {record.env_id} has {record.obs_width} components, "
                               f"got shape {o.shape}")
    return record.state_from_obs(o)


# ------------------------------------------------------------------ the env as configured, the rewards

#: Names of `gym_plant` that this module also offers (looked up when asked for: `gym_plant`
#: imports this module, so importing either first works).
PLANT_NAMES = ("env_system", "host_plant", "measure_function", "run_controller")


def register_envs() -> list[str]:
    """Register `empowerment/Pendulum-v1` and `empowerment/Acrobot-v1` with Gymnasium: the env
    with the intrinsic reward, `gymnasium.make("empowerment/Pendulum-v1", scale=1.0, g=5.0)`
    (keywords: `scale` (default 1), `spec`, `from_observation`, `measure_changes`
    (MeasureSpec fields), and the env's own), with the env's own episode length. The entry
    point is a string, so spawned processes can make them. Importing `adapters.gym` calls
    this; calling it again changes nothing.

    **Returns:** the registered ids."""
    gym = _gym()
    ids = []
    for env_id in SUPPORTED_ENVS:
        new = f"empowerment/{env_id}"
        if new not in gym.registry:
            gym.register(id=new, entry_point="empowerment.adapters.gym_reward:intrinsic_env",
                         kwargs={"base_id": env_id}, max_episode_steps=gym.spec(env_id).max_episode_steps)
        ids.append(new)
    return ids


_LAZY = {}


def wrapper_class(name: str) -> type:
    """A reward wrapper class, made once (it subclasses Gymnasium's, so it is built on first use).

    **Arguments:**

    - `name`: "EmpowermentReward" or "VectorEmpowermentReward".

    **Returns:** the class."""
    from . import gym_reward

    makers = {"EmpowermentReward": gym_reward.make_reward_wrapper,
              "VectorEmpowermentReward": gym_reward.make_vector_reward_wrapper}
    if name not in _LAZY:
        _LAZY[name] = makers[name](_gym())
    return _LAZY[name]


def __getattr__(name):
    # The wrappers subclass gymnasium's classes, so they are built on first access.
    if name in ("EmpowermentReward", "VectorEmpowermentReward"):
        return wrapper_class(name)
    if name in PLANT_NAMES:
        from . import gym_plant

        return getattr(gym_plant, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


try:  # the empowerment/ENV ids, registered whenever gymnasium is installed (it has no plugin entry points)
    register_envs()
except EmpowermentError:
    pass
