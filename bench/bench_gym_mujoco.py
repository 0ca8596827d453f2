#!/usr/bin/env python
r"""Benchmark: Gymnasium MuJoCo envs measured by MJX (autodiff, vmapped) and by the C MuJoCo
black box (finite differences, host loop), one process, the same CPU, float64.

For each env (default `InvertedPendulum-v5 InvertedDoublePendulum-v5 Reacher-v5 Hopper-v5`),
the model is the env's own `MjModel` and `frame_skip` (`adapters.gym_mujoco`), the measure the
env's default controller's (`gym_plant.measure_function`: empowerment, the env's dt as Δt, the
horizon 0.5 s or 5 env steps, P = 40, Q = 1).

* **value**: at the env's reset state (seed 0) and one moved by 0.05 in every coordinate,
  MJX against C, against C with its constraint solver converged (tolerance 1e-12, 200
  iterations: MuJoCo's default 1e-8 stops it early, and its finite differences carry that
  error where a constraint is active, e.g. Hopper-v5's joint limits), and C against the env's
  own step differenced as a black box (`backend="black-box"`); max relative difference.
* **landscape**: `--grid`² states over two joint coordinates (the env's `AXES`, ±0.3 about
  the reset state). C: `emp.landscape(f, states, host=True)`, one state at a time. MJX: one
  compiled program over all states, `jax.lax.map` of the one-state measure (`--mjx-mode map`,
  the default) or `emp.landscape(f, states)`, vmapped (`vmap`); the first call compiles, the
  second is timed (compile = first − second). state-steps/s = states × T_e / run time. `map`
  is the default because MJX's vmapped program (its solver's loops batched) is far costlier to
  compile on a CPU: InvertedPendulum-v5's 121 states took 418 s to compile on a loaded 2-core
  machine, Hopper-v5's had not finished after 20 min, at 5 GB.
* **episode** (`--episode-s`, InvertedPendulum-v5 only): `run_controller` with the C model
  (host policy: every candidate's rollout and measure in C MuJoCo) against MJX (the policy one
  compiled program), the env stepped through its wrappers in both, `until_done=False`;
  decisions/s after the policy's first call (its compile).

    python bench/bench_gym_mujoco.py --grid 11
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import gymnasium as gym
import jax.numpy as jnp
import numpy as np

import empowerment as emp
from empowerment.adapters import gym_plant
from empowerment.adapters import mujoco as emj

#: The two joint coordinates each landscape spans (indices into (qpos, qvel)).
AXES = {"InvertedPendulum-v5": (0, 1), "InvertedDoublePendulum-v5": (1, 2), "Reacher-v5": (0, 1),
        "Hopper-v5": (3, 4)}
RESULTS = Path(__file__).parent / "results" / "gym_mujoco.json"


def timed(fn):
    """`(value, seconds)` of `fn()`."""
    t = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t


def grid_states(x0: np.ndarray, axes: tuple[int, int], n: int) -> np.ndarray:
    """n×n states: `x0` with the two `axes` coordinates on x0 ± 0.3, shape (n·n, d_x)."""
    a, b = np.meshgrid(np.linspace(-0.3, 0.3, n), np.linspace(-0.3, 0.3, n), indexing="ij")
    states = np.repeat(x0[None], n * n, axis=0)
    states[:, axes[0]] += a.ravel()
    states[:, axes[1]] += b.ravel()
    return states


def env_row(env_id: str, n: int, mode: str) -> dict:
    """The value and landscape rows of one env."""
    env = gym.make(env_id)
    env.reset(seed=0)
    x0 = gym_plant.read_state(env.unwrapped)
    c_fn = gym_plant.measure_function(env)
    own_fn = gym_plant.measure_function(env, backend="black-box")
    mjx_fn = gym_plant.measure_function(env, backend="mjx")
    checks = [x0, x0 + 0.05]
    c_vals = np.array([float(c_fn(x)) for x in checks])
    own_vals = np.array([float(own_fn(x)) for x in checks])
    mjx_vals, t_first_value = timed(lambda: np.array([float(mjx_fn(x)) for x in checks]))
    system = gym_plant.env_system(env)
    converged = copy.deepcopy(env.unwrapped.model)
    converged.opt.tolerance, converged.opt.iterations = 1e-12, 200
    spec = emp.control.default_controller(system, **gym_plant.env_settings(env)).measure
    conv_fn = spec.bind(emj.mujoco_system(converged, frame_skip=env.unwrapped.frame_skip))
    conv_vals = np.array([float(conv_fn(x)) for x in checks])
    T_e = round(emp.control.default_controller(system, **gym_plant.env_settings(env)).measure.horizon / system.dt)
    states = grid_states(x0, AXES[env_id], n)
    c_land, t_c = timed(lambda: np.asarray(emp.landscape(lambda x: float(c_fn(x)), states, host=True)))
    bound = spec.bind(gym_plant.env_system(env, backend="mjx"))
    if mode == "map":
        mapped = jax.jit(lambda xs: jax.lax.map(bound, xs))
        run = lambda: np.asarray(mapped(jnp.asarray(states)))
    else:
        run = lambda: np.asarray(emp.landscape(bound, jnp.asarray(states)))
    _, t_first = timed(run)
    again, t_again = timed(run)
    steps = len(states) * T_e
    return {"env": env_id, "mjx_mode": mode, "state_dim": int(x0.size), "dt_s": system.dt, "T_e": T_e, "states": len(states),
            "value_c": c_vals.tolist(), "value_mjx": mjx_vals.tolist(),
            "rel_mjx_vs_c": float(np.max(np.abs(mjx_vals - c_vals) / np.abs(c_vals))),
            "value_c_converged": conv_vals.tolist(),
            "rel_mjx_vs_c_converged": float(np.max(np.abs(mjx_vals - conv_vals) / np.abs(conv_vals))),
            "rel_c_vs_env_step": float(np.max(np.abs(own_vals - c_vals) / np.abs(c_vals))),
            "landscape_rel_mjx_vs_c": float(np.max(np.abs(again - c_land) / np.abs(c_land))),
            "c_wall_s": t_c, "c_state_steps_per_s": steps / t_c,
            "mjx_first_s": t_first, "mjx_compile_s": t_first - t_again, "mjx_run_s": t_again,
            "mjx_state_steps_per_s": steps / t_again, "mjx_value_first_s": t_first_value}


def episode_row(duration: float) -> dict:
    """C host policy against the compiled MJX policy on InvertedPendulum-v5."""
    row = {"env": "InvertedPendulum-v5", "duration_s": duration}
    for backend in ("auto", "mjx"):
        _, summary = gym_plant.run_controller("InvertedPendulum-v5", duration=duration, until_done=False,
                                              backend=backend)
        run_s = summary["wall_s"] - summary["compile_s"]
        decisions = round(summary["ended_at_s"] / summary["info"]["dt_s"])
        name = "c" if backend == "auto" else "mjx"
        row.update({f"{name}_compile_s": summary["compile_s"], f"{name}_run_s": run_s,
                    f"{name}_decisions_per_s": decisions / run_s})
    row["mjx_over_c"] = row["mjx_decisions_per_s"] / row["c_decisions_per_s"]
    return row


def main() -> None:
    """Run the rows, print them and write bench/results/gym_mujoco.json."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--envs", nargs="+", default=list(AXES), choices=list(AXES))
    parser.add_argument("--grid", type=int, default=11)
    parser.add_argument("--episode-s", type=float, default=4.0)
    parser.add_argument("--mjx-mode", choices=("map", "vmap"), default="map",
                        help="MJX landscape: lax.map (default) or vmapped emp.landscape")
    args = parser.parse_args()
    print(f"float64, {jax.device_count()} CPU device(s); landscape {args.grid}x{args.grid} over two joints", flush=True)
    rows = []
    for env_id in args.envs:
        print(f"{env_id}: measuring (MJX compiles first, about a minute) ...", flush=True)
        row = env_row(env_id, args.grid, args.mjx_mode)
        rows.append(row)
        print(f"  value rel. diff MJX vs C {row['rel_mjx_vs_c']:.1e} (vs C converged "
              f"{row['rel_mjx_vs_c_converged']:.1e}), C vs the env's own step "
              f"{row['rel_c_vs_env_step']:.1e}; landscape MJX vs C {row['landscape_rel_mjx_vs_c']:.1e}")
        print(f"  landscape ({row['states']} states, T_e = {row['T_e']}): C {row['c_wall_s']:.2f} s "
              f"({row['c_state_steps_per_s']:.0f} state-steps/s); MJX {row['mjx_run_s']:.3f} s "
              f"({row['mjx_state_steps_per_s']:.0f} state-steps/s) after {row['mjx_compile_s']:.1f} s compile",
              flush=True)
    episode = None
    if args.episode_s > 0:
        print(f"episode of {args.episode_s} s on InvertedPendulum-v5 (C host policy, then compiled MJX) ...",
              flush=True)
        episode = episode_row(args.episode_s)
        print(f"  C: {episode['c_decisions_per_s']:.1f} decisions/s; MJX: {episode['mjx_decisions_per_s']:.1f} "
              f"decisions/s after {episode['mjx_compile_s']:.1f} s compile ({episode['mjx_over_c']:.2f}x)")
    RESULTS.parent.mkdir(exist_ok=True)
    load = os.getloadavg()[0]
    print(f"load average (1 min) at the end: {load:.2f} on {os.cpu_count()} cores")
    RESULTS.write_text(json.dumps({"grid": args.grid, "rows": rows, "episode": episode, "load_1min": load},
                                  indent=1))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
