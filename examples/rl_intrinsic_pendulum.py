"""A Stable-Baselines3 PPO agent trained on Gymnasium's Pendulum-v1 with empowerment as its only
reward, then scored on the env's own reward.

    python examples/rl_intrinsic_pendulum.py                      # 1e5 timesteps, 2-3 min on 2 cores
    python examples/rl_intrinsic_pendulum.py --timesteps 20000    # a smoke run (not enough to learn)

needs `pip install 'empowerment[gym,rl]'` (Stable-Baselines3 and torch). No RL code of ours:
the agent is SB3's PPO with the rl-zoo's tuned Pendulum-v1 settings (`PPO_ZOO`), the env is
Gymnasium's, and the reward is `EmpowermentReward`'s value of the simulator state.

**The reward.** Each sub-env is `EmpowermentReward(Monitor(Pendulum-v1), scale, env_reward=False)`:
the env's own reward is dropped, so the reward PPO sees is exactly
`scale` × `info["empowerment"]`, the measure [nats] of the state after the step (the env's
default measure: empowerment, t_e = 0.2 s at Δt = 0.1 s, P = 40 (N·m)² s, Q = 1 (N·m)²/s;
about 1.61 nats hanging at rest, 1.68 upright at rest, its maximum). `Monitor` sits below the
wrapper, so `rollout/ep_rew_mean` and the progress lines report the env's own return.
The four sub-envs run in SB3's `DummyVecEnv`, each with its own single-env wrapper (the
measure costs about 0.12-0.17 ms per step, and compiles once per sub-env, about 1 s each).

**Upright** at a step: |θ| < 0.3 rad, θ the simulator's angle (`env.unwrapped.state[0]`, 0 at
upright) wrapped to (−π, π], read after the step. Pendulum-v1: torque |u| ≤ 2 N·m, dt = 0.05 s,
200 steps (10 s) per episode, each started at a random angle θ ∈ [−π, π] and rate
θ̇ ∈ [−1, 1] rad/s; the env's own reward per step is −(θ² + 0.1 θ̇² + 0.001 u²), 0 at best.

`bench/bench_rl.py` compares this agent with PPO on the env's reward and with a random policy.
"""
import argparse
import sys
import threading
import time


class Heartbeat:
    """Prints a line whenever nothing was printed for `quiet_s` seconds (PPO's update phase and
    the measure's compilation print nothing of their own). Progress goes to stderr, results
    (`say(..., result=True)`) to stdout."""

    def __init__(self, quiet_s: float = 5.0):
        self.quiet_s, self.phase, self.last = quiet_s, "starting", time.monotonic()
        self.start = self.last
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def say(self, line: str, phase: str | None = None, result: bool = False) -> None:
        print(line, file=sys.stdout if result else sys.stderr, flush=True)
        self.last = time.monotonic()
        if phase is not None:
            self.phase = phase

    def _run(self):
        while not self._stop.wait(0.5):
            if time.monotonic() - self.last > self.quiet_s:
                self.say(f"  ... {self.phase} ({time.monotonic() - self.start:.0f} s since start)")

    def stop(self):
        self._stop.set()
        self._thread.join()


if __name__ == "__main__":  # progress at once; imports take several seconds on a loaded machine
    BEAT = Heartbeat()
    BEAT.say("rl_intrinsic_pendulum: importing JAX, torch and Stable-Baselines3 ...", phase="importing")

import jax

jax.config.update("jax_enable_x64", True)

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from empowerment.adapters import gym as egym

# A 64x64 MLP: on 2 cores one thread is faster (8192 timesteps: 10 s on one thread, 67 s on two, loaded machine).
torch.set_num_threads(1)

ENV_ID = "Pendulum-v1"
UPRIGHT_RAD = 0.3
UPRIGHT = f"|theta| < {UPRIGHT_RAD} rad (theta = env.unwrapped.state[0], 0 upright, wrapped to (-pi, pi]), after each step"
N_ENVS = 4
#: rl-baselines3-zoo's tuned PPO settings for Pendulum-v1 (hyperparams/ppo.yml: n_envs 4, 1e5 timesteps,
#: MlpPolicy); the other PPO arguments are SB3's defaults (batch_size 64, clip_range_vf None, ...).
PPO_ZOO = {"n_steps": 1024, "gae_lambda": 0.95, "gamma": 0.9, "n_epochs": 10, "ent_coef": 0.0,
           "learning_rate": 1e-3, "clip_range": 0.2, "use_sde": True, "sde_sample_freq": 4}
ZOO_TIMESTEPS = 100_000


def wrapped_angle(theta):
    """θ [rad] wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(theta, dtype=float), 2 * np.pi)


def env_maker(reward: str, scale: float = 1.0):
    """A function making one sub-env: `reward` "intrinsic" (scale × empowerment only) or "env"
    (Pendulum-v1's own reward); both under a `Monitor` that records the env's own return."""
    if reward not in ("intrinsic", "env"):
        raise ValueError(f"reward must be 'intrinsic' or 'env', got {reward!r}")

    def make():
        env = Monitor(gym.make(ENV_ID))
        if reward == "intrinsic":
            env = egym.EmpowermentReward(env, scale=scale, env_reward=False)
        return env

    return make


def make_agent(reward: str, seed: int, scale: float = 1.0, n_envs: int = N_ENVS, **overrides):
    """SB3 PPO (`PPO_ZOO`, changed by `overrides`) on `n_envs` sub-envs in a `DummyVecEnv`."""
    venv = DummyVecEnv([env_maker(reward, scale)] * n_envs)
    venv.seed(seed)
    return PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **{**PPO_ZOO, **overrides})


class Progress(BaseCallback):
    """A line every `every` timesteps: the mean training reward per step, the fraction of
    training steps upright (θ from the observation (cos θ, sin θ, θ̇)), and the mean env return
    of the episodes finished since the last line (from the `Monitor`s)."""

    def __init__(self, heartbeat: Heartbeat, every: int = 4096, label: str = ""):
        super().__init__()
        self.heartbeat, self.every, self.label = heartbeat, every, label
        self.t0, self.next_at = time.monotonic(), every
        self._reset_window()

    def _reset_window(self):
        self.rewards, self.upright, self.returns = [], [], []

    def _on_training_start(self):
        self.t0 = time.monotonic()
        self.next_at = self.num_timesteps + self.every
        self.heartbeat.phase = "collecting steps"

    def _on_rollout_start(self):
        self.heartbeat.phase = "collecting steps"

    def _on_rollout_end(self):
        self.heartbeat.phase = f"updating the policy ({self.model.n_epochs} epochs over the rollout)"

    def _on_step(self) -> bool:
        obs = np.asarray(self.locals["new_obs"])
        self.rewards.extend(np.asarray(self.locals["rewards"], dtype=float))
        self.upright.extend(np.abs(np.arctan2(obs[:, 1], obs[:, 0])) < UPRIGHT_RAD)
        self.returns += [info["episode"]["r"] for info in self.locals["infos"] if "episode" in info]
        if self.num_timesteps >= self.next_at:
            elapsed = time.monotonic() - self.t0
            ret = f"{np.mean(self.returns):8.1f}" if self.returns else "       -"
            self.heartbeat.say(f"{self.label}{self.num_timesteps:7d} steps {elapsed:6.1f} s "
                               f"({self.num_timesteps / elapsed:4.0f}/s)  reward/step {np.mean(self.rewards):.4f}  "
                               f"upright {np.mean(self.upright):.2f}  env return {ret}")
            self._reset_window()
            self.next_at = self.num_timesteps + self.every
        return True


def eval_env():
    """Pendulum-v1 with the measure in `info["empowerment"]` and its own reward (scale 0); make
    one and reuse it: each `EmpowermentReward` compiles its measure (about 1 s)."""
    return egym.EmpowermentReward(gym.make(ENV_ID), scale=0.0)


def evaluate(act, episodes: int = 10, first_seed: int = 10_000, env=None) -> dict:
    """Runs `episodes` whole episodes of Pendulum-v1 (reset seeds `first_seed`, `first_seed`+1,
    ...: the same starts for every policy) with `act(obs) -> action`, on `env` (an `eval_env()`;
    default: a new one).

    **Returns:** per episode (lists): `env_return` (the env's own reward summed over the 200
    steps), `upright` (fraction of the steps upright, `UPRIGHT`), `upright_last_half` (of the last
    100 steps), `empowerment` (the mean measure over the steps [nats])."""
    env = eval_env() if env is None else env
    out = {"env_return": [], "upright": [], "upright_last_half": [], "empowerment": []}
    for i in range(episodes):
        obs, _ = env.reset(seed=first_seed + i)
        total, up, emp, done = 0.0, [], [], False
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += float(reward)
            up.append(abs(float(wrapped_angle(env.unwrapped.state[0]))) < UPRIGHT_RAD)
            emp.append(info["empowerment"])
            done = terminated or truncated
        for key, value in (("env_return", total), ("upright", np.mean(up)),
                           ("upright_last_half", np.mean(up[len(up) // 2:])), ("empowerment", np.mean(emp))):
            out[key].append(float(value))
    return out


def policy_of(model):
    """The trained agent's deterministic action (its mean action)."""
    return lambda obs: model.predict(obs, deterministic=True)[0]


def random_policy(seed: int = 0):
    """Uniform torques in [−2, 2] N·m."""
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-2.0, 2.0, size=1).astype(np.float32)


def summary_line(name: str, scores: dict) -> str:
    return (f"{name:28s} env return {np.mean(scores['env_return']):8.1f} ± {np.std(scores['env_return']):5.1f}   "
            f"upright {np.mean(scores['upright']):.2f} (last half {np.mean(scores['upright_last_half']):.2f})   "
            f"empowerment {np.mean(scores['empowerment']):.4f} nats")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--timesteps", type=int, default=ZOO_TIMESTEPS, help="training timesteps (default: the zoo's 1e5)")
    p.add_argument("--scale", type=float, default=1.0, help="reward = scale x empowerment [nats] (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes after training (default 10)")
    args = p.parse_args(argv)
    beat = globals().get("BEAT") or Heartbeat()
    beat.say(f"PPO (rl-zoo Pendulum-v1 settings) on reward = {args.scale} x empowerment only; "
             f"{args.timesteps} timesteps, {N_ENVS} sub-envs, seed {args.seed}", phase="compiling the measure")
    model = make_agent("intrinsic", args.seed, args.scale)
    t = time.perf_counter()
    model.learn(args.timesteps, callback=Progress(beat, every=4096))
    wall = time.perf_counter() - t
    beat.say(f"trained {model.num_timesteps} timesteps (whole rollouts of {N_ENVS} x {PPO_ZOO['n_steps']}) in "
             f"{wall:.1f} s ({model.num_timesteps / wall:.0f} timesteps/s)",
             phase=f"evaluating {args.episodes} episodes", result=True)
    beat.say(f"evaluation, {args.episodes} episodes from the same starts; upright: {UPRIGHT}", result=True)
    env = eval_env()
    beat.say(summary_line("PPO on empowerment only", evaluate(policy_of(model), args.episodes, env=env)),
             result=True)
    beat.say(summary_line("random torques", evaluate(random_policy(args.seed), args.episodes, env=env)), result=True)
    env.close()
    beat.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
