"""What every part of `outputs` shares: the default `note`, optional imports, OSError reasons,
and what makes a path unusable."""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

from .._checks import EmpowermentError


def note_stderr(message: str) -> None:
    """The default `note`: one line on stderr."""
    print(f"empowerment: {message}", file=sys.stderr, flush=True)


def require(module: str):
    """Import an optional dependency, or fail with a message naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise EmpowermentError(f"{module} is needed for figures, netCDF and zarr output; "
                               "install it with: pip install 'empowerment[plots]'") from None


def failure_reason(exc: OSError) -> str:
    """An OSError's reason in words ("No space left on device"), for messages."""
    return exc.strerror or str(exc) or type(exc).__name__


def path_problem(path) -> tuple[Path, str] | None:
    """What makes `path` unusable: `(P, what P is)`, "a dangling symlink to T" or "a symlink
    loop", P being `path` or the first of its parents that is one; None when none is. Only
    `lstat` and `stat` calls: nothing is created."""
    path = Path(path)
    for p in (path, *path.parents):
        if not os.path.islink(p):  # also False when a parent is the problem: found further up
            continue
        try:
            os.stat(p)
        except OSError as exc:
            return p, ("a symlink loop" if exc.errno == errno.ELOOP else f"a dangling symlink to {os.readlink(p)}")
    return None


def file_problem(path) -> str | None:
    """Why `path`, which must be a file, is unusable, in words ("P is a directory", or as
    `path_problem`); None when nothing is wrong with it."""
    if os.path.isdir(path):
        return f"{path} is a directory"
    problem = path_problem(path)
    return None if problem is None else f"{problem[0]} is {problem[1]}"
