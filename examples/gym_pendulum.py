"""Gymnasium's own Pendulum-v1 swung up with no reward, and empowerment as an intrinsic reward.

    python examples/gym_pendulum.py            # needs pip install 'empowerment[gym]'

1. `run_controller` steps the real environment (its semi-implicit Euler, its clipping) and
   scores the greedy rule's candidates on the matching model (`matching_model`).
2. `EmpowermentReward` puts the empowerment of the env's state in `info["empowerment"]` and
   adds `scale` times it to the reward, for reinforcement-learning agents.
"""
import json

from _heartbeat import Heartbeat  # examples/_heartbeat.py: progress lines on stderr

beat = Heartbeat()
beat.step("gym_pendulum.py: loading JAX, Gymnasium and empowerment ...")

import jax

jax.config.update("jax_enable_x64", True)

import gymnasium as gym
import numpy as np

from empowerment.adapters import gym as egym

if __name__ == "__main__":
    beat.step("swinging up Pendulum-v1 for 30 s (the first decision compiles the measure) ...")
    episode, summary = egym.run_controller("Pendulum-v1", duration=30.0, seed=0)
    summary.pop("settings")
    print(json.dumps(summary, indent=1))

    beat.step("empowerment as an intrinsic reward: 5 random steps (the first compiles the wrapper's measure) ...")
    env = egym.EmpowermentReward(gym.make("Pendulum-v1"), scale=0.1)
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-2, 2, size=1).astype(np.float32))
        print(f"theta = {env.unwrapped.state[0]:+.3f} rad   empowerment = {info['empowerment']:.4f} nats   "
              f"reward (env + 0.1 x empowerment) = {reward:+.4f}")
    beat.done()
