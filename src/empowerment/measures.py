r"""Generalized empowerment $\mathcal C^{T_e,T_a,\Delta T}(x)$ and its named cases.

In the linear-response approximation (the paper's eqs. LinResp_Noise, setEmpMaxGeneral,
WaterFilling) the future observations are a linear Gaussian channel of the actions,

$$y = \mathcal F\,\tilde a + \tilde\eta, \qquad \textstyle\sum_k|\tilde a_k|^2 \le P,$$

whose capacity is the water-filling solution over the gains of the whitened $\mathcal F$. The
noise $\tilde\eta$ is observation noise (covariance R at every observed step) plus process
noise of intensity Q propagated through the same linearized dynamics.

| measure | T_a | ΔT | observed steps |
|---|---|---|---|
| `empowerment` | T_e | 0 | T_e |
| `kicked_cef` | 1 | 0 | 1..T_e |
| `controlled_lyapunov` | 1 | T_e − 1 | T_e |

Every function takes one state; batch with `jax.vmap` or `landscape`. All are differentiable
in the state and in `system.params` (`jax.grad`). Values are in nats unless `units="bits"`.
Set `jax.config.update("jax_enable_x64", True)` for float64 (the CLI and tests do).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Callable, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError, NonFiniteDynamicsError
from .capacity import (
    UNITS,
    capacity_from_gains,
    generalized_eigvals,
    symmetric_eigvals,
    whitened_gains,
)
from .linearize import first_nonfinite_step, linearize
from .response import (
    final_state_gramians,
    final_state_response,
    information_matrix,
    observed_noise_covariance,
    sensitivity_matrix,
)
from .systems import BlackBoxSystem, ControlSystem, DiscreteBase, DiscreteSystem, check_shapes

METHODS = ("auto", "gramian", "response", "information", "dense")


class Window(abc.ABC):
    r"""A measure's window (abstract): which steps carry actions and which states are observed,
    $(T_a, \Delta T)$ for a horizon of $T_e$ steps. The one place that knows a measure's window;
    concrete windows are frozen dataclasses, `WINDOWS` holds the named ones by name."""

    name: ClassVar[str]

    @abc.abstractmethod
    def split(self, T_e: int) -> tuple[int, int]:
        """(T_a, ΔT) for the horizon T_e (≥ 1) [steps]."""

    def steps(self, T_e: int) -> tuple[int, int, int]:
        """(T_e, T_a, ΔT) [steps], validated (`check_window`)."""
        T_e = _checks.step_count("T_e", T_e, 1)
        return check_window(T_e, *self.split(T_e))


@dataclasses.dataclass(frozen=True)
class EmpowermentWindow(Window):
    """Empowerment: actions at every step, the final state observed: (T_a, ΔT) = (T_e, 0)."""

    name: ClassVar[str] = "empowerment"

    def split(self, T_e):
        return T_e, 0


@dataclasses.dataclass(frozen=True)
class KickedCEFWindow(Window):
    """Kicked causal entropic forcing: one action, the whole trajectory observed: (1, 0)."""

    name: ClassVar[str] = "kicked-cef"

    def split(self, T_e):
        return 1, 0


@dataclasses.dataclass(frozen=True)
class ControlledLyapunovWindow(Window):
    """Controlled Lyapunov measure: one action, the state at T_e observed: (1, T_e − 1)."""

    name: ClassVar[str] = "controlled-lyapunov"

    def split(self, T_e):
        return 1, T_e - 1


@dataclasses.dataclass(frozen=True)
class GeneralizedWindow(Window):
    """An explicit window: `T_a` action steps (≥ 1), then a gap of `delta_T` steps (≥ 0)."""

    name: ClassVar[str] = "generalized"
    T_a: int = 1
    delta_T: int = 0

    def split(self, T_e):
        return self.T_a, self.delta_T


#: The named measures' windows by name.
WINDOWS: dict[str, Window] = {w.name: w for w in (EmpowermentWindow(), KickedCEFWindow(), ControlledLyapunovWindow())}
MEASURES = tuple(WINDOWS)


def window_of(measure: str, T_a: int | None = None, delta_T: int | None = None) -> Window:
    """The `Window` of a measure name: a named one ("empowerment", "kicked-cef",
    "controlled-lyapunov"), which fixes its own window, or "generalized" with `T_a` and
    `delta_T` [steps]."""
    _checks.choice("measure", measure, (*MEASURES, GeneralizedWindow.name))
    explicit = (T_a is not None, delta_T is not None)
    if measure == GeneralizedWindow.name:
        if not all(explicit):
            raise EmpowermentError("measure='generalized' needs its window: T_a and delta_T (in steps)")
        return GeneralizedWindow(T_a, delta_T)
    if any(explicit):
        raise EmpowermentError(f"T_a and delta_T are for measure='generalized'; {measure!r} fixes its own window")
    return WINDOWS[measure]


def named_window(measure: str, T_e: int) -> tuple[int, int]:
    """(T_a, ΔT) of a named measure with horizon T_e (see the table in the module docstring).

    **Arguments:**

    - `measure`: "empowerment" (T_e, 0), "kicked-cef" (1, 0) or "controlled-lyapunov"
      (1, T_e − 1).
    - `T_e`: the horizon in steps (≥ 1).

    **Returns:** `(T_a, delta_T)` [steps].

    **Example:**

        emp.named_window("controlled-lyapunov", 5)    # (1, 4): one kick, the state at T_e observed
    """
    _checks.choice("measure", measure, MEASURES)
    return WINDOWS[measure].steps(T_e)[1:]


def check_window(T_e: int, T_a: int, delta_T: int) -> tuple[int, int, int]:
    """Validate a window: 1 ≤ T_a ≤ T_e, ΔT ≥ 0, T_a + ΔT ≤ T_e.

    **Arguments:**

    - `T_e`: the horizon in steps (≥ 1).
    - `T_a`: the number of action steps (≥ 1).
    - `delta_T`: the gap ΔT in steps between the last action and the first observed state (≥ 0).

    **Returns:** `(T_e, T_a, delta_T)` as Python ints; raises `EmpowermentError` otherwise.

    **Example:**

        emp.check_window(5, 2, 1)      # (5, 2, 1): actions at steps 0, 1; states 3..5 observed
    """
    T_e = _checks.step_count("T_e", T_e, 1)
    T_a = _checks.step_count("T_a", T_a, 1)
    delta_T = _checks.step_count("delta_T", delta_T, 0)
    if T_a > T_e:
        raise EmpowermentError(f"T_a (action steps) must be <= T_e (horizon steps); got T_a={T_a} > T_e={T_e}")
    if T_a + delta_T > T_e:
        raise EmpowermentError(
            f"T_a + delta_T must be <= T_e so that at least one state is observed; "
            f"got {T_a} + {delta_T} > {T_e}"
        )
    return T_e, T_a, delta_T


def _check_system(system):
    if isinstance(system, ControlSystem):
        raise EmpowermentError(
            "a continuous-time ControlSystem must be discretized first: "
            "empowerment.discretize(system, dt=..., method='rk4')"
        )
    if not isinstance(system, DiscreteBase):
        raise EmpowermentError(f"system must be a DiscreteSystem or BlackBoxSystem, got {type(system).__name__}")
    if isinstance(system, DiscreteSystem):
        check_shapes(system)


def _choose_method(method, system, T_e, T_a, delta_T):
    _checks.choice("method", method, METHODS)
    single = T_a + delta_T == T_e
    if method == "auto":
        if not single:
            return "information"
        return "response" if system.action_dim * T_a < system.observed_dim else "gramian"
    if method in ("gramian", "response") and not single:
        raise EmpowermentError(
            f"method={method!r} needs a single observed step (T_a + delta_T == T_e); "
            "use 'information' or 'auto' for this window"
        )
    return method


def channel_gains(system: DiscreteBase, x0: ArrayLike, *, T_e: int, T_a: int, delta_T: int = 0,
                  obs_noise: ArrayLike = 1.0, process_noise: ArrayLike = 0.0, method: str = "auto") -> jax.Array:
    r"""The gains $\rho_i$ of the whitened linear-response channel for window (T_e, T_a, ΔT).

    **Arguments:**

    - `system`: a `DiscreteSystem` (or `BlackBoxSystem`: linearized on the host by its own
      `jacobians` or finite differences; its observation acts on its tangent space).
    - `x0`: the state, shape (d_x,) (a black box's own coordinates, `state_dim`).
    - `T_e`, `T_a`, `delta_T`: the window in steps (see module docstring).
    - `obs_noise`: observation-noise variance σ² (scalar, meaning σ²·I) or a (d_y, d_y)
      covariance R, at every observed step; must be positive definite [(state unit)²].
    - `process_noise`: Wiener intensity Q of dW (scalar or (d_w, d_w)), per unit time; 0 for
      none [(action unit)²/s]. It enters through the noise gain h (= g by default).
    - `method`: "auto", "gramian", "response", "information" or "dense" (the explicit big
      matrix; eager only, for reference).

    A `DiscreteSystem` is linearized inside the compiled recursion; a black box is linearized
    on the host first and its `Linearization` handed to the same compiled function (so a
    black box's measure cannot run under jit/vmap/grad).

    **Returns:** a 1-D array of gains $\rho_i$ [1/(action unit)² s], in any order, zeros for
    unused channels; `capacity_from_gains(gains, P)` is the measure.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        gains = emp.channel_gains(pend, [0.0, 0.0], T_e=5, T_a=5)
        emp.capacity_from_gains(gains, 1.0)     # = emp.empowerment(pend, [0.0, 0.0], T_e=5)
    """
    _check_system(system)
    T_e, T_a, delta_T = check_window(T_e, T_a, delta_T)
    x0 = _checks.state_vector(x0, system.state_dim)
    method = _choose_method(method, system, T_e, T_a, delta_T)
    dy = system.observed_dim
    R, _ = _checks.covariance("obs_noise", obs_noise, dy, allow_zero=False,
                              scalar_meaning="observation-noise variance")
    Q, q_zero = _checks.covariance("process_noise", process_noise, system.noise_dim, allow_zero=True,
                                   scalar_meaning="process-noise intensity")
    Q = None if q_zero else Q
    q_iso = np.ndim(process_noise) == 0
    C = jnp.asarray(system.observation, dtype=float)
    host = isinstance(system, BlackBoxSystem)
    if host or method == "dense":
        what = "a BlackBoxSystem is stepped on the host" if host else "method='dense' is a NumPy reference"
        _checks.require_concrete(what, "use landscape(), which evaluates it one state at a time" if host
                                 else "use method='auto'", x0, R, Q, getattr(system, "params", None))
    if method == "dense":
        return _dense_gains(linearize(system, x0, T_e), C, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T)
    lin, model = (linearize(system, x0, T_e), None) if host else (None, system)
    return _gains_jit(model, lin, x0, C, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method, q_iso=q_iso)


def _gains(system, lin, x0, C, R, Q, *, T_e, T_a, delta_T, method, q_iso):
    r"""The gains for validated inputs, as one pure function: the linear response of `system`
    linearized on the fly (`lin` None), or of a stored `lin` (`system` None); Q None means no
    process noise."""
    if method == "gramian":
        Ga, Gw = final_state_gramians(system, x0, T_e, T_a, Q, lin=lin, q_isotropic=q_iso)
        N = R if Gw is None else R + C @ Gw @ C.T
        return generalized_eigvals(C @ Ga @ C.T, N)
    if method == "response":
        M, Gw = final_state_response(system, x0, T_e, T_a, Q, lin=lin)
        N = R if Gw is None else R + C @ Gw @ C.T
        CM = C @ M
        return symmetric_eigvals(CM.T @ jnp.linalg.solve(N, CM))
    J = information_matrix(system, x0, T_e, T_a, delta_T, C, R, Q, lin=lin)
    return symmetric_eigvals(J)


# Eager calls reuse one compiled program per (system functions, window, method); inside an outer
# jit/vmap/grad the call is inlined.
_gains_jit = jax.jit(_gains, static_argnames=("T_e", "T_a", "delta_T", "method", "q_iso"))


def _dense_gains(lin, C, R, Q, *, T_e, T_a, delta_T):
    """The reference: the explicit sensitivity matrix and noise covariance, whitened (NumPy)."""
    s1 = T_a + delta_T
    F = sensitivity_matrix(lin, T_e, T_a, delta_T)
    F_obs = np.kron(np.eye(T_e - s1 + 1), np.asarray(C)) @ F
    Sigma = observed_noise_covariance(lin, T_e, s1, C, R, Q)
    return whitened_gains(jnp.asarray(F_obs), jnp.asarray(Sigma))


_capacity_jit = jax.jit(capacity_from_gains, static_argnames=("units",))


def generalized_empowerment(system: DiscreteBase, x0: ArrayLike, *, T_e: int, T_a: int, delta_T: int = 0,
                            power: ArrayLike = 1.0, obs_noise: ArrayLike = 1.0, process_noise: ArrayLike = 0.0,
                            units: str = "nats", method: str = "auto") -> jax.Array:
    r"""Generalized empowerment $\mathcal C^{T_e,T_a,\Delta T}(x_0)$, the capacity of the channel
    from the actions at steps $0..T_a-1$ to the observations at steps $T_a+\Delta T..T_e$.

    **Arguments:**

    - `system`: a `DiscreteSystem` or `BlackBoxSystem` (a continuous `ControlSystem` must be
      `discretize`d first).
    - `x0`: the state, shape (d_x,) (a black box's own coordinates).
    - `T_e`: the horizon in steps (time T_e·Δt).
    - `T_a`: the number of action steps (1 ≤ T_a ≤ T_e).
    - `delta_T`: the gap ΔT ≥ 0 in steps between the last action and the first observed state
      (default 0; T_a + ΔT ≤ T_e).
    - `power`: the budget P ≥ 0 (default 1): the total action energy
      $\int|a|^2dt = \sum_k|a_k|^2\Delta t$ over the action window (units of action² · s).
    - `obs_noise`: observation-noise variance σ² (scalar, meaning σ²·I; default 1) or a
      (d_y, d_y) covariance R, at every observed step; must be positive definite
      [(state unit)²].
    - `process_noise`: Wiener intensity Q (scalar or (d_w, d_w)), covariance Q·Δt per step;
      0 (default) for none [(action unit)²/s].
    - `units`: "nats" (default) or "bits".
    - `method`: "auto" (default), "gramian", "response", "information" or "dense" (see
      `channel_gains`).

    **Returns:** the capacity (a scalar) in `units`. Differentiable in `x0` and
    `system.params` for a `DiscreteSystem`.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)     # RK4 steps of 0.1 s
        # Actions at steps 0, 1; the states at steps 3, 4, 5 observed (T_e = 5: 0.5 s).
        emp.generalized_empowerment(pend, [jnp.pi, 0.0], T_e=5, T_a=2, delta_T=1, power=1.0)
    """
    _checks.choice("units", units, UNITS)
    power = _checks.nonnegative_scalar("power", power)
    gains = channel_gains(system, x0, T_e=T_e, T_a=T_a, delta_T=delta_T, obs_noise=obs_noise,
                          process_noise=process_noise, method=method)
    value = _capacity_jit(gains, power, units=units)
    if _checks.is_concrete(value) and not np.isfinite(np.asarray(value)):
        _raise_nonfinite(system, x0, T_e)
    return value


def _raise_nonfinite(system, x0, T_e):
    if isinstance(system, DiscreteSystem):
        k = first_nonfinite_step(system, jnp.asarray(x0), T_e)
        if k is not None:
            raise NonFiniteDynamicsError(
                f"the dynamics returned a non-finite value at step {k} (t = {k * system.dt:.6g} s) "
                f"of the action-free trajectory from state {np.asarray(x0).tolist()}"
            )
    raise EmpowermentError(
        "the capacity is not finite although the trajectory is: the noise covariance is "
        "numerically singular or the gains overflow; increase obs_noise or shorten the horizon"
    )


#: The arguments the three named measures share, written once (`power` differs: the budget of
#: a window of actions, or of a single kick).
_NAMED_ARGUMENTS = """**Arguments:**

    - `system`: a `DiscreteSystem` or `BlackBoxSystem` (a continuous `ControlSystem` must be
      `discretize`d first).
    - `x0`: the state, shape (d_x,) (a black box's own coordinates).
    - `T_e`: the horizon in steps (time T_e·Δt).
    - `power`: POWER
    - `obs_noise`: observation-noise variance σ² (scalar, meaning σ²·I; default 1) or a
      (d_y, d_y) covariance R, at every observed step; must be positive definite
      [(state unit)²].
    - `process_noise`: Wiener intensity Q (scalar or (d_w, d_w)), covariance Q·Δt per step;
      0 (default) for none [(action unit)²/s].
    - `units`: "nats" (default) or "bits".
    - `method`: "auto" (default), "gramian", "response", "information" or "dense" (see
      `channel_gains`).

    **Returns:** the capacity (a scalar) in `units`; see `generalized_empowerment`."""


def _windowed(window, system, x0, T_e, power, obs_noise, process_noise, units, method):
    """`generalized_empowerment` in a named `window` of horizon T_e."""
    T_e, T_a, delta_T = window.steps(T_e)
    return generalized_empowerment(system, x0, T_e=T_e, T_a=T_a, delta_T=delta_T, power=power, obs_noise=obs_noise,
                                   process_noise=process_noise, units=units, method=method)


def _named_measure_arguments(power: str):
    """Put the shared argument list, with this measure's `power` text, into its docstring."""
    def decorate(fn):
        fn.__doc__ = fn.__doc__.replace("ARGUMENTS", _NAMED_ARGUMENTS.replace("POWER", power))
        return fn
    return decorate


@_named_measure_arguments(power="the budget P ≥ 0 (default 1): the total action energy\n"
                                "      $\\int|a|^2dt = \\sum_k|a_k|^2\\Delta t$ over the action window (units of "
                                "action² · s).")
def empowerment(system: DiscreteBase, x0: ArrayLike, *, T_e: int, power: ArrayLike = 1.0,
                obs_noise: ArrayLike = 1.0, process_noise: ArrayLike = 0.0, units: str = "nats",
                method: str = "auto") -> jax.Array:
    r"""Empowerment $\mathcal C^{T_e,T_e,0}$: actions at every step, the final state observed.

    ARGUMENTS

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        emp.empowerment(pend, [0.0, 0.0], T_e=5, power=1.0)      # upright, t_e = 0.5 s [nats]
        # Differentiable in the state: the gradient of empowerment at a tilt of 1 rad.
        jax.grad(lambda x: emp.empowerment(pend, x, T_e=5))(jnp.array([1.0, 0.0]))
    """
    return _windowed(EmpowermentWindow(), system, x0, T_e, power, obs_noise, process_noise, units, method)


@_named_measure_arguments(power="the budget P ≥ 0 (default 1): the total action energy\n"
                                "      $|a_0|^2\\Delta t$ of the single kick at step 0 (units of action² · s).")
def kicked_cef(system: DiscreteBase, x0: ArrayLike, *, T_e: int, power: ArrayLike = 1.0,
               obs_noise: ArrayLike = 1.0, process_noise: ArrayLike = 0.0, units: str = "nats",
               method: str = "auto") -> jax.Array:
    r"""Kicked causal entropic forcing $\mathcal C^{T_e,1,0}$: one action at step 0, the whole
    trajectory $x_1..x_{T_e}$ observed.

    ARGUMENTS

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        emp.kicked_cef(pend, [jnp.pi, 0.0], T_e=5, power=1.0, process_noise=0.1)   # hanging [nats]
    """
    return _windowed(KickedCEFWindow(), system, x0, T_e, power, obs_noise, process_noise, units, method)


@_named_measure_arguments(power="the budget P ≥ 0 (default 1): the total action energy\n"
                                "      $|a_0|^2\\Delta t$ of the single kick at step 0 (units of action² · s).")
def controlled_lyapunov(system: DiscreteBase, x0: ArrayLike, *, T_e: int, power: ArrayLike = 1.0,
                        obs_noise: ArrayLike = 1.0, process_noise: ArrayLike = 0.0, units: str = "nats",
                        method: str = "auto") -> jax.Array:
    r"""Controlled Lyapunov measure $\mathcal C^{T_e,1,T_e-1}$: one action at step 0, the state at
    $T_e$ observed (the finite-horizon form of eq. LyapExp).

    ARGUMENTS

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        # Observe the angle only: C = (1, 0).
        emp.controlled_lyapunov(pend.replace(observation=(0,)), [0.0, 0.0], T_e=5, units="bits")
    """
    return _windowed(ControlledLyapunovWindow(), system, x0, T_e, power, obs_noise, process_noise, units,
                     method)


def measure(name: str) -> Callable[..., jax.Array]:
    """The measure function for a CLI-style name ("empowerment", "kicked-cef", "controlled-lyapunov").

    **Arguments:**

    - `name`: "empowerment", "kicked-cef" or "controlled-lyapunov".

    **Returns:** `empowerment`, `kicked_cef` or `controlled_lyapunov`.

    **Example:**

        emp.measure("kicked-cef") is emp.kicked_cef       # True
    """
    _checks.choice("measure", name, MEASURES)
    return _FUNCTIONS[name]


#: Each named measure's function by its window's name.
_FUNCTIONS = {EmpowermentWindow.name: empowerment, KickedCEFWindow.name: kicked_cef,
              ControlledLyapunovWindow.name: controlled_lyapunov}
