#!/usr/bin/env python
r"""Benchmark: the pendulum empowerment landscape against a dense sensitivity-matrix baseline.

Setup (the paper's Fig. pendulum): `systems.pendulum()`, a 101×101 grid θ ∈ [−π, π],
θ̇ ∈ [−8, 8]; horizon t_e = 0.5 s at Δt = 10⁻³ s (T = 500 steps, actions at every step, the
final state observed), power P = 1, observation noise σ² = 1, no process noise. Both the
paper's Euler step and the library's default RK4 step are measured.

Rows of the table (all in one process, float64, on the same devices):

* `landscape` — the library's fast path exactly as a user calls it:
  `emp.landscape(lambda x: emp.empowerment(dsys, x, T_e=500, power=1.0), states)`.
  Whatever `landscape` does per call (tracing, compiling, splitting over devices, copying the
  result back) is in its time.
* `compiled once` — the same one-state function, `jax.jit(jax.vmap(fn))` built here, compiled
  once per device on equal (padded) shards of the grid, inputs already on the devices, and
  dispatched asynchronously to every device: the computation alone, so the gap to
  `landscape` is what `landscape` adds per call (splitting, transfers, and any re-tracing or
  re-compiling; see the compiles/call column). Diagnostic only; the targets are judged on
  `landscape`.
* `baseline (cumprod)` — an independent plain-JAX implementation of the paper's recipe, per
  state: the nominal trajectory $\bar x_0..\bar x_{T-1}$ (`lax.scan` of the same step
  function with a = w = 0); step Jacobians $A_k = \partial_x\mathrm{step}$,
  $\tilde B_k = \partial_a\mathrm{step}/\sqrt{\Delta t}$ by `jax.jacfwd` at every $\bar x_k$;
  the transition matrices $\Phi(T, k+1) = A_{T-1}\cdots A_{k+1}$ by one *backward cumulative
  product* (a reverse `lax.scan`: $\Phi(T,T) = I$, $\Phi(T,k) = \Phi(T,k+1)A_k$, T matrix
  products); the full sensitivity row
  $\mathcal F = [\Phi(T,1)\tilde B_0,\ \Phi(T,2)\tilde B_1,\ \dots,\ \Phi(T,T)\tilde B_{T-1}]$
  (d_x × T·d_a = 2 × 500, forward column order; the paper's reverse order has the same
  singular values); whitening $L^{-1}C\mathcal F$ with $R = LL^\top$ (here R = I, C = I);
  `jnp.linalg.svd` (singular values only, one LAPACK call per state through `lax.map`: a
  vmapped, batched SVD can deadlock jaxlib's CPU thread pool when several host devices reach
  it at once); water-filling over $s_i^2$ with budget P.
  Everything but the SVD is `jax.vmap`ped; the whole is `jax.jit`ted and run on a subset of the grid (default 1024 states, spread over
  the same devices), scaled to state-steps per second.
* `baseline (naive)` — the same, but every $\Phi(T, r+1)$ formed separately by its own chain
  of Jacobian products ($T(T-1)/2$ 2×2 products per state, $O(T^2)$), the literal reading of
  eq. (LinRespMat). Smaller subset (default 64 states). Reported for context only.

Both baselines are checked against `landscape` on their subsets (assert: max relative
difference ≤ 1e-9).

Timings: the first call and at least 5 steady-state calls; "compile s" = first − best steady
call; run s = best / median steady call; state-steps/s = states · T / best. "CPU s" is the
process CPU time (all threads) of the cheapest steady call: on a machine shared with other
jobs the wall-clock time is inflated while CPU s is not, and the script then also prints the
idle-machine estimate CPU s ÷ devices (labelled as an estimate). The number of XLA
compilations inside each steady call is counted (jax.monitoring), so a path that recompiles
every call is visible. Peak memory: `getrusage(RUSAGE_SELF).ru_maxrss` for each phase (reset
between phases through /proc/self/clear_refs where the kernel allows it, else the process
peak so far), and XLA's `memory_analysis()` of the compiled per-device function
(arguments + outputs + temporaries).

Usage::

    python bench/bench_landscape.py              # all cores as JAX host devices
    python bench/bench_landscape.py --devices 1  # one device (one core) for comparison
    python bench/bench_landscape.py --quick      # 21×21 grid, fewer baseline states
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--devices", type=int, default=None,
                   help="number of JAX host devices (default: os.cpu_count())")
    p.add_argument("--quick", action="store_true", help="21×21 grid and small baseline subsets")
    p.add_argument("--grid", type=int, default=None, help="grid points per axis (default 101, quick 21)")
    p.add_argument("--steps", type=int, default=500, help="horizon T in steps of dt = 1e-3 s (default 500)")
    p.add_argument("--repeats", type=int, default=7, help="steady-state calls per row (at least 5)")
    p.add_argument("--baseline-states", type=int, default=None, help="states for the cumprod baseline (default 1024, quick 128)")
    p.add_argument("--naive-states", type=int, default=None, help="states for the naive O(T^2) baseline (default 64, quick 16; 0 skips)")
    p.add_argument("--integrators", default="euler,rk4", help="comma-separated: euler, rk4")
    args = p.parse_args(argv)
    args.repeats = max(5, args.repeats)
    args.grid = args.grid or (21 if args.quick else 101)
    args.baseline_states = args.baseline_states or (128 if args.quick else 1024)
    if args.naive_states is None:
        args.naive_states = 16 if args.quick else 64
    args.integrators = [s.strip() for s in args.integrators.split(",") if s.strip()]
    return args


ARGS = parse_args()

# ---------------------------------------------------------------- devices, before JAX starts
# `import empowerment` imports jax but does not start its backend, so `use_cpu_cores` (JAX's
# `jax_num_cpu_devices` setting) still works here; it says False once the backend is up or
# when XLA_FLAGS already forces a device count.
from empowerment.devices import use_cpu_cores  # noqa: E402

_flags_before = os.environ.get("XLA_FLAGS", "")
_requested = (os.cpu_count() or 1) if ARGS.devices is None else ARGS.devices
_set = use_cpu_cores(_requested)
_device_notes = [f"use_cpu_cores({_requested}) -> {_set}"]

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402

# ---------------------------------------------------------------- instrumentation

_COMPILES = {"n": 0, "s": 0.0}


def _on_duration(event, duration, **_):
    if event == "/jax/core/compile/backend_compile_duration":
        _COMPILES["n"] += 1
        _COMPILES["s"] += duration


jax.monitoring.register_event_duration_secs_listener(_on_duration)


def _reset_peak_rss() -> bool:
    """Reset the kernel's RSS high-water mark (Linux ≥ 4.0); False if not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _maxrss_mb() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _xla_mb(compiled) -> float | None:
    try:
        m = compiled.memory_analysis()
        return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
                - m.alias_size_in_bytes) / 2**20
    except Exception:
        return None


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def timed(run, repeats: int, label: str = ""):
    """First call and `repeats` steady calls of `run()` (which must block until done)."""
    log(f"{label}: first call")
    peak_reset = _reset_peak_rss()
    c0 = dict(_COMPILES)
    t = time.perf_counter()
    out = run()
    first = time.perf_counter() - t
    first_compiles = _COMPILES["n"] - c0["n"]
    times, cpus, n_comp, s_comp = [], [], [], []
    log(f"{label}: first call {first:.3f} s; {repeats} steady calls")
    for _ in range(repeats):
        c0 = dict(_COMPILES)
        t, cpu = time.perf_counter(), time.process_time()
        run()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - cpu)
        n_comp.append(_COMPILES["n"] - c0["n"])
        s_comp.append(_COMPILES["s"] - c0["s"])
    best = min(times)
    return dict(out=out, first=first, best=best, median=float(np.median(times)), cpu=min(cpus),
                compile=max(first - best, 0.0), first_compiles=first_compiles,
                steady_compiles=float(np.mean(n_comp)), steady_compile_s=float(np.mean(s_comp)),
                rss=_maxrss_mb(), rss_reset=peak_reset)


# ---------------------------------------------------------------- spreading a batch over devices

def shard(flat: np.ndarray, devices):
    """Equal shards (the last state repeated as padding), one committed to each device."""
    n = len(flat)
    per = -(-n // len(devices))
    padded = np.concatenate([flat, np.repeat(flat[-1:], per * len(devices) - n, axis=0)])
    return [jax.device_put(padded[i * per:(i + 1) * per], d) for i, d in enumerate(devices)], n


def run_sharded(batched, shards, n):
    outs = [batched(s) for s in shards]  # asynchronous: all devices run at once
    return np.concatenate([np.asarray(o) for o in outs])[:n]


# ---------------------------------------------------------------- the baselines (independent)

def water_fill(gains, power):
    """Capacity ½Σ ln(1 + ρ_i σ_i) with σ_i = (ν − 1/ρ_i)⁺, Σσ_i = P (sorted closed form)."""
    g = jnp.sort(gains)[::-1]
    pos = g > 0
    inv = jnp.where(pos, 1.0 / jnp.where(pos, g, 1.0), jnp.inf)
    k = jnp.arange(1, g.shape[0] + 1, dtype=g.dtype)
    nu = (power + jnp.cumsum(jnp.where(pos, inv, 0.0))) / k
    n_act = jnp.sum(pos & (nu > inv))
    level = nu[jnp.maximum(n_act - 1, 0)]
    act = jnp.arange(g.shape[0]) < n_act
    return 0.5 * jnp.sum(jnp.where(act, jnp.log(jnp.where(act, level * g, 1.0)), 0.0))


def make_baseline(dsys, T: int, power: float, R, naive: bool):
    """A batch of states (N, d_x) → empowerment (N,), through each state's explicit
    2 × T sensitivity row and its SVD."""
    d, da, dw = dsys.state_dim, dsys.action_dim, dsys.noise_dim
    C = jnp.asarray(dsys.observation, dtype=float)
    R = jnp.asarray(R, dtype=float)
    zero_w = jnp.zeros(dw)

    def step(x, a):
        return dsys.step(x, a, zero_w, dsys.params)

    def one(x0):
        zero_a = jnp.zeros(da, x0.dtype)

        def advance(x, _):
            return step(x, zero_a), x

        _, xs = jax.lax.scan(advance, x0, None, length=T)              # x̄_0 .. x̄_{T-1}
        A, B = jax.vmap(jax.jacfwd(step, argnums=(0, 1)))(xs, jnp.zeros((T, da), x0.dtype))
        B = B / math.sqrt(dsys.dt)                                      # B̃_k (power-normalized)
        eye = jnp.eye(d, dtype=x0.dtype)
        if naive:
            # Φ(T, r+1) = A_{T-1} ⋯ A_{r+1} for every r separately: all T chains advance
            # together, chain r takes A_k only for k > r (T² masked 2×2 products).
            r = jnp.arange(T)

            def chain(Phi, kA):
                k, Ak = kA
                return jnp.where((k > r)[:, None, None], Ak @ Phi, Phi), None

            Phi, _ = jax.lax.scan(chain, jnp.broadcast_to(eye, (T, d, d)), (jnp.arange(T), A))
        else:
            # Backward cumulative product: carry P = Φ(T, k+1), emit it, then P ← P A_k.
            def back(P, Ak):
                return P @ Ak, P

            _, Phi = jax.lax.scan(back, eye, A, reverse=True)           # Phi[k] = Φ(T, k+1)
        blocks = Phi @ B                                                # (T, d, da): Φ(T,k+1) B̃_k
        F = jnp.transpose(blocks, (1, 0, 2)).reshape(d, T * da)         # [Φ(T,1)B̃_0 … Φ(T,T)B̃_{T-1}]
        L = jnp.linalg.cholesky(R)
        return jax.scipy.linalg.solve_triangular(L, C @ F, lower=True)  # whitened L⁻¹ C F

    def batched(x0s):
        Fw = jax.vmap(one)(x0s)
        # One LAPACK SVD per state (lax.map), not one batched call: with several CPU devices
        # a batched SVD (jaxlib's ParallelBatchMap, which waits on the shared intra-op pool
        # from inside a pool thread) can deadlock when all devices reach it at once.
        s = jax.lax.map(lambda f: jnp.linalg.svd(f, compute_uv=False), Fw)
        return jax.vmap(water_fill, in_axes=(0, None))(s**2, power)

    return batched


# ---------------------------------------------------------------- one integrator

def bench_integrator(method: str, states: np.ndarray, T: int, devices, rows: list):
    dsys = emp.discretize(emp.systems.pendulum(), dt=1e-3, method=method)
    flat = states.reshape(-1, states.shape[-1])
    n = len(flat)
    power, obs_noise = 1.0, 1.0

    def fn(x):
        return emp.empowerment(dsys, x, T_e=T, power=power, obs_noise=obs_noise, process_noise=0.0)

    def row(name, n_states, r, xla_mb=None, note=""):
        rate = n_states * T / r["best"]
        rows.append(dict(integrator=method, method=name, states=n_states, compile=r["compile"],
                         best=r["best"], median=r["median"], rate=rate, rss=r["rss"], cpu=r["cpu"],
                         rss_reset=r["rss_reset"], xla_mb=xla_mb, steady_compiles=r["steady_compiles"],
                         steady_compile_s=r["steady_compile_s"], first_compiles=r["first_compiles"],
                         note=note))
        return rate

    # 1. the library's landscape, as a user calls it
    r_land = timed(lambda: emp.landscape(fn, states), ARGS.repeats, f"{method} landscape")
    values = np.asarray(r_land["out"]).reshape(-1)
    shards, _ = shard(flat, devices)
    batched = jax.jit(jax.vmap(fn))
    xla_fast = _xla_mb(batched.lower(shards[0]).compile())
    rate_land = row("landscape", n, r_land, xla_fast)

    # 2. the same function compiled once, spread over the same devices
    r_once = timed(lambda: run_sharded(batched, shards, n), ARGS.repeats, f"{method} compiled once")
    diff_once = float(np.max(np.abs(r_once["out"] - values)))
    rate_once = row("compiled once", n, r_once, xla_fast, f"max|Δ| vs landscape {diff_once:.1e}")

    # 3. baselines on evenly spaced subsets of the grid, same devices
    results = dict(values=values, rate_land=rate_land, rate_once=rate_once)
    for name, naive, m in (("baseline (cumprod)", False, ARGS.baseline_states),
                           ("baseline (naive)", True, ARGS.naive_states)):
        if m <= 0:
            continue
        idx = np.unique(np.linspace(0, n - 1, min(m, n)).round().astype(int))
        bshards, nb = shard(flat[idx], devices)
        bfun = jax.jit(make_baseline(dsys, T, power, obs_noise * np.eye(dsys.observed_dim), naive))
        r_b = timed(lambda: run_sharded(bfun, bshards, nb), ARGS.repeats, f"{method} {name}")
        ref = values[idx]
        rel = float(np.max(np.abs(r_b["out"] - ref) / np.maximum(np.abs(ref), 1e-300)))
        rate_b = row(name, nb, r_b, _xla_mb(bfun.lower(bshards[0]).compile()),
                     f"max rel diff vs landscape {rel:.1e}")
        assert rel <= 1e-9, f"{method} {name}: max relative difference {rel:.3e} > 1e-9"
        results["naive" if naive else "cumprod"] = dict(rate=rate_b, rel=rel, states=nb)
    return results


# ---------------------------------------------------------------- main

def main():
    devices = jax.local_devices()
    th = np.linspace(-np.pi, np.pi, ARGS.grid)
    om = np.linspace(-8.0, 8.0, ARGS.grid)
    states = emp.state_grid({0: th, 1: om}, [0.0, 0.0])
    T = ARGS.steps
    n = states.shape[0] * states.shape[1]

    print("== empowerment landscape benchmark: pendulum, P = 1, obs noise 1, no process noise")
    print(f"grid {ARGS.grid}×{ARGS.grid} = {n} states (θ ∈ [−π, π], θ̇ ∈ [−8, 8]), T = {T} steps of "
          f"dt = 1e-3 s (t_e = {T * 1e-3:g} s) -> {n * T:.3e} state-steps per landscape")
    print(f"jax {jax.__version__}, float64 = {jax.config.jax_enable_x64}, os.cpu_count() = {os.cpu_count()}")
    print(f"XLA_FLAGS: {_flags_before!r}")
    for note in _device_notes:
        print(note)
    print(f"jax.devices() = {jax.devices()}")
    print(f"devices used: {len(devices)} (requested {_requested})"
          + ("" if len(devices) == _requested else "  <-- MISMATCH"))
    load0 = os.getloadavg()
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}"
          + ("  (other processes are using the CPUs: timings will be noisy/slow)"
             if load0[0] > 0.5 else ""))
    print(f"steady state: best and median of {ARGS.repeats} calls after the first")
    print()

    rows, results = [], {}
    for method in ARGS.integrators:
        results[method] = bench_integrator(method, states, T, devices, rows)

    head = (f"{'integrator':<10} {'method':<19} {'states':>6} {'compile s':>9} {'best s':>8} "
            f"{'median s':>8} {'CPU s':>7} {'M st-steps/s':>12} {'× baseline':>10} {'peak RSS MB':>11} "
            f"{'XLA MB/dev':>10} {'compiles/call':>13}")
    print(head)
    print("-" * len(head))
    for r in rows:
        base = results[r["integrator"]].get("cumprod")
        ratio = r["rate"] / base["rate"] if base else float("nan")
        xla = f"{r['xla_mb']:.2f}" if r["xla_mb"] is not None else "n/a"
        comp = f"{r['steady_compiles']:.0f} ({r['steady_compile_s']:.2f}s)"
        print(f"{r['integrator']:<10} {r['method']:<19} {r['states']:>6} {r['compile']:>9.3f} "
              f"{r['best']:>8.4f} {r['median']:>8.4f} {r['cpu']:>7.3f} {r['rate'] / 1e6:>12.2f} {ratio:>10.1f} "
              f"{r['rss']:>11.0f} {xla:>10} {comp:>13}")
    print()
    for r in rows:
        if r["note"]:
            print(f"  {r['integrator']:<6} {r['method']:<19} {r['note']}")
    reset_ok = all(r["rss_reset"] for r in rows)
    print(f"  peak RSS: ru_maxrss per row ({'reset before each row' if reset_ok else 'process peak so far; reset not permitted'});"
          f" XLA MB/dev: memory_analysis() args+outputs+temps of one device's compiled function")
    print("  compile s = first call − best steady call; compiles/call = XLA compilations inside each steady call")
    print(f"  CPU s = least process CPU time (all threads) of a steady call; on an idle machine with "
          f"{len(devices)} device(s) busy, best s ≈ CPU s / {len(devices)} or less")
    print()

    print("== targets (judged on `landscape`, the library call; baseline = cumprod)")
    full = ARGS.grid == 101 and T == 500
    if not full:
        print("  (not the 101×101, T = 500 configuration: indicative only)")
    for method, res in results.items():
        rate = res["rate_land"]
        t_land = n * T / rate
        ok_rate = rate >= 5e7
        line = (f"  {method:<6} {rate / 1e6:8.2f} M state-steps/s (landscape {t_land:.3f} s): "
                f">= 5e7 {'MET' if ok_rate else 'NOT MET'}")
        if "cumprod" in res:
            ratio = rate / res["cumprod"]["rate"]
            line += f"; {ratio:.1f}× baseline: >= 100× {'MET' if ratio >= 100 else 'NOT MET'}"
        print(line)
        land_row = next(r for r in rows if r["integrator"] == method and r["method"] == "landscape")
        if load0[0] > 0.5:
            est = n * T / (land_row["cpu"] / len(devices))
            print(f"         machine was loaded: optimistic idle-machine estimate from CPU time "
                  f"{est / 1e6:.1f} M state-steps/s (states·T ÷ (CPU s ÷ {len(devices)} devices); not a measurement)")
        once = res["rate_once"]
        extra = f"         compiled once: {once / 1e6:.2f} M state-steps/s ({n * T / once:.3f} s)"
        if "cumprod" in res:
            extra += f", {once / res['cumprod']['rate']:.1f}× baseline"
        if "naive" in res:
            extra += f"; landscape is {rate / res['naive']['rate']:.0f}× the naive O(T²) baseline"
        print(extra)
    load1 = os.getloadavg()
    print(f"\nload average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")


if __name__ == "__main__":
    main()
