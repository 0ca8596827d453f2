"""Processes, signals and the process-level failures (issue 23): each is exactly one line on
stderr starting with "empowerment" (or, for a reader of stdout that went away, none) and a
stated exit code, never a traceback, an orphan or a hang.

Most checks run the real program (`python -m empowerment`, ~2-4 s each: the JAX import);
those that run at once start their processes together. The ones that wait on `--processes 2`
(two more JAX imports and a distributed start) are marked slow. Which process catches which
signal is read from Linux's /proc (`SigCgt`), so a signal is sent only once the program's
handler is in place, never during Python's start-up.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import pytest

from empowerment import distributed
from empowerment.cli import main

CLI = [sys.executable, "-m", "empowerment"]
#: A landscape that computes for about a minute on this machine: long enough to be signalled.
LONG = ["landscape", "pendulum", "--grid", "2000x2000", "--quiet"]

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the processes from /proc")


@pytest.fixture
def backend_started():
    """JAX's backend running before an in-process `main` call, so that its `use_cpu_cores`
    cannot change this worker's device count under the test files that follow."""
    jax.devices()


def _one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("empowerment") and "Traceback" not in err, err
    return lines[0]


def _start(argv, env=None, **kw) -> subprocess.Popen:
    kw.setdefault("stdout", subprocess.PIPE)
    return subprocess.Popen(CLI + list(argv), stderr=subprocess.PIPE, text=True, env={**os.environ, **(env or {})},
                            **kw)


def _wait_for(condition, what: str, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"waited {timeout_s} s for {what}"
        time.sleep(0.05)


def _catches(pid: int, signum: int) -> bool:
    """Whether process `pid` has a handler for `signum` (the `SigCgt` mask of /proc/PID/status)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(mask, 16) >> (signum - 1) & 1)


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]
    except OSError:
        return []


def _gone(pid: int) -> bool:
    """Whether process `pid` has ended (no longer there, or a zombie nobody reaped yet)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] in "ZX"
    except OSError:
        return True


def _process_index(pid: int) -> int:
    environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return int(next(v for v in environ if v.startswith(b"EMPOWERMENT_PROCESS_ID=")).split(b"=")[1])


def _launched(tmp_path) -> tuple[subprocess.Popen, list[int]]:
    """A two-process landscape, once the launcher and both processes handle SIGTERM (running)."""
    p = _start(LONG + ["--processes", "2", "--out", str(tmp_path / "ls")])
    _wait_for(lambda: len(_children(p.pid)) == 2 and all(_catches(c, signal.SIGTERM) for c in _children(p.pid)),
              "two processes with their signal handlers")
    time.sleep(1.0)  # into the run
    return p, _children(p.pid)


# ----------------------------------------------------------------------------- a single run

@linux
@pytest.mark.parametrize("signum", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow)],
                         ids=["SIGTERM", "SIGHUP"])
def test_a_signalled_run_is_one_line_and_exit_1(tmp_path, signum):
    p = _start(LONG + ["--out", str(tmp_path / "ls")])
    _wait_for(lambda: _catches(p.pid, signum), "the run's signal handler")
    time.sleep(1.0)
    p.send_signal(signum)
    _, err = p.communicate(timeout=30)
    line = _one_line(err)
    assert p.returncode == 1 and "rerun the same command" in line, line
    assert ("terminated" if signum == signal.SIGTERM else "hung up") in line


CAUGHT_IN_GC = """
import gc, signal, time
signal.signal(signal.SIGINT, signal.default_int_handler)  # as a foreground process has it (a background job inherits SIGINT ignored, which stays ignored)
from empowerment.cli import reporting
reporting.exit_on_signals(lambda signum: "empowerment: " + reporting.stopped_line(signum))
def collecting(phase, info):
    if phase == "start":
        print("ready", flush=True)  # inside the callback: the Ctrl-C comes here, however loaded the machine
        time.sleep(30)  # a KeyboardInterrupt raised here would be printed as "Exception ignored" and dropped
gc.disable()  # the one collection is this one, in the main thread
gc.callbacks.append(collecting)
gc.collect()
print("went on", flush=True)
"""


def test_ctrl_c_inside_a_gc_callback_still_ends_the_run_at_once():
    # Issue 23: a Ctrl-C that raised KeyboardInterrupt inside JAX's garbage-collection callback
    # was printed as "Exception ignored ... Traceback" and the run went on.
    p = subprocess.Popen([sys.executable, "-c", CAUGHT_IN_GC], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.2)  # into the callback's sleep
    start = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=20)
    assert p.returncode == 1 and "interrupted" in _one_line(err) and out == ""
    assert time.monotonic() - start < 10


# ----------------------------------------------------------------------------- --processes 2

@linux
@pytest.mark.slow  # two processes start and join (about 10 s)
def test_sigterm_to_the_launcher_stops_its_processes(tmp_path):
    p, children = _launched(tmp_path)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 1 and "terminated" in _one_line(err)
    assert all(_gone(c) for c in children)


@linux
@pytest.mark.slow
def test_a_process_killed_by_sigkill_is_named_and_the_others_stopped(tmp_path):
    p, children = _launched(tmp_path)
    second = next(c for c in children if _process_index(c) == 1)
    os.kill(second, signal.SIGKILL)
    _, err = p.communicate(timeout=30)
    line = _one_line(err)
    assert p.returncode == 1 and "process 1 of 2 was killed by SIGKILL" in line, line
    assert all(_gone(c) for c in children)


@linux
@pytest.mark.slow
def test_the_processes_die_with_a_launcher_killed_hard(tmp_path):
    # SIGKILL leaves the launcher no chance to stop them: the kernel does (PR_SET_PDEATHSIG).
    p, children = _launched(tmp_path)
    p.kill()
    p.communicate(timeout=30)
    _wait_for(lambda: all(_gone(c) for c in children), "the orphaned processes to end", timeout_s=15)


# ----------------------------------------------------------------------------- joining

@pytest.mark.parametrize("coordinator", [":1234", "1234", "host:", "host:0", "host:port", "[]:1"])
def test_a_malformed_coordinator_is_one_line_exit_2(coordinator, monkeypatch, capsys, backend_started):
    monkeypatch.setenv(distributed.ENV_COORDINATOR, coordinator)
    monkeypatch.setenv(distributed.ENV_NUM_PROCESSES, "2")
    monkeypatch.setenv(distributed.ENV_PROCESS_ID, "0")
    assert main(["value", "pendulum", "--state", "0,0"]) == 2
    assert "EMPOWERMENT_COORDINATOR" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("timeout", ["0", "-1", "soon", "inf"])
def test_a_malformed_join_timeout_is_one_line_exit_2(timeout, monkeypatch, capsys, backend_started):
    monkeypatch.setenv(distributed.ENV_COORDINATOR, "127.0.0.1:1")
    monkeypatch.setenv(distributed.ENV_NUM_PROCESSES, "2")
    monkeypatch.setenv(distributed.ENV_PROCESS_ID, "1")
    monkeypatch.setenv(distributed.ENV_TIMEOUT, timeout)
    assert main(["value", "pendulum", "--state", "0,0"]) == 2
    assert "EMPOWERMENT_COORDINATOR_TIMEOUT" in _one_line(capsys.readouterr().err)


def test_joining_a_coordinator_that_never_answers_gives_up_in_one_line():
    # Process 0 of 2 starts the coordinator and waits for process 1, which never comes.
    address = f"127.0.0.1:{distributed.free_port()}"
    start = time.monotonic()
    p = _start(["value", "pendulum", "--state", "0,0"], env={distributed.ENV_COORDINATOR: address,
                                                             distributed.ENV_NUM_PROCESSES: "2",
                                                             distributed.ENV_PROCESS_ID: "0",
                                                             distributed.ENV_TIMEOUT: "1"})
    out, err = p.communicate(timeout=60)
    line = _one_line(err)
    assert p.returncode == 1 and out == "" and address in line and "EMPOWERMENT_COORDINATOR_TIMEOUT" in line, line
    assert time.monotonic() - start < 30


# ----------------------------------------------------------------------------- the backend's settings

def test_a_missing_gpu_backend_and_an_unknown_xla_flag_are_one_line_exit_2():
    value = ["value", "pendulum", "--state", "0,0"]
    gpu = _start(value, env={"JAX_PLATFORMS": "cuda"})
    flag = _start(value, env={"XLA_FLAGS": "--bogus_flag=1"})
    for p, words in ((gpu, ("JAX_PLATFORMS=cuda", "no GPU backend", "cpu")), (flag, ("XLA_FLAGS", "--bogus_flag=1"))):
        out, err = p.communicate(timeout=60)
        line = _one_line(err)
        assert p.returncode == 2 and out == "" and all(w in line for w in words), line


# ----------------------------------------------------------------------------- standard output

def test_printing_never_fails_on_an_encoding():
    # The value's line holds "ΔT": a stdout that cannot encode it gets a backslash escape.
    # (Under LC_ALL=C alone Python 3.7+ writes UTF-8: PYTHONIOENCODING=ascii is the hard case.)
    p = _start(["value", "pendulum", "--state", "0,0", "--dt", "0.1", "--horizon", "0.5"],
               env={"PYTHONIOENCODING": "ascii", "LC_ALL": "C"})
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0 and err == "" and "nats" in out and "\\u0394T=0" in out, (out, err)


def test_a_result_that_stdout_refuses_is_one_line_exit_1_and_a_gone_reader_is_quiet(tmp_path):
    with open("/dev/full", "w") as full:
        to_full = _start(["systems"], stdout=full)
    closed = subprocess.Popen(["bash", "-c", 'exec "$@" >&-', "_", *CLI, "systems"], stderr=subprocess.PIPE, text=True)
    reader_gone = _start(["systems"])
    reader_gone.stdout.close()  # before anything is written: the first write meets EPIPE
    _, err = to_full.communicate(timeout=60)
    assert to_full.returncode == 1 and "No space left on device" in _one_line(err)
    _, err = closed.communicate(timeout=60)
    assert closed.returncode == 1 and "standard output is closed" in _one_line(err)
    reader_gone.wait(timeout=60)
    assert reader_gone.returncode == 141 and reader_gone.stderr.read() == ""


# ----------------------------------------------------------------------------- the user's code

USER_CODE = """
import sys
import jax.numpy as jnp
import empowerment as emp

def _gain(x, p):
    return jnp.array([[0.0], [1.0]])

def _quits(x, p):
    sys.exit(0)

def _closes(x, p):
    raise GeneratorExit("closed")

quits = emp.ControlSystem(drift=_quits, gain=_gain, params=None, state_dim=2, action_dim=1)
closes = emp.ControlSystem(drift=_closes, gain=_gain, params=None, state_dim=2, action_dim=1)
"""


@pytest.mark.parametrize("name, words", [("quits", "sys.exit(0)"), ("closes", "GeneratorExit")])
def test_model_code_that_ends_the_program_is_one_line_exit_2(name, words, tmp_path, capsys, backend_started):
    model = tmp_path / "model.py"
    model.write_text(textwrap.dedent(USER_CODE))
    assert main(["value", f"{model}:{name}", "--state", "0,0", "--dt", "0.1", "--horizon", "0.5", "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert words in line and "model.py" in line, line
