r"""Step Jacobians along the action-free ("nominal") trajectory.

For a step $x_{k+1} = \mathrm{step}(x_k, a_k, w_k)$ the linear response needs, at
$\bar x_k$ with $a = w = 0$,

$$A_k = \partial_x \mathrm{step}, \qquad \tilde B_k = \partial_a \mathrm{step}/\sqrt{\Delta t},
\qquad \tilde W_k = \partial_w \mathrm{step}/\sqrt{\Delta t}.$$

The $1/\sqrt{\Delta t}$ makes the inputs power-normalized: with $\tilde a_k = a_k\sqrt{\Delta t}$,
$\sum_k|\tilde a_k|^2 = \int|a|^2dt$ (the energy budget $P$), and with
$\tilde w_k \sim \mathcal N(0, Q)$ the noise increment has covariance $Q\,\Delta t$ per step.
So $\sum_k \Phi \tilde B_k \tilde B_k^\top \Phi^\top$ is a Riemann sum of the continuous
controllability Gramian and converges as $\Delta t \to 0$.

JAX systems are differentiated exactly (forward-mode autodiff of the same step that advances the
trajectory); black-box systems by their own `jacobians` (e.g. MuJoCo's) or by central finite
differences (see `BlackBoxSystem`).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Literal
from jax.typing import ArrayLike

from ._checks import EmpowermentError, NonFiniteDynamicsError, step_count
from .systems import BlackBoxSystem, DiscreteBase, DiscreteSystem


class Linearization(NamedTuple):
    """The nominal trajectory and its power-normalized step Jacobians.

    - `states`: (T+1, d_x), $\\bar x_0 \\dots \\bar x_T$.
    - `A`: (T, d_x, d_x), $A_k = \\partial \\bar x_{k+1}/\\partial \\bar x_k$.
    - `B`: (T, d_x, d_a), $\\tilde B_k$ (action, divided by $\\sqrt{\\Delta t}$).
    - `W`: (T, d_x, d_w), $\\tilde W_k$ (process noise, divided by $\\sqrt{\\Delta t}$).

    For a `BlackBoxSystem` with a tangent space (MuJoCo: 2nv + na), `A`, `B` and `W` have the
    tangent size d_t in place of d_x; `states` keep the simulator's coordinates.
    """

    states: jax.Array
    A: jax.Array
    B: jax.Array
    W: jax.Array


def step_jacobians(system: DiscreteSystem, x: ArrayLike,
                   with_noise: bool = True) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array | None]:
    """One step from `x` with zero inputs and its Jacobians: (x_next, A, B̃, W̃).

    **Arguments:**

    - `system`: the `DiscreteSystem` whose `step` is differentiated (forward-mode autodiff).
    - `x`: the state (d_x,) the step starts from; action and noise are held at zero.
    - `with_noise`: also compute the noise Jacobian W̃ (default `True`). With
      `with_noise=False`, W̃ is returned as None (and not computed).

    **Returns:** `x_next` (d_x,), `A` (d_x, d_x), B̃ = ∂step/∂a / √Δt (d_x, d_a) and
    W̃ = ∂step/∂w / √Δt (d_x, d_w). For a system whose noise enters like the action
    (`noise_like_action`), W̃ is B̃ itself.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        x1, A, B, W = emp.step_jacobians(pend, jnp.array([0.0, 0.0]))
        A.shape, B.shape             # (2, 2), (2, 1); B = ∂x_1/∂a_0 / √Δt
    """
    d, da, dw = system.state_dim, system.action_dim, system.noise_dim
    params = system.params
    zw = jnp.zeros(dw, dtype=jnp.result_type(x))

    shared = with_noise and getattr(system, "noise_like_action", False)
    if with_noise and not shared:
        def fz(z):
            return system.step(z[:d], z[d:d + da], z[d + da:], params)
        z = jnp.concatenate([x, jnp.zeros(da + dw, dtype=jnp.result_type(x))])
    else:
        def fz(z):
            return system.step(z[:d], z[d:], zw, params)
        z = jnp.concatenate([x, jnp.zeros(da, dtype=jnp.result_type(x))])
    basis = jnp.eye(z.shape[0], dtype=z.dtype)
    x_next, J = jax.vmap(lambda v: jax.jvp(fz, (z,), (v,)), out_axes=(None, 1))(basis)
    scale = 1.0 / np.sqrt(system.dt)
    A = J[:, :d]
    B = J[:, d:d + da] * scale
    if shared:  # h = g: the noise Jacobian is the action's
        return x_next, A, B, B
    W = J[:, d + da:] * scale if with_noise else None
    return x_next, A, B, W


# ---------------------------------------------------------------- the step, one scalar per entry

#: Largest array (in elements) inside a step that `scalar_step_jacobians` takes apart; a step
#: with a larger one (or a loop, a conditional on arrays, a primitive it does not know) keeps
#: the array path of `step_jacobians`.
SCALAR_MAX_SIZE = 64
#: ... and a step of at most this many scalar operations (structural ones not counted): the
#: pendulum's RK4 step has 70, the cart-pole's 216, the double pendulum's 356. Taken apart, a
#: larger step compiled 2-4× slower than the array path (cart-pole, double pendulum, with
#: process noise), which the measure's gradients inside the planner would pay again.
SCALAR_MAX_OPERATIONS = 100

_ELEMENTWISE = frozenset({
    "abs", "acos", "acosh", "add", "and", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil",
    "convert_element_type", "copy", "cos", "cosh", "div", "eq", "erf", "erfc", "exp", "exp2", "expm1",
    "floor", "ge", "gt", "integer_pow", "is_finite", "le", "log", "log1p", "logistic", "lt", "max", "min",
    "mul", "ne", "neg", "nextafter", "not", "or", "pow", "rem", "round", "rsqrt", "select_n", "sign", "sin",
    "sinh", "sqrt", "square", "sub", "tan", "tanh"})
_STRUCTURAL = frozenset({"slice", "squeeze", "reshape", "broadcast_in_dim", "concatenate", "stack", "transpose",
                         "reduce_sum", "dot_general"})
_CALLS = frozenset({"pjit", "jit", "closed_call"})


def _obj(value) -> np.ndarray:
    """`value` as a NumPy object array of JAX scalars (a 0-d one for a scalar)."""
    if isinstance(value, np.ndarray) and value.dtype == object:
        return value
    shape = np.shape(value)
    out = np.empty(shape, dtype=object)
    for idx in np.ndindex(shape):
        out[idx] = value[idx] if shape else value
    return out


def _objects(values) -> np.ndarray:
    """A 1-D object array holding `values` (JAX scalars) as they are."""
    out = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        out[i] = v
    return out


def _implode(value: np.ndarray) -> jax.Array:
    """An object array of scalars as one JAX array (for a primitive taken whole)."""
    if value.ndim == 0:
        return jnp.asarray(value[()])
    return jnp.stack([jnp.asarray(e) for e in value.ravel()]).reshape(value.shape)


def _scalar_operations(jaxpr) -> int:
    """The scalar operations `_scalar_eval` emits for `jaxpr` (structural primitives free)."""
    n = 0
    for eqn in jaxpr.eqns:
        closed = _called(eqn) if eqn.primitive.name in _CALLS else None
        if closed is not None:
            n += _scalar_operations(closed.jaxpr)
        elif eqn.primitive.name not in _STRUCTURAL or eqn.primitive.name in ("reduce_sum", "dot_general"):
            n += sum(math.prod(getattr(v.aval, "shape", ())) for v in eqn.outvars)
    return n


def _scalarizable(jaxpr) -> bool:
    """Whether `_scalar_eval` takes every array of `jaxpr` apart (small, known primitives)."""
    for eqn in jaxpr.eqns:
        avals = [v.aval for v in (*eqn.invars, *eqn.outvars)]
        if any(np.prod(getattr(a, "shape", ()), dtype=int) > SCALAR_MAX_SIZE for a in avals):
            return False
        name = eqn.primitive.name
        if name in _CALLS:
            closed = _called(eqn)
            if closed is None or not _scalarizable(closed.jaxpr):
                return False
        elif name not in _ELEMENTWISE and name not in _STRUCTURAL and any(getattr(a, "shape", ()) for a in avals):
            return False  # e.g. a loop or conditional on arrays
        elif name == "reduce_sum" and 0 in eqn.invars[0].aval.shape:
            return False
        elif name == "dot_general" and any(eqn.params["dimension_numbers"][1]):
            return False  # batch dimensions
    return True


def _called(eqn):
    """The closed jaxpr a call primitive (nested `jit`, `closed_call`) runs, or None."""
    closed = eqn.params.get("jaxpr", eqn.params.get("call_jaxpr"))
    return closed if hasattr(closed, "consts") else None


def _bind(eqn, args):
    with eqn.ctx.manager:
        out = eqn.primitive.bind(*args, **eqn.primitive.get_bind_params(eqn.params))
    return tuple(out) if eqn.primitive.multiple_results else out


def _structural(name: str, p: dict, ins: list) -> np.ndarray:
    """The structural primitive `name` on object arrays (NumPy's own indexing and reshaping)."""
    a = ins[0]
    if name == "slice":
        strides = p["strides"] or (1,) * a.ndim
        return a[tuple(slice(s, e, st) for s, e, st in zip(p["start_indices"], p["limit_indices"], strides))]
    if name == "squeeze":
        return np.squeeze(a, axis=tuple(p["dimensions"]))
    if name == "reshape":
        return a.reshape(p["new_sizes"])
    if name == "broadcast_in_dim":
        shape = [1] * len(p["shape"])
        for i, d in enumerate(p["broadcast_dimensions"]):
            shape[d] = a.shape[i]
        return np.broadcast_to(a.reshape(shape), p["shape"])
    if name == "concatenate":
        return np.concatenate(ins, axis=p["dimension"])
    if name == "stack":
        return np.stack(ins, axis=p["axis"])
    if name == "transpose":
        return np.transpose(a, p["permutation"])
    if name == "reduce_sum":
        return _obj(np.add.reduce(a, axis=tuple(p["axes"])))
    (lc, rc), _ = p["dimension_numbers"]  # dot_general without batch dimensions
    return _obj(np.tensordot(a, ins[1], axes=(tuple(lc), tuple(rc))))


def _scalar_eqn(eqn, ins: list) -> list:
    """One equation on object arrays of scalars; its outputs as object arrays."""
    name, n_out = eqn.primitive.name, len(eqn.outvars)
    if name in _CALLS:
        closed = _called(eqn)
        return _scalar_eval(closed.jaxpr, closed.consts, ins)
    if name in _STRUCTURAL and not (name == "dot_general" and any(eqn.params["dimension_numbers"][1])):
        return [_structural(name, eqn.params, ins)]
    if name in _ELEMENTWISE or all(v.ndim == 0 for v in ins) and all(not v.aval.shape for v in eqn.outvars):
        out = np.frompyfunc(lambda *xs: _bind(eqn, xs), len(ins), n_out)(*ins)
        return [_obj(o) for o in out] if n_out > 1 else [_obj(out)]
    out = _bind(eqn, [_implode(v) for v in ins])  # taken whole: correct, not vectorized per entry
    return [_obj(o) for o in (out if n_out > 1 else [out])]


def _scalar_eval(jaxpr, consts, args: list) -> list:
    """Evaluate `jaxpr` with every array held as an object array of scalars (`_obj`)."""
    env = {}

    def read(v):
        return _obj(v.val) if isinstance(v, Literal) else env[v]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = _obj(c)
    for v, a in zip(jaxpr.invars, args):
        env[v] = _obj(a)
    for eqn in jaxpr.eqns:
        for v, o in zip(eqn.outvars, _scalar_eqn(eqn, [read(v) for v in eqn.invars])):
            env[v] = o
    return [read(v) for v in jaxpr.outvars]


def scalar_step(system: DiscreteSystem, dtype) -> Callable | None:
    """`system.step` as a function of scalars, or None when its step is not taken apart.

    Under `jax.vmap` every scalar is one contiguous batch array, so XLA's CPU backend fuses and
    vectorizes the step over the states (the array form interleaves a state's entries, in
    (N, d_x) arrays). The step's jaxpr is evaluated with every array held as a NumPy object
    array of scalars: structural primitives (slice, squeeze, stack, concatenate, reshape,
    broadcast, transpose, sums, small products) become NumPy indexing, elementwise ones are
    applied entry by entry, and any primitive on scalars alone (e.g. `_fastmath.sincos`) is
    bound as it is. The same operations run in the same order as in `system.step`.

    **Arguments:**

    - `system`: the `DiscreteSystem`; its `params` (traced ones too) are read at the call.
    - `dtype`: the floating dtype of the state.

    **Returns:** `step(x_1..x_d, a_1..a_da, w_1..w_dw) -> (x'_1..x'_d)`, a function of
    d_x + d_a + d_w scalars returning d_x scalars; or None when the step holds an array of
    more than `SCALAR_MAX_SIZE` entries, more than `SCALAR_MAX_OPERATIONS` scalar operations
    or a primitive on arrays that is not listed (a loop, a conditional on arrays, a gather):
    `step_jacobians` then serves.
    """
    d, da, dw = system.state_dim, system.action_dim, system.noise_dim
    leaves, tree = jax.tree.flatten(system.params)
    if not d or d * d > SCALAR_MAX_SIZE:
        return None
    closed = jax.make_jaxpr(lambda x, a, w, *lv: system.step(x, a, w, jax.tree.unflatten(tree, lv)))(
        jax.ShapeDtypeStruct((d,), dtype), jax.ShapeDtypeStruct((da,), dtype), jax.ShapeDtypeStruct((dw,), dtype),
        *leaves)
    if (len(closed.jaxpr.outvars) != 1 or not _scalarizable(closed.jaxpr)
            or _scalar_operations(closed.jaxpr) > SCALAR_MAX_OPERATIONS):
        return None

    def step(*z):
        x, a, w = _objects(z[:d]), _objects(z[d:d + da]), _objects(z[d + da:])
        (out,) = _scalar_eval(closed.jaxpr, closed.consts, [x, a, w, *leaves])
        return tuple(out.ravel())

    return step


def scalar_step_jacobians(step: Callable, x: tuple, d_a: int, d_w: int, dt: float,
                          with_noise: bool = True) -> tuple[tuple, np.ndarray, np.ndarray, np.ndarray | None]:
    """One step of a `scalar_step` from zero inputs, with its Jacobians entry by entry.

    Forward mode: `jax.linearize` evaluates the step once (sin and cos once per stage) and
    keeps its residuals; each Jacobian column is then one tangent of that linear map, so every
    entry of A, B̃, W̃ is its own scalar (under `vmap`, a contiguous batch array).

    **Arguments:**

    - `step`: a function from `scalar_step`.
    - `x`: the state's d_x scalars.
    - `d_a`, `d_w`: the action and noise sizes (d_a + d_w zeros follow the state).
    - `dt`: the step Δt [s]; B̃ and W̃ are divided by √Δt.
    - `with_noise`: also the noise Jacobian W̃ (default `True`).

    **Returns:** `(x_next, A, B̃, W̃)`: the next state's d_x scalars and NumPy object arrays
    of scalars, A (d_x, d_x), B̃ = ∂step/∂a / √Δt (d_x, d_a), W̃ = ∂step/∂w / √Δt
    (d_x, d_w), or None without `with_noise`.
    """
    d = len(x)
    zero = jnp.zeros((), jnp.result_type(*x))
    x_next, tangent = jax.linearize(step, *x, *(zero,) * (d_a + d_w))
    n = d + d_a + (d_w if with_noise else 0)
    J = np.empty((d, n), dtype=object)
    one = zero + 1.0
    for j in range(n):
        for i, t in enumerate(tangent(*(one if i == j else zero for i in range(d + d_a + d_w)))):
            J[i, j] = t
    scale = 1.0 / np.sqrt(dt)
    return x_next, J[:, :d], J[:, d:d + d_a] * scale, (J[:, d + d_a:] * scale if with_noise else None)


def nominal_trajectory(system: DiscreteSystem, x0: ArrayLike, n_steps: int) -> jax.Array:
    """The action-free, noise-free trajectory $\\bar x_0..\\bar x_T$, shape (T+1, d_x).

    **Arguments:**

    - `system`: the `DiscreteSystem` to step (with a = 0 and w = 0).
    - `x0`: the initial state $\\bar x_0$, shape (d_x,).
    - `n_steps`: the number of steps T ≥ 0 (T = 0 returns `x0` alone, shape (1, d_x)).

    **Returns:** the states $\\bar x_0..\\bar x_T$, shape (T+1, d_x), in the system's units.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        xs = emp.nominal_trajectory(pend, jnp.array([0.1, 0.0]), 10)    # 1 s of falling
        xs.shape                     # (11, 2)
    """
    n_steps = step_count("n_steps", n_steps, 0)
    zero_a = jnp.zeros(system.action_dim)
    zero_w = jnp.zeros(system.noise_dim)

    def body(x, _):
        xn = system.step(x, zero_a, zero_w, system.params)
        return xn, xn

    _, xs = jax.lax.scan(body, x0, None, length=n_steps)
    return jnp.concatenate([x0[None], xs], axis=0)


def linearize(system: DiscreteBase, x0: ArrayLike, n_steps: int) -> Linearization:
    """Nominal trajectory and step Jacobians for `n_steps` steps from `x0`.

    **Arguments:**

    - `system`: a `DiscreteSystem` (autodiff; works under jit/vmap/grad) or a `BlackBoxSystem`
      (eager, NumPy: its own `jacobians`, or else central finite differences).
    - `x0`: the initial state $\\bar x_0$, shape (d_x,).
    - `n_steps`: the number of steps T ≥ 1.

    **Returns:** a `Linearization`. A black box's `states` are in its own coordinates
    (state_dim) and its A, B, W in its tangent space (tangent_dim); its W is its B (the noise
    enters like the action).

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        lin = emp.linearize(pend, jnp.array([jnp.pi, 0.0]), 5)
        lin.states.shape, lin.A.shape, lin.B.shape     # (6, 2), (5, 2, 2), (5, 2, 1)
    """
    n_steps = step_count("n_steps", n_steps, 1)
    if isinstance(system, BlackBoxSystem):
        return _linearize_fd(system, np.asarray(x0, dtype=float), n_steps)

    def body(x, _):
        xn, A, B, W = step_jacobians(system, x)
        return xn, (xn, A, B, W)

    _, (xs, A, B, W) = jax.lax.scan(body, x0, None, length=n_steps)
    return Linearization(jnp.concatenate([x0[None], xs], axis=0), A, B, W)


def finite_difference_jacobian(fun: Callable[[np.ndarray], ArrayLike], z: ArrayLike, rel_step: float) -> np.ndarray:
    """Central-difference Jacobian of `fun` at `z`, step $h_j = $ rel_step·max(1, |z_j|).

    **Arguments:**

    - `fun`: a NumPy function of the 1-D vector `z` returning a 1-D vector.
    - `z`: the point (1-D) at which to differentiate.
    - `rel_step`: the relative step; coordinate j is perturbed by ±`rel_step`·max(1, |z_j|).

    **Returns:** the (len(fun(z)), len(z)) Jacobian, a NumPy array.

    **Example:**

        emp.finite_difference_jacobian(lambda z: np.array([z[0] * z[1], np.sin(z[0])]),
                                       np.array([1.0, 2.0]), rel_step=1e-6)   # ≈ [[2, 1], [cos 1, 0]]
    """
    z = np.asarray(z, dtype=float)
    h = rel_step * np.maximum(1.0, np.abs(z))
    cols = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = h[j]
        cols.append((np.asarray(fun(z + e), dtype=float) - np.asarray(fun(z - e), dtype=float)) / (2 * h[j]))
    return np.stack(cols, axis=1)


def _linearize_fd(system: BlackBoxSystem, x0: np.ndarray, n_steps: int) -> Linearization:
    """The black box's nominal trajectory (states in its own coordinates, (T+1, d_x)) and its
    Jacobians in its tangent space ((T, d_t, d_t) and (T, d_t, d_a)): from `system.jacobians`
    when given, else central differences of `system.step` with `system.fd_step`."""
    d, dt_, da = system.state_dim, system.tangent_dim, system.action_dim
    zero_a = np.zeros(da)
    scale = 1.0 / np.sqrt(system.dt)
    xs, As, Bs = [x0], [], []
    x = x0
    for k in range(n_steps):
        if system.jacobians is not None:
            x_next, A, B = system.jacobians(x, zero_a)
            x_next = np.asarray(x_next, dtype=float)
            A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
            if A.shape != (dt_, dt_) or B.shape != (dt_, da):
                raise EmpowermentError(
                    f"black-box jacobians must return A of shape ({dt_}, {dt_}) and B of shape ({dt_}, {da}) "
                    f"(tangent_dim {dt_}, action_dim {da}); returned {A.shape} and {B.shape} at step {k}")
        else:
            J = finite_difference_jacobian(lambda z: system.step(z[:d], z[d:]), np.concatenate([x, zero_a]),
                                           system.fd_step)
            x_next = np.asarray(system.step(x, zero_a), dtype=float)
            A, B = J[:, :d], J[:, d:]
        if x_next.shape != (d,):
            raise NonFiniteDynamicsError(
                f"black-box step must return shape ({d},), returned {x_next.shape} at step {k}"
            )
        if not (np.all(np.isfinite(x_next)) and np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise NonFiniteDynamicsError(
                f"black-box dynamics returned a non-finite value at step {k} "
                f"(t = {k * system.dt:.6g} s) from state {x.tolist()}"
            )
        As.append(A)
        Bs.append(B * scale)
        xs.append(x_next)
        x = x_next
    B = jnp.asarray(np.stack(Bs))
    return Linearization(jnp.asarray(np.stack(xs)), jnp.asarray(np.stack(As)), B, B)


def first_nonfinite_step(system: DiscreteSystem, x0, n_steps: int):
    """The first step k whose result $\\bar x_{k+1}$ or Jacobians are not finite, else None.

    Used to turn a NaN into an error message that says where the dynamics broke."""
    lin = jax.jit(lambda x: linearize(system, x, n_steps))(jnp.asarray(x0))
    ok = (
        np.all(np.isfinite(np.asarray(lin.states[1:])), axis=1)
        & np.all(np.isfinite(np.asarray(lin.A)), axis=(1, 2))
        & np.all(np.isfinite(np.asarray(lin.B)), axis=(1, 2))
        & np.all(np.isfinite(np.asarray(lin.W)), axis=(1, 2))
    )
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else None
