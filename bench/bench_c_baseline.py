#!/usr/bin/env python
r"""Benchmark: the library's pendulum landscape against a plain C loop (OpenMP, libm).

The same configuration as `bench_landscape.py`: `systems.pendulum()` (m = l = 1, g = 9.81), a
101×101 grid θ ∈ [−π, π], θ̇ ∈ [−8, 8]; horizon t_e = 0.5 s at Δt = 10⁻³ s (T = 500 steps,
actions at every step, the final state observed), power P = 1, observation noise σ² = 1, no
process noise; Euler and RK4 steps.

* `library` — `emp.landscape(lambda x: emp.empowerment(dsys, x, T_e=T, power=P,
  obs_noise=σ², process_noise=0.0), states)` on this process's XLA host devices
  (`emp.use_cpu_cores()` first thing: one device per core).
* `C -O3` / `C -O3 -march=native` — `c_baseline/pendulum_landscape.c` compiled here with
  `gcc -O3 -fopenmp` (and with `-march=native` added), run with `OMP_NUM_THREADS` = the number
  of cores. Per state it computes what the library computes: the nominal trajectory, the step
  Jacobians A_k and B̃_k = ∂_a step/√Δt (derived by hand), the Gramian recursion
  G ← A G Aᵀ + B̃ B̃ᵀ, the closed-form 2×2 eigenvalues of G/σ² and exact water-filling with
  budget P (nats); libm `sin`/`cos`; an OpenMP parallel-for over the states. It times each
  full landscape itself (`omp_get_wtime`), so process start-up is not counted.

The C values must agree with the library's to 1e-9 relative (assert). Timings: the library
after its first (compiling) call and the C program are run alternately in `--rounds` rounds of
`--repeats` calls each, so that both see the same load; best and median over all calls are
reported. "CPU s" is the CPU time (all threads) per landscape: the library's least per call,
the C program's total over its process divided by its runs (start-up included). On a machine
shared with other jobs the wall-clock times are inflated, CPU s much less so.

Usage::

    python bench/bench_c_baseline.py                 # 101×101, T = 500, Euler and RK4
    python bench/bench_c_baseline.py --quick         # 21×21 grid
    python bench/bench_c_baseline.py --integrators rk4 --rounds 5
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# ---------------------------------------------------------------- devices, before JAX starts
import empowerment as emp  # imports jax without starting its backend

CORES_SET = emp.use_cpu_cores()

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "c_baseline" / "pendulum_landscape.c"
TOLERANCE = 1e-9  # max relative difference C vs library

# The configuration (bench_landscape.py's): pendulum defaults, grid, horizon, budget, noise.
M, L, G = 1.0, 1.0, 9.81
THETA = (-np.pi, np.pi)
OMEGA = (-8.0, 8.0)
DT = 1e-3
POWER = 1.0
SIGMA2 = 1.0


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", type=int, default=None, help="grid points per axis (default 101, quick 21)")
    p.add_argument("--quick", action="store_true", help="21×21 grid")
    p.add_argument("--steps", type=int, default=500, help="horizon T in steps of dt = 1e-3 s (default 500)")
    p.add_argument("--repeats", type=int, default=5, help="timed calls per round and implementation (default 5)")
    p.add_argument("--rounds", type=int, default=3, help="alternating rounds library / C (default 3)")
    p.add_argument("--integrators", default="euler,rk4", help="comma-separated: euler, rk4")
    p.add_argument("--threads", type=int, default=None, help="OMP_NUM_THREADS for C (default: os.cpu_count())")
    p.add_argument("--no-native", action="store_true", help="skip the -march=native build")
    args = p.parse_args(argv)
    args.grid = args.grid or (21 if args.quick else 101)
    args.threads = args.threads or (os.cpu_count() or 1)
    args.integrators = [s.strip() for s in args.integrators.split(",") if s.strip()]
    return args


# ---------------------------------------------------------------- the C program

def compile_c(out_dir: Path, native: bool) -> Path:
    """Compile the C baseline with `gcc -O3 [-march=native] -fopenmp`; returns the binary."""
    exe = out_dir / ("pendulum_landscape_native" if native else "pendulum_landscape")
    cmd = ["gcc", "-O3", *(["-march=native"] if native else []), "-fopenmp", "-o", str(exe),
           str(C_SOURCE), "-lm"]
    subprocess.run(cmd, check=True)
    return exe


def run_c(exe: Path, method: str, n: int, T: int, repeats: int, threads: int, out_file: Path):
    """Run `repeats` landscapes in one process: (wall times [s], CPU s per landscape, values)."""
    argv = [str(exe), method, str(n), repr(THETA[0]), repr(THETA[1]), str(n), repr(OMEGA[0]),
            repr(OMEGA[1]), str(T), repr(DT), repr(M), repr(L), repr(G), repr(POWER), repr(SIGMA2),
            str(repeats), str(out_file)]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(argv, check=True, capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime) / repeats
    times = [float(line.split()[2]) for line in proc.stdout.splitlines() if line.startswith("run ")]
    values = np.fromfile(out_file, dtype=np.float64).reshape(n, n)
    return times, cpu, values


# ---------------------------------------------------------------- the library

def library_runner(method: str, states: np.ndarray, T: int):
    dsys = emp.discretize(emp.systems.pendulum(), dt=DT, method=method)

    def fn(x):  # one object for all calls: landscape reuses its compiled program
        return emp.empowerment(dsys, x, T_e=T, power=POWER, obs_noise=SIGMA2, process_noise=0.0)

    def run():
        return emp.landscape(fn, states)

    return run


def time_library(run, repeats: int):
    times, cpus, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = run()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return times, min(cpus), out


# ---------------------------------------------------------------- main

def main():
    args = parse_args()
    n, T = args.grid, args.steps
    states = emp.state_grid({0: np.linspace(*THETA, n), 1: np.linspace(*OMEGA, n)}, [0.0, 0.0])
    steps_total = n * n * T
    load0 = os.getloadavg()
    print("== pendulum landscape: library vs plain C (OpenMP, libm sin/cos)")
    print(f"grid {n}×{n} = {n * n} states, T = {T} steps of dt = {DT:g} s -> {steps_total:.3e} state-steps; "
          f"P = {POWER:g}, obs noise {SIGMA2:g}, no process noise")
    print(f"jax {jax.__version__}, use_cpu_cores() -> {CORES_SET}, devices {len(jax.devices())}, "
          f"os.cpu_count() = {os.cpu_count()}, OMP_NUM_THREADS = {args.threads}")
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}"
          + ("  (other processes are using the CPUs: timings are noisy/inflated)" if load0[0] > 0.5 else ""))
    gcc = subprocess.run(["gcc", "--version"], check=True, capture_output=True, text=True).stdout.splitlines()[0]
    print(f"compiler: {gcc}")

    tmp = Path(tempfile.mkdtemp(prefix="emp_c_baseline_"))
    try:
        builds = [("C -O3", compile_c(tmp, native=False))]
        if not args.no_native:
            builds.append(("C -O3 -march=native", compile_c(tmp, native=True)))
        rows = []
        for method in args.integrators:
            run = library_runner(method, states, T)
            t0 = time.perf_counter()
            first = run()
            first_s = time.perf_counter() - t0
            lib_times, lib_cpu = [], float("inf")
            c_res = {name: {"times": [], "cpu": float("inf"), "values": None} for name, _ in builds}
            for _ in range(args.rounds):
                times, cpu, values = time_library(run, args.repeats)
                lib_times += times
                lib_cpu = min(lib_cpu, cpu)
                for name, exe in builds:
                    times, cpu, cvals = run_c(exe, method, n, T, args.repeats, args.threads,
                                              tmp / f"{method}.bin")
                    r = c_res[name]
                    r["times"] += times
                    r["cpu"] = min(r["cpu"], cpu)
                    r["values"] = cvals
            lib_values = np.asarray(values).reshape(n, n)
            assert np.array_equal(lib_values, np.asarray(first).reshape(n, n)), "library not deterministic"
            rows.append({"method": method, "impl": "library", "times": lib_times, "cpu": lib_cpu, "rel": None,
                         "note": f"first call {first_s:.2f} s (compile)"})
            for name, _ in builds:
                r = c_res[name]
                rel = float(np.max(np.abs(r["values"] - lib_values) / np.abs(lib_values)))
                rows.append({"method": method, "impl": name, "times": r["times"], "cpu": r["cpu"], "rel": rel, "note": ""})
                assert rel <= TOLERANCE, f"{method} {name}: max relative difference {rel:.3e} > {TOLERANCE:g}"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    head = (f"{'integrator':<10} {'implementation':<20} {'best s':>8} {'median s':>8} {'CPU s':>7} "
            f"{'M st-steps/s':>12} {'library/C':>9} {'max rel diff':>12}")
    print()
    print(head)
    print("-" * len(head))
    for r in rows:
        best = min(r["times"])
        lib_best = min(next(x for x in rows if x["method"] == r["method"] and x["impl"] == "library")["times"])
        ratio = "" if r["impl"] == "library" else f"{lib_best / best:9.2f}"
        rel = "" if r["rel"] is None else f"{r['rel']:12.1e}"
        print(f"{r['method']:<10} {r['impl']:<20} {best:8.4f} {float(np.median(r['times'])):8.4f} "
              f"{r['cpu']:7.3f} {steps_total / best / 1e6:12.1f} {ratio:>9} {rel:>12}")
    print()
    print(f"  best / median of {args.rounds} rounds × {args.repeats} calls, alternating library and C; "
          f"library/C = library best ÷ C best (< 1: the library is faster)")
    for r in rows:
        if r["note"]:
            print(f"  {r['method']:<6} {r['impl']}: {r['note']}")
    load1 = os.getloadavg()
    print(f"load average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
