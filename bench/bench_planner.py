#!/usr/bin/env python
r"""Benchmark: a 60 s double-pendulum episode of the receding-horizon planner, against the
paper's greedy rule in the same process.

Settings: the double pendulum's defaults (the book acrobot, |a| ≤ 1 N·m). The measure is
empowerment, t_e = 0.5 s at Δt = 0.1 s (T_e = 5, RK4), P = 40 (N·m)² s, Q = 1 (N·m)²/s, unit
observation noise, full observation (the library's defaults: the authors' pendulum script's
numbers read in the library's units, about 10× the script's power and process noise). The
planner uses K = 20 segments of τ = 0.1 s (a 2 s horizon), the sum objective, 4 projected
Newton iterations per decision and rollouts of RK4 at 0.01 s; the plant is RK4 at 1 ms. The
greedy row is the paper's parabola rule (3 candidates held 0.4 s, a decision every 0.01 s) on
the same measure.

Rows: compile [s] (the first call minus a second one), wall after compile [s], the ratio
to real time (episode seconds per wall second), decisions per second, the cost of one
decision [ms] and the peak RSS of the process. The planner starts 0.005 rad off upright
(the hold it must keep); the greedy rule from the same state (it falls: its ratio is the
baseline cost, not a success).

    python bench/bench_planner.py [--duration 60]
"""

from __future__ import annotations

import argparse
import resource
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import control  # noqa: E402

X0 = (0.005, 0.0, 0.0, 0.0)


def timed(system, controller, duration):
    t = time.perf_counter()
    ep, summary = control.run(system, controller, x0=X0, duration=duration)
    first = time.perf_counter() - t
    t = time.perf_counter()
    ep, summary = control.run(system, controller, x0=X0, duration=duration)
    wall = time.perf_counter() - t
    return first - wall, wall, ep, summary


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=60.0)
    args = p.parse_args(argv)
    dp = emp.systems.double_pendulum()
    # The library's default measure (empowerment, t_e 0.5 s), not the task's (its default rule
    # is now the whole-trajectory one, with controlled Lyapunov): the figures stay comparable.
    rows = {"planner (rule plan)": control.Controller.from_settings(rule="plan"),
            "greedy parabola (paper)": control.Controller.from_settings(rule="parabola")}
    print(f"double pendulum, {args.duration:g} s episode from {X0}, jax {jax.__version__}, "
          f"{jax.local_devices()[0].platform}")
    print(f"{'rule':26s} {'compile_s':>10s} {'wall_s':>8s} {'x real time':>12s} {'decisions/s':>12s} "
          f"{'ms/decision':>12s} {'held_s':>7s}")
    walls = {}
    for name, ctl in rows.items():
        compile_s, wall, ep, summary = timed(dp, ctl, args.duration)
        n = len(ep.actions)
        walls[name] = wall
        print(f"{name:26s} {compile_s:10.1f} {wall:8.2f} {args.duration / wall:12.2f} {n / wall:12.1f} "
              f"{wall / n * 1e3:12.2f} {summary['held_s']:7.2f}", flush=True)
    names = list(rows)
    print(f"planner wall / greedy wall: {walls[names[0]] / walls[names[1]]:.2f}")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
