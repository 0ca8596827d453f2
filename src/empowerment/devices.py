"""Which XLA devices a computation runs on: one place for the host-device set-up and the rule.

On CPU, JAX sees one device unless asked for more before its backend starts; `use_cpu_cores`
asks for one per core (the CLI and the benchmarks do), through JAX's public
`jax_num_cpu_devices` setting. `devices_for(jitted, *args)` is the rule that landscapes and
batched episodes share: every local device, except for programs that call LAPACK (eigenvalues
of more than eight observed components, the linear solves of the kicked CEF and the controlled
Lyapunov measure, the LQR catch's Riccati design), which run on one. Up to eight observed
components the eigenvalues are pure JAX (`capacity.symmetric_eigvals`). With jaxlib 0.10.2, batched LAPACK calls on two XLA host devices at once were seen to
deadlock (a 101×101 double-pendulum landscape hung with every thread waiting on a futex).

Two checks turn a bad backend setting into one clear error before any work:
`check_platforms` (a `JAX_PLATFORMS` naming no usable backend, e.g. `cuda` without a GPU) and
`check_xla_flags` (an `XLA_FLAGS` that XLA refuses by ending the process from C++).
"""

from __future__ import annotations

import os
import re
import select
import signal
import time

import jax
import jax.numpy as jnp

from ._checks import EmpowermentError

_GPU_PLATFORMS = {"gpu", "cuda", "rocm"}
#: glog's prefix of XLA's log lines: severity (E error, F fatal), date, time, thread, file:line].
_GLOG_PREFIX = re.compile(r"^[FEWI]\d{4} [\d:.]+\s+\d+ [^\]]*\] ")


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


def check_platforms() -> None:
    """Start JAX's backend now when `JAX_PLATFORMS` is set, so that one naming no usable
    backend (`gpu`, `cuda` or `rocm` on a machine without one, a misspelling) is one
    `EmpowermentError` naming the variable and what is available, not a failure deep inside
    the first computation. Nothing is done when the variable is unset or empty."""
    wanted = os.environ.get("JAX_PLATFORMS", "").strip()
    if not wanted:
        return
    try:
        jax.devices()
    except (RuntimeError, AssertionError) as exc:  # JAX asserts when a skipped cuda leaves no backend
        asked = {p.strip().lower() for p in wanted.split(",")}
        if asked & _GPU_PLATFORMS:
            why = "no GPU backend is installed or no GPU is visible (for NVIDIA: pip install 'jax[cuda12]')"
        else:
            why = str(exc).split(" (set JAX_PLATFORMS=")[0].rstrip(".") or type(exc).__name__
        raise EmpowermentError(f"JAX_PLATFORMS={wanted} names no backend that works here: {why}; the CPU backend "
                               "is available: unset JAX_PLATFORMS or set it to cpu") from None


def check_xla_flags(timeout_s: float = 30.0) -> None:
    """Refuse, as one `EmpowermentError` naming `XLA_FLAGS`, flags that XLA would refuse: it
    ends the process from C++ with a fatal log (and a stack trace) when its backend starts,
    beyond Python's reach. Call it before anything starts the backend.

    Only when `XLA_FLAGS` is set: a forked copy of this process starts the backend and its
    fate is read (measured: 40-50 ms); the copy's own errors of other kinds (a missing
    GPU) are left to `check_platforms`. Where `os.fork` is missing, or the copy outlives
    `timeout_s`, nothing is refused.
    """
    flags = os.environ.get("XLA_FLAGS", "").strip()
    if not flags or not hasattr(os, "fork"):
        return
    refusal = _backend_refusal(timeout_s)
    if refusal is not None:
        raise EmpowermentError(f"XLA_FLAGS={flags} is refused by XLA: {refusal}")


def _backend_refusal(timeout_s: float) -> str | None:
    """XLA's fatal message if starting the backend ends the process, else None (the backend
    started, or raised a Python error, or the forked copy did not finish within `timeout_s`)."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the copy: its stderr into the pipe, the backend started, gone without clean-up
        try:
            os.dup2(write_end, 2)
            jax.devices()
        except BaseException:  # noqa: BLE001, S110 - only a fatal end of the process is a refusal here
            pass
        os._exit(0)
    os.close(write_end)
    text, ended, deadline = b"", False, time.monotonic() + timeout_s
    try:
        while not ended and time.monotonic() < deadline:
            ready, _, _ = select.select([read_end], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(read_end, 65536) if ready else b""
            ended = bool(ready) and not chunk  # the copy's end of the pipe closed: it is ending
            text += chunk
    finally:
        os.close(read_end)
    if not ended:
        os.kill(pid, signal.SIGKILL)
    code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    if not ended or code == 0:
        return None
    lines = text.decode(errors="replace").splitlines()
    said = [ln for ln in lines if ln[:1] in "EF" and _GLOG_PREFIX.match(ln)] or [ln for ln in lines if ln.strip()]
    return _GLOG_PREFIX.sub("", said[0]).strip() if said else f"XLA ended the process (exit status {code})"
