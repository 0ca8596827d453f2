"""Benchmark and study of the nonlinear channel check (`empowerment.nonlinear`).

Prints, for the pendulum's empowerment (t_e = 0.5 s, Δt = 1 ms Euler, observation-noise
variance 1, no process noise):

1. the issue's table: upright and hanging at P = 1, 10, 100 (N·m)² s with the CLI's defaults
   (4096 samples in 8 batches, seed 0): linear value, nonlinear estimate ± standard error,
   relative gap, and the wall time of a warm call (the first call's compile time apart);
2. the estimator's bias against the inner sample count n − 1 at upright, P = 100: the nested
   (upper) and contrastive (lower) estimates, each the mean of 8 batches, for n from 16 to 4096;
3. throughput of the relative-gap landscape (41 × 41 states, 512 samples each) beside the
   linear measure's landscape of the same grid in the same process: states/s, rollout
   state-steps/s, compile time, peak RSS.

    python bench/bench_nonlinear.py [--quick]
"""

from __future__ import annotations

import argparse
import resource
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402

SPEC = emp.MeasureSpec(horizon=0.5, dt=1e-3, integrator="euler", obs_noise=1.0, process_noise=0.0)
STATES = {"upright": [0.0, 0.0], "hanging": [np.pi, 0.0]}


def table(pend):
    print("| state | P [(N m)² s] | linear [nats] | nonlinear [nats] | stderr | relative gap | warm wall [s] |")
    print("|---|---|---|---|---|---|---|")
    first = None
    for name, x in STATES.items():
        for P in (1.0, 10.0, 100.0):
            spec = SPEC.replace(power=P)
            c = emp.nonlinear_channel(pend, x, spec, seed=0)
            if first is None:
                first = c.wall_s
                c = emp.nonlinear_channel(pend, x, spec, seed=0)
            print(f"| {name} | {P:g} | {c.linear:.5f} | {c.nonlinear:.5f} | {c.stderr:.5f} | "
                  f"{100 * c.relative_gap:+.2f}% | {c.wall_s:.2f} |")
    print(f"\nfirst call, compilation included: {first:.2f} s\n")


def bias(pend, sizes):
    print("| n per batch | upper (nested) [nats] | lower (contrastive) [nats] | upper − lower | stderr |")
    print("|---|---|---|---|---|")
    spec = SPEC.replace(power=100.0)
    for n in sizes:
        c = emp.nonlinear_channel(pend, STATES["upright"], spec, samples=8 * n, batches=8, seed=1)
        print(f"| {n} | {c.nonlinear:.4f} | {c.lower:.4f} | {c.nonlinear - c.lower:.4f} | {c.stderr:.4f} |")
    print(f"(linear response: {c.linear:.4f} nats)\n")


def throughput(pend, n_grid, samples):
    states = emp.state_grid({0: np.linspace(-np.pi, np.pi, n_grid), 1: np.linspace(-8, 8, n_grid)}, [0.0, 0.0])
    spec = SPEC.replace(power=10.0)
    gap = emp.relative_gap_function(pend, spec, samples=samples, batches=4)
    linear = spec.bind(pend)
    rows = []
    for label, fn in (("linear measure (baseline)", linear), ("nonlinear gap", gap)):
        t = time.perf_counter()
        emp.landscape(fn, states, chunk_size=256)  # compiles the chunk shapes, then runs
        first = time.perf_counter() - t
        t = time.perf_counter()
        emp.landscape(fn, states, chunk_size=256)
        warm = time.perf_counter() - t
        rows.append((label, first - warm, warm))
    T_e = 500
    print(f"| {n_grid}×{n_grid} landscape | compile [s] (first − warm) | warm wall [s] | states/s | rollout state-steps/s |")
    print("|---|---|---|---|---|")
    for label, c, w in rows:
        steps = n_grid**2 * T_e * (samples if "gap" in label else 1)
        print(f"| {label} | {c:.2f} | {w:.2f} | {n_grid**2 / w:.0f} | {steps / w:.3g} |")
    print(f"\nratio nonlinear/linear wall: {rows[1][2] / rows[0][2]:.0f}×; peak RSS "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smaller bias study and grid")
    args = p.parse_args()
    emp.use_cpu_cores()
    pend = emp.systems.pendulum()
    table(pend)
    bias(pend, (16, 64, 256) if args.quick else (16, 64, 256, 1024, 4096))
    throughput(pend, 21 if args.quick else 41, 512)


if __name__ == "__main__":
    main()
