#!/usr/bin/env python
r"""Benchmark: Stable-Baselines3 PPO on Pendulum-v1 with empowerment as its only reward, against
PPO on the env's own reward and a random policy, on the same timestep budget.

    python bench/bench_rl.py                                  # 3 seeds x 1e5 timesteps, about 12 min on 2 cores
    python bench/bench_rl.py --seeds 0 --timesteps 20000      # a smoke run

Agents (both PPO ones with the rl-baselines3-zoo's tuned Pendulum-v1 settings, `PPO_ZOO` of
`examples/rl_intrinsic_pendulum.py`: 4 sub-envs in SB3's `DummyVecEnv`, n_steps 1024,
gamma 0.9, gae_lambda 0.95, 10 epochs, lr 1e-3, clip 0.2, gSDE with sample freq 4, batch 64,
1e5 timesteps):

* `intrinsic`: reward = scale × `info["empowerment"]` [nats] of the simulator state after each
  step (`EmpowermentReward(..., env_reward=False)`: the env's reward is dropped);
* `env`: Pendulum-v1's own reward −(θ² + 0.1 θ̇² + 0.001 u²);
* `random`: torques uniform in [−2, 2] N·m (the env's bound).

Scores, on the env's own terms: after training, `--episodes` evaluation episodes (deterministic
policy, reset seeds 10000, 10001, ...: the same starts for every agent and seed), each the
env's 200 steps of 0.05 s: the env's return (summed reward, 0 at best), the fraction of the
steps upright (|θ| < 0.3 rad, θ wrapped to (−π, π], 0 upright, read from `env.unwrapped.state`
after each step), the same over the last 100 steps, and the mean empowerment. The learning
curves evaluate `--curve-episodes` episodes (seeds 20000, ...) before every PPO rollout.
Training wall time (and process CPU time, steadier when other jobs share the machine) is
`learn()`'s minus the curve evaluations' (it includes compiling the
measure, about 1 s per sub-env); SB3 trains whole rollouts of 4 × 1024 steps, so 1e5 asked for
is 102 400 trained. Also measured: the wrapper's
cost per env step in the `DummyVecEnv` (random actions), against the bare env's.

Writes `bench/results/rl_pendulum.json` and `rl_pendulum.png` (`--out`).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

print("bench_rl: importing JAX, torch and Stable-Baselines3 ...", file=sys.stderr, flush=True)  # progress: stderr
_imported = threading.Event()


def _importing():
    while not _imported.wait(5):
        print("  ... importing", file=sys.stderr, flush=True)


threading.Thread(target=_importing, daemon=True).start()
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
import argparse
import json
import os
import platform

import numpy as np
import rl_intrinsic_pendulum as rl
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

_imported.set()
AGENTS = ("intrinsic", "env", "random")
SCORES = ("env_return", "upright", "upright_last_half", "empowerment")


class Curve(BaseCallback):
    """Evaluates the current policy before every rollout (and `finish` after the last update):
    `points` = [(timesteps, mean env return, upright, upright last half, empowerment)]."""

    def __init__(self, beat, episodes: int, env):
        super().__init__()
        self.beat, self.episodes, self.env = beat, episodes, env
        self.points, self.eval_s, self.eval_cpu_s = [], 0.0, 0.0

    def _evaluate(self):
        t, cpu = time.perf_counter(), time.process_time()
        s = rl.evaluate(rl.policy_of(self.model), self.episodes, first_seed=20_000, env=self.env)
        self.eval_s += time.perf_counter() - t
        self.eval_cpu_s += time.process_time() - cpu
        self.points.append([int(self.num_timesteps)] + [float(np.mean(s[k])) for k in SCORES])

    def _on_rollout_start(self):
        self.beat.phase = f"evaluating {self.episodes} curve episodes"
        self._evaluate()
        self.beat.phase = "collecting steps"

    def _on_step(self) -> bool:
        return True

    def finish(self):
        self._evaluate()


def train(agent: str, seed: int, args, beat, env) -> dict:
    """One PPO run: its curve, its training wall time and its final evaluation."""
    beat.say(f"--- PPO on the {'empowerment' if agent == 'intrinsic' else 'env'} reward, seed {seed}: "
             f"{args.timesteps} timesteps", phase="building the sub-envs (compiling the measure)")
    model = rl.make_agent(agent, seed, args.scale)
    curve = Curve(beat, args.curve_episodes, env)
    t, cpu = time.perf_counter(), time.process_time()
    model.learn(args.timesteps, callback=[curve, rl.Progress(beat, every=8192, label=f"{agent:9s} s{seed} ")])
    wall, cpu = time.perf_counter() - t - curve.eval_s, time.process_time() - cpu - curve.eval_cpu_s
    curve.finish()
    beat.phase = f"evaluating {args.episodes} episodes"
    scores = rl.evaluate(rl.policy_of(model), args.episodes, env=env)
    beat.say(rl.summary_line(f"{agent} s{seed}", scores) + f"   trained {wall:.1f} s ({cpu:.1f} s CPU)", result=True)
    model.get_env().close()
    n = int(model.num_timesteps)  # whole rollouts of 4 x 1024: 102400 for 1e5
    return {"agent": agent, "seed": seed, "timesteps": n, "train_wall_s": wall, "train_cpu_s": cpu,
            "timesteps_per_s": n / wall, "load_average": os.getloadavg(), "curve": curve.points, "final": scores}


def step_cost(steps: int = 2000) -> dict:
    """µs per env step (wall, and process CPU `_cpu`) of the 4 sub-envs in a DummyVecEnv, random
    actions, per reward."""
    out = {}
    for agent in ("env", "intrinsic"):
        venv = DummyVecEnv([rl.env_maker(agent)] * rl.N_ENVS)
        venv.seed(0)
        venv.reset()
        actions = np.random.default_rng(0).uniform(-2, 2, (steps + 50, rl.N_ENVS, 1)).astype(np.float32)
        for a in actions[:50]:
            venv.step(a)
        t, cpu = time.perf_counter(), time.process_time()
        for a in actions[50:]:
            venv.step(a)
        out[agent] = (time.perf_counter() - t) / (steps * rl.N_ENVS) * 1e6
        out[f"{agent}_cpu"] = (time.process_time() - cpu) / (steps * rl.N_ENVS) * 1e6
        venv.close()
    out["measure_overhead"] = out["intrinsic"] - out["env"]
    out["measure_overhead_cpu"] = out["intrinsic_cpu"] - out["env_cpu"]
    return out


def pooled(runs: list[dict], agent: str) -> dict:
    """An agent's scores: the mean over its seeds of each seed's mean over the final episodes,
    the spread (std) of those seed means, and every episode's value pooled."""
    mine = [r for r in runs if r["agent"] == agent]
    out = {"seeds": [r["seed"] for r in mine]}
    for key in SCORES:
        per_seed = [float(np.mean(r["final"][key])) for r in mine]
        out[key] = {"mean": float(np.mean(per_seed)), "std_over_seeds": float(np.std(per_seed)), "per_seed": per_seed}
    for key in ("train_wall_s", "train_cpu_s", "timesteps_per_s"):
        if mine and key in mine[0]:
            out[key] = [float(r[key]) for r in mine]
    return out


def figure(runs: list[dict], summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    colours = {"intrinsic": "tab:blue", "env": "tab:orange", "random": "tab:gray"}
    names = {"intrinsic": "PPO on empowerment only", "env": "PPO on the env's reward", "random": "random torques"}
    for ax, (col, key, label) in zip(axes, ((1, "env_return", "env's own return per episode"),
                                            (2, "upright", "fraction of steps upright (|θ| < 0.3 rad)"),
                                            (4, "empowerment", "mean empowerment [nats]")), strict=True):
        for agent in ("intrinsic", "env"):
            curves = [np.asarray(r["curve"]) for r in runs if r["agent"] == agent]
            for c in curves:
                ax.plot(c[:, 0], c[:, col], color=colours[agent], alpha=0.3, lw=0.8)
            if curves:
                n = min(len(c) for c in curves)
                ax.plot(curves[0][:n, 0], np.mean([c[:n, col] for c in curves], axis=0), color=colours[agent],
                        lw=2, label=names[agent])
        ax.axhline(summary["random"][key]["mean"], color=colours["random"], ls="--", label=names["random"])
        ax.set_xlabel("training timesteps")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("SB3 PPO (rl-zoo Pendulum-v1 settings) on Pendulum-v1: curve evaluations, "
                 "thin lines one seed each, thick the mean", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(summary: dict) -> list[str]:
    head = (f"{'agent':10s} {'env return':>18s} {'upright':>14s} {'last half':>14s} {'empowerment':>12s} "
            f"{'train wall s':>14s} {'CPU s':>7s} {'steps/s':>8s}")
    lines = [head]
    for agent in AGENTS:
        s = summary[agent]
        cell = [f"{s[k]['mean']:8.1f} ± {s[k]['std_over_seeds']:6.1f}" if k == "env_return" else
                f"{s[k]['mean']:.3f} ± {s[k]['std_over_seeds']:.3f}" for k in SCORES[:3]]
        wall = f"{np.mean(s['train_wall_s']):14.1f}" if "train_wall_s" in s else f"{'-':>14s}"
        cpu = f"{np.mean(s['train_cpu_s']):7.1f}" if "train_cpu_s" in s else f"{'-':>7s}"
        rate = f"{np.mean(s['timesteps_per_s']):8.0f}" if "timesteps_per_s" in s else f"{'-':>8s}"
        lines.append(f"{agent:10s} {cell[0]:>18s} {cell[1]:>14s} {cell[2]:>14s} {s['empowerment']['mean']:12.4f} "
                     f"{wall} {cpu} {rate}")
    return lines


def environment() -> dict:
    import gymnasium
    import jax
    import stable_baselines3
    import torch

    return {"date": time.strftime("%Y-%m-%d %H:%M:%S"), "cpus": os.cpu_count(), "machine": platform.machine(),
            "python": platform.python_version(), "jax": jax.__version__, "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(), "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__, "load_average_at_end": os.getloadavg()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--timesteps", type=int, default=rl.ZOO_TIMESTEPS)
    p.add_argument("--seeds", default="0,1,2", help="comma-separated (default 0,1,2)")
    p.add_argument("--episodes", type=int, default=20, help="final evaluation episodes per run (default 20)")
    p.add_argument("--curve-episodes", type=int, default=5, help="episodes per learning-curve point (default 5)")
    p.add_argument("--scale", type=float, default=1.0, help="intrinsic reward = scale x empowerment (default 1)")
    p.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    beat = rl.Heartbeat()
    beat.say(f"upright: {rl.UPRIGHT}", phase="measuring the wrapper's cost per step")
    cost = step_cost()
    beat.say(f"per env step in DummyVecEnv: bare env {cost['env']:.0f} µs, with EmpowermentReward "
             f"{cost['intrinsic']:.0f} µs (the measure: +{cost['measure_overhead']:.0f} µs wall, "
             f"+{cost['measure_overhead_cpu']:.0f} µs CPU)", result=True)
    env, runs, t0 = rl.eval_env(), [], time.perf_counter()
    for seed in seeds:
        for agent in ("intrinsic", "env"):
            runs.append(train(agent, seed, args, beat, env))
        scores = rl.evaluate(rl.random_policy(seed), args.episodes, env=env)
        runs.append({"agent": "random", "seed": seed, "final": scores})
        beat.say(rl.summary_line(f"random s{seed}", scores), result=True)
    summary = {agent: pooled(runs, agent) for agent in AGENTS}
    beat.say(f"\nover seeds {seeds}, the last {args.episodes} evaluation episodes each (mean ± std over seeds); "
             f"upright: {rl.UPRIGHT}", result=True)
    for line in table(summary):
        beat.say(line, result=True)
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"settings": {"env": rl.ENV_ID, "timesteps": args.timesteps, "seeds": seeds, "episodes": args.episodes,
                           "curve_episodes": args.curve_episodes, "scale": args.scale, "ppo": rl.PPO_ZOO,
                           "n_envs": rl.N_ENVS, "upright": rl.UPRIGHT, "max_torque_Nm": 2.0, "dt_s": 0.05},
              "step_cost_us": cost, "summary": summary, "runs": runs, "total_wall_s": time.perf_counter() - t0,
              "environment": environment()}
    (args.out / "rl_pendulum.json").write_text(json.dumps(record, indent=1))
    figure(runs, summary, args.out / "rl_pendulum.png")
    beat.say(f"wrote {args.out / 'rl_pendulum.json'} and rl_pendulum.png; total {record['total_wall_s']:.0f} s",
             result=True)
    beat.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
