r"""Float64 sine and cosine that XLA's CPU backend can vectorize: `sincos(x)`.

Why: XLA's CPU backend evaluates float64 `sin` and `cos` by calling libm once per element, which
keeps every fused loop that contains them scalar; in the pendulum's linear response these calls
(4 `sin` and 4 `cos` per RK4 step, every one re-evaluated in each fused consumer) dominated the
run time. `sincos` computes both from one range reduction with multiplies, adds and selects
only, which XLA fuses and vectorizes over a batch.

**Method.** For $|x| \le$ `FAST_LIMIT`:

1. Range reduction (Cody & Waite): $k = \operatorname{rint}(x\cdot 2/\pi)$ and
   $r = ((x - kP_1) - kP_2) - kP_3 \approx x - k\pi/2$, $|r| \le \pi/4$ (to rounding). $P_1$
   and $P_2$ are the first and the next 33 bits of $\pi/2$ and $P_3$ the rest rounded to a
   double ($|\pi/2 - P_1 - P_2 - P_3| \approx 10^{-37}$): for $|k| < 2^{20}$ the products
   $kP_1$, $kP_2$ are exact and $x - kP_1$ has no rounding error, so $r$ is within about one
   rounding of $x - k\pi/2$ even next to a multiple of $\pi/2$ (at $k = 0$, $r = x$).
2. Kernels on $|r| \le \pi/4$, $z = r^2$ (Horner's scheme):
   $S(r) = r + r z\,p(z)$, $C(r) = (1 - z/2) + z^2 q(z)$, with $p$, $q$ of degree 5: weighted
   minimax fits (Lawson's iteration in 60-digit arithmetic on $z \in [0, 1.0001\,(\pi/4)^2]$)
   of $(\sin r - r)/r^3$ and $(\cos r - 1 + z/2)/z^2$; the relative error of $S$ and $C$
   before rounding is at most $3.5\cdot10^{-18}$ and $6\cdot10^{-20}$ ($2^{-53} \approx
   1.1\cdot10^{-16}$).
3. Quadrant $q = k \bmod 4$ (in floating point, exact for $|k| < 2^{52}$):
   $(\sin x, \cos x) = (S, C), (C, -S), (-S, -C), (-C, S)$ for $q = 0, 1, 2, 3$; $\sin x = x$
   for $x = \pm 0$ and subnormal $x$ (bit for bit).

Accuracy (`tests/test_fastmath.py`): within 1.5 ulp of the exact value (60-digit reference)
and 2 ulp of glibc's libm on $|x| \le 10^4$ — random arguments, arguments next to multiples of
$\pi/2$ (there within 0.5 ulp, to $|x| = 10^5$) and of $\pi/4$, tiny and subnormal ones. For
$|x| >$ `FAST_LIMIT`, ±inf and NaN the values are XLA's own `jnp.sin`/`jnp.cos` (libm, with
its Payne–Hanek reduction): correct, slower. (XLA's CPU backend contracts multiply–add pairs
into fused multiply–adds as it compiles; these figures are those of the compiled kernels, which
the conditional keeps the same wherever `sincos` is called.)

**Which path.** An elementwise choice (`jnp.where`) would call libm for every element and make
the loop scalar again, so an input of at least `COND_MIN_SIZE` elements is checked as a whole:
one `lax.cond` on $\max|x| \le$ `FAST_LIMIT` runs the polynomial alone (the usual case), or else
the elementwise choice. The conditional also stores $\sin x$ and $\cos x$ once for all their
consumers (XLA would otherwise re-evaluate the polynomial inside every fused consumer). Under
`jax.vmap` the whole batch is checked at once (`jax.custom_batching.custom_vmap`, the batch
handed on unchanged through nested vmaps): one conditional per call, not one per element. A
batch sharded over several devices (`landscape`'s SPMD program, `sharding.map_rows`: the batch
is the leading axis, split over the mesh) is checked shard by shard (`jax.shard_map` over the
mesh that JAX's types carry, the leading axis split over all of it): no cross-device reduction,
no synchronization of the devices. The compiled program is the one `custom_partitioning` gave
(the same operations, counted, for the pendulum's Euler and RK4 landscapes), but its HLO names
no Python object, so JAX's persistent compilation cache shares it between processes (a
`custom_partitioning` call is keyed by the address of a Python object, new in every process:
such programs were compiled again by every command). A batch sharded along another axis is
resharded to its leading one (correct, with communication); a leading axis that does not split
evenly, or a mesh with explicit axes, gets one conditional on the whole array (a cross-device
maximum); inside a `shard_map` (manual axes) the array is the device's own already. Smaller
inputs, where a conditional's fixed cost (a few microseconds) would dominate, use
`jnp.sin`/`jnp.cos` directly; their values may differ from the polynomial's in the last bit
(both are within the bounds above), so a state can differ by a rounding between a batch of 1000
states and one of 2000. The decision uses the whole batch's size, never a shard's, so it
does not depend on the number of devices.

**Derivatives.** `jax.custom_jvp`: $d\sin x = \cos x\,dx$, $d\cos x = -\sin x\,dx$, with the
same `sincos` values (higher derivatives recurse through the rule).

**Scope.** float64 on the CPU backend. Other dtypes (float32, complex, integers) and other
backends (whose `sin`/`cos` are vectorized already) get `jnp.sin`/`jnp.cos` unchanged.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.sharding import AxisType, PartitionSpec
from jax.typing import ArrayLike

#: Largest |x| [rad] for the polynomial path; beyond it, libm through `jnp.sin`/`jnp.cos`. The
#: reduction's products stay exact to |k| < 2^20 (|x| < 1.6e6); next to a multiple of π/2 the
#: rounding of k·P3 (about 2^-53·|k|·2e-21 absolute) grows with |k| and is still far below an
#: ulp of the result at 10^5 (measured: within 0.5 ulp there).
FAST_LIMIT = 1.0e5

#: Inputs with at least this many elements take the polynomial path behind one `lax.cond` (a few
#: microseconds per call); smaller ones call `jnp.sin`/`jnp.cos` (module docstring).
COND_MIN_SIZE = 1024

_TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")  # 2/π rounded
_PIO2_1 = float.fromhex("0x1.921fb54400000p+0")  # π/2, first 33 bits (exact products k·P1, |k| < 2^20)
_PIO2_2 = float.fromhex("0x1.0b4611a600000p-34")  # π/2 - P1, next 33 bits
_PIO2_3 = float.fromhex("0x1.3198a2e037073p-69")  # π/2 - P1 - P2, rounded to 53 bits

#: p(z) ≈ (sin r - r)/r³, z = r², coefficients of z⁰..z⁵ (minimax, see the module docstring).
_SIN_COEFFS = (-1.6666666666666632e-01, 8.333333333322418e-03, -1.984126982981227e-04,
               2.7557313693539042e-06, -2.5050758379650602e-08, 1.589681154862262e-10)
#: q(z) ≈ (cos r - 1 + z/2)/z², coefficients of z⁰..z⁵.
_COS_COEFFS = (4.1666666666666595e-02, -1.3888888888873047e-03, 2.4801587288846323e-05,
               -2.7557314177709665e-07, 2.0875700621776596e-09, -1.135852489088287e-11)


def _horner(z: jax.Array, coeffs: tuple[float, ...]) -> jax.Array:
    """$\\sum_i c_i z^i$ by Horner's scheme, highest coefficient first."""
    acc = jnp.full_like(z, coeffs[-1])
    for c in coeffs[-2::-1]:
        acc = c + z * acc
    return acc


def _reduce(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Cody–Waite reduction: $(r, k)$ with $x = k\\pi/2 + r$, $|r| \\lesssim \\pi/4$, k a float
    integer. Valid for $|x| \\le$ `FAST_LIMIT`."""
    k = jnp.round(x * _TWO_OVER_PI)  # round half to even, like rint
    return ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3, k


def _kernels(r: jax.Array) -> tuple[jax.Array, jax.Array]:
    """$(\\sin r, \\cos r)$ for $|r| \\le \\pi/4$ by the two polynomials."""
    z = r * r
    s = r + (r * z) * _horner(z, _SIN_COEFFS)
    c = (1.0 - 0.5 * z) + (z * z) * _horner(z, _COS_COEFFS)
    return s, c


def _by_quadrant(s: jax.Array, c: jax.Array, k: jax.Array) -> tuple[jax.Array, jax.Array]:
    """$(\\sin, \\cos)$ of $r + k\\pi/2$ from $(\\sin r, \\cos r)$: rotate by the quadrant k mod 4."""
    q = k - 4.0 * jnp.floor(0.25 * k)  # 0, 1, 2 or 3, exactly
    odd = (q == 1.0) | (q == 3.0)
    sin_x = jnp.where(odd, c, s)
    cos_x = jnp.where(odd, s, c)
    sin_x = jnp.where(q >= 2.0, -sin_x, sin_x)
    cos_x = jnp.where((q == 1.0) | (q == 2.0), -cos_x, cos_x)
    return sin_x, cos_x


def _sincos_poly(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The polynomial path alone (every |x| ≤ `FAST_LIMIT`)."""
    r, k = _reduce(x)
    s, c = _by_quadrant(*_kernels(r), k)
    # sin x = x for ±0 and for subnormals (which XLA's CPU arithmetic flushes to zero, and its
    # comparison with 0 treats as zero): the select returns them bit for bit, sign included.
    return jnp.where(x == 0, x, s), c


def _sincos_select(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Elementwise: the polynomial where |x| ≤ `FAST_LIMIT`, libm elsewhere (and for NaN)."""
    large = ~(jnp.abs(x) <= FAST_LIMIT)
    s, c = _sincos_poly(jnp.where(large, 0.0, x))
    safe = jnp.where(large, x, 0.0)  # libm on 0 where the polynomial's value is used
    return jnp.where(large, jnp.sin(safe), s), jnp.where(large, jnp.cos(safe), c)


def _stacked(f):
    """`f` with its two results stacked into one (2, ...) array: one buffer out of a branch."""
    return lambda x: jnp.stack(f(x))


def _sincos_local(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The polynomial behind one conditional on the elements at hand (module docstring)."""
    any_large = ~(jnp.max(jnp.abs(x)) <= FAST_LIMIT)  # NaN counts as large
    both = jax.lax.cond(any_large, _stacked(_sincos_select), _stacked(_sincos_poly), x)
    return both[0], both[1]


def _sincos_sharded(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """`_sincos_local` on each device's rows of `x` (module docstring): under a mesh of several
    devices whose axes JAX places automatically (`sharding.map_rows`: the batch, the leading axis,
    split over every axis of the mesh), one `jax.shard_map`; otherwise (one device, a leading
    axis that does not split evenly, explicit or manual axes) `_sincos_local` on the whole."""
    mesh = getattr(getattr(jax.typeof(x), "sharding", None), "mesh", None)
    if (mesh is None or mesh.empty or mesh.size == 1 or x.shape[0] % mesh.size
            or any(t != AxisType.Auto for t in mesh.axis_types)):
        return _sincos_local(x)
    rows = PartitionSpec(mesh.axis_names)
    return jax.shard_map(_sincos_local, mesh=mesh, in_specs=rows, out_specs=(rows, rows))(x)


def _sincos_array(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """`sincos` of a whole (batched) array: libm below `COND_MIN_SIZE` elements, else the
    polynomial, decided per device."""
    if x.size < COND_MIN_SIZE:
        return jnp.sin(x), jnp.cos(x)
    return _sincos_sharded(x)


@jax.custom_batching.custom_vmap
def _sincos_batchable(x):
    return _sincos_array(x)


@_sincos_batchable.def_vmap
def _sincos_batched(axis_size, in_batched, x):
    # Hand the batched array on unchanged: under nested vmaps each level does the same, so
    # `_sincos_array` runs once, outside every vmap, on the whole batch. Through `_sincos64`
    # (the custom_jvp), not `_sincos_batchable` itself: where a derivative has inlined this
    # custom_vmap (forward over reverse: `jax.hessian`, `jacfwd(grad)`), JAX differentiates the
    # rule, and a rule that binds the same custom_vmap again recursed without end.
    return _sincos64(x), (in_batched[0], in_batched[0])


@jax.custom_jvp
def _sincos64(x):
    return _sincos_batchable(x)


@_sincos64.defjvp
def _sincos64_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos64(x)
    return (s, c), (c * dx, -s * dx)


def sincos(x: ArrayLike) -> tuple[jax.Array, jax.Array]:
    """$(\\sin x, \\cos x)$ [x in rad], elementwise, from one range reduction.

    **Arguments:**

    - `x`: an array (or scalar) of angles in radians.

    **Returns:** `(sin(x), cos(x))`, each of the shape of `x`. For float64 on the CPU backend and
    at least `COND_MIN_SIZE` elements (a batch under `jax.vmap` counts whole) the vectorizable
    polynomial path of the module docstring (within 1.5 ulp for |x| ≤ 10⁴, libm beyond
    `FAST_LIMIT`); otherwise `jnp.sin(x), jnp.cos(x)`. Differentiable to any order.

    **Example:**

        s, c = sincos(jnp.array([0.0, jnp.pi / 6]))      # ([0, 0.5], [1, 0.866...])
    """
    x = jnp.asarray(x)
    if x.dtype != jnp.float64 or jax.default_backend() != "cpu":
        return jnp.sin(x), jnp.cos(x)
    return _sincos64(x)
