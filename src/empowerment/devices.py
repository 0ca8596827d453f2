"""Which XLA devices a computation runs on: one place for the host-device set-up and the rule.

On CPU, JAX sees one device unless asked for more before its backend starts; `use_cpu_cores`
asks for one per core (the CLI and the benchmarks do), through JAX's public
`jax_num_cpu_devices` setting. `devices_for(jitted, *args)` is the rule that landscapes and
batched episodes share: every local device, except for programs that call LAPACK (eigenvalues
of more than eight observed components, the linear solves of the kicked CEF and the controlled
Lyapunov measure, the LQR catch's Riccati design), which run on one. Up to eight observed
components the eigenvalues are pure JAX (`capacity.symmetric_eigvals`). With jaxlib 0.10.2, batched LAPACK calls on two XLA host devices at once were seen to
deadlock (a 101×101 double-pendulum landscape hung with every thread waiting on a futex).
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp


def use_cpu_cores(n: int | None = None) -> bool:
    """Ask XLA for `n` host devices (default: one per core) so batched work uses every core.

    Works only before JAX runs its first operation.

    **Arguments:**

    - `n`: the number of host (CPU) devices; `None` (default) for `os.cpu_count()`.

    **Returns:** True if the setting took effect, False if the backend had already started (or
    `XLA_FLAGS` already sets a device count).

    **Example:**

        # First thing in a script, before any JAX computation:
        emp.use_cpu_cores()        # True in a fresh process; False once JAX has started
        len(jax.devices())         # one device per core, when it took effect
    """
    n = (os.cpu_count() or 1) if n is None else int(n)
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return False
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # the backend is running: too late to change its devices
        return False
    return True


def calls_lapack(jitted, *args, **static_kwargs) -> bool:
    """Whether the jitted function, traced at the shapes and dtypes of `args` (pytrees of arrays)
    with `static_kwargs`, calls LAPACK. Only shapes are used: nothing is computed."""
    avals = jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a)), args)
    return "lapack" in jitted.lower(*avals, **static_kwargs).as_text()


def devices_for(jitted, *args, **static_kwargs) -> list:
    """The local devices a batched call of `jitted` may be split over: all of them, or the
    first alone if it calls LAPACK (see the module docstring)."""
    devices = jax.local_devices()
    if len(devices) > 1 and calls_lapack(jitted, *args, **static_kwargs):
        return devices[:1]
    return devices
