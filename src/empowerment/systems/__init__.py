"""Built-in systems and the registry the CLI uses.

`get(name)` returns a fresh system with default parameters; `names()` lists them.
A user's own system is a `ControlSystem`, `DiscreteSystem` or `BlackBoxSystem` (see `_base`);
what a swing-up needs beyond the equations (start, goal, tolerance, controller defaults, drawing)
is its `Task` (see `task`), which each built-in carries as `system.task`.
"""

from __future__ import annotations

from typing import Callable

from .._checks import EmpowermentError
from ._base import BlackBoxSystem, ControlSystem, DiscreteBase, DiscreteSystem, as_black_box, check_shapes, discrete_map
from .cart_pole import CartPoleParams, cart_pole
from .chaos import henon, lorenz
from .double_pendulum import DoublePendulumParams, double_pendulum
from .pendulum import PendulumParams, pendulum
from .task import CatchCalibration, Task, require_task, wrap_angle

_REGISTRY: dict[str, Callable] = {
    "pendulum": pendulum,
    "lorenz": lorenz,
    "henon": henon,
    "double-pendulum": double_pendulum,
    "cart-pole": cart_pole,
}


def names() -> list[str]:
    """Names of the built-in systems.

    **Returns:** the names `get` accepts, sorted: "cart-pole", "double-pendulum", "henon",
    "lorenz", "pendulum".
    """
    return sorted(_REGISTRY)


def get(name: str) -> ControlSystem | DiscreteSystem:
    """A built-in system by name, with its default parameters.

    **Arguments:**

    - `name`: one of `names()`: "cart-pole", "double-pendulum", "henon", "lorenz" or
      "pendulum".

    **Returns:** a fresh system (each call builds a new one); raises `EmpowermentError` for an
    unknown name.
    """
    if name not in _REGISTRY:
        raise EmpowermentError(f"unknown system {name!r}; built-in systems are: {', '.join(names())} "
                               "(or give path/to/file.py:object)")
    return _REGISTRY[name]()


__all__ = ["BlackBoxSystem", "CartPoleParams", "CatchCalibration", "ControlSystem", "DiscreteBase",
           "DiscreteSystem", "DoublePendulumParams", "PendulumParams", "Task", "as_black_box", "cart_pole", "check_shapes",
           "discrete_map", "double_pendulum", "get", "henon", "lorenz", "names", "pendulum", "require_task",
           "wrap_angle"]
