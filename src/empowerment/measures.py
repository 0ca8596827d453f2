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

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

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
from .systems._base import BlackBoxSystem, ControlSystem, DiscreteSystem

METHODS = ("auto", "gramian", "response", "information", "dense")
MEASURES = ("empowerment", "kicked-cef", "controlled-lyapunov")


def named_window(measure: str, T_e: int) -> tuple[int, int]:
    """(T_a, ΔT) of a named measure with horizon T_e (see the table in the module docstring)."""
    _checks.choice("measure", measure, MEASURES)
    T_e = _checks.step_count("T_e", T_e, 1)
    return {"empowerment": (T_e, 0), "kicked-cef": (1, 0), "controlled-lyapunov": (1, T_e - 1)}[measure]


def check_window(T_e, T_a, delta_T) -> tuple[int, int, int]:
    """Validate a window: 1 ≤ T_a ≤ T_e, ΔT ≥ 0, T_a + ΔT ≤ T_e."""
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
    if not isinstance(system, (DiscreteSystem, BlackBoxSystem)):
        raise EmpowermentError(f"system must be a DiscreteSystem or BlackBoxSystem, got {type(system).__name__}")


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


def channel_gains(system, x0, *, T_e: int, T_a: int, delta_T: int = 0, obs_noise=1.0,
                  process_noise=0.0, method: str = "auto"):
    r"""The gains $\rho_i$ of the whitened linear-response channel for window (T_e, T_a, ΔT).

    **Arguments:**

    - `system`: a `DiscreteSystem` (or `BlackBoxSystem`: linearized on the host by its own
      `jacobians` or finite differences; its observation acts on its tangent space).
    - `x0`: the state, shape (d_x,) (a black box's own coordinates, `state_dim`).
    - `T_e`, `T_a`, `delta_T`: the window in steps (see module docstring).
    - `obs_noise`: observation-noise variance σ² (scalar, meaning σ²·I) or a (d_y, d_y)
      covariance R, at every observed step; must be positive definite.
    - `process_noise`: Wiener intensity Q of dW (scalar or (d_w, d_w)), per unit time; 0 for
      none. It enters through the noise gain h (= g by default).
    - `method`: "auto", "gramian", "response", "information" or "dense" (the explicit big
      matrix; eager only, for reference).

    Returns a 1-D array of gains (any order; zeros for unused channels).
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
    if isinstance(system, BlackBoxSystem):
        if not _checks.is_concrete((x0, R, Q)):
            raise EmpowermentError("a BlackBoxSystem is stepped on the host: its measures cannot run under "
                                   "jit/vmap/grad (use landscape(), which evaluates it one state at a time)")
        lin = linearize(system, x0, T_e)
        view = _TangentView(system.tangent_dim, system.action_dim, system.noise_dim, np.asarray(system.observation))
        if method == "dense":
            return _gains(view, x0, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method, lin=lin, q_iso=q_iso)
        # One compiled program per (sizes, window, method); the trajectory's Jacobians are traced.
        return _gains_lin_jit(view.observation, x0, R, Q, lin, dims=view[:3], T_e=T_e, T_a=T_a, delta_T=delta_T,
                              method=method, q_iso=q_iso)
    if method == "dense":
        if not _checks.is_concrete((x0, R, Q, system.params)):
            raise EmpowermentError("method='dense' is a NumPy reference; it cannot run under jit/vmap/grad")
        lin = linearize(system, x0, T_e)
        return _gains(system, x0, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method, lin=lin, q_iso=q_iso)
    if _checks.is_concrete((x0, R, Q, system)):
        # Called eagerly: reuse one compiled program per (system, window, method).
        return _gains_jit(system, x0, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method, q_iso=q_iso)
    return _gains(system, x0, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method, q_iso=q_iso)


def _gains(system, x0, R, Q, *, T_e, T_a, delta_T, method, lin=None, q_iso=False):
    """The gains for validated inputs (Q None: no process noise)."""
    C = jnp.asarray(system.observation, dtype=float)
    if method == "dense":
        s1 = T_a + delta_T
        F = sensitivity_matrix(lin, T_e, T_a, delta_T)
        n_obs = T_e - s1 + 1
        F_obs = np.kron(np.eye(n_obs), np.asarray(C)) @ F
        Sigma = observed_noise_covariance(lin, T_e, s1, C, R, Q)
        return whitened_gains(jnp.asarray(F_obs), jnp.asarray(Sigma))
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


_gains_jit = jax.jit(_gains, static_argnames=("T_e", "T_a", "delta_T", "method", "lin", "q_iso"))


class _TangentView(NamedTuple):
    """What the response recursions read of a system when its Jacobians are given: for a
    black box the sizes of its tangent space (MuJoCo: 2nv + na), not of its state vector."""

    state_dim: int
    action_dim: int
    noise_dim: int
    observation: object


def _gains_from_lin(C, x0, R, Q, lin, *, dims, T_e, T_a, delta_T, method, q_iso):
    return _gains(_TangentView(*dims, C), x0, R, Q, T_e=T_e, T_a=T_a, delta_T=delta_T, method=method,
                  lin=lin, q_iso=q_iso)


_capacity_jit = jax.jit(capacity_from_gains, static_argnames=("units",))
_gains_lin_jit = jax.jit(_gains_from_lin, static_argnames=("dims", "T_e", "T_a", "delta_T", "method", "q_iso"))


def generalized_empowerment(system, x0, *, T_e: int, T_a: int, delta_T: int = 0, power=1.0,
                            obs_noise=1.0, process_noise=0.0, units: str = "nats",
                            method: str = "auto"):
    r"""Generalized empowerment $\mathcal C^{T_e,T_a,\Delta T}(x_0)$, the capacity of the channel
    from the actions at steps $0..T_a-1$ to the observations at steps $T_a+\Delta T..T_e$.

    `power` is the budget P ≥ 0: the total action energy $\int|a|^2dt = \sum_k|a_k|^2\Delta t$
    over the action window (units of action² · s). Other arguments as `channel_gains`;
    `units` is "nats" (default) or "bits".
    """
    _checks.choice("units", units, UNITS)
    power = _checks.nonnegative_scalar("power", power)
    gains = channel_gains(system, x0, T_e=T_e, T_a=T_a, delta_T=delta_T, obs_noise=obs_noise,
                          process_noise=process_noise, method=method)
    if isinstance(system, BlackBoxSystem):  # host values: one compiled call, not op-by-op water-filling
        value = _capacity_jit(gains, power, units=units)
    else:
        value = capacity_from_gains(gains, power, units)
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


def empowerment(system, x0, *, T_e: int, power=1.0, obs_noise=1.0, process_noise=0.0,
                units: str = "nats", method: str = "auto"):
    r"""Empowerment $\mathcal C^{T_e,T_e,0}$: actions at every step, the final state observed."""
    return generalized_empowerment(system, x0, T_e=T_e, T_a=T_e, delta_T=0, power=power,
                                   obs_noise=obs_noise, process_noise=process_noise,
                                   units=units, method=method)


def kicked_cef(system, x0, *, T_e: int, power=1.0, obs_noise=1.0, process_noise=0.0,
               units: str = "nats", method: str = "auto"):
    r"""Kicked causal entropic forcing $\mathcal C^{T_e,1,0}$: one action at step 0, the whole
    trajectory $x_1..x_{T_e}$ observed."""
    return generalized_empowerment(system, x0, T_e=T_e, T_a=1, delta_T=0, power=power,
                                   obs_noise=obs_noise, process_noise=process_noise,
                                   units=units, method=method)


def controlled_lyapunov(system, x0, *, T_e: int, power=1.0, obs_noise=1.0, process_noise=0.0,
                        units: str = "nats", method: str = "auto"):
    r"""Controlled Lyapunov measure $\mathcal C^{T_e,1,T_e-1}$: one action at step 0, the state at
    $T_e$ observed (the finite-horizon form of eq. LyapExp)."""
    return generalized_empowerment(system, x0, T_e=T_e, T_a=1, delta_T=T_e - 1, power=power,
                                   obs_noise=obs_noise, process_noise=process_noise,
                                   units=units, method=method)


def measure(name: str):
    """The measure function for a CLI-style name ("empowerment", "kicked-cef", "controlled-lyapunov")."""
    _checks.choice("measure", name, MEASURES)
    return {"empowerment": empowerment, "kicked-cef": kicked_cef,
            "controlled-lyapunov": controlled_lyapunov}[name]
