r"""Models of one step learned from `Transitions`, each a `DiscreteSystem`.

Both families model the step's increment $\Delta = x' - x$ as a Gaussian,
$\Delta \mid x, a \sim \mathcal N(\mu(x, a), \Sigma(x, a))$, and make it a map

$$x' = x + \mu(x, a) + \sqrt{\Delta t}\, S(x, a)\, w, \qquad S S^\top = \Sigma,$$

with the noise input $w$ (d_w = d_x). The library's convention for process noise of
intensity $Q$ is $w \sim \mathcal N(0, Q/\Delta t)$, so **`process_noise=1.0` makes the
channel's process noise the learned one**, $\Sigma$ per step; `process_noise=0` (the measures'
default) leaves it out. Every measure, landscape, controller and stability analysis then
applies to the learned model unchanged: it is one more `DiscreteSystem` (integrator
"learned"), whose Jacobians JAX takes through the model.

* `fit_linear`: least squares, $\Delta = \Theta^\top [x; a; 1]$, $\Sigma$ the residuals'
  covariance (unbiased). Exact for a linear system; the baseline of system identification.
* `fit`: an ensemble of M small MLPs (Equinox, trained with Optax's Adam on the Gaussian
  negative log-likelihood), each on its own bootstrap resample of the data and its own
  initialization, with a learned diagonal $\Sigma(x, a)$ (Chua et al. 2018's probabilistic
  ensembles, "PETS"). The ensemble's spread in a measure is its interval (`LearnedModel.interval`).

Inputs and increments are standardized by the data's mean and spread inside the model, so
the same settings fit a pendulum in radians and a cart in metres.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import EmpowermentError, step_count
from .._checks import seed as check_seed
from ..systems import DiscreteSystem
from ._system import as_system, data_settings
from .data import Transitions

#: Bounds of the standardized log-variance (PETS's soft bounds): a variance far below the
#: data's resolution, or far above its spread, is not something the data can tell.
LOG_VAR_MIN, LOG_VAR_MAX = -20.0, 2.0


@dataclasses.dataclass(frozen=True)
class LearnedModel:
    """A model of the step learned from transitions.

    **Arguments:**

    - `system`: the model as a `DiscreteSystem` (an ensemble: its members' mean increment and
      mean variance).
    - `members`: the members, each a `DiscreteSystem` (an ensemble's networks, or
      `fit_linear`'s bootstrap refits); the spread of a measure over them is its interval.
    - `family`: "linear" or "mlp-ensemble".
    - `report`: what the fit did: transitions, members, seconds, the mean's RMS error per
      state component on the data, the mean learned noise variance per step.
    - `settings`: how it was fitted (the family's arguments, the data's d_x, d_a, Δt and
      bound): with the members' parameters, what `learn.save` writes and `learn.load` rebuilds
      from.
    """

    system: DiscreteSystem
    members: tuple[DiscreteSystem, ...]
    family: str
    report: dict
    settings: dict = dataclasses.field(default_factory=dict)

    def values(self, measure: Callable[[DiscreteSystem], jax.Array]) -> np.ndarray:
        """`measure(member)` for every member, e.g.
        `model.values(lambda s: emp.empowerment(s, x, T_e=5, power=40.0))`.

        **Arguments:**

        - `measure`: a function of a `DiscreteSystem` to a number (or an array).

        **Returns:** the values, (M, ...)."""
        return np.stack([np.asarray(measure(m)) for m in self.members])

    def interval(self, measure: Callable[[DiscreteSystem], jax.Array], level: float = 0.9) -> dict:
        r"""The measure under the model and its interval from the members' spread.

        The interval is a prediction interval for one more draw from the members'
        distribution (Student's t with M − 1 degrees of freedom, $\bar v \pm t\, s
        \sqrt{1 + 1/M}$): the truth is read as one more member.

        **Arguments:**

        - `measure`: a function of a `DiscreteSystem` to a number or an array.
        - `level`: the interval's nominal coverage, in (0, 1) (default 0.9).

        **Returns:** a dict with `value` (the measure under `system`), `low`, `high`,
        `level` and `members` (each member's value)."""
        from scipy import stats

        if not 0.0 < float(level) < 1.0:
            raise EmpowermentError(f"level must lie in (0, 1), got {level!r}")
        v = self.values(measure)
        m = v.shape[0]
        if m < 2:
            raise EmpowermentError("an interval needs at least 2 members; fit with members >= 2")
        half = stats.t.ppf(0.5 + level / 2, m - 1) * v.std(axis=0, ddof=1) * math.sqrt(1 + 1 / m)
        centre = np.asarray(measure(self.system))
        return {"value": centre, "low": v.mean(axis=0) - half, "high": v.mean(axis=0) + half, "level": float(level),
                "members": v}


# ----------------------------------------------------------------------------------- linear


def _linear_solution(data: Transitions):
    """(Θ (d_x + d_a + 1, d_x), Σ (d_x, d_x)) of the least-squares fit of the increments."""
    z = np.hstack([data.states, data.actions, np.ones((data.size, 1))])
    delta = data.next_states - data.states
    theta, *_ = np.linalg.lstsq(z, delta, rcond=None)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below, in one line
        resid = delta - z @ theta
        cov = resid.T @ resid / max(data.size - z.shape[1], 1)
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(cov))):
        raise EmpowermentError(f"the least-squares fit overflowed (states up to {np.max(np.abs(data.states)):.3g}); "
                               "rescale the transitions to moderate units")
    return theta, cov


def _linear_step(x, a, w, params):
    theta, s, sqrt_dt = params["theta"], params["noise_factor"], params["sqrt_dt"]
    z = jnp.concatenate([x, a, jnp.ones(1)])
    return x + z @ theta + sqrt_dt * (s @ w)


def _linear_params(theta, cov, dt):
    # S = chol(Σ); a Σ with a zero direction (a noise-free component) gets S's column zero.
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    s = vecs * np.sqrt(np.clip(vals, 0.0, None))
    return {"theta": jnp.asarray(theta), "noise_factor": jnp.asarray(s), "sqrt_dt": jnp.sqrt(dt)}


def fit_linear(transitions: Transitions, *, members: int = 5, seed: int = 0, name: str = "learned-linear"
               ) -> LearnedModel:
    r"""The least-squares linear model of the step, $x' = x + \Theta^\top [x; a; 1] + \sqrt{\Delta
    t}\,S w$ with $SS^\top = \Sigma$ the residual covariance, and `members` bootstrap refits.

    For data from $x' = Ax + Ba + \varepsilon$, $\varepsilon \sim \mathcal N(0, \Sigma)$, the
    fit's step Jacobians are $A$ and $B$ up to the sampling error, $O(\sqrt{\Sigma / N})$.

    **Arguments:**

    - `transitions`: the data.
    - `members`: bootstrap refits for the interval (default 5; 0 for none).
    - `seed`: seeds the resamples.
    - `name`: the system's name.

    **Returns:** the `LearnedModel` (family "linear")."""
    start = time.perf_counter()
    members = step_count("members", members, minimum=0)
    settings = data_settings(transitions, name)
    theta, cov = _linear_solution(transitions)
    system = as_system(_linear_step, _linear_params(theta, cov, transitions.dt), settings)
    rng = np.random.default_rng(check_seed("seed", seed))
    refits = []
    for _ in range(members):
        th, cv = _linear_solution(transitions.subset(rng.integers(0, transitions.size, transitions.size)))
        refits.append(as_system(_linear_step, _linear_params(th, cv, transitions.dt), settings))
    z = np.hstack([transitions.states, transitions.actions, np.ones((transitions.size, 1))])
    rms = np.sqrt(np.diag(cov) * (transitions.size - z.shape[1]) / transitions.size)  # the residuals' RMS
    report = {"transitions": transitions.size, "members": members, "fit_s": time.perf_counter() - start,
              "rms_error": rms.tolist(), "noise_variance": np.diag(cov).tolist()}
    return LearnedModel(system, tuple(refits), "linear", report, settings)


def linear_skeleton(settings: dict, members: int) -> LearnedModel:
    """A linear model of the settings' structure, its parameters zero (for `learn.load` to fill)."""
    d_x, d_a = settings["state_dim"], settings["action_dim"]
    params = _linear_params(np.zeros((d_x + d_a + 1, d_x)), np.zeros((d_x, d_x)), settings["dt"])
    system = as_system(_linear_step, params, settings)
    return LearnedModel(system, tuple(system for _ in range(members)), "linear", {}, settings)

