#!/usr/bin/env python
r"""Benchmark: scale-out of landscapes (devices, processes), the streamed store's cost, and the
double pendulum's full 4-D landscape killed and resumed.

Parts (`--parts`, default all), each measured in this one run, on this machine:

* `devices` — one process, the same landscape on a mesh of 1 device and of 2 devices
  (`emp.landscape(..., devices=...)`, the sharded path): wall time after compile, state-steps/s,
  and the ratio. Cases: the pendulum 101×101 (t_e = 0.5 s, Δt = 1 ms, T = 500, Euler and RK4,
  P = 1) and the double pendulum's (θ₁, θ₂) slice 101×101 at Fig. 4's settings (empowerment,
  t_e = 0.5 s, Δt = 0.1 s, P = 40, unit noises, every component observed: d_y = 4).
* `processes` — `empowerment landscape pendulum --grid 201x201 --integrator euler` as 1 process
  with 1 device and as `--processes 2` (1 device each), started the same way; the time is the
  compute wall the command reports (`wall_s`: blocks computed and written, compile included),
  and the whole command's wall time beside it.
* `resume` — the pendulum on a 3000×3000 grid (9·10⁶ states, t_e = 0.5 s, Δt = 10 ms, T = 50,
  RK4): the computation alone (`emp.landscape` over the same blocks, values kept in memory)
  against `compute_landscape` streaming every block to the zarr store and reading what is done
  first; overhead = (streamed − alone) / alone. Then the same run killed (SIGKILL) part way and
  resumed: the time to find the finished blocks.
* `store` — the store's cost alone: the same 3000×3000 landscape as `resume` by
  `compute_landscape` in memory (`store_path=None`) and streamed to a fresh zarr store (blocks
  written from the background `BlockWriter`), alternated `--repeats` times in this process;
  best of each and the overhead (streamed − in memory) / in memory. Not in the default parts.
* `dp4` — `empowerment landscape double-pendulum --slice 0,1,2,3 --grid 41x41x41x41 --dt 0.1
  --power 40` (2 825 761 states): uninterrupted; then again killed part way (SIGKILL) and
  resumed by the same command; the two results compared exactly; peak RSS of each process
  (`getrusage(RUSAGE_CHILDREN)` read after each one alone).

Usage::

    python bench/bench_scale.py                    # all parts (about 10 minutes on 2 cores)
    python bench/bench_scale.py --parts devices,processes --quick
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--parts", default="devices,processes,resume,dp4")
    p.add_argument("--quick", action="store_true", help="smaller grids (a smoke run, not the figures)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--keep", default=None, help="folder to keep the runs' outputs in (default: a temporary one)")
    return p.parse_args(argv)


ARGS = parse_args()
PARTS = [s.strip() for s in ARGS.parts.split(",") if s.strip()]

import empowerment as emp  # noqa: E402

emp.use_cpu_cores(2)
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

from empowerment.experiments import landscape_files as lf  # noqa: E402
from empowerment.measure_spec import MeasureSpec  # noqa: E402

CLI = [sys.executable, "-m", "empowerment"]
WORK = Path(ARGS.keep) if ARGS.keep else Path(tempfile.mkdtemp(prefix="bench-scale-"))
WORK.mkdir(parents=True, exist_ok=True)


def best_of(f, repeats):
    f()  # compile
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def part_devices():
    print("\n## devices: one process, a mesh of 1 device against 2 (after compile, best of "
          f"{ARGS.repeats})\n")
    print("| case | states | T | 1 device | 2 devices | state-steps/s (2) | speed-up | max diff [ulp] |")
    print("|---|---|---|---|---|---|---|---|")
    n = 31 if ARGS.quick else 101
    pend = emp.systems.pendulum()
    dp = emp.systems.double_pendulum()
    cases = [("pendulum, Euler", pend, MeasureSpec(horizon=0.5, dt=1e-3, integrator="euler", power=1.0), 500),
             ("pendulum, RK4", pend, MeasureSpec(horizon=0.5, dt=1e-3, integrator="rk4", power=1.0), 500),
             ("double pendulum (θ₁, θ₂), d_y = 4", dp, MeasureSpec(horizon=0.5, dt=0.1, power=40.0), 5)]
    devs = jax.local_devices()
    for label, system, spec, T in cases:
        fn = spec.bind(system)
        d = spec.model(system).state_dim
        states = emp.state_grid({0: np.linspace(-np.pi, np.pi, n), 1: np.linspace(-np.pi if d == 4 else -8,
                                                                                 np.pi if d == 4 else 8, n)},
                                np.zeros(d)).reshape(-1, d)
        one = best_of(lambda: emp.landscape(fn, states, devices=devs[:1]), ARGS.repeats)
        two = best_of(lambda: emp.landscape(fn, states, devices=devs[:2]), ARGS.repeats)
        a = emp.landscape(fn, states, devices=devs[:1])
        b = emp.landscape(fn, states, devices=devs[:2])
        ulp = float(np.max(np.abs(a - b) / np.spacing(np.abs(a))))
        assert ulp <= 4, f"1 and 2 devices disagree by {ulp} ulp"
        print(f"| {label} | {len(states)} | {T} | {one:.3f} s | {two:.3f} s | {len(states) * T / two:.3g} | "
              f"{one / two:.2f}× | {ulp:.0f} |")


def written_chunks(store: Path, name: str = "empowerment") -> int:
    """Chunk files of the variable `name` in a landscape store (blocks written so far; the
    coordinates have chunk files of their own)."""
    folder = store / name / "c"
    return sum(1 for f in folder.rglob("*") if f.is_file()) if folder.exists() else 0


def kill_when_written(proc, store: Path, blocks: int, timeout: float = 1800.0) -> None:
    """SIGKILL the process group once `blocks` chunk files are in `store` (or at `timeout`)."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if store.exists() and written_chunks(store) >= blocks:
            break
        time.sleep(0.05)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)


def run_cli(argv, env=None, kill_at=None):
    """Run the CLI; returns (rc, stdout, wall, peak RSS of the children so far in MB, stderr).
    `kill_at=(store, blocks)` kills it once that many blocks are written."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    proc = subprocess.Popen(CLI + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})}, start_new_session=True)
    if kill_at is not None:
        kill_when_written(proc, *kill_at)
    out, err = proc.communicate()
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if proc.returncode not in (0, -9) and kill_at is None:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {err.strip()[-400:]}")
    return proc.returncode, out, wall, max(before, peak) / 1024, err


def part_processes():
    n = 101 if ARGS.quick else 601  # compute must outweigh each process's own compile
    print(f"\n## processes: `empowerment landscape pendulum --grid {n}x{n} --integrator euler` "
          "(t_e = 0.5 s, Δt = 1 ms)\n")
    print("| processes × devices | compute wall (wall_s) | whole command | speed-up (wall_s) |")
    print("|---|---|---|---|")
    argv = ["landscape", "pendulum", "--grid", f"{n}x{n}", "--integrator", "euler", "--no-progress", "--json",
            "--force"]
    rows = []
    for label, extra, env in [("1 × 1", [], {"XLA_FLAGS": "--xla_force_host_platform_device_count=1"}),
                              ("2 × 1", ["--processes", "2"], {})]:
        best = None
        for k in range(max(1, ARGS.repeats - 1)):
            out = WORK / f"proc-{label.replace(' ', '')}"
            rc, stdout, wall, _, _ = run_cli(argv + extra + ["--out", str(out)], env)
            r = json.loads(stdout)
            if best is None or r["wall_s"] < best[0]:
                best = (r["wall_s"], wall)
        rows.append((label, *best))
    a = lf._load_written(WORK / "proc-1×1" / "landscape.nc")
    b = lf._load_written(WORK / "proc-2×1" / "landscape.nc")
    assert np.array_equal(a["empowerment"].values, b["empowerment"].values), "1 and 2 processes disagree"
    for label, w, whole in rows:
        print(f"| {label} | {w:.2f} s | {whole:.2f} s | {rows[0][1] / w:.2f}× |")
    print("\n(the two landscapes are bit-identical)")


def part_resume():
    n = 1000 if ARGS.quick else 3000
    pend = emp.systems.pendulum()
    spec = MeasureSpec(horizon=0.5, dt=0.01, power=1.0)
    grid = dict(grid=(n, n))
    plan = lf._plan(pend, spec, **grid)
    evaluate, per_step = lf._evaluator(plan, 1)  # as compute_landscape does: one block per device per call
    rows = plan.rows
    blocks = [(r0, min(r0 + rows, n)) for r0 in range(0, n, rows)]
    print(f"\n## resume: pendulum {n}×{n} ({n * n} states), t_e = 0.5 s, Δt = 10 ms (T = 50), RK4; "
          f"{len(blocks)} blocks of {rows} rows\n")
    evaluate(blocks[:per_step])  # compile
    t = time.perf_counter()
    alone = np.empty((n, n))
    for g in range(0, len(blocks), per_step):
        group = blocks[g:g + per_step]
        group = group + [group[-1]] * (per_step - len(group))
        for (r0, r1), v in zip(group, evaluate(group)):
            alone[r0:r1] = v.reshape(r1 - r0, n)
    t_alone = time.perf_counter() - t
    store = WORK / "resume.zarr"
    shutil.rmtree(store, ignore_errors=True)
    t = time.perf_counter()
    ds = lf.compute_landscape(pend, spec, store_path=store, note=lambda m: None, **grid)
    t_store = time.perf_counter() - t
    streamed = ds["empowerment"].values
    assert np.array_equal(streamed, alone)
    # killed part way (a child process), then resumed here: the time to find the finished blocks
    code = (f"import empowerment as emp, jax; emp.use_cpu_cores(2); jax.config.update('jax_enable_x64', True)\n"
            f"from empowerment.experiments import landscape_files as lf\n"
            f"from empowerment.measure_spec import MeasureSpec\n"
            f"lf.compute_landscape(emp.systems.pendulum(), MeasureSpec(horizon=0.5, dt=0.01, power=1.0), "
            f"store_path={str(WORK / 'killed.zarr')!r}, note=lambda m: None, grid=({n}, {n}))\n")
    shutil.rmtree(WORK / "killed.zarr", ignore_errors=True)
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    kill_when_written(proc, WORK / "killed.zarr", len(blocks) // 2)
    proc.wait()
    st = lf.landscape_store.LandscapeStore(WORK / "killed.zarr", "empowerment", ("theta", "theta_dot"), (n, n), rows)
    t = time.perf_counter()
    todo = st.todo()
    t_scan = time.perf_counter() - t
    t = time.perf_counter()
    resumed = lf.compute_landscape(pend, spec, store_path=WORK / "killed.zarr", note=lambda m: None, **grid)
    t_resumed = time.perf_counter() - t
    assert np.array_equal(resumed["empowerment"].values, alone)
    print("| run | wall | overhead |")
    print("|---|---|---|")
    print(f"| computation alone (in memory) | {t_alone:.2f} s | — |")
    print(f"| streamed to the store (reads what is done, writes every block) | {t_store:.2f} s | "
          f"{(t_store - t_alone) / t_alone:+.1%} |")
    print(f"| killed with {len(blocks) - len(todo)} of {len(blocks)} blocks done, resumed | {t_resumed:.2f} s | "
          f"finding the finished blocks: {t_scan:.2f} s |")
    print("\n(streamed and resumed values equal the in-memory ones exactly)")


def part_store():
    n = 1000 if ARGS.quick else 3000
    pend = emp.systems.pendulum()
    spec = MeasureSpec(horizon=0.5, dt=0.01, power=1.0)
    print(f"\n## store: pendulum {n}×{n} ({n * n} states), T = 50, RK4: in memory vs streamed to zarr, "
          f"alternated, best of {ARGS.repeats}\n")
    times = {"in memory": [], "streamed": []}
    rows = lf.landscape_store.block_rows((n, n), lf.BLOCK_STATES)
    lf.compute_landscape(pend, spec, note=lambda m: None, grid=(2 * rows, n))  # compile: blocks of the same shape
    values = {}
    for _ in range(ARGS.repeats):
        for label in times:
            store = WORK / "store.zarr" if label == "streamed" else None
            if store is not None:
                shutil.rmtree(store, ignore_errors=True)
            t = time.perf_counter()
            ds = lf.compute_landscape(pend, spec, store_path=store, note=lambda m: None, grid=(n, n))
            times[label].append(time.perf_counter() - t)
            values[label] = np.asarray(ds["empowerment"].values)
    assert np.array_equal(values["in memory"], values["streamed"])
    best = {k: min(v) for k, v in times.items()}
    print("| run | best | all |")
    print("|---|---|---|")
    for k, v in times.items():
        print(f"| {k} | {best[k]:.2f} s | {', '.join(f'{t:.2f}' for t in v)} |")
    print(f"\noverhead {(best['streamed'] - best['in memory']) / best['in memory']:+.1%} (load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")


def part_dp4():
    n = 15 if ARGS.quick else 41
    argv = ["landscape", "double-pendulum", "--slice", "0,1,2,3", "--grid", "x".join([str(n)] * 4), "--dt", "0.1",
            "--power", "40", "--no-progress", "--json", "--force"]
    print(f"\n## dp4: `empowerment {' '.join(argv[:-3])}` ({n ** 4} states)\n")
    print("| run | wall (command) | compute wall_s | peak RSS | result |")
    print("|---|---|---|---|---|")
    rc, out, wall, rss, _ = run_cli(argv + ["--out", str(WORK / "dp4-full")])
    r = json.loads(out)
    print(f"| uninterrupted | {wall:.1f} s | {r['wall_s']:.1f} s | {rss:.0f} MB | max {r['max']:.4f} nats |")
    shutil.rmtree(WORK / "dp4-killed", ignore_errors=True)
    rc, _, wall_k, rss_k, _ = run_cli(argv[:-1] + ["--out", str(WORK / "dp4-killed")],
                                      kill_at=(WORK / "dp4-killed" / lf.STORE, r["chunks"] // 2))
    rc, out, wall_r, rss_r, _ = run_cli(argv[:-1] + ["--out", str(WORK / "dp4-killed")])
    r2 = json.loads(out)
    print(f"| killed (SIGKILL) with {r['chunks'] // 2} of {r['chunks']} blocks written | {wall_k:.1f} s | — | "
          f"{rss_k:.0f} MB | — |")
    print(f"| resumed ({r2['resumed_chunks']} of {r2['chunks']} blocks done) | {wall_r:.1f} s | {r2['wall_s']:.1f} s | "
          f"{rss_r:.0f} MB | max {r2['max']:.4f} nats |")
    import xarray as xr

    a = xr.open_zarr(WORK / "dp4-full" / lf.STORE, consolidated=False)["empowerment"].values
    b = xr.open_zarr(WORK / "dp4-killed" / lf.STORE, consolidated=False)["empowerment"].values
    print(f"\nkilled + resumed equals uninterrupted exactly: {bool(np.array_equal(a, b))}")
    print("(peak RSS: the largest of the commands run so far in this part, RUSAGE_CHILDREN)")


def main():
    print(f"machine: {os.cpu_count()} cores; jax {jax.__version__}, {len(jax.local_devices())} host devices; "
          f"outputs in {WORK}")
    for part in PARTS:
        {"devices": part_devices, "processes": part_processes, "resume": part_resume, "store": part_store,
         "dp4": part_dp4}[part]()
        sys.stdout.flush()
    if not ARGS.keep:
        shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    main()
