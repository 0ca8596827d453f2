r"""MuJoCo models through MJX (MuJoCo in JAX): an MJCF model becomes a pure-JAX `DiscreteSystem`.

    from empowerment.adapters import mjx as emx
    pend = emx.mjx_system("pendulum", frame_skip=10)     # a shipped model, dt = 10 x 0.01 s
    emp.empowerment(pend, jnp.array([0.0, 0.0]), T_e=5, power=40.0, process_noise=1.0)

Unlike `adapters.mujoco.mujoco_system` (the C MuJoCo black box: finite differences, host
loops), the step here is traced by JAX, so everything the library does for its built-in
systems applies: exact Jacobians by autodiff through the library's normal path, `jax.vmap`ped
landscapes (`emp.landscape`), compiled episodes.

**State.** $x = (q, v)$, `qpos` then `qvel`, of size $n_q + n_v = 2n_v$: only models whose
joints are all hinges or slides (where $q$ and the tangent space coincide) and that have no
actuator activations ($n_a = 0$). Ball and free joints (quaternions) and activations are
refused; use the C MuJoCo black box `adapters.mujoco.mujoco_system` for them.

**One step** is `frame_skip` calls of `mjx.step` (a `jax.lax.fori_loop`) with
`ctrl = a + w` held, from fresh MJX data (`mjx.make_data`: time, warm start and applied forces
zero) with `qpos, qvel = x`; `dt = frame_skip * timestep`. The process noise $w$ enters exactly
like the action (`noise_like_action=True`), as in the black box. MJX, like MuJoCo, clamps
`ctrl` to each actuator's `ctrlrange` when `ctrllimited`; the default `action_bound` is the
largest $b$ with $[-b, b]$ inside every range (None if some actuator is unlimited).

**Precision.** MJX follows JAX's default float type: with `jax_enable_x64` the model, data and
step are float64 on CPU, and one step equals C MuJoCo's `mj_step` to rounding ($\sim 10^{-16}$
for the shipped pendulum). Without x64 everything is float32.

MJX is the optional extra `mjx` (`pip install 'empowerment[mjx]'`, the package
`mujoco-mjx`), imported only when a function here is called.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from typing import Any

import numpy as np
from jax.typing import ArrayLike

from .._checks import EmpowermentError
from ..systems import DiscreteSystem, Task
from . import require
from ._mujoco_models import (
    ALIASES,
    SHIPPED,
    coordinate_names,
    ctrlrange_bound,
    load_model,
)
from ._mujoco_models import mujoco_module as _mujoco

#: The largest `frame_skip` (a loop bound; as the black box's).
MAX_FRAME_SKIP = 2**31 - 1


def _mjx():
    # MJX prints "Failed to import warp" on stdout when the optional GPU backend is absent; that
    # would break a command's --json output and says nothing about the CPU path used here.
    with contextlib.redirect_stdout(io.StringIO()):
        return require("mujoco.mjx", "mjx")


def _check_supported(model) -> None:
    """Refuse what the (q, v) state cannot hold: ball/free joints, actuator activations."""
    mujoco = _mujoco()
    J = mujoco.mjtJoint
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in (int(J.mjJNT_HINGE), int(J.mjJNT_SLIDE)):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            kind = "free" if int(model.jnt_type[j]) == int(J.mjJNT_FREE) else "ball"
            raise EmpowermentError(
                f"mjx_system supports hinge and slide joints only; joint {name!r} is a {kind} joint: use the C "
                f"MuJoCo black box adapters.mujoco.mujoco_system for this model")
    if model.na:
        raise EmpowermentError(
            f"mjx_system supports models without actuator activations; this model has na = {model.na}: use the C "
            f"MuJoCo black box adapters.mujoco.mujoco_system for it")
    if model.nu == 0:
        raise EmpowermentError("the MuJoCo model has no actuators (nu = 0): there is no action to measure")


def make_step(model: Any, frame_skip: int = 1) -> Callable[[Any, Any, Any, Any], Any]:
    """The pure-JAX step of `frame_skip` `mjx.step` calls with the control held.

    **Arguments:**

    - `model`: the `mujoco.MjModel` (hinge and slide joints only, na = 0).
    - `frame_skip`: `mjx.step` calls per step (default 1).

    **Returns:** `step(x, a, w, params) -> x'` for `DiscreteSystem`: x = (qpos, qvel) (2nv,),
    a and w (nu,) entering as `ctrl = a + w`; `params` is unused (the MJX model is closed
    over)."""
    import jax
    import jax.numpy as jnp

    mjx = _mjx()
    try:
        mx = mjx.put_model(model)
    except NotImplementedError as exc:
        raise EmpowermentError(f"MJX does not support this model ({exc}): use the C MuJoCo black box "
                               f"adapters.mujoco.mujoco_system for it") from None
    d0 = mjx.make_data(mx)
    nq, n = model.nq, int(frame_skip)

    def step(x, a, w, params):
        x = jnp.asarray(x, dtype=d0.qpos.dtype)
        ctrl = jnp.asarray(a, dtype=d0.ctrl.dtype) + w
        d = d0.replace(qpos=x[:nq], qvel=x[nq:], ctrl=ctrl)
        with jax.numpy_rank_promotion("allow"):  # MJX broadcasts implicitly
            d = jax.lax.fori_loop(0, n, lambda _, d: mjx.step(mx, d), d)
        return jnp.concatenate([d.qpos, d.qvel])

    return step


def _shipped_key(spec: Any) -> str | None:
    if isinstance(spec, str):
        key = ALIASES.get(spec, spec)
        return key if key in SHIPPED else None
    return None


def mjx_system(model_or_path: Any, *, frame_skip: int = 1, observation: tuple[int, ...] | ArrayLike | None = None,
               name: str | None = None, task: Task | None = None) -> DiscreteSystem:
    """A MuJoCo model (an `MjModel`, a model file, or a shipped model's name) as a pure-JAX
    `DiscreteSystem` stepped by MJX.

    **Arguments:**

    - `model_or_path`: a `mujoco.MjModel`, a path to an MJCF file, or a shipped model's name
      ("pendulum", "acrobot", "cart-pole"; see `adapters.mujoco.SHIPPED`).
    - `frame_skip`: `mjx.step` calls per step; `dt = frame_skip * model.opt.timestep` [s].
    - `observation`: None (the whole state), state indices, or a matrix (d_y × 2nv).
    - `name`: the system's name (default "mjx:<model name or file stem>", or "mjx").
    - `task`: the system's `Task`; default the matched built-in's for a shipped model (as
      `adapters.mujoco.load`), else None.

    The state is (qpos, qvel) of size 2nv; hinge and slide joints only, no activations (the
    others are refused: use `adapters.mujoco.mujoco_system`). Process noise enters like the
    action (`ctrl = a + w`).

    **Returns:** the `DiscreteSystem` (integrator label "mjx-<integrator>[x<frame_skip>]")."""
    from .mujoco import builtin_task

    mujoco = _mujoco()
    _mjx()
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or frame_skip < 1 \
            or frame_skip > MAX_FRAME_SKIP:
        raise EmpowermentError(f"frame_skip must be an integer in [1, {MAX_FRAME_SKIP}], got {frame_skip!r}")
    model, path = load_model(model_or_path)
    _check_supported(model)
    key = _shipped_key(model_or_path)
    if name is None:
        name = f"mjx:{key}" if key else (f"mjx:{path.stem}" if path is not None else "mjx")
    if task is None and not isinstance(model_or_path, mujoco.MjModel):
        task = builtin_task(model_or_path)
    names, units, _ = coordinate_names(model)  # hinge and slide joints only: tangent = state
    integ = {int(v): k for k, v in mujoco.mjtIntegrator.__members__.items()}.get(int(model.opt.integrator), "?")
    integ = integ.replace("mjINT_", "").lower()
    desc = (f"MuJoCo model {str(path) if path is not None else '(MjModel)'} through MJX: nq={model.nq}, "
            f"nu={model.nu}; {frame_skip} x mjx.step of {model.opt.timestep:g} s ({integ}) per step")
    return DiscreteSystem(
        make_step(model, int(frame_skip)), None, model.nq + model.nv, model.nu,
        frame_skip * float(model.opt.timestep), integrator=f"mjx-{integ}" + (f"x{frame_skip}" if frame_skip > 1 else ""),
        noise_like_action=True, observation=observation, action_bound=ctrlrange_bound(model), name=name,
        state_names=names, state_units=units, action_units="ctrl", description=desc, task=task)
