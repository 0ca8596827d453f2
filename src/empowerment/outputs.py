"""Writing results so they are never lost or silently overwritten.

- every file is written to a temporary name in its target folder and moved into place with
  `os.replace` (atomic on one file system), so a crash leaves the old file or none, never half;
- `check_targets` refuses existing targets unless `force=True`;
- `save_partial` / `load_partial` keep the finished chunks of a long computation so an
  interrupted run resumes from them.

netCDF is written by xarray's scipy engine (no netCDF4 library needed); install the `plots` extra.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ._checks import EmpowermentError


class OutputExistsError(EmpowermentError):
    """A target file exists and `--force` was not given."""


def require(module: str):
    """Import an optional dependency, or fail with a message naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise EmpowermentError(f"{module} is needed for figures and netCDF output; "
                               "install it with: pip install 'empowerment[plots]'") from None


def check_targets(out_dir, names: Iterable[str], force: bool = False) -> Path:
    """Create `out_dir` and make sure none of `names` exists in it (unless `force`)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EmpowermentError(f"--out {out} cannot be created: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise EmpowermentError(f"--out {out} is not writable")
    existing = [n for n in names if (out / n).exists()]
    if existing and not force:
        raise OutputExistsError(f"{', '.join(str(out / n) for n in existing)} already exist(s); "
                                "give --force to overwrite")
    return out


def _new_temporary(path: Path) -> str:
    """A new, empty file beside `path` with the usual mode (0o666 less the process umask, as
    the OS applies it: no need to read or change the umask)."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp{path.suffix}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return str(tmp)
        except FileExistsError:
            continue
    raise EmpowermentError(f"could not create a temporary file beside {path}")  # pragma: no cover


def atomic_write(path, write: Callable[[str], None]) -> Path:
    """Call `write(tmp_path)` and move the temporary file onto `path`; on error remove it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_temporary(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def write_text(path, text: str) -> Path:
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return atomic_write(path, w)


def write_json(path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, default=_jsonable) + "\n")


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def write_npz(path, **arrays) -> Path:
    def w(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return atomic_write(path, w)


def write_netcdf(path, dataset) -> Path:
    """Write an xarray Dataset as netCDF (scipy engine, netCDF3 64-bit)."""
    require("scipy")
    return atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="scipy"))


def save_figure(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically; the format is taken from the target's suffix."""
    fmt = Path(path).suffix.lstrip(".")
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, **kw))


def save_partial(path, key: str, values: np.ndarray, done: np.ndarray) -> Path:
    """Keep a computation's finished chunks: `values` with a boolean `done` mask, tagged by
    `key` (a string naming every setting) so a resume never mixes different runs."""
    return write_npz(path, key=np.array(key), values=values, done=done)


def load_partial(path, key: str, shape) -> tuple[np.ndarray, np.ndarray] | None:
    """The `(values, done)` of a partial file written with the same `key` and shape, else None."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        with np.load(path) as z:
            if str(z["key"]) != key or z["values"].shape != tuple(shape):
                return None
            return z["values"].copy(), z["done"].copy()
    except Exception:  # unreadable partial file: start afresh
        return None
