r"""Reference chaotic systems with published Lyapunov spectra, fully actuated (g = identity).

* `lorenz` — Lorenz (1963), $\dot x = \sigma(y-x)$, $\dot y = x(\rho - z) - y$,
  $\dot z = xy - \beta z$; defaults σ = 10, ρ = 28, β = 8/3. Spectrum ≈ (0.9056, 0, −14.5723)
  1/s (Sprott, *Chaos and Time-Series Analysis*, 2003, Table A.1); its sum is exactly
  $-(\sigma + 1 + \beta)$.
* `henon` — Hénon (1976) map $x' = 1 - a x^2 + y$, $y' = b x$; defaults a = 1.4, b = 0.3.
  Spectrum ≈ (0.41922, −1.62319) per iteration (Sprott 2003); its sum is exactly $\ln b$.

The action enters every coordinate (g = I), so the controlled spectrum equals the ordinary one.
Dimensionless; time in arbitrary units.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ._base import ControlSystem, DiscreteSystem, discrete_map


class LorenzParams(NamedTuple):
    """The Lorenz-63 parameters: `sigma` σ [1/s], `rho` ρ (dimensionless), `beta` β [1/s]."""

    sigma: float = 10.0
    rho: float = 28.0
    beta: float = 8.0 / 3.0

    UNITS = {"sigma": "1/s", "rho": "1", "beta": "1/s"}  # not a field: each parameter's unit (time in s)


def _lorenz_drift(s, p):
    x, y, z = s[0], s[1], s[2]
    return jnp.stack([p.sigma * (y - x), x * (p.rho - z) - y, x * y - p.beta * z])


def _identity_gain(s, p):
    return jnp.eye(s.shape[0], dtype=s.dtype)


def lorenz(sigma: float = 10.0, rho: float = 28.0, beta: float = 8.0 / 3.0) -> ControlSystem:
    """The Lorenz-63 flow with the action on every coordinate (g = I).

    Dimensionless, time in arbitrary units (the Lyapunov exponents are per unit time).

    **Arguments:**

    - `sigma`: σ, the Prandtl number (default 10).
    - `rho`: ρ, the Rayleigh number relative to its critical value (default 28; chaotic).
    - `beta`: β, the geometric factor (default 8/3).

    **Returns:** a `ControlSystem` with state (x, y, z), three actions (one per coordinate), no
    action bound and no `task`.
    """
    return ControlSystem(
        drift=_lorenz_drift, gain=_identity_gain, params=LorenzParams(sigma, rho, beta),
        state_dim=3, action_dim=3, name="lorenz", state_names=("x", "y", "z"),
        description="Lorenz-63 flow, fully actuated",
    )


class HenonParams(NamedTuple):
    """The Hénon map's parameters `a` and `b` (dimensionless)."""

    a: float = 1.4
    b: float = 0.3

    UNITS = {"a": "1", "b": "1"}  # not a field: both dimensionless


def _henon_map(s, p):
    return jnp.stack([1.0 - p.a * s[0] ** 2 + s[1], p.b * s[0]])


def henon(a: float = 1.4, b: float = 0.3) -> DiscreteSystem:
    """The Hénon map with the action on both coordinates (G = I), one step per unit time.

    **Arguments:**

    - `a`: the quadratic coefficient in $x' = 1 - a x^2 + y$ (dimensionless; default 1.4).
    - `b`: the contraction in $y' = b x$ (dimensionless; default 0.3); the map's Jacobian
      determinant is −b, so the exponents sum to ln |b|.

    **Returns:** a `DiscreteSystem` (`dt` = 1) with state (x, y), two actions, no action bound
    and no `task`.
    """
    return discrete_map(
        _henon_map,
        _identity_gain,
        HenonParams(a, b), state_dim=2, action_dim=2, dt=1.0, name="henon",
        state_names=("x", "y"), description="Henon map, fully actuated",
    )
