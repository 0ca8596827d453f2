#!/usr/bin/env python
r"""Benchmark: empowerment from data. A pendulum's empowerment landscape from a model fitted to
N random transitions, against the true model's, for N = 10³, 10⁴, 10⁵.

Setting: the built-in pendulum (m = ℓ = 1, g = 9.81, |a| ≤ 1 N·m); transitions of one RK4
step of Δt from states uniform in θ ∈ [−π, π] rad, θ̇ ∈ [−8, 8] rad/s and actions uniform in
[−1, 1] N·m (`learn.collect`); the model `learn.fit` (5 members, width 64, depth 2, 3000 Adam
steps of 256 per member, θ also as sin/cos). The measure: empowerment over t_e = 0.5 s at the
data's Δt (T_e = t_e/Δt), P = 1 (N·m)² s, observation noise 1, no process noise; the paper's
landscape settings but for Δt (default 0.05 s here, 10⁻³ s in the paper: a learned step of
1 ms is 500 model steps per value). The true value is the library's measure of the true model
discretized at the same Δt. Grid: θ × θ̇ on `--grid`² points.

Rows per N: the learned landscape's relative error |C_learned − C_true|/C_true (median, 95th
percentile), the coverage of the ensemble's 90 % interval (the share of the grid where the
true value lies inside it), the fit's wall time and the process's peak RSS, and the learned
landscape's time against the true model's (both compiled, same grid, same process; "x true"
is how many times longer the learned model takes: five networks' Jacobians per step against
the pendulum's two lines).

Then the swing-up: the library's default pendulum controller (the greedy parabola rule,
empowerment over 0.5 s, P = 40 (N·m)² s, a decision every 0.01 s), its candidates rolled out
and scored on a model fitted to `--control-transitions` random transitions of
`--control-dt` (default 10⁴ of 0.1 s), acting on the true pendulum (RK4, 1 ms substeps) for
30 s from hanging.

    python bench/bench_learn.py [--sizes 1000 10000 100000] [--grid 41] [--dt 0.05] [--figure PATH]
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import learn  # noqa: E402

LOW, HIGH = [-np.pi, -8.0], [np.pi, 8.0]


def grid_states(n):
    th, om = np.meshgrid(np.linspace(LOW[0], HIGH[0], n), np.linspace(LOW[1], HIGH[1], n), indexing="ij")
    return jnp.asarray(np.stack([th.ravel(), om.ravel()], 1))


def timed_landscape(spec, system, states):
    """(values, seconds of the compiled call, best of 2)."""
    fn = jax.jit(jax.vmap(spec.bind(system)))
    jax.block_until_ready(fn(states))
    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(states))
        best = min(best, time.perf_counter() - t0)
    return np.asarray(out), best


def row(n, spec, true_values, true_s, states, dt, seed):
    pend = emp.systems.pendulum()
    data = learn.collect(pend, n, low=LOW, high=HIGH, dt=dt, seed=seed)
    t0 = time.perf_counter()
    model = learn.fit(data, angles=pend.task.angles, seed=seed)
    fit_s = time.perf_counter() - t0
    _, learned_s = timed_landscape(spec, model.system, states)
    iv = model.interval(lambda s: jax.jit(jax.vmap(spec.bind(s)))(states), level=0.9)
    values, low, high = (np.asarray(iv[k]) for k in ("value", "low", "high"))
    half = (high - low) / 2
    rel = np.abs(values - true_values) / np.abs(true_values)
    return {"transitions": n, "median_rel_error": float(np.median(rel)), "p95_rel_error": float(np.quantile(rel, 0.95)),
            "coverage_90": float(np.mean((low <= true_values) & (true_values <= high))), "fit_s": fit_s,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "landscape_learned_s": learned_s, "landscape_true_s": true_s, "learned_over_true": learned_s / true_s,
            "rms_step_error": model.report["rms_error"]}, (values, half)


def figure(path, n_grid, true_values, values, half, n):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ext = [LOW[1], HIGH[1], LOW[0], HIGH[0]]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for ax, data, title in zip(axes, (values, np.abs(values - true_values) / true_values, half),
                               ("learned model: empowerment [nats]", "relative error vs the true model",
                                "ensemble spread: half-width of the 90 % interval [nats]")):
        im = ax.imshow(data.reshape(n_grid, n_grid), origin="lower", aspect="auto", extent=ext)
        ax.set(xlabel="θ̇ [rad/s]", ylabel="θ [rad] (0 upright)", title=title)
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"pendulum, model fitted to {n:,} random transitions")
    fig.savefig(path, dpi=110)


def control_row(n, dt, seed):
    """The greedy rule on a model fitted to `n` random transitions of Δt = `dt`, run on the true
    pendulum (RK4, 1 ms substeps) from hanging: the library's default pendulum controller, its
    lookahead rolled out in the learned model's own steps."""
    from empowerment import control
    from empowerment.controller import default_controller

    pend = emp.systems.pendulum()
    data = learn.collect(pend, n, low=LOW, high=HIGH, dt=dt, seed=seed)
    t0 = time.perf_counter()
    model = learn.fit(data, angles=pend.task.angles, seed=seed)
    fit_s = time.perf_counter() - t0
    ctl = default_controller(pend, lookahead_dt=dt)
    policy = jax.jit(control.make_policy(model.system, ctl))
    truth = emp.discretize(pend, dt=ctl.plant.decision_dt / ctl.plant.sim_substeps)
    w0 = jnp.zeros(truth.noise_dim)
    advance = jax.jit(lambda x, a: jax.lax.fori_loop(0, ctl.plant.sim_substeps,
                                                     lambda i, y: truth.step(y, a, w0, truth.params), x))
    plant = control.HostPlant(system=pend, policy=policy, decision_dt=ctl.plant.decision_dt, controller=ctl,
                              step=lambda x, a: np.asarray(advance(jnp.asarray(x), jnp.asarray(a))))
    _, summary = control.run(plant, duration=30.0, seed=seed)
    return {"transitions": n, "dt": dt, "fit_s": fit_s, **{k: summary[k] for k in (
        "reached_at_s", "held_s", "closest_to_upright_rad", "mean_abs_action_last_5s", "wall_s", "compile_s")}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--grid", type=int, default=41)
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", default="bench/results/learn_pendulum.png")
    ap.add_argument("--json", default="bench/results/learn.json")
    ap.add_argument("--control-transitions", type=int, default=10000,
                    help="transitions for the swing-up row (0: skip it)")
    ap.add_argument("--control-dt", type=float, default=0.1, help="the learned step of the swing-up row [s]")
    args = ap.parse_args()
    spec = emp.MeasureSpec("empowerment", horizon=0.5, dt=args.dt, power=1.0)
    states = grid_states(args.grid)
    true_values, true_s = timed_landscape(spec, emp.discretize(emp.systems.pendulum(), dt=args.dt), states)
    print(f"pendulum empowerment, t_e 0.5 s at dt {args.dt} s (T_e {spec.window(args.dt)[0]}), P 1, "
          f"{args.grid}x{args.grid} grid; true model {true_s:.3f} s")
    print(f"{'N':>8} {'median':>8} {'p95':>8} {'cover90':>8} {'fit s':>7} {'RSS MB':>7} {'learned s':>9} {'x true':>8}")
    rows = []
    for n in args.sizes:
        r, (values, half) = row(n, spec, true_values, true_s, states, args.dt, args.seed)
        rows.append(r)
        print(f"{n:>8} {r['median_rel_error']:>8.4f} {r['p95_rel_error']:>8.4f} {r['coverage_90']:>8.2f} "
              f"{r['fit_s']:>7.1f} {r['peak_rss_mb']:>7.0f} {r['landscape_learned_s']:>9.3f} {r['learned_over_true']:>8.0f}",
              flush=True)
        if n == 10000 and args.figure:
            figure(args.figure, args.grid, true_values, values, half, n)
    swing = None
    if args.control_transitions:
        swing = control_row(args.control_transitions, args.control_dt, args.seed)
        print(f"swing-up of the true pendulum by the greedy rule on a model of {swing['transitions']} transitions "
              f"(dt {swing['dt']} s): reached at {swing['reached_at_s']} s, held {swing['held_s']:.2f} s, closest "
              f"{swing['closest_to_upright_rad']:.2e} rad, mean |a| over the last 5 s {swing['mean_abs_action_last_5s']:.3f} "
              f"N m; fit {swing['fit_s']:.1f} s, episode {swing['wall_s']:.1f} s", flush=True)
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else []
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"settings": vars(args), "load_average": load, "rows": rows,
                                           "swing_up": swing}, indent=2))


if __name__ == "__main__":
    main()
