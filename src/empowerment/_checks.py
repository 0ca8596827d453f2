"""Input validation shared by every public entry point.

Checks run in Python on concrete values, before anything is traced; under `jax.jit`,
`jax.vmap` or `jax.grad` the array checks are skipped (the values are tracers) and the
static checks (shapes, step counts) still run.
"""

from __future__ import annotations

import math

import jax
import numpy as np


class EmpowermentError(ValueError):
    """A parameter is outside what the method allows. The message names it."""


class NonFiniteDynamicsError(EmpowermentError):
    """The dynamics returned a non-finite value along the nominal trajectory."""


def is_concrete(x) -> bool:
    """True when `x` holds actual values (not a tracer inside jit/vmap/grad)."""
    leaves = jax.tree_util.tree_leaves(x)
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in leaves)


def require_concrete(what: str, hint: str, *values) -> None:
    """Refuse traced values where only concrete ones can be computed (host code, NumPy)."""
    if not is_concrete(values):
        raise EmpowermentError(f"{what}: it cannot run under jit/vmap/grad ({hint})")


def hashable(value):
    """Arrays and lists as nested tuples of plain Python numbers (NumPy scalars as numbers), so
    a setting can be part of a hashable record (a static jit argument)."""
    if isinstance(value, (np.ndarray, np.generic, jax.Array)):
        value = np.asarray(value).tolist()
    if isinstance(value, (list, tuple)):
        return tuple(hashable(v) for v in value)
    return value


def positive_float(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EmpowermentError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise EmpowermentError(f"{name} must be a positive finite number, got {value!r}")
    return v


def nonnegative_float(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EmpowermentError(f"{name} must be a non-negative number, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise EmpowermentError(f"{name} must be a non-negative finite number, got {value!r}")
    return v


def nonnegative_scalar(name: str, value):
    """Like `nonnegative_float` but lets a traced scalar through (for `jax.grad`)."""
    if not is_concrete(value):
        return value
    if np.ndim(value) != 0:
        raise EmpowermentError(f"{name} must be a scalar, got shape {np.shape(value)}")
    return nonnegative_float(name, value)


def finite_array(name: str, value) -> None:
    """Refuse a concrete array `value` (parameter `name`) with a NaN or ±inf entry. A tracer
    (inside jit/vmap/grad) is let through unchecked: there a non-finite entry propagates."""
    if not is_concrete(value):
        return
    arr = np.asarray(value)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise EmpowermentError(f"{name} must be finite, got {bad} among its {arr.size} entries")


#: Relative tolerance of a gain "≥ 0": eigenvalues of a PSD matrix from `eigvalsh` may come out
#: negative by rounding, about n·ε·max|g| (1e-13 for n ~ 500); one below -GAIN_RTOL·max|g| is no
#: rounding of zero but a wrong gain.
GAIN_RTOL = 1e-9


def nonnegative_gains(name: str, value) -> None:
    """Refuse concrete channel gains `value` (parameter `name`) that are non-finite or negative
    beyond rounding (`GAIN_RTOL` of the largest |g|). A tracer is let through unchecked."""
    if not is_concrete(value):
        return
    finite_array(name, value)
    arr = np.asarray(value, dtype=float)
    if arr.size and arr.min() < -GAIN_RTOL * np.max(np.abs(arr)):
        raise EmpowermentError(f"{name} must be >= 0 (channel gains, signal-to-noise per unit power), got "
                               f"{arr.min():.6g}")


def step_count(name: str, value, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise EmpowermentError(f"{name} must be an integer number of steps, got {value!r}")
    if value < minimum:
        raise EmpowermentError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


#: The most steps any duration may span (a 60 s episode at 1 ms is 6·10⁴): more is refused
#: rather than allocated or looped over for hours.
MAX_STEPS = 10**8


#: Seeds are integers in [0, SEED_MAX]: what NumPy, JAX and Gymnasium all accept.
SEED_MAX = 2**32 - 1


def seed(name: str, value) -> int:
    """A random seed: an integer in [0, 2³² − 1] (a bool or a float is refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 0 <= value <= SEED_MAX:
        raise EmpowermentError(f"{name} must be an integer in [0, {SEED_MAX}], got {value!r}")
    return int(value)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux `MemAvailable`; else the physical
    memory), or None where neither can be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        import os

        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def fits_in_memory(name: str, value, nbytes: int, share: float = 0.5) -> None:
    """Refuse `value` of parameter `name` when its arrays (`nbytes`) would take more than
    `share` of the available memory, before anything is allocated."""
    free = available_memory()
    if free is not None and nbytes > share * free:
        raise EmpowermentError(f"{name} {value} needs about {nbytes / 2**30:.3g} GiB for its arrays, more than "
                               f"{share:.0%} of the {free / 2**30:.3g} GiB available; choose a coarser {name}")


def fits_on_disk(name: str, value, nbytes: int, folder) -> None:
    """Refuse `value` of parameter `name` when its output (`nbytes`, uncompressed) would not fit
    in the free space of the file system that holds `folder` (or its nearest existing parent).
    Outputs under 1 GiB are not checked: a write that fails says so itself (a full disk, or a
    folder where nothing can be written, such as /proc)."""
    import shutil
    from pathlib import Path

    if nbytes < 2**30:
        return

    where = Path(folder).absolute()
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        free = shutil.disk_usage(where).free
    except OSError:
        return
    if nbytes > free:
        raise EmpowermentError(f"{name} {value} needs about {nbytes / 2**30:.3g} GiB on disk for its values, more than "
                               f"the {free / 2**30:.3g} GiB free under {where}; choose a coarser {name}")


def whole_steps(seconds: float, dt: float) -> int | None:
    """The number n ≥ 1 of steps of `dt` [s] that make `seconds` [s] (to 1e-9 relative), or
    None when `seconds` is not a whole number of them: the one test of "a whole number of steps"."""
    ratio = seconds / dt
    if not np.isfinite(ratio):
        return None
    n = round(ratio)
    return n if n >= 1 and abs(n * dt - seconds) <= 1e-9 * max(1.0, seconds) else None


def steps_from_seconds(name: str, seconds, dt: float) -> int:
    """The number of steps of length `dt` in `seconds`; refuses a non-integer ratio and more
    than `MAX_STEPS` steps."""
    seconds = positive_float(name, seconds)
    ratio = seconds / dt
    if not np.isfinite(ratio) or ratio > MAX_STEPS:
        raise EmpowermentError(f"{name} = {seconds} s is {ratio:.3g} steps of dt = {dt} s; at most {MAX_STEPS:.0e} "
                               "steps are allowed")
    n = whole_steps(seconds, dt)
    if n is None:
        raise EmpowermentError(
            f"{name} = {seconds} s is not a whole number of steps of dt = {dt} s "
            f"(ratio {seconds / dt:.6g}); choose values with {name}/dt an integer >= 1"
        )
    return n


#: Relative tolerance of "the same time step": two steps within it are one (a step computed as
#: 0.5/5 and one typed as 0.1 differ by an ulp or so; a different step by far more).
SAME_STEP_RTOL = 1e-9


def same_step(name: str, dt: float, own_dt: float, owner: str, hint: str = "") -> float:
    """Refuse a step `dt` [s] (`name`) that is not `owner`'s own step `own_dt` [s] to within
    `SAME_STEP_RTOL`; returns `own_dt`."""
    if not abs(dt - own_dt) <= SAME_STEP_RTOL * abs(own_dt):
        raise EmpowermentError(f"{name} = {dt:g} s must equal {owner}'s own step dt = {own_dt:g} s{hint}")
    return own_dt


def state_vector(value, dim: int, name: str = "state"):
    """Check a single state of shape (dim,) with finite entries; return it as an array."""
    if not is_concrete(value):
        if np.shape(value) != (dim,):
            raise EmpowermentError(f"{name} must have shape ({dim},), got {np.shape(value)}")
        return value
    arr = np.asarray(value, dtype=float)
    if arr.shape != (dim,):
        raise EmpowermentError(
            f"{name} must have shape ({dim},) for this system, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise EmpowermentError(f"{name} must be finite, got {arr.tolist()}")
    return jax.numpy.asarray(arr)


#: The smallest variance that is inverted (observation noise): 1/v overflows float64 below
#: 1/max_float ≈ 5.6e-309 (the subnormals, e.g. 1e-320). Every command's measure goes through
#: `covariance`, so `value`, `control` and `stability` refuse the same values.
SMALLEST_VARIANCE = 1.0 / float(np.finfo(float).max)


def covariance(name: str, value, dim: int, *, allow_zero: bool, scalar_meaning: str):
    """Turn a scalar variance or a (dim, dim) matrix into a covariance matrix.

    A scalar `s` means `s * I`. The matrix must be symmetric and positive semi-definite,
    and positive definite when `allow_zero` is False (it is then inverted).
    Returns (matrix, is_zero) where is_zero is known only for concrete input.
    """
    import jax.numpy as jnp

    if not is_concrete(value):
        if np.ndim(value) == 0:
            return value * jnp.eye(dim), False
        if np.shape(value) != (dim, dim):
            raise EmpowermentError(f"{name} must be a scalar or a ({dim}, {dim}) matrix")
        return value, False
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        s = float(arr)
        if not math.isfinite(s) or s < 0 or (s == 0 and not allow_zero):
            allowed = "non-negative" if allow_zero else "positive"
            raise EmpowermentError(f"{name} ({scalar_meaning}) must be {allowed}, got {s!r}")
        if not allow_zero and s < SMALLEST_VARIANCE:
            raise EmpowermentError(f"{name} ({scalar_meaning}) = {s!r} is too small to invert: the channel is "
                                   f"whitened by 1/{name}, which overflows below {SMALLEST_VARIANCE:.3g}")
        return jnp.asarray(s * np.eye(dim)), s == 0
    if arr.shape != (dim, dim):
        raise EmpowermentError(
            f"{name} must be a scalar ({scalar_meaning}) or a ({dim}, {dim}) covariance "
            f"matrix, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-14):
        raise EmpowermentError(f"{name} must be a finite symmetric matrix")
    eig = np.linalg.eigvalsh(arr)
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    if eig.min() < -1e-12 * scale:
        raise EmpowermentError(
            f"{name} must be positive semi-definite; its smallest eigenvalue is {eig.min():.3g}"
        )
    if not allow_zero and eig.min() <= 1e-12 * scale:
        raise EmpowermentError(
            f"{name} is singular (eigenvalues {np.array2string(eig, precision=3)}); the "
            "channel would have infinite capacity. Give a positive-definite covariance."
        )
    return jnp.asarray(arr), bool(np.all(arr == 0))


def choice(name: str, value, allowed) -> str:
    if value not in allowed:
        raise EmpowermentError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def shown_text(text, limit: int = 120) -> str:
    """`text` (a path, a name) for a one-line message: itself, or its first and last
    `limit // 2` characters and its length when longer than `limit`."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit // 2]}...{text[-limit // 2:]} ({len(text)} characters)"
