#!/usr/bin/env python
r"""The whole-trajectory maximizer (`empowerment.trajectory`) on the double pendulum from hanging.

Steps, each cached as an npz under bench/results/trajectory/ (computed once, reused):

- `traversal`: Fig. 4's greedy traversal (the paper's parabola rule, controlled Lyapunov,
  t_e = 1 s, observing the angles, lookahead 0.1 s, Q = 0.1), 60 s from hanging at rest, plant
  RK4 at 1 ms, decisions every 0.01 s (`experiments.fig4.TRAVERSAL`).
- `reference`: **reward-based, not the library's method**: min ∫a² dt subject to the dynamics,
  |a| ≤ 1, hanging at rest at t = 0 and upright at rest at the end (with the traversal's own
  winding at that time), by `trajectory.minimum_effort`, N intervals of 0.05 s (RK4 sub-steps
  of 0.01 s), warm-started from the traversal. It shows that a held swing-up exists within the
  bound; the end time is the first multiple of 0.05 s after the traversal's closest approach to
  upright, plus `--reference-margin` seconds.
- `maximize`: the reward-free maximizer: the measure summed every τ = 0.05 s along the whole
  horizon (no target, no end constraint), from hanging at rest, warm-started from the traversal
  (`--warm traversal`), from the reference (`--warm reference`, a feasible swing-up: is it near
  a maximum?), from a previous answer (`--warm FILE.npz`), from a random pumping sequence
  (`--warm random`: square waves ±1 with a random period) or from the receding-horizon planner
  (`--warm planner`: its episode from hanging, which does not move; `--warm zeros` is the same
  plan without running it). Each answer is replayed
  open loop on a 1 ms RK4 and its defect reported.

    python bench/bench_trajectory.py traversal
    python bench/bench_trajectory.py reference [--max-iter 3000]
    python bench/bench_trajectory.py maximize --warm traversal --horizon 45 --max-iter 400 [--tag NAME]
    python bench/bench_trajectory.py effort --end-s 38 --warm bench/results/trajectory/max-reference-45-polish.npz
    python bench/bench_trajectory.py track --plan bench/results/trajectory/max-reference-45.npz --at 20 --perturb 1e-3
    python bench/bench_trajectory.py report
    python bench/bench_trajectory.py plot        # trajectories.png: every saved answer

Every figure printed states the machine: a 2-core CPU shared with other jobs (timings are
wall-clock and vary with the load).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import resource
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import trajectory  # noqa: E402

RESULTS = pathlib.Path(__file__).resolve().parent / "results" / "trajectory"
TAU = 0.05          #: segment τ [s]: the measure is summed and the action held this long
SUBSTEPS = 5        #: RK4 sub-steps per segment (0.01 s)
TOLERANCE = 0.3     #: both links within this of upright [rad] (the task's goal tolerance)

#: The measure the findings suggest (Fig. 4's traversal's): controlled Lyapunov, t_e 1 s, Δt 0.1,
#: P 40, Q 0.1, observing the angles.
MEASURES = {
    "cl-1s-angles-q0.1": dict(measure="controlled-lyapunov", horizon=1.0, dt=0.1, power=40.0, process_noise=0.1,
                              observation=(0, 1)),
    "emp-0.5s-full-q1": dict(measure="empowerment", horizon=0.5, dt=0.1, power=40.0, process_noise=1.0),
}


def system():
    return emp.systems.double_pendulum()


def machine() -> str:
    import os
    return f"{os.cpu_count()}-core CPU shared with other agents' jobs"


# ---------------------------------------------------------------------------------- traversal

def traversal(duration: float = 60.0, force: bool = False) -> dict:
    """Fig. 4's greedy traversal from hanging (cached)."""
    path = RESULTS / "traversal.npz"
    if path.exists() and not force:
        return dict(np.load(path))
    from empowerment import control
    from empowerment.experiments.fig4 import TRAVERSAL
    dp = system()
    t0 = time.perf_counter()
    ep, _ = control.run(dp, TRAVERSAL, duration=duration, seed=0)
    wall = time.perf_counter() - t0
    data = {"times": np.asarray(ep.times), "states": np.asarray(ep.states), "actions": np.asarray(ep.actions),
            "wall_s": wall}
    RESULTS.mkdir(parents=True, exist_ok=True)
    np.savez(path, **data)
    err = np.asarray(dp.task.distance(data["states"]))
    i = int(np.argmin(err[: int(50 / 0.01)]))
    print(f"traversal: {duration:g} s in {wall:.1f} s wall; closest to upright {err[i]:.4f} rad at "
          f"{data['times'][i]:.2f} s, state {np.round(data['states'][i], 4).tolist()}")
    return data


def coarse(data: dict, tau: float = TAU, t_end: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States every τ (x_0..x_N) and actions averaged over each τ of an episode sampled finer."""
    dt = float(data["times"][1] - data["times"][0])
    r = int(round(tau / dt))
    n = (len(data["actions"]) // r) if t_end is None else int(round(t_end / tau))
    states = np.asarray(data["states"])[: n * r + 1: r]
    actions = np.asarray(data["actions"])[: n * r].reshape(n, r, -1).mean(axis=1)
    return states, actions


# ---------------------------------------------------------------------------------- reference

def reference(max_iter: int = 3000, margin: float = 0.45, force: bool = False, max_wall_s: float | None = None) -> dict:
    """The reward-based reference swing-up (min ∫a², upright at rest at the end; cached)."""
    path = RESULTS / "reference.npz"
    if path.exists() and not force:
        return dict(np.load(path))
    dp = system()
    tr = traversal()
    err = np.asarray(dp.task.distance(tr["states"]))
    limit = int(50 / 0.01)
    i = int(np.argmin(err[:limit]))
    t_end = np.ceil((tr["times"][i] + margin) / TAU - 1e-9) * TAU
    N = int(round(t_end / TAU))
    states, actions = coarse(tr, TAU, t_end)
    winding = 2 * np.pi * np.round(states[-1][:2] / (2 * np.pi))
    end = np.array([winding[0], winding[1], 0.0, 0.0])
    print(f"reference: N = {N} intervals of {TAU} s (end {t_end:.2f} s), end state {end.round(4).tolist()} "
          f"(the traversal's winding at {t_end:.2f} s: {states[-1][:2].round(3).tolist()} rad)", flush=True)
    t0 = time.perf_counter()

    def progress(it, J, s, a):
        if it % 50 == 0:
            print(f"  iteration {it}: ∫a² = {J:.4f}, |x_N - x*| = {np.max(np.abs(s[-1] - end)):.2e}, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)

    res = trajectory.minimum_effort(dp, dp.task.start, end, segments=N, segment_s=TAU, substeps=SUBSTEPS,
                                    warm_states=states, warm_actions=actions, max_iter=max_iter, tol=1e-8,
                                    max_wall_s=max_wall_s, callback=progress)
    data = _save(path, res, dp, kind="reference (reward-based: min ∫a² dt, end upright at rest)",
                 extra={"end_state": end})
    return data


def effort(end_s: float, warm_file: str, max_iter: int = 1000, max_wall_s: float | None = None) -> dict:
    """Reward-based reference (not the library's method) at another end time: min ∫a² dt with
    upright at rest (the warm start's winding) fixed at `end_s`, warm-started from the first
    end_s/τ segments of a saved answer. Feasible = IPOPT converges with the end state met; the
    smallest feasible end time bounds the minimum swing-up time from above."""
    dp = system()
    d = dict(np.load(warm_file))
    N = int(round(end_s / TAU))
    states, actions = _extend(dp, d["states"], d["actions"], N)
    winding = 2 * np.pi * np.round(states[-1][:2] / (2 * np.pi))
    end = np.array([winding[0], winding[1], 0.0, 0.0])
    print(f"effort: end {end_s:g} s ({N} segments), end state {end.round(4).tolist()}, warm {warm_file}", flush=True)
    res = trajectory.minimum_effort(dp, dp.task.start, end, segments=N, segment_s=TAU, substeps=SUBSTEPS,
                                    warm_states=states, warm_actions=actions, max_iter=max_iter, tol=1e-8,
                                    max_wall_s=max_wall_s)
    return _save(RESULTS / f"effort-{end_s:g}s.npz", res, dp,
                 kind=f"reference (reward-based: min ∫a² dt, upright at rest at {end_s:g} s)",
                 extra={"end_state": end, "warm": warm_file})


def _save(path, res, dp, kind, extra=None) -> dict:
    # The local defect: each segment integrated by a 1 ms RK4 from the plan's own state, against the
    # plan's next state (the plan's consistency). The open-loop replay from x_0 on the 1 ms RK4
    # (what executing the plan blindly does): chaotic, it departs exponentially.
    import jax.numpy as jnp
    phi = jax.jit(jax.vmap(trajectory._segment_map(dp, TAU, int(round(TAU / 1e-3)))))
    local = np.asarray(phi(jnp.asarray(res.states[:-1]), jnp.asarray(res.actions))) - res.states[1:]
    defect = float(np.max(np.abs(local)))
    fine = trajectory.replay(dp, res.states[0], res.actions, segment_s=TAU, dt=1e-3)
    open_loop = np.max(np.abs(fine - res.states), axis=1)
    departs = np.flatnonzero(open_loop > 1e-3)
    err = np.asarray(dp.task.distance(res.states))
    inside = err < TOLERANCE
    # from when both links stay within the tolerance to the end
    stay = None if not inside[-1] else float(res.times[len(inside) - np.argmin(inside[::-1])] if not inside.all()
                                             else 0.0)
    data = {"times": res.times, "states": res.states, "actions": res.actions, "objective": res.objective,
            "scores": res.scores, "iterations": res.iterations, "status": res.status, "solve_s": res.solve_s,
            "constraint_violation": res.constraint_violation, "history": res.history, "replay_defect": defect,
            "open_loop_error": open_loop, "open_loop_departs_s": float(res.times[departs[0]]) if departs.size else np.nan,
            "open_loop_end_error_rad": float(np.asarray(dp.task.distance(fine[-1]))),
            "end_error_rad": float(err[-1]), "end_speed": float(np.max(np.abs(res.states[-1, 2:]))),
            "within_tolerance_from_s": np.nan if stay is None else stay, "kind": kind,
            "max_abs_action": float(np.max(np.abs(res.actions))),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    data.update(extra or {})
    RESULTS.mkdir(parents=True, exist_ok=True)
    np.savez(path, **data)
    print(json.dumps(summary(data), indent=1), flush=True)
    return data


def summary(d: dict) -> dict:
    keys = ("kind", "objective", "iterations", "status", "solve_s", "constraint_violation", "replay_defect", "open_loop_departs_s", "open_loop_end_error_rad",
            "end_error_rad", "end_speed", "within_tolerance_from_s", "max_abs_action", "peak_rss_mb")
    out = {}
    for k in keys:
        v = d.get(k)
        v = v.item() if isinstance(v, np.ndarray) and v.ndim == 0 else v
        out[k] = v if not isinstance(v, (float, np.floating)) else float(v)
    out["horizon_s"] = float(d["times"][-1])
    out["machine"] = machine()
    return out


# ---------------------------------------------------------------------------------- maximize

def warm_start(kind: str, N: int, seed: int = 0):
    dp = system()
    if kind == "traversal":
        s, a = coarse(traversal(), TAU)
        return _extend(dp, s, a, N)
    if kind == "reference":
        d = reference()
        return _extend(dp, d["states"], d["actions"], N)
    if kind == "zeros":  # the receding-horizon planner's plan from hanging (its actions are < 5e-13 N m)
        return None, np.zeros((N, 1))
    if kind == "random":
        rng = np.random.default_rng(seed)
        a = np.empty(N)
        k = 0
        sign = rng.choice([-1.0, 1.0])
        while k < N:  # square waves ±1 with random half-periods of 0.3-1.5 s: a pumping guess
            run = int(rng.uniform(0.3, 1.5) / TAU)
            a[k:k + run] = sign
            sign, k = -sign, k + run
        return None, a[:, None]
    if kind == "planner":
        from empowerment import control
        ep, _ = control.run(dp, control.default_controller(dp), duration=N * TAU, seed=0)
        d = {"times": np.asarray(ep.times), "states": np.asarray(ep.states), "actions": np.asarray(ep.actions)}
        s, a = coarse(d, TAU)
        return _extend(dp, s, a, N)
    d = dict(np.load(kind))
    return _extend(dp, d["states"], d["actions"], N)


def _extend(dp, states, actions, N):
    """Cut to N segments, or extend by holding at rest (a = 0, rolling the dynamics on)."""
    states, actions = np.asarray(states), np.asarray(actions).reshape(len(states) - 1, -1)
    if len(actions) >= N:
        return states[: N + 1], actions[:N]
    extra = np.zeros((N - len(actions), actions.shape[1]))
    more = trajectory.rollout(dp, states[-1], extra, segment_s=TAU, substeps=SUBSTEPS)
    return np.concatenate([states, more[1:]]), np.concatenate([actions, extra])


def maximize(warm: str, horizon: float, max_iter: int, measure: str = "cl-1s-angles-q0.1", tag: str | None = None,
             seed: int = 0, max_wall_s: float | None = None, ipopt: dict | None = None) -> dict:
    dp = system()
    N = int(round(horizon / TAU))
    score = emp.MeasureSpec(**MEASURES[measure]).bind(dp)
    states, actions = warm_start(warm, N, seed)
    problem = trajectory.build(dp, score, segments=N, segment_s=TAU, substeps=SUBSTEPS)
    start = states if states is not None else trajectory.rollout(dp, dp.task.start, actions, segment_s=TAU,
                                                                 substeps=SUBSTEPS)
    J0 = -problem.objective(problem.pack(start[1:], actions))
    print(f"maximize: {measure}, {horizon:g} s ({N} segments of {TAU} s), warm start {warm} (J = {J0:.3f} nats)",
          flush=True)
    t0 = time.perf_counter()

    def progress(it, J, s, a):
        if it % 25 == 0:
            e = float(dp.task.distance(s[-1]))
            print(f"  iteration {it}: J = {J:.4f} nats, end {e:.3f} rad from upright, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)

    res = problem.solve(dp.task.start, warm_states=states, warm_actions=actions, max_iter=max_iter, tol=1e-8,
                        max_wall_s=max_wall_s, ipopt_options=ipopt, callback=progress)
    name = tag or f"max-{measure}-{warm if warm in ('traversal', 'reference', 'random', 'planner', 'zeros') else 'file'}-{horizon:g}s"
    return _save(RESULTS / f"{name}.npz", res, dp, kind=f"reward-free maximizer ({measure}), warm {warm}",
                 extra={"warm_objective": J0, "measure": measure, "warm": warm, "ipopt": json.dumps(ipopt or {})})


def track(plan_file: str, at_s: float, perturb: float, max_iter: int, measure: str = "cl-1s-angles-q0.1",
          ipopt: dict | None = None, tag: str | None = None) -> dict:
    """One tracking re-solve: the plan in `plan_file` executed open loop on the 1 ms RK4 up to `at_s`,
    θ₁ perturbed by `perturb` rad (the measured state), then the same N-segment window re-solved from
    there, warm-started from the rest of the plan followed by its last state held (a = 0)."""
    dp = system()
    d = dict(np.load(plan_file))
    N = len(d["actions"])
    k = int(round(at_s / TAU))
    fine = trajectory.replay(dp, d["states"][0], d["actions"][:k], segment_s=TAU, dt=1e-3)
    x_meas = fine[-1] + np.array([perturb, 0.0, 0.0, 0.0])
    states = np.concatenate([d["states"][k:], np.repeat(d["states"][-1:], k, axis=0)])
    actions = np.concatenate([d["actions"][k:], np.zeros((k, d["actions"].shape[1]))])
    score = emp.MeasureSpec(**MEASURES[measure]).bind(dp)
    problem = trajectory.build(dp, score, segments=N, segment_s=TAU, substeps=SUBSTEPS)
    print(f"track: {plan_file} executed open loop to {at_s:g} s (drift from the plan "
          f"{np.max(np.abs(fine[-1] - d['states'][k])):.2e}), θ₁ perturbed by {perturb:g} rad; re-solving the "
          f"{N * TAU:g} s window from there", flush=True)
    t0 = time.perf_counter()

    def progress(it, J, s, a):
        if it % 10 == 0:
            e = np.asarray(dp.task.distance(s))
            print(f"  iteration {it}: J = {J:.4f} nats, end {e[-1]:.4f} rad, {time.perf_counter() - t0:.0f} s",
                  flush=True)

    res = problem.solve(x_meas, warm_states=states, warm_actions=actions, max_iter=max_iter, tol=1e-8,
                        ipopt_options=ipopt, callback=progress)
    res = res._replace(times=res.times + k * TAU)
    name = tag or f"track-{pathlib.Path(plan_file).stem}-at{at_s:g}s"
    return _save(RESULTS / f"{name}.npz", res, dp, kind=f"tracking re-solve of {plan_file} at {at_s:g} s, "
                 f"perturbed {perturb:g} rad", extra={"at_s": at_s, "perturb": perturb, "ipopt": json.dumps(ipopt or {})})


def report():
    for p in sorted(RESULTS.glob("*.npz")):
        d = dict(np.load(p, allow_pickle=False))
        if "objective" in d:
            print(p.name, json.dumps(summary(d)))


def plot(out: pathlib.Path | None = None):
    """Distance from upright along the saved answers: the reward-free ones (top), the consistent
    reward-based references (middle, constraint violation < 1e-6), and the best plan's torque."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    dp = system()
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True, height_ratios=[1.3, 1, 0.8])
    tr = traversal()
    axes[0].semilogy(tr["times"], np.asarray(dp.task.distance(tr["states"])), lw=0.5, color="0.7",
                     label="Fig. 4 greedy traversal (warm start)")
    best = None
    for p in sorted(RESULTS.glob("*.npz")):
        d = dict(np.load(p))
        if "objective" not in d:
            continue
        err = np.maximum(np.asarray(dp.task.distance(d["states"])), 1e-7)
        reward_based = str(d["kind"]).startswith("reference")
        if reward_based and float(d["constraint_violation"]) > 1e-6:
            continue  # an unconverged fixed-end solve: its end is met by construction, its path is not a motion
        ax = axes[1] if reward_based else axes[0]
        unit = "(N m)² s" if reward_based else "nats"
        ax.semilogy(d["times"], err, lw=0.9, label=f"{p.stem}: {float(d['objective']):.1f} {unit}, "
                                                   f"defect {float(d['constraint_violation']):.0e}")
        if p.stem == "max-reference-45-polish":
            best = d
    for ax in axes[:2]:
        ax.axhline(TOLERANCE, color="k", ls="--", lw=0.8)
        ax.set_ylabel("distance from upright [rad]")
        ax.legend(fontsize=6, loc="lower left")
        ax.set_ylim(1e-7, 5)
    axes[0].set_title("reward-free: controlled Lyapunov (t_e 1 s, angles, Q 0.1) summed every 0.05 s", fontsize=8)
    axes[1].set_title("reward-based references (not the library's method): min ∫a² dt, upright at rest at the end",
                      fontsize=8)
    if best is not None:
        axes[2].step(best["times"][:-1], best["actions"][:, 0], where="post", lw=0.6, color="tab:red",
                     label="max-reference-45-polish (reward-free)")
        axes[2].legend(fontsize=6)
    axes[2].set_ylabel("torque [N m]")
    axes[2].set_xlabel("time [s]")
    fig.suptitle("Double pendulum from hanging at rest, |a| ≤ 1 N m", fontsize=9)
    fig.tight_layout()
    out = out or RESULTS / "trajectories.png"
    fig.savefig(out, dpi=130)
    print(out)


def _options(pairs):
    out = {}
    for p in pairs:
        k, v = p.split("=", 1)
        for cast in (int, float):
            try:
                v = cast(v)
                break
            except ValueError:
                pass
        out[k] = v
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("step", choices=("traversal", "reference", "effort", "maximize", "track", "report", "plot"))
    ap.add_argument("--end-s", type=float, default=38.0, help="effort: the fixed arrival time [s]")
    ap.add_argument("--plan", default=str(RESULTS / "max-reference-45.npz"), help="track: the plan executed")
    ap.add_argument("--at", type=float, default=20.0, help="track: when the re-solve happens [s]")
    ap.add_argument("--perturb", type=float, default=1e-3, help="track: offset of θ₁ at the re-solve [rad]")
    ap.add_argument("--warm", default="traversal")
    ap.add_argument("--horizon", type=float, default=45.0)
    ap.add_argument("--max-iter", type=int, default=None)
    ap.add_argument("--max-wall-s", type=float, default=None)
    ap.add_argument("--measure", default="cl-1s-angles-q0.1", choices=sorted(MEASURES))
    ap.add_argument("--tag", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reference-margin", type=float, default=0.45)
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--ipopt", action="append", default=[], metavar="NAME=VALUE",
                    help="an IPOPT option (repeatable), e.g. --ipopt mu_strategy=adaptive")
    a = ap.parse_args(argv)
    if a.step == "traversal":
        traversal(force=a.force)
    elif a.step == "reference":
        reference(max_iter=a.max_iter or 3000, margin=a.reference_margin, force=a.force, max_wall_s=a.max_wall_s)
    elif a.step == "maximize":
        maximize(a.warm, a.horizon, a.max_iter or 400, a.measure, a.tag, a.seed, a.max_wall_s, _options(a.ipopt))
    elif a.step == "effort":
        effort(a.end_s, a.warm, a.max_iter or 1000, a.max_wall_s)
    elif a.step == "track":
        track(a.plan, a.at, a.perturb, a.max_iter or 100, a.measure, _options(a.ipopt), a.tag)
    elif a.step == "plot":
        plot()
    else:
        report()


if __name__ == "__main__":
    sys.exit(main())
