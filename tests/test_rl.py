"""A maintained RL library learns on the intrinsic reward through the wrapper (issue 20, item 4):
Stable-Baselines3's PPO runs a few hundred steps on Pendulum-v1 built as
`examples/rl_intrinsic_pendulum.py` builds it (`EmpowermentReward(..., env_reward=False)`,
four `DummyVecEnv` sub-envs there, two here), and the reward SB3 sees is the scale times the
measure of each sub-env's simulator state, computed here on its own by `measure_function`. The
training run itself and its figures are `bench/bench_rl.py`'s."""

import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import gymnasium as gym
from stable_baselines3.common.callbacks import BaseCallback

from empowerment.adapters import gym as egym

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "rl_intrinsic_pendulum.py"
SCALE, N_ENVS, N_STEPS, ROLLOUTS = 0.5, 2, 128, 2  # 256 steps per sub-env: one 200-step episode ends in each


def load_example():
    spec = importlib.util.spec_from_file_location("rl_intrinsic_pendulum", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Record(BaseCallback):
    """What SB3 saw at each step: its rewards and dones (before its own time-limit bootstrap),
    and every sub-env's simulator state then."""

    def __init__(self):
        super().__init__()
        self.rewards, self.dones, self.states = [], [], []

    def _on_step(self) -> bool:
        self.rewards.append(np.array(self.locals["rewards"], dtype=float))
        self.dones.append(np.array(self.locals["dones"], dtype=bool))
        self.states.append(np.stack([np.array(e.unwrapped.state, dtype=float) for e in self.training_env.envs]))
        return True


@pytest.fixture(scope="module")
def trained():
    rl = load_example()
    model = rl.make_agent("intrinsic", seed=0, scale=SCALE, n_envs=N_ENVS, n_steps=N_STEPS, batch_size=64,
                          n_epochs=2)
    before = [p.detach().clone() for p in model.policy.parameters()]
    record = Record()
    model.learn(N_ENVS * N_STEPS * ROLLOUTS, callback=record)
    return model, record, before


def test_ppo_learns_a_few_hundred_steps_through_the_wrapper(trained):
    model, record, before = trained
    assert model.num_timesteps == N_ENVS * N_STEPS * ROLLOUTS == len(record.rewards) * N_ENVS
    changed = [not np.array_equal(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters(),
                                                                                    strict=True)]
    assert any(changed)  # PPO's updates ran
    assert all(np.isfinite(p.detach().numpy()).all() for p in model.policy.parameters())


def test_the_reward_sb3_sees_is_the_scale_times_the_measure_of_the_simulator_state(trained):
    _, record, _ = trained
    f = egym.measure_function(gym.make("Pendulum-v1"))  # the env's default measure, built on its own
    rewards, dones, states = (np.concatenate(v) for v in (record.rewards, record.dones, record.states))
    assert dones.sum() == N_ENVS  # each sub-env ended its episode once (and was reset: its state is the new one's)
    expected = SCALE * np.array([float(f(x)) for x in states[~dones]])
    np.testing.assert_allclose(rewards[~dones], expected, rtol=1e-6)  # SB3's reward buffer is float32
    assert 1.5 < expected.min() / SCALE and expected.max() / SCALE < 1.7  # nats, about 1.61 hanging to 1.68 upright


def test_the_monitor_below_the_wrapper_reports_the_envs_own_return(trained):
    model, _, _ = trained
    returns = [info["r"] for info in model.ep_info_buffer]
    assert len(returns) == N_ENVS and all(r < 0 for r in returns)  # Pendulum's own reward is ≤ 0; the intrinsic > 0


@pytest.mark.slow
def test_the_example_prints_within_5_s_and_is_never_silent_for_10_s():
    proc = subprocess.Popen([sys.executable, str(EXAMPLE), "--timesteps", "4096", "--episodes", "1"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    start, times, lines = time.monotonic(), [], []
    for line in proc.stdout:
        times.append(time.monotonic() - start)
        lines.append(line)
    assert proc.wait(timeout=300) == 0, "".join(lines)[-2000:]
    gaps = np.diff([0.0] + times + [time.monotonic() - start])
    assert times[0] < 5.0 and gaps.max() < 10.0, list(zip(times, lines, strict=True))
    out = "".join(lines)
    assert "PPO on empowerment only" in out and "random torques" in out and "trained in" in out
