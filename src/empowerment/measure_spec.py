r"""`MeasureSpec`: one frozen record of a measure's settings, bound to a system in one place.

Every part of the library that needs "the measure at a state" (the controller's score, a
landscape, the Gymnasium reward wrapper, the command line) builds it from a `MeasureSpec`:

    spec = MeasureSpec("kicked-cef", horizon=0.5, dt=0.1, power=40.0, process_noise=1.0)
    fn = spec.bind(emp.systems.pendulum())        # x ↦ C^{T_e,1,0}(x) [nats], jit/vmap/grad-able
    fn(np.array([np.pi, 0.0]))

The window in steps follows the paper's notation: $T_e = t_e/\Delta t$ the horizon, actions at
steps $0..T_a-1$, observations at $T_a+\Delta T..T_e$. A named measure fixes $(T_a, \Delta T)$
(`measures.named_window`); `measure="generalized"` takes them from `T_a` and `delta_T`.

The example's P = 40 (N·m)² s and Q = 1 (N·m)²/s are the values of the controller's defaults
(`controller.DEFAULT_MEASURE`): the authors' script's numbers read in the library's units, about
10× the script's power and process noise. `from_script_units` converts the script's numbers.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np
from jax.typing import ArrayLike

from . import _checks
from ._checks import EmpowermentError
from .capacity import UNITS
from .discretize import INTEGRATORS, discretize
from .measures import GeneralizedWindow, Window, generalized_empowerment, window_of
from .systems import BlackBoxSystem, ControlSystem, DiscreteBase

#: The step Δt of a continuous system's discretization when a spec gives none [s].
DEFAULT_DT = 1e-3
GENERALIZED = GeneralizedWindow.name


@dataclasses.dataclass(frozen=True)
class MeasureSpec:
    r"""The settings of one measure $\mathcal C^{T_e,T_a,\Delta T}$.

    **Arguments:**

    - `measure`: "empowerment" ($T_a = T_e$, $\Delta T = 0$), "kicked-cef" ($T_a = 1$,
      $\Delta T = 0$), "controlled-lyapunov" ($T_a = 1$, $\Delta T = T_e - 1$), or
      "generalized" with an explicit window `T_a`, `delta_T` [steps].
    - `horizon`: $t_e$ [s]; $T_e = t_e/\Delta t$ must be a whole number.
    - `dt`: $\Delta t$ of the measure's discretization [s]; None: 1 ms for a continuous system,
      a discrete system's or black box's own step (which a given `dt` must equal).
    - `integrator`: "rk4" or "euler" (the paper's) for a continuous system.
    - `power`: the action-energy budget $P = \int|a|^2dt$ [(action unit)² s].
    - `obs_noise`: observation-noise variance σ² or a (d_y, d_y) covariance.
    - `process_noise`: Wiener intensity Q (scalar or (d_w, d_w)) [(action unit)²/s].
    - `observation`: None (the system's own), state indices, or a (d_y, d_x) matrix.
    - `units`: "nats" or "bits".
    - `T_a`, `delta_T`: the window of a "generalized" measure [steps].

    Frozen and hashable (arrays are stored as nested tuples); `replace(**changes)` makes a
    changed copy.

    **Example:**

        spec = emp.MeasureSpec("kicked-cef", horizon=0.5, dt=0.1, power=10.0)
        spec.window(0.1)                          # (T_e, T_a, ΔT) = (5, 1, 0)
        fn = spec.bind(emp.systems.pendulum())    # x ↦ C^{5,1,0}(x) [nats]
        fn(jnp.array([jnp.pi, 0.0]))
    """

    measure: str = "empowerment"
    horizon: float = 0.5
    dt: float | None = None
    integrator: str = "rk4"
    power: float = 1.0
    obs_noise: Any = 1.0
    process_noise: Any = 0.0
    observation: Any = None
    units: str = "nats"
    T_a: int | None = None
    delta_T: int | None = None

    def __post_init__(self):
        window_of(self.measure, self.T_a, self.delta_T)  # a named measure, or "generalized" with its window
        _checks.choice("integrator", self.integrator, INTEGRATORS)
        _checks.choice("units", self.units, UNITS)
        _checks.positive_float("horizon", self.horizon)
        if self.dt is not None:
            object.__setattr__(self, "dt", _checks.positive_float("dt", self.dt))
            _checks.steps_from_seconds("horizon", self.horizon, self.dt)
        object.__setattr__(self, "power", _checks.nonnegative_float("power", self.power))
        for name in ("obs_noise", "process_noise", "observation"):
            object.__setattr__(self, name, _checks.hashable(getattr(self, name)))
        if np.ndim(self.obs_noise) == 0:
            _checks.positive_float("obs_noise", self.obs_noise)
        if np.ndim(self.process_noise) == 0:
            _checks.nonnegative_float("process_noise", self.process_noise)

    def replace(self, **changes: Any) -> MeasureSpec:
        """A copy with the fields in `changes` changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ binding to a system

    def model(self, system: ControlSystem | DiscreteBase) -> DiscreteBase:
        """The discrete system the measure is computed on: `system` with this spec's observation,
        discretized at `dt` with `integrator` if it is continuous."""
        if self.observation is not None:
            system = system.replace(observation=self.observation)
        if isinstance(system, ControlSystem):
            return discretize(system, dt=DEFAULT_DT if self.dt is None else self.dt, method=self.integrator)
        if not isinstance(system, DiscreteBase):
            raise EmpowermentError(f"a measure needs a ControlSystem, DiscreteSystem or BlackBoxSystem, "
                                   f"got {type(system).__name__}")
        if self.dt is not None:
            black_box = isinstance(system, BlackBoxSystem)
            _checks.same_step("the measure's dt", self.dt, system.dt, "the black box" if black_box else
                              "the discrete system", " (a MuJoCo model's step is frame_skip x timestep: choose the "
                              "frame skip, not dt)" if black_box else "")
        return system

    @property
    def window_type(self) -> Window:
        """The measure's `measures.Window` (which steps carry actions, which are observed)."""
        return window_of(self.measure, self.T_a, self.delta_T)

    def window(self, dt: float) -> tuple[int, int, int]:
        """(T_e, T_a, ΔT) in steps of `dt` seconds."""
        return self.window_type.steps(_checks.steps_from_seconds("horizon", self.horizon, dt))

    def bind(self, system: ControlSystem | DiscreteBase) -> BoundMeasure:
        r"""The one-state function $x \mapsto \mathcal C^{T_e,T_a,\Delta T}(x)$ of `system`, a
        `BoundMeasure`.

        Pure JAX for a continuous or discrete system (jit, vmap and grad apply); host code for
        a black box. Binding the same spec to the same system object twice gives equal (and
        equally hashed) functions, so `landscape` reuses its compiled program."""
        return BoundMeasure(self, system)

    def settings(self, system: ControlSystem | DiscreteBase) -> dict[str, Any]:
        """Every setting as bound to `system`, for JSON and netCDF attributes (window in steps,
        Δt and integrator as used, the power's units)."""
        model = self.model(system)
        T_e, T_a, delta_T = self.window(model.dt)
        return {"measure": self.measure, "units": self.units, "horizon_s": float(self.horizon),
                "dt_s": float(model.dt), "integrator": model.integrator, "T_e": T_e, "T_a": T_a,
                "delta_T": delta_T, "power": float(self.power),
                "power_units": f"({model.action_units or 'action'})^2 s",
                "obs_noise": np.asarray(self.obs_noise, float).tolist(),
                "process_noise": np.asarray(self.process_noise, float).tolist(),
                "observation": np.asarray(model.observation).tolist()}


class BoundMeasure:
    r"""A `MeasureSpec` bound to one system: called on a state $x$ (d_x,) it gives
    $\mathcal C^{T_e,T_a,\Delta T}(x)$ [nats or bits].

    Two bound measures are equal (and hash equal) when their specs are equal and their systems
    are the same object: a compiled program cached by the function (`landscape`) is then
    reused, and a changed system (`system.replace(...)`) is a new function.

    **Arguments:**

    - `spec`: the `MeasureSpec`.
    - `system`: the system it is bound to (kept as given).

    Also read: `model` (the discrete system the measure is computed on, `spec.model(system)`)
    and `steps` ((T_e, T_a, ΔT) in steps of `model.dt`)."""

    __slots__ = ("spec", "system", "model", "steps", "__weakref__")

    def __init__(self, spec: MeasureSpec, system: ControlSystem | DiscreteBase):
        self.spec, self.system = spec, system
        self.model = spec.model(system)
        self.steps = spec.window(self.model.dt)

    def __call__(self, x: ArrayLike) -> jax.Array:
        T_e, T_a, delta_T = self.steps
        s = self.spec
        return generalized_empowerment(self.model, x, T_e=T_e, T_a=T_a, delta_T=delta_T, power=s.power,
                                       obs_noise=np.asarray(s.obs_noise, float),
                                       process_noise=np.asarray(s.process_noise, float), units=s.units)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, BoundMeasure) and other.spec == self.spec and other.system is self.system

    def __hash__(self) -> int:
        return hash((self.spec, id(self.system)))

    def __repr__(self) -> str:
        return f"BoundMeasure({self.spec!r}, system={self.system.name!r})"


def from_script_units(*, power_sum: float, noise_variance: float, dt: float) -> tuple[float, float]:
    r"""The power P and process-noise intensity Q, in the library's units, of a channel given in
    the units of the authors' pendulum script.

    The script steps $x_{k+1} = x_k + f(x_k)\Delta t + g\,\Delta t\,a_k + g\,\Delta t\,w_k$ and
    bounds the plain sum $\sum_k a_k^2 \le P_\Sigma$ over its steps, with
    $w_k \sim \mathcal N(0, \sigma_w^2)$ per step. The library's Euler step is the same with
    $g\,\Delta W_k$ in place of $g\,\Delta t\,w_k$, $\Delta W_k \sim \mathcal N(0, Q\,\Delta t)$, and
    bounds the action energy $\sum_k a_k^2\,\Delta t \le P$. The two budgets admit the same
    actions, and the two noise increments have the same covariance, exactly when

    $$P = P_\Sigma\,\Delta t, \qquad Q = \sigma_w^2\,\Delta t.$$

    The script's $P_\Sigma = 40$ and $\sigma_w^2 = 1$ at $\Delta t = 0.1$ s are P = 4 (N·m)² s and
    Q = 0.1 (N·m)²/s (`controller.SCRIPT_MEASURE`). The observation-noise variance is a variance
    per observation in both and needs no conversion.

    **Arguments:**

    - `power_sum`: $P_\Sigma$, the bound on $\sum_k a_k^2$ over the action steps
      [(action unit)²], non-negative.
    - `noise_variance`: $\sigma_w^2$, the variance of the process noise $w_k$ per step, which
      enters like the action, as $g\,\Delta t\,w_k$ [(action unit)²], non-negative.
    - `dt`: the step $\Delta t$ of the script's discretization [s], positive.

    **Returns:** `(power, process_noise)`: P [(action unit)² s] and Q [(action unit)²/s], the
    `MeasureSpec` fields of the same channel.

    **Example:**

        power, process_noise = emp.from_script_units(power_sum=40.0, noise_variance=1.0, dt=0.1)
        power, process_noise        # (4.0, 0.1): controller.SCRIPT_MEASURE's P and Q
    """
    power_sum = _checks.nonnegative_float("power_sum", power_sum)
    noise_variance = _checks.nonnegative_float("noise_variance", noise_variance)
    dt = _checks.positive_float("dt", dt)
    return power_sum * dt, noise_variance * dt


#: The horizon t_e when none is given: 0.5 s, or `DEFAULT_HORIZON_STEPS` steps of a model whose
#: own step (a map's, a MuJoCo model's frame skip x timestep) does not divide 0.5 s.
DEFAULT_HORIZON_S, DEFAULT_HORIZON_STEPS = 0.5, 5


def default_horizon(system: ControlSystem | DiscreteBase, dt: float | None = None, integrator: str = "rk4") -> float:
    """The horizon t_e [s] of a measure of `system` when none is given (what `empowerment value`
    and `landscape` use without `--horizon`).

    **Arguments:**

    - `system`: a `ControlSystem`, `DiscreteSystem` or `BlackBoxSystem`.
    - `dt`, `integrator`: the `MeasureSpec` fields of the measure's discretization (None: 1 ms
      for a continuous system, a discrete system's own step).

    **Returns:** `DEFAULT_HORIZON_S` (0.5 s) when it is a whole number of the model's steps, else
    `DEFAULT_HORIZON_STEPS` (5) of them (the Hénon map's 1 s step: 5 s). A `dt` that is given
    must divide 0.5 s (an `EmpowermentError` otherwise, as for a horizon given as 0.5 s)."""
    step = MeasureSpec(horizon=DEFAULT_HORIZON_S, dt=dt, integrator=integrator).model(system).dt
    return DEFAULT_HORIZON_S if _checks.whole_steps(DEFAULT_HORIZON_S, step) else DEFAULT_HORIZON_STEPS * step
