"""Run keys: what a result depends on, by content, as one sha256.

A run's key is the sha256 (hex) of its settings (JSON-able) and its `content_fingerprint`:
the library version, the sha256 of each input file, of the source files that define a user's
system (outside this library), and, for a black box, its simulator's own `fingerprint()` (a
MuJoCo model as compiled and its model file). File names never enter, only contents: equal
keys, the same run. `begin_outputs` and the resume of `landscape_files` compare these keys.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .. import _version
from .._checks import EmpowermentError
from ..systems import BlackBoxSystem
from ._common import failure_reason
from .atomic import jsonable

#: The entries of `content_fingerprint` that a black box's own `fingerprint()` may not set.
_OWN_ENTRIES = ("version", "inputs", "sources")


def file_sha256(path) -> str:
    """The sha256 of a file's content (hex)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise EmpowermentError(f"cannot read input {path}: {failure_reason(exc)}") from None
    return h.hexdigest()


def tree_sha256(tree) -> str:
    """The sha256 of a pytree of arrays and numbers (its structure, dtypes, shapes and bytes):
    the content of a system's `params`, where `repr` abbreviates large arrays."""
    import jax

    leaves, treedef = jax.tree_util.tree_flatten(tree)
    h = hashlib.sha256(str(treedef).encode())
    for leaf in leaves:
        try:
            a = np.asarray(leaf)
        except Exception:  # not an array (an opaque object): its repr is all there is
            h.update(repr(leaf).encode())
            continue
        if a.dtype == object:
            h.update(repr(leaf).encode())
        else:
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _package_dir() -> Path:
    """The folder of the `empowerment` package (this file is in its `outputs/`)."""
    return Path(__file__).resolve().parent.parent


def _source_files(system) -> list[Path]:
    """The files (outside this library) that define the functions of `system`'s fields: a
    user's model's own source, whose edits a version number does not show."""
    files = set()
    if not dataclasses.is_dataclass(system):
        return []
    for f in dataclasses.fields(system):
        fn = getattr(system, f.name, None)
        if not callable(fn) or isinstance(fn, type):
            continue
        while hasattr(fn, "func"):  # functools.partial
            fn = fn.func
        try:
            fn = inspect.unwrap(fn)
            src = inspect.getsourcefile(fn) or inspect.getsourcefile(type(fn))
        except (TypeError, ValueError):
            continue
        if not src:
            continue
        path = Path(src).resolve()
        if path.is_file() and _package_dir() not in path.parents:
            files.add(path)
    return sorted(files)


def _simulator_fingerprint(system: BlackBoxSystem) -> dict:
    """A black box's `fingerprint()`, checked not to replace the entries that are not its own."""
    own = system.fingerprint()
    clash = [k for k in _OWN_ENTRIES if k in own]
    if clash:
        raise EmpowermentError(f"the fingerprint() of black box {system.name!r} sets {', '.join(clash)}; "
                               f"those entries are the run key's own ({', '.join(_OWN_ENTRIES)})")
    return own


def content_fingerprint(system=None, inputs: Sequence = ()) -> dict:
    """What a result depends on beyond its settings, by content: the library version, the
    sha256 of each file in `inputs` (a model's source or MJCF files, as the caller knows them),
    of the source files defining `system`'s functions (when outside this library), and a
    black box's own `fingerprint()` (a MuJoCo black box: `mujoco_model`, its compiled model,
    and `model_file`, its model file). File names do not enter, only contents."""
    fp = {"version": _version.__version__,
          "inputs": [file_sha256(p) for p in inputs]}
    if system is not None:
        fp["sources"] = sorted({file_sha256(p) for p in _source_files(system)})
        if isinstance(system, BlackBoxSystem):
            fp.update(_simulator_fingerprint(system))
    return fp


def run_key(obj, *, system=None, inputs: Sequence = ()) -> str:
    """A short key (sha256 hex) for a run: `obj` (its settings, JSON-able) and
    `content_fingerprint(system, inputs)`. Equal keys: the same run."""
    text = json.dumps({"run": obj, "content": content_fingerprint(system, inputs)}, sort_keys=True,
                      default=jsonable)
    return hashlib.sha256(text.encode()).hexdigest()


def command_key(command: str, options: dict, *, inputs: Sequence = (),
                ignore: Iterable[str] = ("out", "force", "wait", "json", "no_progress", "config", "quiet",
                                         "verbose")) -> str:
    """`run_key` of a command line: the command's name and its parsed `options` (e.g.
    `vars(args)`), less those in `ignore` (where to write, how to report) and any callables
    (argparse's handlers), with the contents of the files in `inputs`."""
    skip = set(ignore)
    opts = {k: v for k, v in options.items() if k not in skip and not callable(v)}
    return run_key({"command": command, "options": opts}, inputs=inputs)
