#!/usr/bin/env python
r"""Benchmark: a 30 s pendulum swing-up episode at the paper's resolution.

Setting (controller issue): measure = empowerment, t_e = 0.5 s at Δt = 10⁻³ (T = 500,
Euler, the paper's eq. discretized-dynamics), a decision every 0.01 s, 3 candidates
(−1, 0, +1 N·m) each held for a 0.4 s lookahead (RK4, 0.01 s steps) then scored, parabola
rule, plant RK4 with 10 substeps, P = 40 (N·m)² s, unit observation noise, Q = 1 (N·m)²/s (the
library's default P and Q: the authors' script's numbers read in the library's units, about 10×
the script's power and process noise).

Rows, in one process:
* `library` — `control.run_episode` / `control.run_episodes` (64 episodes, vmapped).
* `baseline` — an independent plain-JAX version of exactly this: per candidate, the lookahead
  rollout by `lax.scan`, then per measure step `jax.jacfwd` of the Euler step and the (2, 2)
  Gramians $G \leftarrow AGA^\top + \tilde B\tilde B^\top$ as arrays, `eigvalsh` of the
  whitened Gramian, water-filling; the whole episode one `lax.scan` over decisions.
Both must give the same actions, in both rows (checked: the bench stops if they differ by
10⁻⁹ or more). The rows take turns, best of `--reps` (3) after compilation, in wall and in
the process's CPU time (steadier where other jobs share the machine).

    python bench/bench_control.py [--episodes 64] [--reps 3] [--skip-batch]
"""

from __future__ import annotations

import argparse
import os
import time

from empowerment.devices import use_cpu_cores

use_cpu_cores()  # one XLA host device per core, before JAX starts; batched episodes use all
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import control  # noqa: E402

DT, T, DEC, LOOK, P, R, Q = 1e-3, 500, 0.01, 40, 40.0, 1.0, 1.0
G_ACC = 9.81


def baseline_episode(x0, n_decisions):
    def f(x, a):  # pendulum, θ from upright, m = ℓ = 1
        return jnp.array([x[1], G_ACC * jnp.sin(x[0]) + a[0]])

    def euler(x, a):
        return x + DT * f(x, a)

    def rk4(x, a, h):
        k1 = f(x, a); k2 = f(x + h / 2 * k1, a); k3 = f(x + h / 2 * k2, a); k4 = f(x + h * k3, a)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def empowerment(x0):
        def body(c, _):
            x, G = c
            A, B = jax.jacfwd(euler, argnums=(0, 1))(x, jnp.zeros(1))
            B = B / jnp.sqrt(DT)
            return (euler(x, jnp.zeros(1)), A @ G @ A.T + B @ B.T), None
        (_, G), _ = jax.lax.scan(body, (x0, jnp.zeros((2, 2))), None, length=T)
        ev = jnp.linalg.eigvalsh(G)
        gains = ev / (R + Q * ev)  # noise enters like the action: N = R·I + Q·G shares G's eigenvectors
        wf = emp.water_filling(gains, P)  # the one shared piece: exact water-filling
        return wf.capacity

    def score(x, a):
        y, _ = jax.lax.scan(lambda y, _: (rk4(y, a, DEC), None), x, None, length=LOOK)
        return empowerment(y)

    cands = jnp.array([[-1.0], [0.0], [1.0]])

    def decide(x, _):
        s = jax.vmap(lambda a: score(x, a))(cands)
        curv = s[0] - 2 * s[1] + s[2]
        a = jnp.where(curv < 0, jnp.clip(0.5 * (s[0] - s[2]) / jnp.where(curv < 0, curv, -1.0), -1, 1),
                      cands[jnp.argmax(s), 0])
        xn = x
        for _ in range(10):
            xn = rk4(xn, a[None], DEC / 10)
        return xn, a

    return jax.lax.scan(decide, x0, None, length=n_decisions)


def race(fns, reps):
    """Each of `fns` (name -> thunk) once to compile, then `reps` rounds taking turns, so every
    row sees the same load on a shared machine: {name: (output, compile s, best wall s, best
    CPU s)}. CPU is the process's (all its threads): steadier than wall when other jobs share
    the cores, and for a batch over both devices it counts both."""
    out, first, wall, cpu = {}, {}, {k: np.inf for k in fns}, {k: np.inf for k in fns}
    for k, fn in fns.items():
        t = time.perf_counter(); out[k] = jax.block_until_ready(fn()); first[k] = time.perf_counter() - t
    for _ in range(reps):
        for k, fn in fns.items():
            t, c = time.perf_counter(), time.process_time()
            jax.block_until_ready(fn())
            wall[k] = min(wall[k], time.perf_counter() - t); cpu[k] = min(cpu[k], time.process_time() - c)
    return {k: (out[k], first[k] - wall[k], wall[k], cpu[k]) for k in fns}


def report(name, row, base, work):
    _, compile_s, wall, cpu = row
    print(f"{name:<22}{compile_s:>10.2f}{wall:>9.3f}{cpu:>9.3f}{work / wall / 1e6:>17.1f}"
          f"{base[2] / wall:>11.2f}{base[3] / cpu:>11.2f}")


def agree(library, baseline, what):
    diff = float(np.max(np.abs(np.asarray(library, float) - np.asarray(baseline, float))))
    print(f"max |action difference| library vs baseline, {what}: {diff:.2e}")
    if not diff < 1e-9:
        raise SystemExit(f"the library's actions differ from the baseline's ({what}): {diff:.3g}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--reps", type=int, default=3, help="timed rounds per row (best of), after compiling")
    p.add_argument("--skip-batch", action="store_true")
    args = p.parse_args()
    pend = emp.systems.pendulum()
    ctl = control.Controller.from_settings(dt=DT, integrator="euler")
    n = int(round(30.0 / DEC))
    x0 = jnp.array(pend.task.start)
    print(f"load average: {os.getloadavg()}; devices: {jax.devices()}")
    base = jax.jit(lambda x: baseline_episode(x, n))
    one = race({"baseline": lambda: base(x0),
                "library": lambda: control.run_episode(pend, x0, ctl, duration=30.0)}, args.reps)
    ep = one["library"][0]
    agree(ep.actions[:, 0], one["baseline"][0][1], "1 episode")
    steps = n * 3 * (T + LOOK)
    print(f"{'row':<22}{'compile s':>10}{'run s':>9}{'cpu s':>9}{'M state-steps/s':>17}{'× base run':>11}"
          f"{'× base cpu':>11}")
    report("baseline, 1 episode", one["baseline"], one["baseline"], steps)
    report("library, 1 episode", one["library"], one["baseline"], steps)
    m = control.summarize(pend, ep, ctl)
    print(f"episode: reached upright at {m['reached_at_s']} s, mean |a| last 5 s {m['mean_abs_action_last_5s']:.2g}")
    if not args.skip_batch:
        k = args.episodes
        rng = np.random.default_rng(0)
        x0s = np.stack([np.pi + rng.uniform(-0.3, 0.3, k), rng.uniform(-0.3, 0.3, k)], 1)
        bb = jax.jit(jax.vmap(lambda x: baseline_episode(x, n)))
        devs = jax.local_devices()
        halves = np.array_split(x0s, len(devs))  # the baseline gets the same cores

        def base_batch():
            return [bb(jax.device_put(h, d)) for h, d in zip(halves, devs)]
        many = race({"baseline": base_batch,
                     "library": lambda: control.run_episodes(pend, x0s, np.arange(k), ctl, duration=30.0)},
                    args.reps)
        agree(many["library"][0].actions[..., 0], np.concatenate([a for _, a in many["baseline"][0]]),
              f"{k} batched")
        report(f"baseline, {k} batched", many["baseline"], many["baseline"], k * steps)
        report(f"library, {k} batched", many["library"], many["baseline"], k * steps)
    print(f"load average at the end: {os.getloadavg()}")
    print("targets: 1 episode <= 0.3 s; 64 batched <= 6 s; library >= 1.0 x baseline in both rows")


if __name__ == "__main__":
    main()
