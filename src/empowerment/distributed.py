r"""Several processes on JAX's distributed runtime: start-up, barriers, and a local launcher.

A run in N processes is N copies of the same command, each told the coordinator's address, the
process count and its own index. `initialize` reads them, in this order, from

1. its arguments;
2. the environment variables `EMPOWERMENT_COORDINATOR` (host:port), `EMPOWERMENT_NUM_PROCESSES`
   and `EMPOWERMENT_PROCESS_ID` (what `launch` sets, and what a cluster script can set);
3. a cluster manager that JAX detects itself (SLURM: the tasks of an `srun -n N` step, with
   `SLURM_STEP_NUM_TASKS` > 1; process 0's node is the coordinator; `EMPOWERMENT_DISTRIBUTED=0`
   opts out),

and starts `jax.distributed.initialize` with CPU collectives through gloo. With none of them
it does nothing: one process. `launch(argv, n)` is what `empowerment ... --processes N` runs:
it starts N local copies of the command line with the variables of item 2 set, one CPU device
each (the machine's cores shared out), and returns the worst exit code.

Processes agree through `barrier(name)` (`multihost_utils.sync_global_devices`); results are
never gathered to one process: each writes its own part (see `experiments.landscape_files`).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from typing import Sequence

import jax

from ._checks import EmpowermentError

ENV_COORDINATOR = "EMPOWERMENT_COORDINATOR"
ENV_NUM_PROCESSES = "EMPOWERMENT_NUM_PROCESSES"
ENV_PROCESS_ID = "EMPOWERMENT_PROCESS_ID"
#: CPU devices per process that `launch` asks for (the cores shared out between the processes).
ENV_CPU_DEVICES = "EMPOWERMENT_CPU_DEVICES"

_STARTED = False


def _in_slurm() -> bool:
    """Whether this process is one task of a SLURM job step of several (`srun -n N`); a batch
    script itself, or a step of one task, runs alone. `EMPOWERMENT_DISTRIBUTED=0` opts out."""
    if os.environ.get("EMPOWERMENT_DISTRIBUTED") == "0":
        return False
    try:
        return "SLURM_PROCID" in os.environ and int(os.environ.get("SLURM_STEP_NUM_TASKS", "1")) > 1
    except ValueError:
        return False


def initialize(coordinator: str | None = None, num_processes: int | None = None,
               process_id: int | None = None) -> bool:
    """Join JAX's distributed runtime when this process is one of several (see the module
    docstring for where the settings come from); call it before any JAX computation.

    **Arguments:**

    - `coordinator`: process 0's `host:port`; `None` (default) for the environment.
    - `num_processes`: the number of processes; `None` (default) for the environment.
    - `process_id`: this process's index in [0, num_processes); `None` (default) for the
      environment.

    **Returns:** True if the runtime was started (now or by an earlier call), False for a
    single process.

    **Example:**

        # Each of N processes, first thing:  EMPOWERMENT_COORDINATOR=host:port
        # EMPOWERMENT_NUM_PROCESSES=N EMPOWERMENT_PROCESS_ID=i python script.py
        emp.distributed.initialize()       # False when run as one plain process
    """
    global _STARTED
    if _STARTED:
        return True
    coordinator = coordinator or os.environ.get(ENV_COORDINATOR)
    num_processes = num_processes if num_processes is not None else _env_int(ENV_NUM_PROCESSES)
    process_id = process_id if process_id is not None else _env_int(ENV_PROCESS_ID)
    explicit = coordinator is not None or num_processes is not None or process_id is not None
    if not explicit and not _in_slurm():
        return False
    if explicit and (coordinator is None or num_processes is None or process_id is None):
        raise EmpowermentError(f"a distributed run needs all of {ENV_COORDINATOR}, {ENV_NUM_PROCESSES} and "
                               f"{ENV_PROCESS_ID} (or the arguments coordinator, num_processes, process_id)")
    if explicit and not (num_processes >= 1 and 0 <= process_id < num_processes):
        raise EmpowermentError(f"process_id must be in [0, num_processes), got {process_id} of {num_processes}")
    if explicit and num_processes == 1:
        return False
    cpu_devices = _env_int(ENV_CPU_DEVICES)
    if cpu_devices is not None:
        from .devices import use_cpu_cores

        use_cpu_cores(cpu_devices)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if explicit:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                   process_id=process_id)
    else:
        jax.distributed.initialize()  # SLURM: JAX reads the job's variables
    _STARTED = True
    return True


def _env_int(name: str) -> int | None:
    text = os.environ.get(name)
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise EmpowermentError(f"{name} must be an integer, got {text!r}") from None


def process_index() -> int:
    """This process's index (0 for a single process)."""
    return jax.process_index()


def process_count() -> int:
    """The number of processes (1 for a single process)."""
    return jax.process_count()


def barrier(name: str) -> None:
    """Wait until every process has reached the barrier `name` (nothing with one process)."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def free_port() -> int:
    """A TCP port on this host that nothing listens on now (for a local coordinator)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(argv: Sequence[str], processes: int, *, cores: int | None = None, poll_s: float = 0.2,
           program: Sequence[str] | None = None) -> int:
    """Run `python -m empowerment *argv` (or `python *program *argv`) as `processes` local
    processes on JAX's distributed runtime, and wait for them.

    Each process gets `max(1, cores // processes)` CPU devices (default cores:
    `os.cpu_count()`). If one fails, the others are stopped. Output streams are inherited.

    **Arguments:**

    - `argv`: the command line after `empowerment` (without `--processes`).
    - `processes`: how many processes, ≥ 1.
    - `cores`: the cores to share out; `None` (default) for `os.cpu_count()`.
    - `poll_s`: how often to look at the processes [s].
    - `program`: what follows `python` before `argv` (e.g. `["bench/robustness.py"]`, a script
      that calls `initialize` first); `None` (default) for `["-m", "empowerment"]`.

    **Returns:** 0 if all succeeded, else the first nonzero exit code seen.
    """
    if processes < 1:
        raise EmpowermentError(f"processes must be >= 1, got {processes}")
    cores = cores or os.cpu_count() or 1
    env = dict(os.environ)
    env.update({ENV_COORDINATOR: f"127.0.0.1:{free_port()}", ENV_NUM_PROCESSES: str(processes),
                ENV_CPU_DEVICES: str(max(1, cores // processes))})
    children, relays, stopping = [], [], threading.Event()
    for i in range(processes):
        child = subprocess.Popen([sys.executable, *(program or ["-m", "empowerment"]), *argv],
                                 env={**env, ENV_PROCESS_ID: str(i)}, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        children.append(child)
        for stream, to in ((child.stdout, sys.stdout if i == 0 else sys.stderr), (child.stderr, sys.stderr)):
            relays.append(threading.Thread(target=_relay, args=(stream, to, stopping), daemon=True))
            relays[-1].start()
    try:
        while True:
            codes = [c.poll() for c in children]
            failed = [rc for rc in codes if rc not in (None, 0)]
            if failed:
                time.sleep(poll_s)  # let the failing process's own message through
                stopping.set()  # the others' dying words (runtime aborts at a lost peer) are not news
                _stop(children)
                return failed[0]
            if all(rc == 0 for rc in codes):
                for relay in relays:
                    relay.join(timeout=5.0)
                return 0
            time.sleep(poll_s)
    except BaseException:
        stopping.set()
        _stop(children)
        raise


def _relay(stream, to, stopping: threading.Event) -> None:
    """Copy a child's output lines to `to`, leaving out the gloo library's own connection notes
    (it prints them on stdout, where they would break `--json`), and everything once the
    children are being stopped."""
    for line in stream:
        if not line.startswith("[Gloo]") and not stopping.is_set():
            to.write(line)
            to.flush()


def _stop(children, grace_s: float = 5.0) -> None:
    """Terminate the children still running, then kill those that outlive `grace_s`; a second
    Ctrl-C while waiting kills them at once."""
    for c in children:
        if c.poll() is None:
            c.terminate()
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.wait(timeout=max(0.0, deadline - time.monotonic()))
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            c.kill()
            c.wait()
