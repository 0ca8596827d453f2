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
it does nothing: one process. The coordinator must be `host:port`; joining gives up after
`EMPOWERMENT_COORDINATOR_TIMEOUT` seconds (default 60) with one line naming the coordinator
(JAX itself would end the process from C++ with a stack trace, or wait for minutes).

`launch(argv, n)` is what `empowerment ... --processes N` runs: it starts N local copies of the
command line with the variables of item 2 set, one CPU device each (the machine's cores
shared out), and returns the worst exit code. The copies never outlive the launcher:

- SIGINT, SIGTERM or SIGHUP to the launcher stop them (SIGTERM, then SIGKILL after a grace
  period, at once on a second signal) before `launch` raises `Interrupted`; they run in
  their own process group, so a terminal's Ctrl-C reaches the launcher alone;
- a copy that a signal ended (SIGKILL, a crash) stops the others and raises `LaunchError`
  naming the process and the signal;
- if the launcher dies without a word (SIGKILL), the kernel ends each copy: `initialize` asks
  Linux for SIGKILL at its parent's death (`prctl(PR_SET_PDEATHSIG)`; elsewhere a thread
  watches the parent's pid), and a copy whose launcher is already gone leaves at once.

Processes agree through `barrier(name)` (`multihost_utils.sync_global_devices`); results are
never gathered to one process: each writes its own part (see `experiments.landscape_files`).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence

import jax

from ._checks import EmpowermentError

ENV_COORDINATOR = "EMPOWERMENT_COORDINATOR"
ENV_NUM_PROCESSES = "EMPOWERMENT_NUM_PROCESSES"
ENV_PROCESS_ID = "EMPOWERMENT_PROCESS_ID"
#: Seconds that joining may take before the process gives up (default `DEFAULT_TIMEOUT_S`).
ENV_TIMEOUT = "EMPOWERMENT_COORDINATOR_TIMEOUT"
#: CPU devices per process that `launch` asks for (the cores shared out between the processes).
ENV_CPU_DEVICES = "EMPOWERMENT_CPU_DEVICES"
#: The launcher's pid, which `launch` gives its processes so that they die with it.
ENV_LAUNCHER = "EMPOWERMENT_LAUNCHER_PID"

DEFAULT_TIMEOUT_S = 60.0
#: The signals that stop a run or a launch (Ctrl-C, `kill`, a closed terminal), where the OS has them.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
_JAX_TIMEOUT_MARGIN_S = 30  # JAX's own deadline comes this much after ours: ours speaks first
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

_STARTED = False


class LaunchError(RuntimeError):
    """A process of a `launch` was ended by a signal (SIGKILL, a crash); the others are stopped."""


class OutputRefused(OSError):
    """This process's standard output (or error) refused the output a `launch` relayed (a
    closed pipe, a full disk): `errno` and `strerror` say why."""


class Interrupted(KeyboardInterrupt):
    """A `launch` was stopped by the signal `signum` (SIGINT, SIGTERM, SIGHUP); its processes
    are stopped. A KeyboardInterrupt, so that a Ctrl-C stays one."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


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
               process_id: int | None = None, timeout_s: float | None = None) -> bool:
    """Join JAX's distributed runtime when this process is one of several (see the module
    docstring for where the settings come from); call it before any JAX computation.

    **Arguments:**

    - `coordinator`: process 0's `host:port`; `None` (default) for the environment.
    - `num_processes`: the number of processes; `None` (default) for the environment.
    - `process_id`: this process's index in [0, num_processes); `None` (default) for the
      environment.
    - `timeout_s`: how long joining may take [s]; `None` (default) for
      `EMPOWERMENT_COORDINATOR_TIMEOUT`, else 60 s. Past it the process ends with one line on
      stderr naming the coordinator, exit code 1 (JAX would end it from C++).

    **Returns:** True if the runtime was started (now or by an earlier call), False for a
    single process.

    **Raises:** `EmpowermentError` for incomplete or malformed settings (a coordinator that is
    not `host:port`, a process index out of range, a timeout that is not a positive number).

    **Example:**

        # Each of N processes, first thing:  EMPOWERMENT_COORDINATOR=host:port
        # EMPOWERMENT_NUM_PROCESSES=N EMPOWERMENT_PROCESS_ID=i python script.py
        emp.distributed.initialize()       # False when run as one plain process
    """
    global _STARTED
    if _STARTED:
        return True
    _follow_launcher()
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
    if explicit:
        _check_coordinator(coordinator)
    timeout_s = _join_timeout(timeout_s)
    if explicit and num_processes == 1:
        return False
    cpu_devices = _env_int(ENV_CPU_DEVICES)
    if cpu_devices is not None:
        from .devices import use_cpu_cores

        use_cpu_cores(cpu_devices)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    where = (f"process {process_id} of {num_processes} got no answer through the coordinator {coordinator} "
             f"({ENV_COORDINATOR})" if explicit else "this SLURM task got no answer from the job's coordinator")
    with _deadline(timeout_s, f"cannot join the distributed run: {where} within {timeout_s:g} s ({ENV_TIMEOUT}); "
                              "are all the processes started, and is the address right?"):
        jax_timeout = math.ceil(timeout_s) + _JAX_TIMEOUT_MARGIN_S
        if explicit:
            jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                       process_id=process_id, initialization_timeout=jax_timeout)
        else:  # SLURM: JAX reads the job's variables
            jax.distributed.initialize(initialization_timeout=jax_timeout)
    _STARTED = True
    return True


def _check_coordinator(address: str) -> None:
    """Refuse a coordinator address that is not `host:port` (a host, then a port in 1-65535;
    an IPv6 host in brackets, `[::1]:1234`), naming `EMPOWERMENT_COORDINATOR`."""
    host, colon, port = address.rpartition(":")
    if not (colon and host.strip("[]") and port.isdigit() and 0 < int(port) < 65536):
        raise EmpowermentError(f"the coordinator ({ENV_COORDINATOR}) must be host:port with a port in 1-65535, "
                               f"e.g. 10.0.0.1:1234 or localhost:1234; got {address!r}")


def _join_timeout(given: float | None) -> float:
    """The seconds joining may take: `given`, else `EMPOWERMENT_COORDINATOR_TIMEOUT`, else the
    default; a positive finite number, or an `EmpowermentError` naming where it came from."""
    text = os.environ.get(ENV_TIMEOUT, "").strip() if given is None else str(given)
    if not text:
        return DEFAULT_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (0 < value < math.inf):
        raise EmpowermentError(f"{ENV_TIMEOUT if given is None else 'timeout_s'} must be a positive number of "
                               f"seconds, got {text!r}")
    return value


class _deadline:
    """`with _deadline(seconds, text):` the block must end within `seconds`, else the process
    ends with `empowerment: error: text` on stderr and exit code 1. For what JAX would end
    the process for anyway, from C++ and with a stack trace, or after a long wait."""

    def __init__(self, seconds: float, text: str):
        self.seconds, self.text, self.done = seconds, text, threading.Event()

    def __enter__(self):
        threading.Thread(target=self._watch, daemon=True, name="empowerment-deadline").start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        return False

    def _watch(self) -> None:
        if not self.done.wait(self.seconds):
            try:
                print(f"empowerment: error: {self.text}", file=sys.stderr, flush=True)
            finally:
                os._exit(1)


def _follow_launcher() -> None:
    """If `launch` started this process (`EMPOWERMENT_LAUNCHER_PID`), make it die with the
    launcher: Linux sends SIGKILL when the parent dies (`prctl(PR_SET_PDEATHSIG)`, asked of
    libc through ctypes); elsewhere a daemon thread polls the parent's pid every second. A
    launcher already gone (it died before the request) ends this process at once."""
    text = os.environ.get(ENV_LAUNCHER, "")
    if not text.isdigit():
        return
    launcher = int(text)
    if not _kill_me_with_parent():
        threading.Thread(target=_poll_parent, args=(launcher,), daemon=True, name="empowerment-launcher").start()
    if os.getppid() != launcher:
        os._exit(1)


def _kill_me_with_parent() -> bool:
    """Ask Linux for SIGKILL when this process's parent dies; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _poll_parent(launcher: int, every_s: float = 1.0) -> None:
    while os.getppid() == launcher:
        time.sleep(every_s)
    os._exit(1)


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
    `os.cpu_count()`). If one fails, the others are stopped. Output streams are relayed. Called
    from the main thread, SIGINT, SIGTERM and SIGHUP stop the processes while it runs (see
    the module docstring); the processes run in their own process group and die with this one.

    **Arguments:**

    - `argv`: the command line after `empowerment` (without `--processes`).
    - `processes`: how many processes, ≥ 1.
    - `cores`: the cores to share out; `None` (default) for `os.cpu_count()`.
    - `poll_s`: how often to look at the processes [s].
    - `program`: what follows `python` before `argv` (e.g. `["bench/robustness.py"]`, a script
      that calls `initialize` first); `None` (default) for `["-m", "empowerment"]`.

    **Returns:** 0 if all succeeded, else the first nonzero exit code seen.

    **Raises:** `LaunchError` when a process was ended by a signal (it said nothing itself);
    `Interrupted` when a signal stopped the launch; `OutputRefused` when this process's
    standard output refused the processes' output (they still ran to their end).
    """
    if processes < 1:
        raise EmpowermentError(f"processes must be >= 1, got {processes}")
    received: list[int] = []  # the stop signals, in the order they came
    restore = _catch_stop_signals(received)
    children, relays, gate, refused = [], [], _Gate(), []
    try:
        cores = cores or os.cpu_count() or 1
        env = {**os.environ, ENV_COORDINATOR: f"127.0.0.1:{free_port()}", ENV_NUM_PROCESSES: str(processes),
               ENV_CPU_DEVICES: str(max(1, cores // processes)), ENV_LAUNCHER: str(os.getpid())}
        for i in range(processes):
            children.append(subprocess.Popen([sys.executable, *(program or ["-m", "empowerment"]), *argv],
                                             env={**env, ENV_PROCESS_ID: str(i)}, stdout=subprocess.PIPE,
                                             stderr=subprocess.PIPE, text=True, process_group=0))
            relays.append(_relays(children[-1], i, sys.stdout if i == 0 else sys.stderr, gate, refused))
        while True:
            if received:
                gate.close()  # the processes' own "terminated" lines are not news
                _stop(children, hurry=lambda: len(received) > 1)
                raise Interrupted(received[0])
            codes = [c.poll() for c in children]
            failed = next(((i, rc) for i, rc in enumerate(codes) if rc not in (None, 0)), None)
            if failed is not None:
                return _after_failure(children, relays, *failed, gate)
            if all(rc == 0 for rc in codes):
                for relay in (r for pair in relays for r in pair):
                    relay.join(timeout=5.0)
                if refused:
                    raise OutputRefused(refused[0].errno, refused[0].strerror)
                return 0
            time.sleep(poll_s)
    except BaseException:
        gate.close()
        _stop(children)
        raise
    finally:
        restore()


def _after_failure(children, relays, index: int, code: int, gate: _Gate) -> int:
    """Stop the others once process `index` ended with `code`; return the code, or raise
    `LaunchError` if a signal ended it (it said nothing). From then on only the words of the
    processes that failed on their own within `RELAY_HOLD_S` are relayed: the others' (a
    runtime's abort at a lost peer) are not news."""
    voices = set()
    if code > 0:  # it said why; so may the others that end on their own meanwhile (the same bad input)
        deadline = time.monotonic() + RELAY_HOLD_S
        while time.monotonic() < deadline and any(c.poll() is None for c in children):
            time.sleep(0.05)
        voices = {i for i, c in enumerate(children) if (c.poll() or 0) > 0}
    gate.close(voices)
    for i in voices:  # they have ended: their streams end, and their messages are written
        for relay in relays[i]:
            relay.join(timeout=2.0)
    _stop(children)
    if code < 0:
        raise LaunchError(f"process {index} of {len(children)} was killed by {_signal_name(-code)}")
    return code


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _catch_stop_signals(received: list[int]):
    """Record each of `STOP_SIGNALS` in `received` instead of its usual effect, and return the
    function that puts the old handlers back. The handler only records (raising from it could
    land inside a callback that swallows the exception); signals ignored since the start
    (`nohup`) stay ignored. Outside the main thread, nothing is changed."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {s: signal.getsignal(s) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    for s in old:
        signal.signal(s, lambda signum, frame: received.append(signum))

    def restore() -> None:
        for s, handler in old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)

    return restore


#: How long a relayed line of a process is held before it is written [s]. A peer's failure
#: found meanwhile (`launch` looks every `poll_s`) silences it: a survivor's "connection closed
#: by peer", printed a moment after the peer was killed, is a consequence, not news.
RELAY_HOLD_S = 1.0


@dataclasses.dataclass
class _Gate:
    """What the relays still write: every process's lines until `close`; then only the lines
    of the processes in `voices` (those that failed on their own: their messages)."""

    closed: threading.Event = dataclasses.field(default_factory=threading.Event)
    voices: frozenset = frozenset()

    def close(self, voices=()) -> None:
        self.voices = frozenset(voices)
        self.closed.set()

    def lets(self, index: int, read_at: float) -> bool:
        """Whether a line of process `index` read at `read_at` (monotonic) is written: held
        for `RELAY_HOLD_S`, unless the gate closes first."""
        self.closed.wait(max(0.0, read_at + RELAY_HOLD_S - time.monotonic()))
        return not self.closed.is_set() or index in self.voices


def _relays(child: subprocess.Popen, index: int, stdout, gate: _Gate, refused: list) -> list[threading.Thread]:
    """The started threads that copy process `index`'s stdout to `stdout` and its stderr to ours."""
    relays = [threading.Thread(target=_relay, args=(stream, to, index, gate, refused), daemon=True)
              for stream, to in ((child.stdout, stdout), (child.stderr, sys.stderr))]
    for relay in relays:
        relay.start()
    return relays


def _relay(stream, to, index: int, gate: _Gate, refused: list) -> None:
    """Copy process `index`'s output lines to `to` as `gate` lets them through, leaving out the
    gloo library's own connection notes (it prints them on stdout, where they would break
    `--json`). Lines are read by a thread of their own, so holding one never holds the child. A
    write that `to` refuses (a closed pipe, a full disk) is kept in `refused`, and the rest is
    read and dropped so that the child never blocks."""
    lines: queue.SimpleQueue = queue.SimpleQueue()

    def read() -> None:
        for line in stream:
            lines.put((time.monotonic(), line))
        lines.put((0.0, None))

    threading.Thread(target=read, daemon=True).start()
    while True:
        read_at, line = lines.get()
        if line is None:
            return
        if line.startswith("[Gloo]") or refused or not gate.lets(index, read_at):
            continue
        try:
            to.write(line)
            to.flush()
        except OSError as exc:
            refused.append(exc)


def _stop(children, grace_s: float = 5.0, hurry=lambda: False) -> None:
    """Terminate the children still running, then kill those that outlive `grace_s`, or all of
    them at once when `hurry()` turns true (a second signal) or a Ctrl-C comes."""
    for c in children:
        if c.poll() is None:
            c.terminate()
    deadline = time.monotonic() + grace_s
    try:
        while any(c.poll() is None for c in children) and time.monotonic() < deadline and not hurry():
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    for c in children:
        if c.poll() is None:
            c.kill()
        c.wait()
