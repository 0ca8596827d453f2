"""SYSTEM text → a system: the one grammar of the command line's SYSTEM argument.

    source = loading.parse("gym:Pendulum-v1")      # a record, nothing loaded yet
    system = source.load()                          # the environment's matching model
    plant = source.plant(system, controller)        # what `control.run` steps: the env itself
    source.input_files                              # files whose contents key a resumable run

The forms:

- a built-in name (`pendulum`, ...; `systems.names()`): `Builtin`;
- `path/to/file.py:object`, a system or a zero-argument function returning one, from the
  file's own code (which `load` runs, with the user's rights): `PythonFile`;
- `gym:ENV_ID`, a supported Gymnasium environment: its matching model, and the environment
  itself as the plant (`adapters.gym`): `Gym`;
- `mujoco:MODEL`, a shipped MJCF model's name or a model file, as a black box with
  `frame_skip` MuJoCo steps per step, and MuJoCo's physics as the plant (`adapters.mujoco`):
  `Mujoco`.

`parse` only reads the text; the registry, the file system and the simulators are touched by
`load`, `plant` and `input_files`. Every error is an `EmpowermentError` naming the SYSTEM.

Layer: adapters (it imports `systems` and, lazily, `adapters.gym` and `adapters.mujoco`).
"""

from __future__ import annotations

import abc
import dataclasses
import importlib.util
from pathlib import Path
from typing import Any, Callable

from . import systems
from ._checks import EmpowermentError

__all__ = ["Builtin", "Gym", "Mujoco", "PythonFile", "SystemSource", "load", "parse"]

Note = Callable[[str], None]

#: What a `path/to/file.py:object` may hold (or its function return).
SYSTEM_KINDS = (systems.ControlSystem, systems.DiscreteSystem, systems.BlackBoxSystem)


class SystemSource(abc.ABC):
    """A parsed SYSTEM: where a system comes from (see the module docstring)."""

    @abc.abstractmethod
    def __str__(self) -> str:
        """The SYSTEM text this record was parsed from (`parse(str(source)) == source`)."""

    @abc.abstractmethod
    def load(self, note: Note | None = None):
        """The system (`ControlSystem`, `DiscreteSystem` or `BlackBoxSystem`); `note` receives
        one-line notes (which file's code runs)."""

    @property
    def input_files(self) -> list[Path]:
        """The files the system is read from, whose contents key a resumable run."""
        return []

    def plant(self, system, controller):
        """What `control.run` steps for `system` (this source's `load()`) under `controller`:
        the system itself, which must be a `ControlSystem` (the episode is compiled)."""
        if not isinstance(system, systems.ControlSystem):
            raise EmpowermentError("control needs a continuous-time system (a ControlSystem), gym:ENV or "
                                   "mujoco:MODEL")
        return system

    def relative_to(self, folder) -> SystemSource:
        """The same source with a relative file path taken from `folder` (a config file's)."""
        return self


@dataclasses.dataclass(frozen=True)
class Builtin(SystemSource):
    """A built-in system by name.

    **Arguments:**

    - `name`: one of `systems.names()` (e.g. "pendulum")."""

    name: str

    def __str__(self) -> str:
        return self.name

    def load(self, note: Note | None = None):
        if self.name not in systems.names():
            raise EmpowermentError(f"unknown SYSTEM {self.name!r}; built-in systems: {', '.join(systems.names())}, "
                                   "or give path/to/file.py:object")
        return systems.get(self.name)


@dataclasses.dataclass(frozen=True)
class PythonFile(SystemSource):
    """An object of a Python file: a system, or a function of no arguments returning one.

    **Arguments:**

    - `path`: the file (`path/to/file.py`); its code runs with the user's rights when loaded.
    - `name`: the object's name in it."""

    path: str
    name: str

    def __str__(self) -> str:
        return f"{self.path}:{self.name}"

    @property
    def input_files(self) -> list[Path]:
        return [Path(self.path)]

    def relative_to(self, folder) -> SystemSource:
        if Path(self.path).is_absolute():
            return self
        return PythonFile(str(Path(folder) / self.path), self.name)

    def load(self, note: Note | None = None):
        file = Path(self.path)
        if not file.is_file():
            raise EmpowermentError(f"SYSTEM file not found: {self.path}")
        # A SYSTEM file is Python code and runs with the user's rights: say which file, always.
        if note is not None:
            note(f"running the code of {file.resolve()} to load {self.name!r}")
        module_spec = importlib.util.spec_from_file_location(file.stem, file)
        module = importlib.util.module_from_spec(module_spec)
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # the user's file failed to import
            raise EmpowermentError(f"could not import {self.path}: {type(exc).__name__}: {exc}") from None
        if not hasattr(module, self.name):
            raise EmpowermentError(f"{self.path} has no object named {self.name!r}")
        return self._system(getattr(module, self.name))

    def _system(self, obj):
        if callable(obj) and not isinstance(obj, SYSTEM_KINDS):
            try:
                obj = obj()
            except TypeError as exc:
                raise EmpowermentError(f"{self}: {self.name}() must take no arguments and return a system "
                                       f"({exc})") from None
            except Exception as exc:  # the user's function failed
                raise EmpowermentError(f"{self}: calling {self.name}() raised {type(exc).__name__}: {exc}") from None
        if not isinstance(obj, SYSTEM_KINDS):
            raise EmpowermentError(f"{self} is a {type(obj).__name__}, not a ControlSystem, DiscreteSystem or "
                                   "BlackBoxSystem")
        return obj


@dataclasses.dataclass(frozen=True)
class Gym(SystemSource):
    """A Gymnasium environment (`adapters.gym`): its matching model; the env itself as the plant.

    **Arguments:**

    - `env_id`: the environment's id (`adapters.gym.SUPPORTED_ENVS`)."""

    env_id: str

    def __str__(self) -> str:
        return f"gym:{self.env_id}"

    def load(self, note: Note | None = None):
        from .adapters import gym

        return gym.matching_model(self.env_id)

    def plant(self, system, controller):
        from .adapters import gym

        return gym.host_plant(self.env_id, controller)


@dataclasses.dataclass(frozen=True)
class Mujoco(SystemSource):
    """A MuJoCo model (`adapters.mujoco`) as a black box; MuJoCo's physics as the plant.

    **Arguments:**

    - `model`: a shipped model's name or a model file (.xml, .mjb).
    - `frame_skip`: MuJoCo steps per step of the black box (None: one, the model's own
      timestep)."""

    model: str
    frame_skip: int | None = None

    def __str__(self) -> str:
        return f"mujoco:{self.model}"

    @property
    def input_files(self) -> list[Path]:
        path = Path(self.model)
        return [path] if path.suffix in (".xml", ".mjb") and path.is_file() else []

    def load(self, note: Note | None = None):
        from .adapters import mujoco

        return mujoco.load(self.model, **({} if self.frame_skip is None else {"frame_skip": self.frame_skip}))

    def plant(self, system, controller):
        from .adapters import mujoco

        return mujoco.host_plant(self.model, controller)


def parse(text: str, *, frame_skip: int | None = None) -> SystemSource:
    """The `SystemSource` of a SYSTEM text (module docstring); reads the text only.

    **Arguments:**

    - `text`: a built-in name, `path/to/file.py:object`, `gym:ENV_ID` or `mujoco:MODEL`.
    - `frame_skip`: MuJoCo steps per step, for `mujoco:MODEL` only (None: the model's own).

    **Returns:** a `Builtin`, `PythonFile`, `Gym` or `Mujoco` record."""
    text = str(text)
    prefix, colon, rest = text.partition(":")
    if frame_skip is not None and not (colon and prefix == "mujoco"):
        raise EmpowermentError(f"frame_skip is for mujoco:MODEL systems (MuJoCo steps per step of the black box), "
                               f"not {text!r}")
    if colon and prefix == "gym":
        return Gym(rest)
    if colon and prefix == "mujoco":
        return Mujoco(rest, frame_skip)
    if colon and prefix.endswith(".py"):
        return PythonFile(prefix, rest)
    return Builtin(text)


def load(source: SystemSource | str, *, frame_skip: int | None = None, note: Note | None = None) -> Any:
    """The system of a SYSTEM text (or a parsed `SystemSource`): `parse(source,
    frame_skip=frame_skip).load(note)`.

    **Arguments:**

    - `source`: the SYSTEM text (see `parse`) or a `SystemSource`.
    - `frame_skip`: MuJoCo steps per step, with a `mujoco:MODEL` text only (None: the model's own).
    - `note`: receives one-line notes (which file's code runs), or None.

    **Returns:** the `ControlSystem`, `DiscreteSystem` or `BlackBoxSystem`."""
    if not isinstance(source, SystemSource):
        source = parse(source, frame_skip=frame_skip)
    elif frame_skip is not None:
        raise EmpowermentError("frame_skip goes with a SYSTEM text; a parsed source carries its own")
    return source.load(note)
