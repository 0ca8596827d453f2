#!/usr/bin/env python
r"""Benchmark: one MuJoCo landscape by MJX (pure JAX, vmapped) and by the C MuJoCo black box.

Setup: the shipped pendulum, `frame_skip=10` (dt = 0.1 s), a `--grid`×`--grid` grid
θ ∈ [−π, π], θ̇ ∈ [−8, 8]; the measure `emp.empowerment(system, x, T_e=5, power=40.0,
process_noise=1.0)` (the defaults' P and Q).

Rows (one process, float64, the same CPU):

* `mjx` — `emp.landscape(fn, states)` on `adapters.mjx.mjx_system("pendulum", frame_skip=10)`:
  exact Jacobians by autodiff, the grid vmapped. The first call traces and compiles; the
  second reuses the compiled program. compile = first − second.
* `c black box` — `emp.landscape(fn, states, host=True)` on
  `adapters.mujoco.load("pendulum", frame_skip=10)`: one state at a time on the host, Jacobians
  by MuJoCo-tangent-space finite differences (no compile).

state-steps/s: states × T_e per second of run time, one state-step being one step of the
system (dt = 0.1 s, `frame_skip` MuJoCo steps). The max relative difference is
max |mjx − c| / |c| over the grid.

    python bench/bench_mjx.py --grid 21
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

import empowerment as emp
from empowerment.adapters import mjx as emx
from empowerment.adapters import mujoco as emj

MEASURE = {"T_e": 5, "power": 40.0, "process_noise": 1.0}


def grid_states(n: int) -> np.ndarray:
    """The n×n grid of (θ, θ̇) states, shape (n, n, 2)."""
    th, om = np.meshgrid(np.linspace(-np.pi, np.pi, n), np.linspace(-8.0, 8.0, n), indexing="ij")
    return np.stack([th, om], axis=-1)


def timed(fn):
    """`(value, seconds)` of `fn()`."""
    t = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t


def main() -> None:
    """Run both rows and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--grid", type=int, default=21)
    parser.add_argument("--frame-skip", type=int, default=10)
    args = parser.parse_args()
    states = grid_states(args.grid)
    n = states.shape[0] * states.shape[1]
    steps = n * MEASURE["T_e"]

    mjx_sys = emx.mjx_system("pendulum", frame_skip=args.frame_skip)
    fn = lambda x: emp.empowerment(mjx_sys, x, **MEASURE)
    first, t_first = timed(lambda: np.asarray(emp.landscape(fn, jnp.asarray(states))))
    again, t_again = timed(lambda: np.asarray(emp.landscape(fn, jnp.asarray(states))))

    black = emj.load("pendulum", frame_skip=args.frame_skip)
    c_values, t_c = timed(lambda: emp.landscape(lambda x: float(emp.empowerment(black, x, **MEASURE)), states,
                                                host=True))
    rel = float(np.max(np.abs(again - c_values) / np.abs(c_values)))
    assert np.array_equal(first, again)

    print(f"pendulum, {args.grid}x{args.grid} grid ({n} states), frame_skip={args.frame_skip}, "
          f"measure {MEASURE}, float64, {jax.device_count()} CPU device(s)")
    print(f"{'path':<14}{'wall [s]':>10}{'compile [s]':>13}{'run [s]':>10}{'state-steps/s':>15}")
    print(f"{'mjx (1st)':<14}{t_first:>10.2f}{t_first - t_again:>13.2f}{t_again:>10.3f}{steps / t_again:>15.0f}")
    print(f"{'c black box':<14}{t_c:>10.2f}{0.0:>13.2f}{t_c:>10.3f}{steps / t_c:>15.0f}")
    print(f"max relative difference mjx vs c black box: {rel:.2e}")


if __name__ == "__main__":
    main()
