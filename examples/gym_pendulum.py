"""Gymnasium's own Pendulum-v1 swung up with no reward, and empowerment as an intrinsic reward.

    python examples/gym_pendulum.py            # needs pip install 'empowerment[gym]'

1. `run_controller` steps the real environment (its semi-implicit Euler, its clipping) and
   scores the greedy rule's candidates on the matching model (`matching_model`).
2. `EmpowermentReward` puts the empowerment of the env's state in `info["empowerment"]` and
   adds `scale` times it to the reward, for reinforcement-learning agents.
"""
import json

import jax

jax.config.update("jax_enable_x64", True)

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from empowerment.adapters import gym as egym  # noqa: E402

if __name__ == "__main__":
    episode, summary = egym.run_controller("Pendulum-v1", duration=30.0, seed=0)
    summary.pop("settings")
    print(json.dumps(summary, indent=1))

    env = egym.EmpowermentReward(gym.make("Pendulum-v1"), scale=0.1)
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-2, 2, size=1).astype(np.float32))
        print(f"theta = {env.unwrapped.state[0]:+.3f} rad   empowerment = {info['empowerment']:.4f} nats   "
              f"reward (env + 0.1 x empowerment) = {reward:+.4f}")
