"""SYSTEM text → a system: the one grammar of the command line's SYSTEM argument.

    source = loading.parse("gym:Pendulum-v1")      # a record, nothing loaded yet
    system = source.load()                          # the environment's matching model
    plant = source.plant(system, controller)        # what `control.run` steps: the env itself
    source.input_files                              # files whose contents key a resumable run

The forms:

- a built-in name (`pendulum`, ...; `systems.names()`): `Builtin`;
- `path/to/file.py:object`, a system, a Gymnasium env as configured (its model, and the env
  itself as the plant), or a zero-argument function returning one, from the file's own code
  (which `load` runs, with the user's rights): `PythonFile`;
- `gym:ENV_ID`, a Gymnasium environment: its matching model, a MuJoCo env's own model in C
  MuJoCo, else the env's own step as a black box, and the environment itself as the plant
  (`adapters.gym_plant`): `Gym`; `mjx:gym:ENV_ID`, a MuJoCo env's model through MJX
  (`Gym` with backend "mjx");
- `mujoco:MODEL`, a shipped MJCF model's name or a model file, as a black box with
  `frame_skip` MuJoCo steps per step, and MuJoCo's physics as the plant (`adapters.mujoco`):
  `Mujoco`;
- `mjx:MODEL`, the same model through MJX as a pure-JAX system (exact Jacobians; hinge and
  slide joints; `adapters.mjx`) for the measures and landscapes, and for `control` the policy
  compiled on MJX with C MuJoCo as the plant: `Mjx`.

`parse` only reads the text; the registry, the file system and the simulators are touched by
`load`, `plant` and `input_files`. Every error is an `EmpowermentError` naming the SYSTEM.

Layer: adapters (it imports `systems` and, lazily, `adapters.gym` and `adapters.mujoco`).
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import importlib.util
import sys
import sysconfig
from pathlib import Path
from typing import Any, Callable

from . import systems
from ._checks import EmpowermentError, shown_text

__all__ = ["Builtin", "Gym", "Mjx", "Mujoco", "PythonFile", "SystemSource", "load", "parse"]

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

    def controller_defaults(self, system) -> dict[str, Any]:
        """Controller settings this source's plant needs beyond the system's task (flat
        `Controller.with_settings` names; default none): a Gymnasium env's own time step."""
        return {}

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


#: The files of the user's code that each `PythonFile` imported when last loaded, by the
#: resolved path of its file: the file itself first, then every other module it loaded that is
#: neither this library, the standard library nor an installed package.
_IMPORTED: dict[Path, tuple[Path, ...]] = {}


#: The Gymnasium env each `PythonFile` held when last loaded (its `plant` steps it).
_ENVS: dict = {}


def _is_env(obj) -> bool:
    """Whether `obj` is a Gymnasium env (or quacks like one: `unwrapped`, `step`, `reset`)."""
    return not isinstance(obj, type) and all(callable(getattr(obj, m, None)) for m in ("step", "reset")) \
        and hasattr(obj, "unwrapped")


def _installed_roots() -> tuple[Path, ...]:
    """The folders of the standard library and of installed packages (this interpreter's
    `sysconfig` paths, and any folder of `sys.path` named site-packages or dist-packages)."""
    roots = {sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    roots |= {p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")}
    return tuple(Path(r).resolve() for r in roots if r)


def is_user_code(path) -> bool:
    """Whether the source file `path` is the user's code: an existing file outside this library,
    the standard library and installed packages (`_installed_roots`).

    **Arguments:**

    - `path`: a source file's path (e.g. a module's `__file__`, a frame's `co_filename`).

    **Returns:** True for the user's own file."""
    try:
        path = Path(path).resolve()
        if not path.is_file():
            return False
    except OSError:
        return False
    excluded = (*_installed_roots(), Path(__file__).resolve().parent)
    return not any(root == path or root in path.parents for root in excluded)


def _user_code(modules) -> list[Path]:
    """The source files of `modules` that are the user's code (`is_user_code`), sorted, resolved."""
    origins = (getattr(module, "__file__", None) for module in modules)
    return sorted({Path(o).resolve() for o in origins if o and is_user_code(o)})


def _user_failure(what: str, exc: BaseException, imported: bool = False) -> EmpowermentError:
    """The one-line error for the user's code failing in `what` ("could not import f.py: it",
    "f.py:g: calling g()"): an exception, or `sys.exit` / `GeneratorExit`, which must not end
    the command silently or with a traceback. An import's exception reads "could not import
    f.py: SyntaxError: ..." (`imported`)."""
    if isinstance(exc, SystemExit):
        return EmpowermentError(f"{what} called sys.exit({exc.code!r}); a SYSTEM file must define the system, "
                                "not end the program")
    detail = f"{type(exc).__name__}" + (f": {exc}" if str(exc) else "")
    if imported:
        return EmpowermentError(f"{what.removesuffix(': it')}: {detail}")
    return EmpowermentError(f"{what} raised {detail}")


@dataclasses.dataclass(frozen=True)
class PythonFile(SystemSource):
    """An object of a Python file: a system, or a function of no arguments returning one.

    The file is imported as `python file.py` runs it: its folder first on `sys.path` (while the
    system is made, then `sys.path` is restored), so it can import the modules beside it. Each load imports it, and the user's modules it imported,
    afresh; `input_files` then names every file of the user's code the import loaded (not this
    library, the standard library or installed packages), so an edit to any of them changes a
    resumable run's key.

    A black box's `step` and `jacobians` from such a file are wrapped so that an exception in
    them is one `EmpowermentError` naming the function (the user's code, not a failure of ours).

    **Arguments:**

    - `path`: the file (`path/to/file.py`); its code runs with the user's rights when loaded.
    - `name`: the object's name in it."""

    path: str
    name: str

    def __str__(self) -> str:
        return f"{self.path}:{self.name}"

    @property
    def input_files(self) -> list[Path]:
        return list(_IMPORTED.get(_resolved(self.path), (Path(self.path),)))

    def relative_to(self, folder) -> SystemSource:
        if Path(self.path).is_absolute():
            return self
        return PythonFile(str(Path(folder) / self.path), self.name)

    def plant(self, system, controller):
        """A Gymnasium env of the file is its own plant (`adapters.gym_plant.host_plant`, as
        configured: wrappers and time limit included); anything else as `SystemSource.plant`."""
        env = _ENVS.get(self)
        if env is None:
            return super().plant(system, controller)
        from .adapters import gym_plant

        return gym_plant.host_plant(env, controller)

    def controller_defaults(self, system) -> dict[str, Any]:
        """A Gymnasium env of the file: its time step as the controller's (`gym_plant.env_settings`)."""
        env = _ENVS.get(self)
        if env is None or system.task is not None:
            return {}
        from .adapters import gym_plant

        return gym_plant.env_settings(env)

    def load(self, note: Note | None = None):
        file = Path(self.path)
        if not _is_file(file, "SYSTEM file"):
            raise EmpowermentError(f"SYSTEM file not found: {shown_text(self.path)}")
        # A SYSTEM file is Python code and runs with the user's rights: say which file, always.
        if note is not None:
            note(f"running the code of {file.resolve()} to load {self.name!r}")
        file = file.resolve()
        _forget_modules(_IMPORTED.pop(file, ())[1:])  # the user's modules of an earlier load: afresh
        folder, saved_path = str(file.parent), list(sys.path)
        sys.path.insert(0, folder)  # as `python file.py` does; restored once the system is made
        before = set(sys.modules)
        try:
            module = self._import(file)
            if not hasattr(module, self.name):
                raise EmpowermentError(f"{self.path} has no object named {self.name!r}")
            system = self._system(getattr(module, self.name))
        finally:
            sys.path[:] = saved_path
            loaded = _user_code(sys.modules[name] for name in set(sys.modules) - before)
            _IMPORTED[file] = (file, *(p for p in loaded if p != file))
        return system

    def _import(self, file: Path):
        """Run `file` as a module (the user's failure to import it is one error)."""
        module_spec = importlib.util.spec_from_file_location(file.stem, file)
        module = importlib.util.module_from_spec(module_spec)
        try:
            module_spec.loader.exec_module(module)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # the user's file failed to import (or called sys.exit)
            raise _user_failure(f"could not import {self.path}: it", exc, imported=True) from None
        return module

    def _system(self, obj):
        if callable(obj) and not isinstance(obj, SYSTEM_KINDS):
            try:
                obj = obj()
            except TypeError as exc:
                raise EmpowermentError(f"{self}: {self.name}() must take no arguments and return a system "
                                       f"({exc})") from None
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # the user's function failed
                raise _user_failure(f"{self}: calling {self.name}()", exc) from None
        if _is_env(obj):  # a Gymnasium env as the user configured it: its model, and itself as the plant
            from .adapters import gym_plant

            _ENVS[self] = obj
            return gym_plant.env_system(obj)
        if not isinstance(obj, SYSTEM_KINDS):
            raise EmpowermentError(f"{self} is a {type(obj).__name__}, not a ControlSystem, DiscreteSystem, "
                                   "BlackBoxSystem or Gymnasium env")
        if isinstance(obj, systems.BlackBoxSystem):
            obj = _guarded_black_box(obj, str(self))
        return obj


def _guarded(fn: Callable, what: str) -> Callable:
    """`fn` with any exception it raises turned into one `EmpowermentError` naming `what`
    (`functools.wraps`: the run key still finds `fn`'s own source file)."""
    @functools.wraps(fn)
    def call(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except EmpowermentError:
            raise
        except Exception as exc:
            raise _user_failure(what, exc) from None
    return call


def _guarded_black_box(box, source: str):
    """`box` with its `step` and `jacobians` guarded (`_guarded`), once."""
    if getattr(box.step, "_empowerment_guarded", False):
        return box
    step = _guarded(box.step, f"{source}: the black box's step(x, a)")
    step._empowerment_guarded = True
    jac = None if box.jacobians is None else _guarded(box.jacobians, f"{source}: the black box's jacobians(x, a)")
    return dataclasses.replace(box, step=step, jacobians=jac)


def _forget_modules(files) -> None:
    """Drop the modules loaded from `files` from `sys.modules`, so the next import reads them
    again (an edited helper of the user's model is then seen)."""
    files = set(files)
    for name, module in list(sys.modules.items()):
        origin = getattr(module, "__file__", None)
        if origin and Path(origin).resolve() in files:
            del sys.modules[name]


def _resolved(path: str) -> Path:
    try:
        return Path(path).resolve()
    except OSError:
        return Path(path)


def _is_file(path: Path, what: str) -> bool:
    """Whether `path` is a file; a path the system cannot even look up (too long, ...) is one
    `EmpowermentError` naming `what`."""
    try:
        return path.is_file()
    except OSError as exc:
        raise EmpowermentError(f"{what} {shown_text(str(path))}: {exc.strerror or exc}") from None


@dataclasses.dataclass(frozen=True)
class Gym(SystemSource):
    """A Gymnasium environment (`adapters.gym`), made with `gymnasium.make(env_id, **kwargs)`:
    its model (the matching model built from the env's parameters, else the env's own
    simulator as a black box, `adapters.gym_plant.env_system`); the env itself as the plant.

    **Arguments:**

    - `env_id`: the environment's id (any registered id whose simulator state can be set).
    - `kwargs`: the env's constructor keywords as (name, value) pairs (default none).
    - `backend`: which model (`gym_plant.env_system`): "auto" (`gym:ENV`) or "mjx"
      (`mjx:gym:ENV`, a Gymnasium MuJoCo env's own model through MJX)."""

    env_id: str
    kwargs: tuple[tuple[str, Any], ...] = ()
    backend: str = "auto"

    def __str__(self) -> str:
        return ("mjx:" if self.backend == "mjx" else "") + f"gym:{self.env_id}"

    def load(self, note: Note | None = None):
        from .adapters import gym_plant

        return gym_plant.env_system(self.env_id, backend=self.backend, **dict(self.kwargs))

    def plant(self, system, controller):
        from .adapters import gym_plant

        return gym_plant.host_plant(self.env_id, controller, backend=self.backend, **dict(self.kwargs))

    def controller_defaults(self, system) -> dict[str, Any]:
        """The env's time step as the controller's when its model has no task
        (`gym_plant.env_settings`)."""
        if system.task is not None:
            return {}
        from .adapters import gym_plant

        env, _ = gym_plant.as_env(self.env_id, dict(self.kwargs))
        try:
            return gym_plant.env_settings(env)
        finally:
            env.close()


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
        return [path] if path.suffix in (".xml", ".mjb") and _is_file(path, "MuJoCo model file") else []

    def load(self, note: Note | None = None):
        from .adapters import mujoco

        return mujoco.load(self.model, **({} if self.frame_skip is None else {"frame_skip": self.frame_skip}))

    def plant(self, system, controller):
        from .adapters import mujoco

        return mujoco.host_plant(self.model, controller)


@dataclasses.dataclass(frozen=True)
class Mjx(Mujoco):
    """A MuJoCo model through MJX (`adapters.mjx`) as a pure-JAX `DiscreteSystem`: the measures
    and landscapes on MJX; `control` steps C MuJoCo with the policy compiled on MJX (`plant`).

    **Arguments:**

    - `model`: a shipped model's name or a model file (.xml, .mjb).
    - `frame_skip`: MuJoCo steps per step (None: one, the model's own timestep)."""

    def __str__(self) -> str:
        return f"mjx:{self.model}"

    def load(self, note: Note | None = None):
        from .adapters import mjx

        return mjx.mjx_system(self.model, **({} if self.frame_skip is None else {"frame_skip": self.frame_skip}))

    def plant(self, system, controller):
        """C MuJoCo's physics as the plant, the policy compiled on MJX (`adapters.mujoco.host_plant`
        with backend "mjx")."""
        from .adapters import mujoco

        return mujoco.host_plant(self.model, controller, backend="mjx")


def parse(text: str, *, frame_skip: int | None = None) -> SystemSource:
    """The `SystemSource` of a SYSTEM text (module docstring); reads the text only.

    **Arguments:**

    - `text`: a built-in name, `path/to/file.py:object`, `gym:ENV_ID`, `mujoco:MODEL` or
      `mjx:MODEL`.
    - `frame_skip`: MuJoCo steps per step, for `mujoco:MODEL` and `mjx:MODEL` only (None: the
      model's own).

    **Returns:** a `Builtin`, `PythonFile`, `Gym`, `Mujoco` or `Mjx` record."""
    text = str(text)
    prefix, colon, rest = text.partition(":")
    if frame_skip is not None and not (colon and prefix in ("mujoco", "mjx")):
        raise EmpowermentError(f"frame_skip is for mujoco:MODEL and mjx:MODEL systems (MuJoCo steps per step), "
                               f"not {text!r}")
    if colon and prefix == "gym":
        return Gym(rest)
    if colon and prefix == "mujoco":
        return Mujoco(rest, frame_skip)
    if colon and prefix == "mjx" and rest.startswith("gym:"):
        if frame_skip is not None:
            raise EmpowermentError(f"frame_skip is the env's own for {text!r} (its frame_skip keyword); "
                                   "--frame-skip is for mujoco:MODEL and mjx:MODEL")
        return Gym(rest.removeprefix("gym:"), backend="mjx")
    if colon and prefix == "mjx":
        return Mjx(rest, frame_skip)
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
