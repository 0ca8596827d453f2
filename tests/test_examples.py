"""Every script in examples/ runs as its docstring documents it (in a fresh process, from the
repository root), writes what it says it writes, and keeps its reader informed: it prints
within 5 s of starting and is never silent for more than 10 s (progress goes to stderr, results
to stdout; either counts as output).

How the progress is measured: each run's stdout and stderr are read as they come, with
PYTHONUNBUFFERED=1 so that a line reaches the pipe when it is printed, as it reaches a terminal.
The first output is the first byte on either stream; a silence is the time between two reads,
or between the start and the first read, or the last read and the exit. Bounds:

- first output within FIRST_OUTPUT_S = 5 s, with no allowance: every example prints its first
  line before importing JAX (0.04-0.12 s after start-up, measured under a load average of 4-5;
  the imports alone take 2-6 s with the machine's load);
- silence at most SILENCE_S = 10 s, with no allowance either: each example says what it is
  doing before each long step and `examples/_heartbeat.py` repeats it every 3 s while nothing
  else is printed (compiles and computations release the GIL), so a loaded machine lengthens the
  steps but not the silences (about 3.3 s at most, measured).
"""

import itertools
import os
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FIRST_OUTPUT_S, SILENCE_S = 5.0, 10.0
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def run(*argv, timeout=600):
    """Run `python *argv` from the repository root; check exit 0, no traceback, the first output
    and the longest silence; return its stdout."""
    proc = subprocess.Popen([sys.executable, *argv], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    start, reads = time.monotonic(), []  # (time, stream, bytes), appended by two readers

    def pump(stream, name):
        for chunk in iter(lambda: os.read(stream.fileno(), 65536), b""):
            reads.append((time.monotonic(), name, chunk))

    readers = [threading.Thread(target=pump, args=(proc.stdout, "out")),
               threading.Thread(target=pump, args=(proc.stderr, "err"))]
    for reader in readers:
        reader.start()
    try:
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for reader in readers:
            reader.join()
    end = time.monotonic()
    out = b"".join(chunk for _, name, chunk in reads if name == "out").decode(errors="replace")
    err = b"".join(chunk for _, name, chunk in reads if name == "err").decode(errors="replace")
    assert proc.returncode == 0, err[-2000:]
    assert "Traceback" not in err
    times = sorted(t for t, _, _ in reads)
    assert times, f"{argv[0]} printed nothing"
    assert times[0] - start <= FIRST_OUTPUT_S, f"{argv[0]}: first output after {times[0] - start:.1f} s"
    marks = [start, *times, end]
    gaps = [(b - a, a - start) for a, b in itertools.pairwise(marks)]
    longest, at = max(gaps)
    assert longest <= SILENCE_S, f"{argv[0]}: silent for {longest:.1f} s from {at:.1f} s"
    return out


def test_every_example_is_tested_here():
    tested = {"compare_measures.py", "gym_pendulum.py", "lqr_hold_region.py", "mujoco_pendulum.py",
              "own_system.py", "sweep_parameter.py", "settings.toml",
              "rl_intrinsic_pendulum.py",  # here its first output; tests/test_rl.py runs its pieces (a full run trains for minutes)
              "_heartbeat.py"}  # not an example: the examples' progress lines
    assert {p.name for p in EXAMPLES.iterdir() if p.suffix in (".py", ".toml")} == tested


@pytest.mark.parametrize("script", sorted(p.name for p in EXAMPLES.glob("*.py") if not p.name.startswith("_")))
def test_example_prints_at_once(script):
    # Only the first output: the example is stopped as soon as it has printed (a few tenths of a
    # second each), so this covers examples whose full run is not tested or needs an extra.
    proc = subprocess.Popen([sys.executable, f"examples/{script}"], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        start = time.monotonic()
        ready, _, _ = select.select([proc.stdout], [], [], FIRST_OUTPUT_S)
        waited = time.monotonic() - start
        first = os.read(proc.stdout.fileno(), 4096) if ready else b""
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert ready and first, f"{script} printed nothing in {FIRST_OUTPUT_S:g} s"
    assert b"Traceback" not in first, first.decode(errors="replace")
    assert waited <= FIRST_OUTPUT_S


def test_own_system_writes_its_landscape_and_its_cli_form_runs(tmp_path):
    out = run("examples/own_system.py", str(tmp_path / "own"))
    assert "landscape.png" in out and (tmp_path / "own" / "landscape.nc").stat().st_size > 0
    r = subprocess.run([sys.executable, "-m", "empowerment.cli", "landscape", "examples/own_system.py:system", "--dt",
                        "0.01", "--range=-2,2,-2,2", "--grid", "21x21", "--out", str(tmp_path / "cli"), "--quiet"],
                       check=False, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "loading JAX" not in r.stderr  # the example's progress line is the script's, not the module's
    assert (tmp_path / "cli" / "landscape.png").stat().st_size > 0


def test_compare_measures_writes_its_figure(tmp_path):
    run("examples/compare_measures.py", str(tmp_path / "cm"))
    assert any(p.suffix == ".png" for p in (tmp_path / "cm").iterdir())


def test_sweep_parameter_prints_a_row_per_length():
    out = run("examples/sweep_parameter.py")
    assert out.count("\n") >= 3


def test_gym_pendulum_swings_up_and_reports_the_intrinsic_reward():
    pytest.importorskip("gymnasium")
    out = run("examples/gym_pendulum.py")
    assert "empowerment" in out


def test_lqr_hold_region_prints_each_system():
    out = run("examples/lqr_hold_region.py")
    for name in ("pendulum", "double-pendulum", "cart-pole"):
        assert name in out


def test_mujoco_pendulum_runs_a_short_episode():
    pytest.importorskip("mujoco")
    out = run("examples/mujoco_pendulum.py", "--duration", "0.2")
    assert "MuJoCo" in out and "built-in" in out
