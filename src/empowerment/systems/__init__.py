"""Built-in systems and the registry the CLI uses.

`get(name)` returns a fresh system with default parameters; `names()` lists them.
A user's own system is a `ControlSystem`, `DiscreteSystem` or `BlackBoxSystem` (see `_base`).
"""

from __future__ import annotations

from typing import Callable

from .._checks import EmpowermentError
from ._base import BlackBoxSystem, ControlSystem, DiscreteSystem, as_black_box, discrete_map
from .cart_pole import CartPoleParams, cart_pole
from .chaos import henon, lorenz
from .double_pendulum import DoublePendulumParams, double_pendulum
from .pendulum import PendulumParams, pendulum

_REGISTRY: dict[str, Callable] = {
    "pendulum": pendulum,
    "lorenz": lorenz,
    "henon": henon,
    "double-pendulum": double_pendulum,
    "cart-pole": cart_pole,
}


def names() -> list[str]:
    """Names of the built-in systems."""
    return sorted(_REGISTRY)


def get(name: str):
    """A built-in system by name, with its default parameters."""
    if name not in _REGISTRY:
        raise EmpowermentError(f"unknown system {name!r}; built-in systems are: {', '.join(names())} "
                               "(or give path/to/file.py:object)")
    return _REGISTRY[name]()


__all__ = ["BlackBoxSystem", "CartPoleParams", "ControlSystem", "DiscreteSystem",
           "DoublePendulumParams", "PendulumParams", "as_black_box", "cart_pole", "discrete_map",
           "double_pendulum", "get", "henon", "lorenz", "names", "pendulum"]
