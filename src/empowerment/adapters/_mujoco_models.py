"""The MuJoCo models `adapters.mujoco` loads: the shipped models, model files, and MuJoCo
itself (imported only when asked, its warnings routed through ours).

Kept apart from `adapters.mujoco` so that module stays small.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from .._checks import EmpowermentError
from ..systems import cart_pole, double_pendulum, pendulum
from . import require

#: Shipped models: name -> (file in empowerment/models, the built-in system it matches, as the
#: function that makes it).
SHIPPED = {"pendulum": ("pendulum.xml", pendulum), "acrobot": ("acrobot.xml", double_pendulum),
           "cart-pole": ("cart-pole.xml", cart_pole)}
ALIASES = {"double-pendulum": "acrobot", "cartpole": "cart-pole"}

def mujoco_module():
    """The `mujoco` package (the extra `mujoco`), its warnings routed through `_warning`."""
    mujoco = require("mujoco", "mujoco")
    if mujoco.get_mju_user_warning() is not _warning:
        mujoco.set_mju_user_warning(_warning)
    return mujoco


def _warning(text: str) -> None:
    """MuJoCo's warnings, instead of its own stderr line: a NaN/Inf/huge state is dropped here
    (the stepper turns its warning counter into an error that says more); any other warning is
    one note "empowerment: MuJoCo warning: ..." on stderr."""
    text = " ".join(str(text).split())
    if "Nan, Inf or huge value" not in text:
        print(f"empowerment: MuJoCo warning: {text}", file=sys.stderr)


def shipped_model_path(name: str) -> Path:
    """The packaged MJCF file of a shipped model.

    **Arguments:**

    - `name`: "pendulum", "acrobot" or "cart-pole" (or an alias: "double-pendulum",
      "cartpole").

    **Returns:** the path of the file in `empowerment/models/`; raises `EmpowermentError` for
    another name."""
    from importlib import resources

    key = ALIASES.get(name, name)
    if key not in SHIPPED:
        raise EmpowermentError(f"unknown shipped MuJoCo model {name!r}; shipped models: {', '.join(SHIPPED)}")
    return Path(str(resources.files("empowerment") / "models" / SHIPPED[key][0]))


def model_path(spec: str | Path) -> Path:
    """The model file of a shipped model's name, or of a path.

    **Arguments:**

    - `spec`: a shipped model's name, or a path to an MJCF (.xml) or compiled (.mjb) model
      file.

    **Returns:** the file's path; raises `EmpowermentError` if there is no such file."""
    text = str(spec)
    if ALIASES.get(text, text) in SHIPPED:
        return shipped_model_path(text)
    path = Path(text).expanduser()
    try:
        found = path.is_file()
    except OSError as exc:  # a path the system cannot look up (a name too long, ...)
        shown = text if len(text) <= 120 else f"{text[:60]}...{text[-60:]} ({len(text)} characters)"
        raise EmpowermentError(f"MuJoCo model file {shown!r}: {exc.strerror or exc}") from None
    if not found:
        raise EmpowermentError(f"MuJoCo model file not found: {text!r} (or give a shipped model: "
                               f"{', '.join(SHIPPED)})")
    return path


def load_model(spec: Any) -> tuple[Any, Path | None]:
    """Load a MuJoCo model.

    **Arguments:**

    - `spec`: an `MjModel` (returned as it is), a path to an .xml or .mjb file, or a shipped
      model's name.

    **Returns:** `(model, path)`: the `mujoco.MjModel` and its file (None for a given
    `MjModel`); raises `EmpowermentError` with MuJoCo's compiler message if it cannot load."""
    mujoco = mujoco_module()
    if isinstance(spec, mujoco.MjModel):
        return spec, None
    path = model_path(spec)
    try:
        if path.suffix == ".mjb":
            return mujoco.MjModel.from_binary_path(str(path)), path
        return mujoco.MjModel.from_xml_path(str(path)), path
    except Exception as exc:  # MuJoCo's compiler error names the element and line
        raise EmpowermentError(f"MuJoCo could not load {str(path)!r}: {exc}") from None
