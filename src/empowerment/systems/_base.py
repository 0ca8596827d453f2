r"""The three kinds of system the library works on.

* `ControlSystem` — continuous time, control-affine, Itô form (the paper's eq. FullDynCont):
  $dx = f(x)\,dt + g(x)\,da + h(x)\,dW$, with $h = g$ unless given.
* `DiscreteSystem` — one step of fixed duration `dt`: $x' = \mathrm{step}(x, a, w)$.
  `discretize` makes one from a `ControlSystem`; `discrete_map` makes one from a map
  $x' = F(x) + G(x)a + H(x)w$.
* `BlackBoxSystem` — a step function `step(x, a) -> x'` that JAX cannot trace (NumPy, a
  foreign simulator); linearized by finite differences.

Conventions shared by all three (see `DiscreteSystem`): within one step the action `a` and the
noise input `w` are held constant ("zero-order hold"). The action energy of a step is
$|a|^2\,dt$, so the power budget $P$ is the total energy $\int |a|^2 dt$ over the action window.
Process noise is a Wiener process of intensity $Q$ (covariance $Q\,dt$ per step), which in the
held-input form means $w \sim \mathcal N(0, Q/dt)$.

`ControlSystem` and `DiscreteSystem` are pytrees: `params` and `observation` are leaves, so
`jax.grad` and `jax.vmap` over a system reach its parameters; everything else is static.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import EmpowermentError, positive_float

PyTree = Any


def observation_matrix(observation, state_dim: int):
    """The observation as a matrix C (d_y × d_x): None → identity, indices → rows of I."""
    if observation is None:
        return np.eye(state_dim)
    if isinstance(observation, (tuple, list)) and all(
        isinstance(i, (int, np.integer)) for i in observation
    ):
        idx = list(observation)
        if not idx or len(set(idx)) != len(idx) or min(idx) < 0 or max(idx) >= state_dim:
            raise EmpowermentError(
                f"observation indices must be distinct integers in [0, {state_dim}), got {idx}"
            )
        return np.eye(state_dim)[idx]
    shape = np.shape(observation)
    if len(shape) != 2 or shape[1] != state_dim or shape[0] < 1:
        raise EmpowermentError(
            f"observation must be None (full state), a tuple of state indices, or a matrix "
            f"of shape (d_y, {state_dim}); got shape {shape}"
        )
    return observation


def _check_dims(state_dim, action_dim):
    for name, v in (("state_dim", state_dim), ("action_dim", action_dim)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise EmpowermentError(f"{name} must be a positive integer, got {v!r}")


def _names(names, n, default):
    if names is None:
        return tuple(f"{default}{i}" for i in range(n))
    names = tuple(names)
    if len(names) != n:
        raise EmpowermentError(f"expected {n} names, got {len(names)}: {names}")
    return names


def _normalize_common(system):
    """Shared `__post_init__` work: the observation as a matrix, names and units as tuples."""
    d = system.state_dim
    object.__setattr__(system, "observation", observation_matrix(system.observation, d))
    object.__setattr__(system, "state_names", _names(system.state_names, d, "x"))
    units = ("",) * d if system.state_units is None else _names(system.state_units, d, "")
    object.__setattr__(system, "state_units", units)


@dataclasses.dataclass(frozen=True)
class ControlSystem:
    r"""A continuous-time control-affine system $dx = f(x)dt + g(x)da + h(x)dW$.

    **Arguments:**

    - `drift`: $f(x, \text{params}) \to \dot x$, shape (d_x,). Written in `jax.numpy`.
    - `gain`: $g(x, \text{params})$, shape (d_x, d_a): how the action enters.
    - `params`: any pytree of parameters (a dict, a NamedTuple, …).
    - `state_dim`, `action_dim`: d_x and d_a.
    - `noise_gain`: $h(x, \text{params})$, shape (d_x, d_w); `None` means $h = g$ (the paper).
    - `noise_dim`: d_w, needed only with a `noise_gain`; inferred when omitted.
    - `observation`: what is observed: `None` (the whole state), a tuple of state indices,
      or a matrix C of shape (d_y, d_x).
    - `action_bound`: $|a_i| \le$ this, for controllers; `None` for unbounded.
    - `name`, `state_names`, `state_units`, `action_units`, `description`: documentation.
    """

    drift: Callable[[jax.Array, PyTree], jax.Array]
    gain: Callable[[jax.Array, PyTree], jax.Array]
    params: PyTree
    state_dim: int
    action_dim: int
    noise_gain: Callable[[jax.Array, PyTree], jax.Array] | None = None
    noise_dim: int | None = None
    observation: Any = None
    action_bound: float | None = None
    name: str = "system"
    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    action_units: str = ""
    description: str = ""

    def __post_init__(self):
        _check_dims(self.state_dim, self.action_dim)
        _normalize_common(self)
        if self.noise_gain is None:
            object.__setattr__(self, "noise_dim", self.action_dim)
        elif self.noise_dim is None:
            shape = jax.eval_shape(self.noise_gain, jnp.zeros(self.state_dim), self.params).shape
            object.__setattr__(self, "noise_dim", int(shape[1]))

    @property
    def observed_dim(self) -> int:
        """d_y, the number of observed components."""
        return int(np.shape(self.observation)[0])

    def vector_field(self, x, a, w, params=None):
        r"""$\dot x = f(x) + g(x)a + h(x)w$ with the inputs held constant."""
        p = self.params if params is None else params
        # g a as multiply-and-sum: XLA fuses it with the drift (a tiny `dot` is a separate kernel).
        if self.noise_gain is None:
            return self.drift(x, p) + jnp.sum(self.gain(x, p) * (a + w), axis=-1)
        return (self.drift(x, p) + jnp.sum(self.gain(x, p) * a, axis=-1)
                + jnp.sum(self.noise_gain(x, p) * w, axis=-1))

    def replace(self, **changes) -> "ControlSystem":
        """A copy with some fields changed (e.g. `params=...`, `observation=(0,)`)."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class DiscreteSystem:
    r"""A discrete-time system, one step of duration `dt`: $x_{k+1} = \text{step}(x_k, a_k, w_k)$.

    `step(x, a, w, params)` takes the action $a$ (d_a,) and the noise input $w$ (d_w,), both
    held over the step. The linear response uses the Jacobians of this same function, so the
    trajectory and its linearization never disagree.

    Power and noise scaling (why `dt` is here even for a map): the energy of a step is
    $|a|^2 dt$; process noise of intensity $Q$ is $w \sim \mathcal N(0, Q/dt)$. For a map with
    `dt = 1` this reads $\sum_k |a_k|^2 \le P$ and $w_k \sim \mathcal N(0, Q)$.

    **Arguments:** as `ControlSystem`, plus `step`, `dt` (seconds), `integrator`
    (a label: "euler", "rk4", "map", ...) and `noise_like_action`: True when the noise enters
    exactly like the action (step(x, a, w) depends on a + w only; h = g), which lets the
    noise Gramian reuse the action's Jacobians.
    """

    step: Callable[[jax.Array, jax.Array, jax.Array, PyTree], jax.Array]
    params: PyTree
    state_dim: int
    action_dim: int
    dt: float
    noise_dim: int | None = None
    observation: Any = None
    action_bound: float | None = None
    integrator: str = "map"
    noise_like_action: bool = False
    name: str = "system"
    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    action_units: str = ""
    description: str = ""

    def __post_init__(self):
        _check_dims(self.state_dim, self.action_dim)
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        _normalize_common(self)
        if self.noise_dim is None:
            object.__setattr__(self, "noise_dim", self.action_dim)

    @property
    def observed_dim(self) -> int:
        return int(np.shape(self.observation)[0])

    def steps(self, seconds: float) -> int:
        """The number of steps in `seconds` (must be a whole multiple of `dt`)."""
        from .._checks import steps_from_seconds

        return steps_from_seconds("duration", seconds, self.dt)

    def __call__(self, x, a=None, w=None):
        """One step with the system's own parameters; `a` and `w` default to zero."""
        a = jnp.zeros(self.action_dim) if a is None else a
        w = jnp.zeros(self.noise_dim) if w is None else w
        return self.step(x, a, w, self.params)

    def replace(self, **changes) -> "DiscreteSystem":
        return dataclasses.replace(self, **changes)


_META_COMMON = ["state_dim", "action_dim", "noise_dim", "action_bound", "name", "state_names",
                "state_units", "action_units", "description"]
jax.tree_util.register_dataclass(
    ControlSystem,
    data_fields=["params", "observation"],
    meta_fields=["drift", "gain", "noise_gain", *_META_COMMON],
)
jax.tree_util.register_dataclass(
    DiscreteSystem,
    data_fields=["params", "observation"],
    meta_fields=["step", "dt", "integrator", "noise_like_action", *_META_COMMON],
)


def discrete_map(
    F: Callable,
    G: Callable,
    params: PyTree = None,
    *,
    state_dim: int,
    action_dim: int,
    H: Callable | None = None,
    noise_dim: int | None = None,
    dt: float = 1.0,
    **info,
) -> DiscreteSystem:
    r"""A discrete-time control-affine map $x' = F(x) + G(x)a + H(x)w$ ($H = G$ by default).

    `F(x, params)` → (d_x,), `G(x, params)` → (d_x, d_a), `H(x, params)` → (d_x, d_w).
    Keyword `info` is passed to `DiscreteSystem` (observation, action_bound, names, ...).
    """
    Hn = G if H is None else H
    if H is not None and noise_dim is None:
        noise_dim = int(jax.eval_shape(H, jnp.zeros(state_dim), params).shape[1])

    def step(x, a, w, p):
        return F(x, p) + G(x, p) @ a + Hn(x, p) @ w

    return DiscreteSystem(step=step, params=params, state_dim=state_dim, action_dim=action_dim,
                          noise_dim=noise_dim, dt=dt, integrator="map", noise_like_action=H is None, **info)


@dataclasses.dataclass(frozen=True)
class BlackBoxSystem:
    r"""A simulator step `step(x, a) -> x'` that JAX cannot trace (plain NumPy, C, a foreign
    simulator). Process noise enters like the action, $x' = \text{step}(x, a + w)$, so the
    noise Jacobian is the action's ($\tilde W = \tilde B$).

    **Linearization.** Without `jacobians`, by central finite differences of `step`,
    $\partial_j \text{step} \approx [\text{step}(z + h e_j) - \text{step}(z - h e_j)]/2h$, with
    $h = $ `fd_step` $\cdot \max(1, |z_j|)$ over $z = (x, a)$. The default `fd_step`
    $= \epsilon^{1/3} \approx 6\cdot 10^{-6}$ balances the truncation error
    $h^2 |\partial^3 \text{step}|/6$ against the rounding error $\epsilon |\text{step}|/h$. For a
    smooth step computed in float64 the rounding term dominates: every entry of
    $\partial\text{step}/\partial(x, a)$ is off by about $\epsilon|x'|/h \approx 4\cdot 10^{-11}|x'|$
    (measured on the built-in pendulum, double pendulum and cart-pole: below
    $10^{-9}\max(1, |x'|)$, tests/test_black_box.py), and measures agree with autodiff to
    $10^{-7}$ relative or better. A step that is itself computed less accurately (an iterative
    solver with a tolerance τ) needs a larger `fd_step`: the rounding term becomes τ/h.

    With `jacobians(x, a) -> (x_next, A, B)` the simulator's own derivatives of one step are used
    instead (e.g. MuJoCo's `mjd_transitionFD`): $A = \partial x'/\partial x$ and
    $B = \partial x'/\partial a$ per unit action (not divided by $\sqrt{\Delta t}$; `linearize`
    does that), at the given `a`.

    **Tangent space.** The state vector `x` is in the simulator's own coordinates (`state_dim`
    numbers, e.g. MuJoCo's qpos, qvel, act of size nq + nv + na, with unit quaternions for ball
    and free joints), but the Jacobians may live in a tangent space of a different size
    `tangent_dim` (MuJoCo: 2 nv + na, a rotation's tangent is 3 numbers, its quaternion 4). Then
    A is (tangent_dim × tangent_dim), B (tangent_dim × d_a), and the `observation` matrix C is
    (d_y × tangent_dim): what is observed are tangent-space deviations. `tangent_dim` defaults
    to `state_dim`; a different one needs `jacobians` (finite differences of `step` in `x`
    would be in the simulator's coordinates).

    Measures on a black box are not differentiable and are evaluated one state at a time
    (`landscape` does so on the host with progress).

    **Arguments:** `step`, `state_dim`, `action_dim`, `dt` (seconds per step), `observation`
    (None, tangent-space indices, or a (d_y, tangent_dim) matrix), `action_bound`, `fd_step`,
    `jacobians`, `tangent_dim`, `integrator` (a label), names and documentation as
    `ControlSystem` (`state_names`, `state_units` name the `state_dim` coordinates of `x`).
    """

    step: Callable[[np.ndarray, np.ndarray], np.ndarray]
    state_dim: int
    action_dim: int
    dt: float
    observation: Any = None
    action_bound: float | None = None
    fd_step: float = float(np.finfo(float).eps ** (1 / 3))
    name: str = "black-box"
    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    action_units: str = ""
    description: str = ""
    jacobians: Callable[[np.ndarray, np.ndarray], tuple] | None = None
    tangent_dim: int | None = None
    integrator: str = "black-box"

    def __post_init__(self):
        _check_dims(self.state_dim, self.action_dim)
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        object.__setattr__(self, "fd_step", positive_float("fd_step", self.fd_step))
        if self.tangent_dim is None:
            object.__setattr__(self, "tangent_dim", int(self.state_dim))
        t = self.tangent_dim
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 1:
            raise EmpowermentError(f"tangent_dim must be a positive integer, got {t!r}")
        object.__setattr__(self, "tangent_dim", int(t))
        if self.jacobians is None and t != self.state_dim:
            raise EmpowermentError(
                f"tangent_dim {t} != state_dim {self.state_dim} needs a `jacobians` function: finite "
                "differences of step(x, a) would be taken in the state's own coordinates")
        if self.jacobians is not None and not callable(self.jacobians):
            raise EmpowermentError(f"jacobians must be a callable (x, a) -> (x_next, A, B), got {self.jacobians!r}")
        d = self.state_dim
        try:
            obs = observation_matrix(self.observation, t)
        except EmpowermentError as exc:
            if t == d:
                raise
            raise EmpowermentError(f"{exc} (the observation acts on the tangent space of size {t}, "
                                   f"not on the {d} state coordinates)") from None
        object.__setattr__(self, "observation", obs)
        object.__setattr__(self, "state_names", _names(self.state_names, d, "x"))
        units = ("",) * d if self.state_units is None else _names(self.state_units, d, "")
        object.__setattr__(self, "state_units", units)

    @property
    def noise_dim(self) -> int:
        return self.action_dim

    @property
    def observed_dim(self) -> int:
        return int(np.shape(self.observation)[0])

    def steps(self, seconds: float) -> int:
        from .._checks import steps_from_seconds

        return steps_from_seconds("duration", seconds, self.dt)

    def replace(self, **changes) -> "BlackBoxSystem":
        """A copy with some fields changed (e.g. `observation=(0,)`)."""
        return dataclasses.replace(self, **changes)


def as_black_box(system: DiscreteSystem, fd_step: float | None = None) -> BlackBoxSystem:
    """Wrap a `DiscreteSystem` as a black box (for checking finite differences against autodiff).

    Only valid when the system's noise enters like its action (the default h = g): checked
    at a zero state and a random one, ∂step/∂w must equal ∂step/∂a."""
    if system.noise_dim != system.action_dim:
        raise EmpowermentError(
            f"as_black_box needs noise entering like the action (noise_dim {system.noise_dim} "
            f"!= action_dim {system.action_dim}); a BlackBoxSystem's noise is step(x, a + w)")
    za = jnp.zeros(system.action_dim)
    for x in (jnp.zeros(system.state_dim), jnp.asarray(np.random.default_rng(0).normal(size=system.state_dim))):
        Ja = jax.jacfwd(lambda a: system.step(x, a, za, system.params))(za)
        Jw = jax.jacfwd(lambda w: system.step(x, za, w, system.params))(za)
        if not np.allclose(np.asarray(Ja), np.asarray(Jw), rtol=1e-9, atol=1e-12):
            raise EmpowermentError(
                "as_black_box needs noise entering like the action (h = g), but this system's "
                "noise gain differs; a BlackBoxSystem's noise is step(x, a + w)")
    jitted = jax.jit(lambda x, a: system.step(x, a, jnp.zeros(system.noise_dim), system.params))

    def step(x, a):
        return np.asarray(jitted(jnp.asarray(x), jnp.asarray(a)))

    kw = {} if fd_step is None else {"fd_step": fd_step}
    return BlackBoxSystem(step=step, state_dim=system.state_dim, action_dim=system.action_dim,
                          dt=system.dt, observation=np.asarray(system.observation),
                          action_bound=system.action_bound, name=system.name,
                          state_names=system.state_names, state_units=system.state_units,
                          action_units=system.action_units, **kw)


AnySystem = ControlSystem | DiscreteSystem | BlackBoxSystem
