"""Atomic files: a result is written whole or not at all.

Every file is written to a temporary name in its target folder (prefix `TMP_PREFIX`, then a
random part, then the target's name) and moved into place with `os.replace` (atomic on one
file system), so a crash leaves the old file or none, never half. The temporary is removed on
any error (KeyboardInterrupt too); temporaries a killed run left behind are removed by the
next run that locks the folder (`remove_stale_temporaries`, called by `output_lock`). An
`OSError` while writing (disk full, read-only file system, no permission) becomes one
`OutputWriteError` naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
from pathlib import Path
from typing import Callable

import numpy as np

from .._checks import EmpowermentError
from ._common import failure_reason

#: Every temporary file starts with this (then a random part, then the target's name).
TMP_PREFIX = ".empowerment-tmp."

_LEGACY_TMP = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp(\.[^.]*)?$")  # before TMP_PREFIX


class OutputWriteError(EmpowermentError):
    """A file could not be written (disk full, read-only file system, no permission, ...).

    The message names the file and the reason; `path` and `errno` hold them. The temporary
    file is removed; files this run already finished stay, with their manifest, so a rerun of
    the same command completes them."""

    def __init__(self, path, reason: str, errno: int | None = None):
        super().__init__(f"cannot write {path}: {reason}")
        self.path, self.reason, self.errno = str(path), reason, errno


def _new_temporary(path: Path) -> str:
    """A new, empty file beside `path` with the usual mode (0o666 less the process umask, as
    the OS applies it: no need to read or change the umask). Its name starts with `TMP_PREFIX`
    and ends with `path`'s name (so writers that look at the suffix see the right one)."""
    for _ in range(100):
        tmp = path.parent / f"{TMP_PREFIX}{secrets.token_hex(6)}.{path.name}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return str(tmp)
        except FileExistsError:
            continue
    raise EmpowermentError(f"could not create a temporary file beside {path}")  # pragma: no cover


def atomic_write(path, write: Callable[[str], None]) -> Path:
    """Call `write(tmp_path)` and move the temporary file onto `path`.

    On any exception (KeyboardInterrupt included) the temporary is removed; an `OSError`
    (disk full, read-only, no permission) is raised as `OutputWriteError` naming `path`."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _new_temporary(path)
        write(tmp)
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        _remove_quietly(tmp)
        raise OutputWriteError(path, failure_reason(exc), exc.errno) from exc
    except BaseException:
        _remove_quietly(tmp)
        raise
    return path


def _remove_quietly(tmp) -> None:
    if tmp is None:
        return
    with contextlib.suppress(OSError):
        os.remove(tmp)


def is_temporary(name: str) -> bool:
    """Whether a file name is one of this library's temporaries (or an older version's)."""
    return name.startswith(TMP_PREFIX) or bool(_LEGACY_TMP.match(name))


def remove_stale_temporaries(folder, older_than: float) -> list[Path]:
    """Remove this library's temporary files in `folder` last modified before `older_than`
    (a `time.time()`): what a killed run left. Call it holding the folder's `output_lock`."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        try:
            if is_temporary(e.name) and e.is_file(follow_symlinks=False) and e.stat().st_mtime < older_than:
                os.remove(e.path)
                removed.append(Path(e.path))
        except OSError:
            continue
    return removed


def write_text(path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically."""
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return atomic_write(path, w)


def write_json(path, obj) -> Path:
    """Write `obj` as indented JSON (NumPy scalars and arrays as numbers and lists, paths and
    anything else as strings) to `path` atomically."""
    return write_text(path, json.dumps(obj, indent=2, default=jsonable) + "\n")


def jsonable(v):
    """JSON's `default`: a NumPy scalar as its number, an array as a list, anything else as its str."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


def write_npz(path, **arrays) -> Path:
    """Write NumPy `arrays` as an (uncompressed) npz archive to `path` atomically."""
    def w(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return atomic_write(path, w)


def save_figure(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically; the format is taken from the target's suffix."""
    fmt = Path(path).suffix.lstrip(".")
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, **kw))
