"""The MuJoCo models `adapters.mujoco` loads: the shipped models, model files, and MuJoCo
itself (imported only when asked, its warnings routed through ours).

Kept apart from `adapters.mujoco` so that module stays small.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import EmpowermentError, shown_text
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
        raise EmpowermentError(f"MuJoCo model file {shown_text(text)!r}: {exc.strerror or exc}") from None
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


def coordinate_names(model: Any) -> tuple[list[str], list[str], list[str]]:
    """The names of a model's coordinates, from its joint names (or "joint<i>").

    **Arguments:**

    - `model`: the `mujoco.MjModel`.

    **Returns:** `(names, units, tangent)`: the names and units of the state (qpos, qvel, act)
    (a hinge: "rad", "rad/s"; a slide: "m", "m/s"; a ball's or free joint's quaternion has no
    unit), and the names of the tangent space (2nv + na: a rotation's three components)."""
    mujoco = mujoco_module()
    J = mujoco.mjtJoint
    qn, qu, tn, vn, vu = [], [], [], [], []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        t = int(model.jnt_type[j])
        if t == int(J.mjJNT_FREE):
            qn += [f"{name}_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
            qu += ["m"] * 3 + [""] * 4
            tn += [f"{name}_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
            vn += [f"{name}_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
            vu += ["m/s"] * 3 + ["rad/s"] * 3
        elif t == int(J.mjJNT_BALL):
            qn += [f"{name}_{c}" for c in ("qw", "qx", "qy", "qz")]
            qu += [""] * 4
            tn += [f"{name}_{c}" for c in ("rx", "ry", "rz")]
            vn += [f"{name}_{c}" for c in ("wx", "wy", "wz")]
            vu += ["rad/s"] * 3
        else:
            slide = t == int(J.mjJNT_SLIDE)
            qn.append(name)
            qu.append("m" if slide else "rad")
            tn.append(name)
            vn.append(f"{name}_dot")
            vu.append("m/s" if slide else "rad/s")
    an = [f"act{i}" for i in range(model.na)]
    return qn + vn + an, qu + vu + [""] * model.na, tn + vn + an


def ctrlrange_bound(model: Any) -> float | None:
    """The largest symmetric action bound inside every actuator's `ctrlrange`.

    **Arguments:**

    - `model`: the `mujoco.MjModel`.

    **Returns:** $b$ [ctrl units] with $[-b, b]$ inside every range, or None when there are no
    actuators, some actuator is unlimited, or the ranges leave no symmetric box."""
    limited = np.asarray(model.actuator_ctrllimited, dtype=bool)
    if model.nu == 0 or not limited.all():
        return None
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    b = float(np.min(np.minimum(-lo, hi)))
    return b if b > 0 else None
