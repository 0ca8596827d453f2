"""Gymnasium envs as they are configured: an instance's own parameters, wrappers and time limit;
the measure of the simulator's state under observation wrappers; black boxes; the vector
wrapper per sub-env; the registered ids."""

import numpy as np
import pytest

import empowerment as emp
from empowerment.adapters import gym as eg
from empowerment.adapters import gym_plant

gym = pytest.importorskip("gymnasium")

HORIZON = {"horizon": 0.2}


def _pendulum(g=5.0, max_torque=1.0, **kwargs):
    env = gym.make("Pendulum-v1", g=g, **kwargs)
    env.unwrapped.max_torque = max_torque
    return env


def _by_hand(g, max_torque):
    """The matching model spelled out from the env's g and torque (uniform rod m = l = 1)."""
    return emp.systems.pendulum(m=0.75, l=2.0 / 3.0, g=g, action_bound=max_torque)


STATES = np.array([[np.pi, 0.0], [0.5, -1.0], [2.0, 3.0]])


def test_measure_of_a_configured_pendulum_is_its_own_models():
    f = eg.measure_function(_pendulum())
    spec = emp.control.default_controller(eg.matching_model("Pendulum-v1")).measure
    mine = np.array([float(f(x)) for x in STATES])
    theirs = np.array([float(spec.bind(_by_hand(5.0, 1.0))(x)) for x in STATES])
    default = np.array([float(eg.measure_function("Pendulum-v1")(x)) for x in STATES])
    np.testing.assert_allclose(mine, theirs, rtol=1e-12)
    assert np.all(np.abs(mine - default) > 1e-3)
    assert float(f(np.array([3, 0]))) == float(f(np.array([3.0, 0.0])))  # an integer state is a float one
    model = eg.matching_model(_pendulum())
    assert model.params.g == 5.0 and model.action_bound == 1.0
    assert eg.matching_model("Pendulum-v1", g=5.0).params.g == 5.0


def test_a_control_episode_steps_the_configured_env_itself():
    env = _pendulum(max_episode_steps=6)
    episode, summary = eg.run_controller(env, changes={"lookahead": 0.1})
    assert episode.states.shape == (7, 2) and summary["time_limit_s"] == pytest.approx(0.3)
    assert summary["truncated_at_s"] == pytest.approx(0.3) and summary["terminated_at_s"] is None
    assert summary["info"]["model"] == "matching" and np.max(np.abs(episode.actions)) <= 1.0
    g, dt = 5.0, 0.05  # each state is one step of the g = 5 env (semi-implicit Euler) from the last
    th, v = episode.states[:-1, 0], episode.states[:-1, 1]
    v_new = np.clip(v + (1.5 * g * np.sin(th) + 3 * episode.actions[:, 0]) * dt, -8, 8)
    np.testing.assert_allclose(episode.states[1:, 1], v_new, rtol=0, atol=1e-12)
    default, _ = eg.run_controller("Pendulum-v1", changes={"lookahead": 0.1}, duration=0.3)
    assert np.max(np.abs(default.states[-1] - episode.states[-1])) > 1e-3


def test_observation_wrappers_leave_the_measure_alone():
    from gymnasium.wrappers import (
        FrameStackObservation,
        NormalizeObservation,
        TransformObservation,
    )

    plain = eg.EmpowermentReward(_pendulum(), scale=1.0, **HORIZON)
    wrapped = {
        "normalize": NormalizeObservation(_pendulum()),
        "transform": TransformObservation(_pendulum(), lambda o: 3 * o + 1, None),
        "frames": FrameStackObservation(_pendulum(), 3),
    }
    _, ref = plain.reset(seed=4)
    ref_step = plain.step(np.array([0.5], np.float32))
    for name, env in wrapped.items():
        rewarded = eg.EmpowermentReward(env, scale=1.0, **HORIZON)
        _, info = rewarded.reset(seed=4)
        assert info["empowerment"] == ref["empowerment"], name
        step = rewarded.step(np.array([0.5], np.float32))
        assert step[4]["empowerment"] == ref_step[4]["empowerment"] and step[1] == ref_step[1], name


def test_vector_rewards_per_sub_env_parameters_with_the_mask():
    vec = gym.make_vec("Pendulum-v1", num_envs=2, vectorization_mode="sync", g=5.0)
    vec.envs[1].unwrapped.g = 10.0  # sub-envs with their own parameters
    rewarded = eg.VectorEmpowermentReward(vec, scale=0.5, **HORIZON)
    _, infos = rewarded.reset(seed=[1, 2])
    assert infos["_empowerment"].tolist() == [True, True]
    _, rewards, _, _, infos = rewarded.step(np.array([[0.3], [0.3]], np.float32))
    spec = emp.control.default_controller(eg.matching_model("Pendulum-v1"), **HORIZON).measure
    states = [np.asarray(e.unwrapped.state) for e in vec.envs]
    expected = [float(spec.bind(_by_hand(g, 2.0))(x)) for g, x in zip((5.0, 10.0), states)]
    np.testing.assert_allclose(infos["empowerment"], expected, rtol=1e-12)
    assert len(rewarded._groups) == 2
    assert np.all(rewards <= 0.5 * infos["empowerment"] + 1e-6)  # Pendulum's own rewards are ≤ 0


def test_env_reward_false_leaves_the_intrinsic_reward_alone():
    action = np.array([0.3], np.float32)
    single = eg.EmpowermentReward(gym.make("Pendulum-v1"), scale=0.5, env_reward=False, **HORIZON)
    single.reset(seed=1)
    _, reward, _, _, info = single.step(action)
    assert reward == 0.5 * info["empowerment"] and reward > 0  # Pendulum's own reward (≤ 0) is gone
    vec = eg.VectorEmpowermentReward(gym.make_vec("Pendulum-v1", num_envs=2, vectorization_mode="sync"), scale=0.5,
                                     env_reward=False, **HORIZON)
    vec.reset(seed=[1, 2])
    _, rewards, _, _, infos = vec.step(np.stack([action, action]))
    np.testing.assert_array_equal(rewards, 0.5 * infos["empowerment"])


class _HeavyPendulum(pytest.importorskip("gymnasium.envs.classic_control").PendulumEnv):
    """A Pendulum subclass with other physics (viscous friction): no matching model."""

    def step(self, u):
        out = super().step(u)
        self.state = np.array([self.state[0], 0.9 * self.state[1]])
        return out


def test_a_subclass_with_other_physics_is_a_black_box_of_its_own_simulator():
    env = gym.wrappers.TimeLimit(_HeavyPendulum(), max_episode_steps=4)
    assert "class=_HeavyPendulum" in eg.model_mismatch(env)
    with pytest.raises(emp.EmpowermentError, match="_HeavyPendulum"):
        eg.matching_model(env)
    box = gym_plant.env_system(env)
    assert isinstance(box, emp.BlackBoxSystem) and box.dt == 0.05 and box.task is not None
    x1 = box.step(np.array([1.0, 2.0]), np.array([0.5]))
    assert x1[1] == pytest.approx(0.9 * (2.0 + (15 * np.sin(1.0) + 1.5) * 0.05), rel=1e-12)
    episode, summary = eg.run_controller(env, changes={"lookahead": 0.05, "horizon": 0.1})
    assert summary["info"]["model"] == "black-box" and episode.states.shape == (5, 2)
    assert summary["truncated_at_s"] == pytest.approx(0.2)


class _NoState(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))
    dt = 0.1

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 0.0, False, False, {}


def test_an_env_whose_state_cannot_be_set_is_refused_in_one_line():
    with pytest.raises(emp.EmpowermentError, match="cannot set the simulator state") as info:
        gym_plant.env_system(_NoState())
    assert "\n" not in str(info.value)


def test_registered_ids_take_the_envs_keywords_and_pass_the_checker():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("empowerment/Pendulum-v1", g=5.0, measure_changes=HORIZON)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    spec = emp.control.default_controller(eg.matching_model("Pendulum-v1"), **HORIZON).measure
    assert info["empowerment"] == pytest.approx(float(spec.bind(_by_hand(5.0, 2.0))(env.unwrapped.state)), rel=1e-12)
    assert gym.make("empowerment.adapters.gym:empowerment/Acrobot-v1").spec.max_episode_steps == 500


@pytest.mark.slow
def test_async_vector_env_with_spawn():
    vec = gym.make_vec("empowerment/Pendulum-v1", num_envs=2, vectorization_mode="async",
                       vector_kwargs={"context": "spawn"}, measure_changes=HORIZON)
    try:
        _, infos = vec.reset(seed=0)
        assert np.all(infos["empowerment"] > 0) and infos["_empowerment"].all()
    finally:
        vec.close()
