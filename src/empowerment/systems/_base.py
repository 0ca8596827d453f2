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

import abc
import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError, positive_float, steps_from_seconds
from .task import Task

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


@dataclasses.dataclass(frozen=True, kw_only=True)
class _System:
    """What every system shares: its observation, action bound, documentation and `Task`
    (keyword-only fields; sizes are each kind's own). Not a system by itself:
    `ControlSystem`, `DiscreteSystem` and `BlackBoxSystem` are."""

    name: str = "system"
    observation: Any = None
    action_bound: float | None = None
    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    action_units: str = ""
    description: str = ""
    task: Task | None = None

    def _observed_space_dim(self) -> int:
        """The size of the space the observation acts on (the state, or a black box's tangent space)."""
        return self.state_dim

    def _normalize(self):
        _check_dims(self.state_dim, self.action_dim)
        d = self.state_dim
        object.__setattr__(self, "observation", observation_matrix(self.observation, self._observed_space_dim()))
        object.__setattr__(self, "state_names", _names(self.state_names, d, "x"))
        units = ("",) * d if self.state_units is None else _names(self.state_units, d, "")
        object.__setattr__(self, "state_units", units)
        if self.task is not None and not isinstance(self.task, Task):
            raise EmpowermentError(f"task must be an empowerment.systems.Task or None, got {type(self.task).__name__}")
        if self.task is not None and len(self.task.goal) != d:
            raise EmpowermentError(f"task goal has {len(self.task.goal)} components; the state has {d}")

    @property
    def observed_dim(self) -> int:
        """d_y, the number of observed components."""
        return int(np.shape(self.observation)[0])

    def replace(self, **changes):
        """A copy with some fields changed (e.g. `params=...`, `observation=(0,)`, `name=...`);
        the task travels with it unless `task=` is given."""
        return dataclasses.replace(self, **changes)


class DiscreteBase(_System, abc.ABC):
    r"""A system advanced in steps of `dt` seconds, as the measures see it.

    Declares what the linear response reads: `state_dim` (d_x), `action_dim` (d_a),
    `noise_dim` (d_w), `observation` (the matrix C, d_y × the size of the linearization's
    space), `noise_like_action` (the noise enters exactly like the action, $\tilde W = \tilde B$)
    and `dt`. `DiscreteSystem` (traced by JAX) and `BlackBoxSystem` (stepped on the host)
    implement it.

    Abstract: not constructed itself. Every system has the keyword fields `name`,
    `observation`, `action_bound` (|a_i| ≤ this for controllers, or None), `state_names`,
    `state_units`, `action_units`, `description` (documentation) and `task` (the swing-up
    `Task`, or None), as in `ControlSystem`."""

    @property
    @abc.abstractmethod
    def noise_dim(self) -> int:
        """d_w, the size of the process-noise input."""

    @property
    @abc.abstractmethod
    def noise_like_action(self) -> bool:
        """Whether the noise enters exactly like the action (h = g)."""

    def steps(self, seconds: float) -> int:
        """The number of steps in `seconds` (must be a whole multiple of `dt`)."""
        return steps_from_seconds("duration", seconds, self.dt)


@dataclasses.dataclass(frozen=True)
class ControlSystem(_System):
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
    - `task`: the swing-up `Task` (start, goal, tolerance, controller defaults, drawing), or
      None; it travels with `replace` and `discretize`.

    `drift`, `gain`, `params`, `state_dim`, `action_dim`, `noise_gain`, `noise_dim` may be
    given in that order; the rest are keywords.

    **Example:**

        # A damped oscillator pushed by a force: x = (position [m], velocity [m/s]).
        osc = emp.ControlSystem(
            drift=lambda x, p: jnp.stack([x[1], -p["k"] * x[0] - p["c"] * x[1]]),
            gain=lambda x, p: jnp.array([[0.0], [1.0]]),
            params={"k": 4.0, "c": 0.5}, state_dim=2, action_dim=1, name="oscillator",
            state_units=("m", "m/s"), action_units="N/kg")
        emp.empowerment(emp.discretize(osc, dt=0.1), [0.0, 0.0], T_e=5)
    """

    drift: Callable[[jax.Array, PyTree], jax.Array]
    gain: Callable[[jax.Array, PyTree], jax.Array]
    params: PyTree
    state_dim: int
    action_dim: int
    noise_gain: Callable[[jax.Array, PyTree], jax.Array] | None = None
    noise_dim: int | None = None

    def __post_init__(self):
        self._normalize()
        if self.noise_gain is None:
            object.__setattr__(self, "noise_dim", self.action_dim)
        elif self.noise_dim is None:
            shape = jax.eval_shape(self.noise_gain, jnp.zeros(self.state_dim), self.params).shape
            object.__setattr__(self, "noise_dim", int(shape[1]))

    def vector_field(self, x: jax.Array, a: jax.Array, w: jax.Array, params: PyTree = None) -> jax.Array:
        r"""$\dot x = f(x) + g(x)a + h(x)w$ with the inputs held constant (`params` None: the
        system's own)."""
        p = self.params if params is None else params
        # g a as multiply-and-sum: XLA fuses it with the drift (a tiny `dot` is a separate kernel).
        if self.noise_gain is None:
            return self.drift(x, p) + jnp.sum(self.gain(x, p) * (a + w)[None, :], axis=-1)
        return (self.drift(x, p) + jnp.sum(self.gain(x, p) * a[None, :], axis=-1)
                + jnp.sum(self.noise_gain(x, p) * w[None, :], axis=-1))


@dataclasses.dataclass(frozen=True)
class DiscreteSystem(DiscreteBase):
    r"""A discrete-time system, one step of duration `dt`: $x_{k+1} = \text{step}(x_k, a_k, w_k)$.

    `step(x, a, w, params)` takes the action $a$ (d_a,) and the noise input $w$ (d_w,), both
    held over the step. The linear response uses the Jacobians of this same function, so the
    trajectory and its linearization never disagree.

    Power and noise scaling (why `dt` is here even for a map): the energy of a step is
    $|a|^2 dt$; process noise of intensity $Q$ is $w \sim \mathcal N(0, Q/dt)$. For a map with
    `dt = 1` this reads $\sum_k |a_k|^2 \le P$ and $w_k \sim \mathcal N(0, Q)$.

    **Arguments:**

    - `step`: `step(x, a, w, params) -> x'`, shape (d_x,), written in `jax.numpy`.
    - `params`: any pytree of parameters (a pytree leaf of the system: `jax.grad` reaches it).
    - `state_dim`, `action_dim`: d_x and d_a.
    - `dt`: the duration of one step in seconds (> 0).
    - `noise_dim`: d_w, the size of `w`; `None` (default) means d_w = d_a.
    - `integrator`: a label: "euler", "rk4", "map" (default), ...
    - `noise_like_action`: True when the noise enters exactly like the action (step(x, a, w)
      depends on a + w only; h = g), which lets the noise Gramian reuse the action's Jacobians
      (default False).
    - `observation`: what is observed: `None` (the whole state), a tuple of state indices,
      or a matrix C of shape (d_y, d_x); stored as the matrix C.
    - `action_bound`: $|a_i| \le$ this, for controllers; `None` (default) for unbounded.
    - `name`: a short name (default "system").
    - `state_names`: one name per state component (default "x0", "x1", ...).
    - `state_units`: one unit string per state component, e.g. "rad" (default "").
    - `action_units`: the unit of the action, e.g. "N m" (default "").
    - `description`: a one-line description (default "").
    - `task`: the swing-up `Task` (start, goal, tolerance, controller defaults, drawing), or
      None; it travels with `replace`.

    `step`, `params`, `state_dim`, `action_dim`, `dt`, `noise_dim` may be given in that order;
    the rest are keywords.

    **Example:**

        # x' = x + a + w in one dimension, one step per second.
        walk = emp.DiscreteSystem(step=lambda x, a, w, p: x + a + w, params=None, state_dim=1,
                                  action_dim=1, dt=1.0, noise_like_action=True)
        walk(jnp.array([0.0]), jnp.array([0.5]))       # [0.5]
        emp.empowerment(walk, [0.0], T_e=4, power=4.0)  # ½ ln(1 + 4·4) = ½ ln 17 nats
    """

    step: Callable[[jax.Array, jax.Array, jax.Array, PyTree], jax.Array]
    params: PyTree
    state_dim: int
    action_dim: int
    dt: float
    noise_dim: int | None = None
    integrator: str = dataclasses.field(default="map", kw_only=True)
    noise_like_action: bool = dataclasses.field(default=False, kw_only=True)

    def __post_init__(self):
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        self._normalize()
        if self.noise_dim is None:
            object.__setattr__(self, "noise_dim", self.action_dim)

    def __call__(self, x: ArrayLike, a: ArrayLike | None = None, w: ArrayLike | None = None) -> jax.Array:
        """One step with the system's own parameters; `a` and `w` default to zero."""
        a = jnp.zeros(self.action_dim) if a is None else a
        w = jnp.zeros(self.noise_dim) if w is None else w
        return self.step(x, a, w, self.params)


_DATA_FIELDS = ["params", "observation"]
for _cls in (ControlSystem, DiscreteSystem):
    jax.tree_util.register_dataclass(
        _cls, data_fields=_DATA_FIELDS,
        meta_fields=[f.name for f in dataclasses.fields(_cls) if f.name not in _DATA_FIELDS])


def _traced_shape(system, what: str, fn, *args):
    """The output shape of `fn(*args)` by tracing it (no computation); a failure in the user's
    function, or an output that is not real (complex numbers, which the state cannot hold),
    becomes one `EmpowermentError` naming it."""
    try:
        out = jax.eval_shape(fn, *args)
    except EmpowermentError:
        raise
    except Exception as exc:  # the user's function, traced on a zero state
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise EmpowermentError(f"{system.name}: {what} failed on a zero state of shape ({system.state_dim},): "
                               f"{type(exc).__name__}{': ' + detail if detail else ''}") from None
    if jnp.issubdtype(out.dtype, jnp.complexfloating) or out.dtype == jnp.bool_:
        raise EmpowermentError(f"{system.name}: {what} must return real numbers (a float array); it returns "
                               f"{out.dtype}")
    return tuple(out.shape)


def check_shapes(system: ControlSystem | DiscreteSystem) -> None:
    """Refuse a system whose functions return the wrong shapes, naming the function: a
    `ControlSystem`'s drift f (d_x,), gain g (d_x, d_a) and noise gain h (d_x, d_w), or a
    `DiscreteSystem`'s step (d_x,). Traced once at a zero state (`jax.eval_shape`: nothing is
    computed); a black box is not checked here (it is stepped on the host).

    **Arguments:**

    - `system`: the `ControlSystem` or `DiscreteSystem` to check.
    """
    d, da = system.state_dim, system.action_dim
    x = jnp.zeros(d)
    if isinstance(system, ControlSystem):
        wanted = {"drift f(x, params)": (system.drift, (d,)), "gain g(x, params)": (system.gain, (d, da))}
        if system.noise_gain is not None:
            wanted["noise_gain h(x, params)"] = (system.noise_gain, (d, system.noise_dim))
        for what, (fn, shape) in wanted.items():
            got = _traced_shape(system, what, fn, x, system.params)
            if got != shape:
                raise EmpowermentError(f"{system.name}: {what} must return shape {shape} for state_dim={d}, "
                                       f"action_dim={da}; it returns {got}")
    elif isinstance(system, DiscreteSystem):
        got = _traced_shape(system, "step(x, a, w, params)", system.step, x, jnp.zeros(da),
                            jnp.zeros(system.noise_dim), system.params)
        if got != (d,):
            raise EmpowermentError(f"{system.name}: step(x, a, w, params) must return shape ({d},) for "
                                   f"state_dim={d}; it returns {got}")


def discrete_map(
    F: Callable[[jax.Array, PyTree], jax.Array],
    G: Callable[[jax.Array, PyTree], jax.Array],
    params: PyTree = None,
    *,
    state_dim: int,
    action_dim: int,
    H: Callable[[jax.Array, PyTree], jax.Array] | None = None,
    noise_dim: int | None = None,
    dt: float = 1.0,
    **info: Any,
) -> DiscreteSystem:
    r"""A discrete-time control-affine map $x' = F(x) + G(x)a + H(x)w$ ($H = G$ by default).

    **Arguments:**

    - `F`: `F(x, params)` → (d_x,), the action-free map.
    - `G`: `G(x, params)` → (d_x, d_a), how the action enters.
    - `params`: any pytree of parameters passed to `F`, `G` and `H` (default None).
    - `state_dim`, `action_dim`: d_x and d_a.
    - `H`: `H(x, params)` → (d_x, d_w), how the noise enters; `None` (default) means H = G (and
      `noise_like_action=True`).
    - `noise_dim`: d_w; inferred from `H` when omitted (d_a when H = G).
    - `dt`: the time one iteration stands for, in seconds (default 1): it fixes the power and
      noise scaling (see `DiscreteSystem`).
    - `**info`: passed to `DiscreteSystem` (`observation`, `action_bound`, `name`,
      `state_names`, `state_units`, `action_units`, `description`, `task`).

    **Returns:** a `DiscreteSystem` with `integrator="map"`.

    **Example:**

        # The logistic map x' = r x (1 - x) + a, pushed additively.
        logistic = emp.discrete_map(lambda x, p: p * x * (1 - x), lambda x, p: jnp.eye(1), 3.5,
                                    state_dim=1, action_dim=1, name="logistic")
        logistic(jnp.array([0.5]))                 # [0.875]
        emp.lyapunov_spectrum(logistic, [0.3], n_steps=1000, transient=100)   # < 0: a stable cycle
    """
    Hn = G if H is None else H
    if H is not None and noise_dim is None:
        noise_dim = int(jax.eval_shape(H, jnp.zeros(state_dim), params).shape[1])

    def step(x, a, w, p):
        return F(x, p) + G(x, p) @ a + Hn(x, p) @ w

    return DiscreteSystem(step=step, params=params, state_dim=state_dim, action_dim=action_dim,
                          noise_dim=noise_dim, dt=dt, integrator="map", noise_like_action=H is None, **info)


@dataclasses.dataclass(frozen=True)
class BlackBoxSystem(DiscreteBase):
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

    **Arguments:**

    - `step`: `step(x, a) -> x'` in NumPy (or anything returning an array), shape (state_dim,).
    - `state_dim`, `action_dim`: the sizes of `x` (the simulator's coordinates) and of `a`.
    - `dt`: seconds per step (> 0).
    - `observation`: `None` (everything), tangent-space indices, or a (d_y, tangent_dim)
      matrix C; stored as the matrix.
    - `action_bound`: $|a_i| \le$ this, for controllers; `None` (default) for unbounded.
    - `fd_step`: the relative finite-difference step (default $\epsilon^{1/3}$), see above.
    - `jacobians`: `jacobians(x, a) -> (x_next, A, B)`, or `None` (default) for finite
      differences.
    - `tangent_dim`: the size of the Jacobians' space (default `state_dim`).
    - `integrator`: a label (default "black-box").
    - `name`: a short name (default "black-box").
    - `state_names`, `state_units`: names and units of the `state_dim` coordinates of `x`.
    - `action_units`: the unit of the action (default "").
    - `description`: a one-line description (default "").
    - `task`: the swing-up `Task`, or None; it travels with `replace`.
    - `model_fingerprint`: `model_fingerprint() -> dict`, what identifies the simulator's model
      by content (see `fingerprint`), or `None` (default): nothing beyond the fields.

    `step`, `state_dim`, `action_dim`, `dt` may be given in that order; the rest are keywords.

    **Example:**

        # A NumPy Euler step of the pendulum (θ from upright), 0.01 s per step.
        def step(x, a):
            return x + 0.01 * np.array([x[1], 9.81 * np.sin(x[0]) + a[0]])

        box = emp.BlackBoxSystem(step, state_dim=2, action_dim=1, dt=0.01)
        emp.empowerment(box, [np.pi, 0.0], T_e=10)   # linearized by finite differences [nats]
    """

    step: Callable[[np.ndarray, np.ndarray], np.ndarray]
    state_dim: int
    action_dim: int
    dt: float
    name: str = dataclasses.field(default="black-box", kw_only=True)
    fd_step: float = dataclasses.field(default=float(np.finfo(float).eps ** (1 / 3)), kw_only=True)
    jacobians: Callable[[np.ndarray, np.ndarray], tuple] | None = dataclasses.field(default=None, kw_only=True)
    tangent_dim: int | None = dataclasses.field(default=None, kw_only=True)
    integrator: str = dataclasses.field(default="black-box", kw_only=True)
    model_fingerprint: Callable[[], dict] | None = dataclasses.field(default=None, kw_only=True, repr=False)

    def __post_init__(self):
        _check_dims(self.state_dim, self.action_dim)
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        if self.model_fingerprint is not None and not callable(self.model_fingerprint):
            raise EmpowermentError("model_fingerprint must be a callable () -> dict or None, "
                                   f"got {self.model_fingerprint!r}")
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
        try:
            self._normalize()
        except EmpowermentError as exc:
            if t == self.state_dim:
                raise
            raise EmpowermentError(f"{exc} (the observation acts on the tangent space of size {t}, "
                                   f"not on the {self.state_dim} state coordinates)") from None

    def _observed_space_dim(self) -> int:
        return self.tangent_dim

    @property
    def noise_dim(self) -> int:
        """d_w = d_a: the noise enters like the action, step(x, a + w)."""
        return self.action_dim

    @property
    def noise_like_action(self) -> bool:
        return True

    def fingerprint(self) -> dict:
        """What identifies this black box's simulator model by content, beyond its fields: a
        JSON-able dict of str keys, which run keys (`outputs.content_fingerprint`) include, so
        a result computed on one model is never resumed or completed on another.

        The fields say the rest: `dt` [s] and `description` (a MuJoCo model's frame skip,
        timestep, derivatives) enter a landscape's key as settings, and the source files
        defining `step` and `jacobians` (outside this library) by content. What they cannot
        show, a model held inside the simulator (a MuJoCo model as compiled, its model file),
        comes from `model_fingerprint()`; without one the fingerprint is `{}`.

        **Returns:** a new dict (the `model_fingerprint()`'s, or `{}`)."""
        import json

        if self.model_fingerprint is None:
            return {}
        fp = self.model_fingerprint()
        if not isinstance(fp, dict) or not all(isinstance(k, str) for k in fp):
            got = type(fp).__name__ if not isinstance(fp, dict) else f"keys {sorted(map(repr, fp))}"
            raise EmpowermentError(f"model_fingerprint() of {self.name!r} must return a dict with str keys, got {got}")
        try:
            json.dumps(fp)
        except (TypeError, ValueError) as exc:
            raise EmpowermentError(f"model_fingerprint() of {self.name!r} must return a JSON-able dict: "
                                   f"{exc}") from None
        return dict(fp)


def as_black_box(system: DiscreteSystem, fd_step: float | None = None) -> BlackBoxSystem:
    """Wrap a `DiscreteSystem` as a black box (for checking finite differences against autodiff).

    Only valid when the system's noise enters like its action (the default h = g): checked
    at a zero state and a random one, ∂step/∂w must equal ∂step/∂a.

    **Arguments:**

    - `system`: the `DiscreteSystem`; its step (with w = 0) is jit-compiled and called on
      NumPy arrays.
    - `fd_step`: the black box's relative finite-difference step; `None` (default) for the
      `BlackBoxSystem` default.

    **Returns:** a `BlackBoxSystem` with the same `dt`, `observation`, `action_bound`, `name`,
    names, units, description and `task` (no `jacobians`: it is linearized by finite
    differences).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        box = emp.as_black_box(pend)
        # By finite differences: emp.empowerment(pend, ...) (autodiff) to about 1e-7.
        emp.empowerment(box, [1.0, 0.0], T_e=5)
    """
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
                          action_units=system.action_units, description=system.description,
                          task=system.task, **kw)


AnySystem = ControlSystem | DiscreteSystem | BlackBoxSystem
