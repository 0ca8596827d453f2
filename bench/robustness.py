"""Success rates of the empowerment controller over random starts near the bottom.

For each system and measure: 64 episodes from the hanging state perturbed by uniform noise
(angles ±0.3 rad, angular velocities ±0.3 rad/s), each with its own seed for the plant's
process noise (intensity `--sim-noise`). Success = the goal of the controller issue
(pendulum: upright within 20 s of a 30 s episode with mean |a| < 0.1 over the last 5 s;
double pendulum: held >= 5 s within 60 s; cart-pole: held >= 5 s within 30 s).
`--map` adds the pendulum's success map over horizon t_e × lookahead Δt'. `--power` and
`--process-noise` replace the measure's P and Q (library units; default: each system's own), e.g.
P = 4, Q = 0.1 for the authors' script's channel (`measure_spec.from_script_units`).

    python bench/robustness.py [--systems pendulum] [--episodes 64] [--map]
    python bench/robustness.py --systems pendulum --power 4 --process-noise 0.1
    python bench/robustness.py --systems cart-pole --measures empowerment --rules plan
    python bench/robustness.py --systems double-pendulum --measures controlled-lyapunov --episodes 16 --hold-s 10

A rule that runs on the host (the double pendulum's default, the whole-trajectory rule) runs its
episodes one after another, each printed as it ends (minutes each).
"""

from __future__ import annotations

import argparse
import sys
import time

from empowerment import distributed

IN_GROUP = distributed.initialize()  # one of --processes N (before JAX starts)
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import control  # noqa: E402

if not IN_GROUP:
    emp.use_cpu_cores()

DURATION = {"pendulum": 30.0, "double-pendulum": 60.0, "cart-pole": 30.0}


def random_starts(system, k, rng):
    """`k` starts: the task's start with each angle, and the velocity of the same coordinate
    (state order (q, q_dot)), perturbed uniformly by ±0.3."""
    task = system.task
    x0 = np.tile(np.array(task.start, dtype=float), (k, 1))
    half = x0.shape[1] // 2
    angles = np.isin(np.arange(half), task.angles)
    x0[:, :half] += np.where(angles, rng.uniform(-0.3, 0.3, (k, half)), 0.0)
    x0[:, half:] += np.where(angles, rng.uniform(-0.3, 0.3, (k, half)), 0.0)
    return x0


HOLD_S = 5.0  #: seconds held at the end that count as success (double pendulum, cart-pole); --hold-s


def success(name, m, duration):
    if m["reached_at_s"] is None:
        return False
    if name == "pendulum":
        return m["reached_at_s"] < 20.0 and m["mean_abs_action_last_5s"] < 0.1
    return duration - m["reached_at_s"] >= HOLD_S


def host_rate(system, ctl, x0s, seeds, duration):
    """A rule that runs on the host (`rule.compiled` False: the whole-trajectory rule): one
    `control.run` per start, each printed as it ends (an episode costs minutes)."""
    ms = []
    for k, (x0, seed) in enumerate(zip(x0s, seeds)):
        _, m = control.run(system, ctl, x0=x0, duration=duration, seed=int(seed))
        ms.append(m)
        print(f"  start {k}: x0 = {np.round(x0, 3).tolist()}, reached {m['reached_at_s']}, held {m['held_s']:g} s, "
              f"closest {m['closest_to_upright_rad']:.3g} rad, wall {m['wall_s']:.0f} s (plan {m.get('plan_s')} s), "
              f"success {success(system.name, m, duration)}", flush=True)
    ok = [success(system.name, m, duration) for m in ms]
    reached = [m["reached_at_s"] for m, o in zip(ms, ok) if o]
    return float(np.mean(ok)), (float(np.median(reached)) if reached else None), ms


def rate(system, ctl, x0s, seeds, duration):
    """Success rate over the episodes. In P processes each runs its share (every P-th episode,
    padded to equal shares) on one SPMD program over all of them (`run_episodes(...,
    across_processes=True)`), and the summaries are gathered to every process."""
    if not ctl.rule.compiled:
        return host_rate(system, ctl, x0s, seeds, duration)
    n, P, me = len(seeds), jax.process_count(), jax.process_index()
    share = -(-n // P)
    mine = np.arange(me, share * P, P) % n  # padded with repeats; only the first n positions count
    eps = control.run_episodes(system, x0s[mine], seeds[mine], ctl, duration=duration, across_processes=P > 1)
    ms = [control.summarize(system, jax.tree_util.tree_map(lambda a: a[i], eps), ctl) for i in range(len(mine))]
    if P > 1:
        from jax.experimental import multihost_utils

        reached = np.array([np.nan if m["reached_at_s"] is None else m["reached_at_s"] for m in ms])
        calm = np.array([np.nan if m.get("mean_abs_action_last_5s") is None else m["mean_abs_action_last_5s"]
                         for m in ms], dtype=float)
        both = np.asarray(multihost_utils.process_allgather(np.stack([reached, calm]), tiled=False))  # (P, 2, share)
        order = np.argsort(np.concatenate([np.arange(p, share * P, P) for p in range(P)]), kind="stable")
        flat = np.concatenate(list(both), axis=1)[:, order][:, :n]
        ms = [{"reached_at_s": None if np.isnan(r) else float(r), "mean_abs_action_last_5s": float(c)}
              for r, c in flat.T]
    ok = [success(system.name, m, duration) for m in ms]
    reached = [m["reached_at_s"] for m, o in zip(ms, ok) if o]
    return float(np.mean(ok)), (float(np.median(reached)) if reached else None), ms


def main():
    global HOLD_S
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--systems", default="pendulum,double-pendulum,cart-pole")
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--sim-noise", type=float, default=1e-4,
                   help="Wiener intensity of the plant noise [(N m)^2 s^-1 or N^2 s^-1]; 1e-4 is an rms torque of 0.1 per 10 ms step")
    p.add_argument("--measures", default=",".join(emp.MEASURES), help="comma-separated measures")
    p.add_argument("--rules", default="default",
                   help="comma-separated decision rules (default: the system's own; e.g. parabola,plan)")
    p.add_argument("--power", type=float, default=None,
                   help="the measure's action energy P [(N m)^2 s or N^2 s] (default: the system's own)")
    p.add_argument("--process-noise", type=float, default=None,
                   help="the measure's process-noise intensity Q [(N m)^2 s^-1 or N^2 s^-1] (default: the system's own)")
    p.add_argument("--hold-s", type=float, default=HOLD_S,
                   help="seconds held to the end that count as success (double pendulum, cart-pole; default 5)")
    p.add_argument("--duration", type=float, default=None, help="episode length [s] (default: each system's)")
    p.add_argument("--map", action="store_true")
    p.add_argument("--processes", type=int, default=1,
                   help="run as N local processes on JAX's distributed runtime, the cores shared out (default 1)")
    args = p.parse_args()
    HOLD_S = args.hold_s
    if args.duration is not None:
        DURATION.update(dict.fromkeys(DURATION, args.duration))
    if args.processes > 1 and not IN_GROUP:
        sys.exit(distributed.launch(sys.argv[1:], args.processes, program=[__file__]))
    say = print if jax.process_index() == 0 else (lambda *a, **k: None)
    measure_settings = {k: v for k, v in (("power", args.power), ("process_noise", args.process_noise))
                        if v is not None}
    if measure_settings:
        say("measure settings: " + ", ".join(f"{k} = {v:g}" for k, v in measure_settings.items()) + "\n")
    rng = np.random.default_rng(2026)
    say(f"| system | measure | rule | success ({args.episodes} episodes) | median reach time [s] | wall [s] |")
    say("|---|---|---|---|---|---|")
    for name in args.systems.split(","):
        system = emp.systems.get(name)
        x0s = random_starts(system, args.episodes, rng)
        seeds = np.arange(args.episodes)
        for measure in args.measures.split(","):
            for rule in args.rules.split(","):
                rule_setting = {} if rule == "default" else {"rule": rule}
                ctl = control.default_controller(system, measure=measure, sim_noise=args.sim_noise,
                                                 **rule_setting, **measure_settings)
                t = time.perf_counter()
                r, med, _ = rate(system, ctl, x0s, seeds, DURATION[name])
                say(f"| {name} | {measure} | {ctl.rule.name} | {100 * r:.0f}% | "
                      f"{med if med is None else f'{med:.1f}'} | {time.perf_counter() - t:.1f} |", flush=True)
    if args.map:
        system = emp.systems.pendulum()
        k = 16
        x0s = random_starts(system, k, rng)
        horizons = [0.1, 0.2, 0.5, 1.0]
        lookaheads = [0.0, 0.1, 0.2, 0.4, 0.8]
        say(f"\nPendulum success rate (empowerment, {k} episodes each): rows t_e [s], columns lookahead Δt' [s]\n")
        say("| t_e \\ Δt' | " + " | ".join(f"{la:g}" for la in lookaheads) + " |")
        say("|---" * (len(lookaheads) + 1) + "|")
        for te in horizons:
            row = []
            for la in lookaheads:
                ctl = control.default_controller(system, horizon=te, lookahead=la, sim_noise=args.sim_noise,
                                                 **measure_settings)
                r, _, _ = rate(system, ctl, x0s, np.arange(k), DURATION["pendulum"])
                row.append(f"{100 * r:.0f}%")
            say(f"| {te:g} | " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
