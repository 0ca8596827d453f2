"""What identifies a MuJoCo model by content: the `model_fingerprint` of MuJoCo black boxes
(`BlackBoxSystem.fingerprint`), which run keys include so that a result computed on one model
is never resumed or completed on another.

Kept apart from `adapters.mujoco` so that module stays small; like it, MuJoCo is imported only
when a fingerprint is taken.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._checks import EmpowermentError


def model_fingerprint(model: Any, path: Path | None) -> Callable[[], dict]:
    """The `model_fingerprint` of a MuJoCo black box: `() -> fingerprint(model, path)`, taken
    when asked (so a model changed in place after loading is seen); picklable.

    **Arguments:**

    - `model`: the `mujoco.MjModel` the black box steps.
    - `path`: the file it was loaded from, or None (a given `MjModel`)."""
    return functools.partial(fingerprint, model, path)


def fingerprint(model: Any, path: Path | None) -> dict:
    """What identifies `model` by content (hex sha256 strings, JSON-able):

    - `mujoco_model`: of the model as compiled, the bytes `mj_saveModel` writes: every included
      file's content, the timestep [s], the integrator and every other option and parameter;
    - `model_file`: of the model's file `path`, when it has one (an existing file).

    The frame skip and the derivatives' settings are not the model's: they are the black box's
    own `dt` and `description`, which a landscape's key holds as settings."""
    import mujoco

    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    fp = {"mujoco_model": hashlib.sha256(buf.tobytes()).hexdigest()}
    if path is not None and Path(path).is_file():
        try:
            with open(path, "rb") as f:
                fp["model_file"] = hashlib.file_digest(f, "sha256").hexdigest()
        except OSError as exc:
            reason = exc.strerror or str(exc) or type(exc).__name__
            raise EmpowermentError(f"cannot read input {path}: {reason}") from None
    return fp
