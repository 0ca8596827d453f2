r"""MuJoCo models as black-box systems: any MJCF model becomes a `BlackBoxSystem`.

    from empowerment.adapters import mujoco as emj
    pend = emj.load("pendulum", frame_skip=10)           # a shipped model, dt = 10 x 0.01 s
    emp.empowerment(pend, np.array([0.0, 0.0]), T_e=5, power=40.0, process_noise=1.0)  # the defaults' P, Q
    sys_ = emj.mujoco_system("path/to/model.xml")         # any MJCF file (or an MjModel)

**State and tangent space.** The state vector is MuJoCo's own, $x = (q, v, \text{act})$ of size
$n_q + n_v + n_a$ (a ball joint's $q$ is a unit quaternion, 4 numbers; a free joint's is
position and quaternion, 7). The linearization lives in MuJoCo's tangent space of size
$2n_v + n_a$: a deviation $\delta x = (\delta q, \delta v, \delta\text{act})$ with $\delta q$ in
velocity coordinates ($q' = q \oplus \delta q$ by `mj_integratePos`), exactly the convention of
MuJoCo's `mjd_transitionFD`. So `A` is $(2n_v+n_a)^2$, `B` is $(2n_v+n_a) \times n_u$ and an
observation matrix is $(d_y \times (2n_v+n_a))$; observation indices count tangent
components ($\delta q_0..\delta q_{n_v-1}$, then $\delta v$, then $\delta\text{act}$). For
hinge and slide joints only (the shipped models) the two coincide.

**One step** of the system is `frame_skip` calls of `mj_step` with `ctrl = a` held, on a private
`MjData`, from the state set by `qpos, qvel, act = x` (time, warm start and applied forces
reset to zero, so `step` is a function of `(x, a)` only); `dt = frame_skip * timestep`.
MuJoCo clamps `ctrl` to each actuator's `ctrlrange` when `ctrllimited`; the default
`action_bound` is the largest $b$ with $[-b, b]$ inside every actuator's range (None if some
actuator is unlimited), so the controller's candidates are never clamped.

**Derivatives** (`derivatives=`):

* `"transitionFD"` — MuJoCo's `mjd_transitionFD(m, d, eps, centered)` per `mj_step`,
  chained over the frame skip: $A = A_k\cdots A_1$, $B = \sum_j A_k\cdots A_{j+1}B_j$.
* `"fd"` — the same centered tangent-space differences (perturb $q$ by `mj_integratePos`,
  difference by `mj_differentiatePos`) taken by this adapter around the whole frame-skipped
  step. Needed for the RK4 integrator, which `mjd_transitionFD` refuses
  ("mjd_transitionFD: RK4 integrator is not supported", MuJoCo 4.0.1).
* `"auto"` (default) — `"fd"` for RK4 models, `"transitionFD"` otherwise.

Both use the absolute step `eps` (default $10^{-6}$): centered differences have truncation
error $\approx eps^2|\partial^3 f|/6 \approx 10^{-13}$ and rounding error
$\approx \epsilon_{mach}|f|/eps \approx 10^{-10}$ relative to the step's scale, so Jacobians are
good to about $10^{-10}$ for a smooth step (contacts and constraints make the step only
piecewise smooth: Jacobians across a contact switch are meaningless at any step size).
`eps` is absolute because MuJoCo's is: with large coordinates (positions of many metres)
prefer a larger one.

**Shipped models** (`load("pendulum" | "acrobot" | "cart-pole")`, files in
`empowerment/models/`): the built-in `pendulum`, `double-pendulum` (the book acrobot) and
`cart-pole` with the same parameters, explicit point-mass/inertia `inertial` elements (the
geoms are drawn only: no mass, no contacts), no damping, a motor with `ctrlrange` ±1, RK4 at
0.01 s. Their XML pose ($q = 0$) is upright, with joint axes chosen so that $q$ *is* the
built-in's angles with the same signs: the coordinate map is the identity, and one MuJoCo step
equals one step of `discretize(builtin, dt=0.01, method="rk4")` to rounding (MuJoCo's RK4 with
no constraints is the classical RK4 on $(q, v)$). RK4 because it agrees with our RK4 this
exactly; 0.01 s because it divides the controller's decision step (0.01 s) and measure step
(0.1 s), and its RK4 error per second ($\approx (\omega h)^4 \sim 10^{-6}$ for these
systems' $\omega \lesssim 5$ rad/s) is far below what the measures resolve.

MuJoCo is the optional extra `mujoco` (`pip install 'empowerment[mujoco]'`), imported only
when a function here is called.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from jax.typing import ArrayLike

from .. import _checks
from .._checks import EmpowermentError, NonFiniteDynamicsError, whole_steps
from ..control import Controller, Episode, HostPlant
from ..systems import BlackBoxSystem, ControlSystem, Task
from ._mujoco_fingerprint import model_fingerprint
from ._mujoco_models import (  # noqa: F401 - public here
    ALIASES,
    SHIPPED,
    coordinate_names,
    ctrlrange_bound,
    load_model,
    model_path,
    shipped_model_path,
)
from ._mujoco_models import mujoco_module as _mujoco

DERIVATIVES = ("auto", "transitionFD", "fd")
#: The largest `frame_skip`: the steps of one `mj_step(m, d, nstep)` call are a C int.
MAX_FRAME_SKIP = 2**31 - 1


# ------------------------------------------------------------------------------ models

def builtin(spec: Any) -> ControlSystem | None:
    """The built-in system a shipped model matches (by name or by its packaged file), else None.

    **Arguments:**

    - `spec`: a shipped model's name, a path, or anything else (an `MjModel`: None).

    **Returns:** a fresh built-in `ControlSystem` (default parameters), or None."""
    if isinstance(spec, (str, Path)):
        text = str(spec)
        key = ALIASES.get(text, text)
        if key in SHIPPED:
            return SHIPPED[key][1]()
        try:
            resolved = Path(text).expanduser().resolve()
        except OSError:  # pragma: no cover
            return None
        for name, (_, make) in SHIPPED.items():
            if shipped_model_path(name).resolve() == resolved:
                return make()
    return None


def builtin_name(spec: Any) -> str | None:
    """The name of the built-in system a shipped model matches, else None.

    **Arguments:**

    - `spec`: as `builtin`.

    **Returns:** "pendulum", "double-pendulum", "cart-pole" or None."""
    system = builtin(spec)
    return None if system is None else system.name


def load(spec: Any, **options: Any) -> BlackBoxSystem:
    """`mujoco_system` of a shipped model's name or a model file path: what
    `empowerment ... mujoco:SPEC` uses.

    A shipped model carries the `Task` of the built-in it matches (their coordinates are the
    same): start, goal, tolerance, controller defaults, drawing.

    **Arguments:**

    - `spec`: "pendulum", "acrobot", "cart-pole", a model file path, or an `MjModel`.
    - `**options`: keywords of `mujoco_system` (`frame_skip`, `observation`, ...); `name` and
      `task` default to the model's.

    **Returns:** the `BlackBoxSystem`."""
    model, path = load_model(spec)
    if "name" not in options:
        options["name"] = _name(spec, path)
    if "task" not in options:
        options["task"] = builtin_task(spec)
    return mujoco_system(model, path=path, **options)


def _name(spec, path) -> str:
    stem = str(spec) if path is None or ALIASES.get(str(spec), str(spec)) in SHIPPED else path.stem
    return f"mujoco:{ALIASES.get(stem, stem)}"


def builtin_task(spec: Any) -> Task | None:
    """The task of the built-in system a shipped model matches, without the LQR catch (which
    runs in compiled episodes only).

    **Arguments:**

    - `spec`: as `builtin`.

    **Returns:** the `Task`, or None for other models."""
    system = builtin(spec)
    return None if system is None else system.task.replace(catch=None)


# ------------------------------------------------------------------------------ naming

def _default_bound(model):
    if model.nu == 0:
        raise EmpowermentError("the MuJoCo model has no actuators (nu = 0): there is no action to measure")
    return ctrlrange_bound(model)


# ------------------------------------------------------------------------------ the system

class _Stepper:
    """A private MjData and the step / Jacobian functions of one frame-skipped step."""

    def __init__(self, model, frame_skip, eps, centered, derivatives):
        mujoco = _mujoco()
        self.mj = mujoco
        self.m = model
        self.d = mujoco.MjData(model)
        self.fs = frame_skip
        self.eps = eps
        self.centered = centered
        self.derivatives = derivatives
        self.nq, self.nv, self.na, self.nu = model.nq, model.nv, model.na, model.nu
        self.nt = 2 * model.nv + model.na
        self.limited = np.asarray(model.actuator_ctrllimited, dtype=bool)
        self.ctrl_lo = np.where(self.limited, model.actuator_ctrlrange[:, 0], -np.inf)
        self.ctrl_hi = np.where(self.limited, model.actuator_ctrlrange[:, 1], np.inf)

    def _set(self, x, a):
        d, nq, nv = self.d, self.nq, self.nv
        d.time = 0.0
        d.qpos[:] = x[:nq]
        d.qvel[:] = x[nq:nq + nv]
        if self.na:
            d.act[:] = x[nq + nv:]
        d.ctrl[:] = a
        d.qacc_warmstart[:] = 0.0
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        for w in self._bad:
            d.warning[w].number = 0

    @property
    def _bad(self):
        W = self.mj.mjtWarning
        return (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC, W.mjWARN_BADCTRL)

    def _raise_if_reset(self, x, a):
        """MuJoCo replaces a NaN/Inf/huge state (or ctrl) by a reset to qpos0 and only warns:
        turn that into an error rather than a finite, wrong state."""
        bad = [str(w).rsplit("_", 1)[-1] for w in self._bad if self.d.warning[w].number > 0]
        if bad:
            raise NonFiniteDynamicsError(
                f"MuJoCo found a NaN, Inf or huge value in {', '.join(bad)} stepping from state {np.asarray(x).tolist()} "
                f"with action {np.asarray(a).tolist()} (it would reset the simulation; the result is refused)")

    def _get(self):
        d = self.d
        return np.concatenate([d.qpos, d.qvel, d.act]) if self.na else np.concatenate([d.qpos, d.qvel])

    def _check(self, x, a):
        x = np.asarray(x, dtype=float).reshape(-1)
        a = np.asarray(a, dtype=float).reshape(-1)
        if x.shape != (self.nq + self.nv + self.na,):
            raise EmpowermentError(f"MuJoCo state must have nq + nv + na = {self.nq + self.nv + self.na} "
                                   f"values (qpos, qvel, act), got {x.shape}")
        if a.shape != (self.nu,):
            raise EmpowermentError(f"MuJoCo action must have nu = {self.nu} values, got {a.shape}")
        return x, a

    def step(self, x, a):
        x, a = self._check(x, a)
        self._set(x, a)
        self.mj.mj_step(self.m, self.d, self.fs)
        self._raise_if_reset(x, a)
        return self._get()

    def jacobians(self, x, a):
        x, a = self._check(x, a)
        if self.derivatives == "transitionFD":
            return self._transition_fd(x, a)
        return self._own_fd(x, a)

    def _transition_fd(self, x, a):
        mj, m, d, nt = self.mj, self.m, self.d, self.nt
        A = np.eye(nt)
        B = np.zeros((nt, self.nu))
        Ak, Bk = np.zeros((nt, nt)), np.zeros((nt, self.nu))
        self._set(x, a)
        for _ in range(self.fs):
            mj.mjd_transitionFD(m, d, self.eps, self.centered, Ak, Bk, None, None)
            A = Ak @ A
            B = Ak @ B + Bk
            mj.mj_step(m, d)
        self._raise_if_reset(x, a)
        return self._get(), A, B

    def _tangent_diff(self, x1, x2):
        """x2 ⊖ x1 in the tangent space (2nv + na)."""
        nq, nv = self.nq, self.nv
        dq = np.empty(nv)
        self.mj.mj_differentiatePos(self.m, dq, 1.0, x1[:nq], x2[:nq])
        return np.concatenate([dq, x2[nq:] - x1[nq:]])

    def _perturbed(self, x, j, h):
        """x ⊕ h e_j for tangent component j."""
        nq, nv = self.nq, self.nv
        y = x.copy()
        if j < nv:
            dq = np.zeros(nv)
            dq[j] = h
            q = y[:nq].copy()
            self.mj.mj_integratePos(self.m, q, dq, 1.0)
            y[:nq] = q
        else:
            y[nq + (j - nv)] += h
        return y

    def _own_fd(self, x, a):
        nt, nu, h = self.nt, self.nu, self.eps
        x_next = self.step(x, a)
        A = np.empty((nt, nt))
        B = np.empty((nt, nu))
        for j in range(nt):
            xp = self.step(self._perturbed(x, j, h), a)
            if self.centered:
                xm = self.step(self._perturbed(x, j, -h), a)
                A[:, j] = self._tangent_diff(xm, xp) / (2 * h)
            else:
                A[:, j] = self._tangent_diff(x_next, xp) / h
        for i in range(nu):
            # one-sided inside the ctrlrange when a centered difference would be clamped
            up, down = a[i] + h <= self.ctrl_hi[i], a[i] - h >= self.ctrl_lo[i]
            e = np.zeros(nu)
            e[i] = h
            if self.centered and up and down:
                B[:, i] = self._tangent_diff(self.step(x, a - e), self.step(x, a + e)) / (2 * h)
            elif up:
                B[:, i] = self._tangent_diff(x_next, self.step(x, a + e)) / h
            else:
                B[:, i] = self._tangent_diff(self.step(x, a - e), x_next) / h
        return x_next, A, B


def resolve_derivatives(model: Any, derivatives: str = "auto") -> str:
    """"fd" or "transitionFD" for `derivatives` on `model`.

    **Arguments:**

    - `model`: the `mujoco.MjModel`.
    - `derivatives`: "auto" (default: "fd" for RK4 models, else "transitionFD"),
      "transitionFD" (refused for RK4) or "fd".

    **Returns:** "fd" or "transitionFD"."""
    mujoco = _mujoco()
    _checks.choice("derivatives", derivatives, DERIVATIVES)
    rk4 = model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    if derivatives == "auto":
        return "fd" if rk4 else "transitionFD"
    if derivatives == "transitionFD" and rk4:
        raise EmpowermentError("mjd_transitionFD does not support MuJoCo's RK4 integrator; use derivatives='fd' "
                               "(or 'auto') for this model")
    return derivatives


def mujoco_system(model_or_path: Any, *, frame_skip: int = 1, observation: tuple[int, ...] | ArrayLike | None = None,
                  action_bound: float | str | None = "ctrlrange", eps: float = 1e-6, centered: bool = True,
                  derivatives: str = "auto", name: str | None = None, task: Task | None = None,
                  path: Path | None = None) -> BlackBoxSystem:
    """A MuJoCo model (an `MjModel`, or a path to an MJCF file) as a `BlackBoxSystem`.

    **Arguments:**

    - `model_or_path`: a `mujoco.MjModel`, a path to a model file, or a shipped model's name.
    - `frame_skip`: `mj_step` calls per step; `dt = frame_skip * model.opt.timestep`.
    - `observation`: None (the whole tangent space), tangent-space indices, or a matrix
      (d_y × (2nv + na)); see the module docstring for the tangent-space order.
    - `action_bound`: |a_i| ≤ this for controllers [ctrl units]; default "ctrlrange": from the
      actuators' `ctrlrange` (the largest symmetric box inside every range; None if some
      actuator is unlimited). MuJoCo itself clamps `ctrl` to `ctrlrange`.
    - `eps`: the absolute finite-difference step of the derivatives (as MuJoCo's
      `mjd_transitionFD`; default 1e-6: Jacobian error ≈ 1e-10, see the module docstring).
    - `centered`: centered (default) or forward differences.
    - `derivatives`: "auto", "transitionFD" or "fd" (see the module docstring).
    - `name`: the system's name (default "mujoco:<file stem>").
    - `task`: the system's `Task` (start, goal, controller defaults), or None.
    - `path`: the model's file, for the description, when `model_or_path` is an `MjModel`.

    The state is (qpos, qvel, act) of size nq + nv + na; the Jacobians are in the tangent
    space of size 2nv + na (`tangent_dim`).

    **Returns:** the `BlackBoxSystem` (`dt` = `frame_skip` × `model.opt.timestep` [s]), with
    MuJoCo's own derivatives as its `jacobians`."""
    mujoco = _mujoco()
    if isinstance(model_or_path, mujoco.MjModel):
        model = model_or_path
    else:
        model, path = load_model(model_or_path)
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or frame_skip < 1:
        raise EmpowermentError(f"frame_skip must be a positive integer, got {frame_skip!r}")
    if frame_skip > MAX_FRAME_SKIP:
        raise EmpowermentError(f"frame_skip must be at most {MAX_FRAME_SKIP} (MuJoCo's mj_step takes a C int of "
                               f"steps), got {frame_skip}")
    eps = _checks.positive_float("eps", eps)
    derivatives = resolve_derivatives(model, derivatives)
    bound = _default_bound(model) if isinstance(action_bound, str) and action_bound == "ctrlrange" else action_bound
    stepper = _Stepper(model, int(frame_skip), eps, bool(centered), derivatives)
    names, units, tangent = coordinate_names(model)
    integ = {int(v): k for k, v in mujoco.mjtIntegrator.__members__.items()}.get(int(model.opt.integrator), "?")
    integ = integ.replace("mjINT_", "").lower()
    label = f"mujoco-{integ}" + (f"x{frame_skip}" if frame_skip > 1 else "")
    if name is None:
        name = f"mujoco:{path.stem}" if path is not None else "mujoco"
    desc = (f"MuJoCo model {str(path) if path is not None else '(MjModel)'}: nq={model.nq}, nv={model.nv}, "
            f"na={model.na}, nu={model.nu}; {frame_skip} x mj_step of {model.opt.timestep:g} s ({integ}) per step; "
            f"derivatives {derivatives} (eps={eps:g}, {'centered' if centered else 'forward'}); "
            f"tangent space: {', '.join(tangent)}")
    system = BlackBoxSystem(
        step=stepper.step, state_dim=model.nq + model.nv + model.na, action_dim=model.nu,
        dt=frame_skip * float(model.opt.timestep), observation=observation, action_bound=bound,
        name=name, state_names=tuple(names), state_units=tuple(units),
        action_units="ctrl", description=desc, jacobians=stepper.jacobians,
        tangent_dim=stepper.nt, integrator=label, task=task,
        model_fingerprint=model_fingerprint(model, path),
    )
    return system


# ------------------------------------------------------------------------------ control

def _frame_skip(name: str, seconds: float, timestep: float) -> int:
    n = whole_steps(seconds, timestep)
    if n is None:
        raise EmpowermentError(f"controller {name} = {seconds} s is not a whole number of MuJoCo timesteps "
                               f"({timestep} s)")
    return int(n)


def host_plant(spec: Any, controller: Controller, *, measure_substeps: int | None = None,
               backend: str = "mujoco") -> HostPlant:
    """A MuJoCo model as the plant of `control.run`, in MuJoCo's physics.

    Three black boxes of the model mirror `control.make_policy`:

    - the **measure**'s, with steps of the measure's `dt` made of `measure_substeps` MuJoCo
      steps (the model's timestep set to dt / measure_substeps). Default: 1 for the shipped
      models, one RK4 step per Δt exactly like the built-in controller's measure model
      (`discretize(system, dt)`), which is 10× cheaper than ten 0.01 s steps; for other models
      the model's own timestep (measure_substeps = dt / timestep), since an arbitrary model
      (contacts, stiff joints) need not be stable at a step of dt;
    - the **lookahead rollout**'s, `lookahead_dt / timestep` MuJoCo steps per step;
    - the **plant**, `decision_dt / timestep` MuJoCo steps per decision. `sim_integrator` and
      `sim_substeps` do not apply (the plant is MuJoCo's own integrator). `sim_noise` > 0
      adds white noise of that intensity to `ctrl` over each decision step, seeded by the
      episode's seed (MuJoCo then clamps it to `ctrlrange`).

    The plant's system is `load(spec)`: a shipped model's task is its built-in's (start hanging
    at rest); another model has none, and its episodes start from `qpos0` at rest.

    **Arguments:**

    - `spec`: a shipped model ("pendulum", "acrobot", "cart-pole"), a model file, or an
      `MjModel`.
    - `controller`: the `Controller` (no catch; its time steps must be whole numbers of the
      model's timestep).
    - `measure_substeps`: MuJoCo steps per measure step, as above (default None).
    - `backend`: where the policy scores its candidates: "mujoco" (default; the black boxes
      above, `host_control.host_policy`) or "mjx" (the same two models through MJX,
      `adapters.mjx.mjx_system`, the policy one compiled program, `control.make_policy` with
      the measure's model as its score); the plant is C MuJoCo either way.

    **Returns:** the `HostPlant`."""
    from ..host_control import host_policy

    if controller.catch is not None:
        raise EmpowermentError("the LQR catch runs in compiled episodes of built-in systems only, not on a "
                               "MuJoCo plant; leave catch unset")
    model, path = load_model(spec)
    matched = builtin_name(spec)
    ts = float(model.opt.timestep)
    name = _name(spec, path) if isinstance(spec, (str, Path)) else "mujoco"
    _checks.choice("backend", backend, ("mujoco", "mjx"))
    measure_model, measure_substeps = _measure_model(model, matched is not None, controller.measure.dt,
                                                     measure_substeps)
    task = builtin_task(spec)
    measure_sys = mujoco_system(measure_model, frame_skip=int(measure_substeps), name=name, path=path, task=task)
    lookahead_dt, decision_dt = controller.rule.lookahead_dt, controller.decision_dt
    rollout = mujoco_system(model, frame_skip=_frame_skip("lookahead_dt", lookahead_dt, ts), name=name, path=path)
    plant = mujoco_system(model, frame_skip=_frame_skip("decision_dt", decision_dt, ts), name=name, path=path,
                          task=task)
    sim_noise = controller.plant.sim_noise
    noise_scale = np.sqrt(sim_noise / decision_dt)
    rng = [np.random.default_rng(0)]

    def reset(x0, seed):
        rng[0] = np.random.default_rng(seed)

    def step(x, a):
        if sim_noise > 0:
            a = a + noise_scale * rng[0].standard_normal(a.shape)
        return plant.step(x, a)

    info = {"model": str(path) if path is not None else None, "matches_builtin": matched, "timestep_s": ts,
            "integrator": plant.integrator, "plant_frame_skip": round(decision_dt / ts),
            "rollout_frame_skip": round(lookahead_dt / ts), "measure_timestep_s": float(measure_model.opt.timestep),
            "measure_frame_skip": int(measure_substeps), "derivatives": resolve_derivatives(model)}
    at_rest = tuple(np.concatenate([model.qpos0, np.zeros(model.nv + model.na)]).tolist())
    info["policy"] = backend
    policy = host_policy(measure_sys, controller, rollout=rollout) if backend == "mujoco" else \
        _mjx_policy(measure_model, int(measure_substeps), model, round(lookahead_dt / ts), controller)
    return HostPlant(system=plant, policy=policy, step=step, decision_dt=decision_dt, reset=reset, info=info,
                     controller=controller, start=None if task is not None else at_rest)


def _measure_model(model, shipped: bool, dt: float, substeps: int | None) -> tuple[Any, int]:
    """`(model, substeps)` of the measure's black box (`host_plant`): a shipped model's (or any
    model's, with `substeps` given) timestep set to dt / substeps; else the model's own."""
    import copy

    if substeps is None and not shipped:
        return model, _frame_skip("dt", dt, float(model.opt.timestep))
    substeps = 1 if substeps is None else substeps
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise EmpowermentError(f"measure_substeps must be a positive integer, got {substeps!r}")
    measure_model = copy.deepcopy(model)
    measure_model.opt.timestep = dt / substeps
    return measure_model, int(substeps)


def _mjx_policy(measure_model, measure_skip: int, model, rollout_skip: int, controller: Controller):
    """The greedy rule compiled on MJX: candidates rolled out by `rollout_skip` MJX steps of
    `model`, scored by the measure on `measure_skip` steps of `measure_model`."""
    import jax

    from ..control import make_policy
    from .mjx import mjx_system

    rollout = mjx_system(model, frame_skip=rollout_skip)
    score = controller.measure.bind(mjx_system(measure_model, frame_skip=measure_skip))
    compiled = jax.jit(make_policy(rollout, controller, score=score))

    def policy(x, key):
        a, s = compiled(x, key)
        return np.asarray(a, dtype=float), float(s)

    return policy


def run_controller(spec: Any, *, changes: dict[str, Any] | None = None, duration: float = 30.0, seed: int = 0,
                   x0: ArrayLike | None = None,
                   measure_substeps: int | None = None) -> tuple[Episode, dict[str, Any]]:
    """The greedy empowerment-maximizing controller on a MuJoCo model, in MuJoCo's physics:
    what `empowerment control mujoco:SPEC` runs, `control.run(host_plant(spec, controller), ...)`.

    The controller is the model's task's default (a shipped model's built-in's; the library's
    defaults for other models) with `changes` (flat `Controller.with_settings` names). `x0`:
    default the task's start (hanging at rest) for the shipped models, else the model's
    `qpos0` at rest.

    **Arguments:**

    - `spec`: a shipped model's name, a model file, or an `MjModel` (as `host_plant`).
    - `changes`: flat `Controller.with_settings` names and values (default None: none).
    - `duration`: the episode's length [s] (default 30).
    - `seed`: the seed of the noise samples and of a noisy plant (default 0).
    - `x0`: the initial state (qpos, qvel, act) (default as above).
    - `measure_substeps`: as `host_plant`.

    **Returns:** `(Episode, summary)` as `control.run`; the summary's `info` names the time
    steps used (see `host_plant`)."""
    from ..control import default_controller, run

    controller = default_controller(load(spec), **(changes or {}))
    return run(host_plant(spec, controller, measure_substeps=measure_substeps), x0=x0, duration=duration, seed=seed)
