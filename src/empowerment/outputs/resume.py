"""Resume files: the finished chunks of a long computation, kept so an interrupted run
resumes from them.

A resume file is an npz archive of `key` (a string naming every setting and input, e.g. a
`run_key`), `values` and a boolean `done` mask. One that is not exactly what this run would
have written (other settings, other inputs, corrupted) is ignored with a note.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ._common import note_stderr
from .atomic import write_npz


def save_partial(path, key: str, values: np.ndarray, done: np.ndarray) -> Path:
    """Keep a computation's finished chunks: `values` with a boolean `done` mask, tagged by
    `key` (a string naming every setting and input) so a resume never mixes different runs."""
    return write_npz(path, key=np.array(key), values=values, done=done)


def load_partial(path, key: str, shape, note: Callable[[str], None] | None = None,
                 dtype=np.float64) -> tuple[np.ndarray, np.ndarray] | None:
    """The `(values, done)` of a partial file written with the same `key`, else None.

    Checked before use: `values` of `shape` and `dtype`, `done` a boolean mask of `shape`,
    every done value finite. A file that fails (other settings, truncated, wrong arrays, NaN
    where done, not an npz at all) is ignored with one line through `note` (default: stderr)."""
    path = Path(path)
    if not path.exists():
        return None
    say = note or note_stderr
    shape = tuple(shape)
    try:
        z = np.load(path, allow_pickle=False)
        if not hasattr(z, "files"):  # a bare .npy array
            raise ValueError("not an npz archive")
        with z:
            if not {"key", "values", "done"} <= set(z.files):
                raise ValueError("not a resume file (arrays key, values, done missing)")
            stored = z["key"]
            if stored.shape != () or stored.dtype.kind != "U" or str(stored) != key:
                say(f"not resuming from {path}: it holds another run's chunks (other settings, inputs "
                    "or library version); starting afresh")
                return None
            values, done = z["values"], z["done"]
            if values.shape != shape or values.dtype != np.dtype(dtype):
                raise ValueError(f"values are {values.dtype}{values.shape}, expected {np.dtype(dtype)}{shape}")
            if done.shape != shape or done.dtype != np.bool_:
                raise ValueError(f"done is {done.dtype}{done.shape}, expected bool{shape}")
            if not np.isfinite(values[done]).all():
                raise ValueError("non-finite values in finished chunks")
            return values.copy(), done.copy()
    except Exception as exc:  # truncated, not a zip, pickled objects, wrong arrays: start afresh
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "pickled" in detail:  # np.load's word for "no npz magic number": not an npz at all
            detail = "not an npz archive"
        say(f"ignoring the resume file {path} ({detail}); starting afresh")
        return None
