"""The Gymnasium adapter: the matching models against the environments' own dynamics, the
controller on the real environments, the intrinsic-reward wrapper, the missing extra."""

import importlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment.adapters import gym as eg

gym = pytest.importorskip("gymnasium")

N_STATES = 1000


def _pendulum_states(rng, n, v_max):
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-v_max, v_max, n)])


def _acrobot_states(rng, n):
    lo = [-np.pi, -np.pi, -4 * np.pi, -9 * np.pi]
    return rng.uniform(lo, np.negative(lo), (n, 4))


def _batched_vector_field(model):
    return jax.jit(jax.vmap(lambda x, a: model.vector_field(x, a, jnp.zeros(1))))


# ------------------------------------------------------------------ vector fields vs the envs

def _pendulum_field_error(model, xs, us):
    """max |model θ̈ − env θ̈|, the env's θ̈ being its velocity update over one step / dt (no
    clipping engages at these states), and max |model θ' − θ̇|."""
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    u = env.unwrapped
    vf = np.asarray(_batched_vector_field(model)(xs, us[:, None]))
    acc = np.empty(len(xs))
    for i, (x, a) in enumerate(zip(xs, us)):
        u.state = x.copy()
        u.step(np.array([a]))
        acc[i] = (u.state[1] - x[1]) / u.dt
    env.close()
    return max(np.max(np.abs(vf[:, 1] - acc)), np.max(np.abs(vf[:, 0] - xs[:, 1])))


def _acrobot_field_error(model, xs, us):
    """max relative difference between the model's vector field and `AcrobotEnv._dsdt`."""
    env = gym.make("Acrobot-v1")
    u = env.unwrapped
    vf = np.asarray(_batched_vector_field(model)(xs, us[:, None]))
    ref = np.array([u._dsdt(np.append(x, a))[:4] for x, a in zip(xs, us)])
    env.close()
    return np.max(np.abs(vf - ref) / np.maximum(1.0, np.abs(ref)))


def _wrong_pendulum_models():
    """Plausible mistakes the comparison must catch."""
    m, l, g = 1.0, 1.0, 10.0
    return {
        "point mass (no 3/2, no 3)": emp.systems.pendulum(m=m, l=l, g=g, action_bound=2.0),
        "gravity g/l instead of 3g/2l": emp.systems.pendulum(m=m / 3, l=l, g=g, action_bound=2.0),
        "inertia m l² instead of m l²/3": emp.systems.pendulum(m=9 * m / 4, l=2 * l / 3, g=g, action_bound=2.0),
        "gravity sign flipped": emp.systems.pendulum(m=0.75 * m, l=2 * l / 3, g=-g, action_bound=2.0),
        "theta from hanging": eg.matching_model("Pendulum-v1").replace(
            drift=lambda x, p: jnp.stack([x[1], p.g / p.l * jnp.sin(x[0] + jnp.pi)])),
        "torque sign flipped": eg.matching_model("Pendulum-v1").replace(
            gain=lambda x, p: jnp.stack([jnp.zeros(1), -jnp.ones(1) / (p.m * p.l**2)])),
    }


def test_pendulum_model_matches_env_vector_field():
    rng = np.random.default_rng(0)
    xs = _pendulum_states(rng, N_STATES, v_max=4.0)  # |Δθ̇| ≤ 21 rad/s² · 0.05 s: never clipped
    us = rng.uniform(-2.0, 2.0, N_STATES)  # within max_torque: not clipped
    model = eg.matching_model("Pendulum-v1")
    assert model.action_bound == 2.0
    assert _pendulum_field_error(model, xs, us) < 1e-12
    # The comparison is not blind: each plausible mistake is off by far more than rounding.
    for name, wrong in _wrong_pendulum_models().items():
        assert _pendulum_field_error(wrong, xs[:50], us[:50]) > 0.1, name


def test_acrobot_model_matches_env_vector_field():
    rng = np.random.default_rng(1)
    xs = _acrobot_states(rng, N_STATES)
    us = np.concatenate([rng.choice([-1.0, 0.0, 1.0], N_STATES // 2), rng.uniform(-1, 1, N_STATES - N_STATES // 2)])
    model = eg.matching_model("Acrobot-v1")
    assert model.action_bound == 1.0
    assert _acrobot_field_error(model, xs, us) < 1e-12
    # The built-in double pendulum without the angle shift (θ₁ from upright) must fail, as must a
    # flipped gravity or the NIPS paper's equations (no θ̇₁² term in θ̈₂).
    builtin = emp.systems.double_pendulum()
    flipped = model.replace(params=model.params._replace(g=-9.8))
    assert _acrobot_field_error(builtin, xs[:50], us[:50]) > 0.1
    assert _acrobot_field_error(flipped, xs[:50], us[:50]) > 0.1
    env = gym.make("Acrobot-v1")
    env.unwrapped.book_or_nips = "nips"
    ref = np.array([env.unwrapped._dsdt(np.append(x, a))[:4] for x, a in zip(xs[:50], us[:50])])
    vf = np.asarray(_batched_vector_field(model)(xs[:50], us[:50, None]))
    assert np.max(np.abs(vf - ref)) > 0.1
    with pytest.raises(emp.EmpowermentError, match="book"):
        eg.matching_model(env)


def test_acrobot_model_is_the_builtin_double_pendulum_shifted_by_pi():
    rng = np.random.default_rng(2)
    xs = _acrobot_states(rng, 20)
    us = rng.uniform(-1, 1, (20, 1))
    ours = np.asarray(_batched_vector_field(emp.systems.double_pendulum())(eg.to_builtin("Acrobot-v1", xs), us))
    theirs = np.asarray(_batched_vector_field(eg.matching_model("Acrobot-v1"))(xs, us))
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-13)


# ------------------------------------------------------------------ the env records

@pytest.mark.parametrize("env_id", eg.SUPPORTED_ENVS)
def test_each_env_record_agrees_with_its_env_and_its_builtin(env_id):
    record = eg.ENVS[env_id]
    assert record.env_id == env_id and eg.env_record(f"gym:{env_id}") is record
    env = gym.make(env_id)
    u = env.unwrapped
    # The defaults and the observation width are the env's own.
    assert record.decision_dt == u.dt and env.observation_space.shape == (record.obs_width,)
    model = eg.matching_model(env)
    env.close()
    assert model.task.controller_settings == record.controller_settings and model.task.catch is None
    assert record.controller_settings["decision_dt"] == u.dt
    # The model is the named built-in, with the model's parameters, at the state shifted by `shift`;
    # the task's goal and start are the built-in's, shifted (angles modulo 2π).
    builtin = getattr(emp.systems, record.builtin)().replace(params=model.params)
    rng = np.random.default_rng(5)
    xs = rng.uniform(-4, 4, (50, model.state_dim))
    us = rng.uniform(-1, 1, (50, 1))
    np.testing.assert_allclose(_batched_vector_field(model)(xs, us),
                               _batched_vector_field(builtin)(eg.to_builtin(env_id, xs), us), rtol=0, atol=1e-12)
    for field in ("goal", "start"):
        off = eg.to_builtin(env_id, getattr(model.task, field)) - np.asarray(getattr(builtin.task, field))
        np.testing.assert_allclose(emp.systems.wrap_angle(off), 0.0, atol=1e-15)


def test_the_records_map_continuous_actions_to_the_envs_own():
    pend, acro = (gym.make(env_id).unwrapped for env_id in ("Pendulum-v1", "Acrobot-v1"))
    for a in (-2.5, -0.7, -0.5, 0.0, 0.4, 1.9):
        a = np.array([a])
        # Pendulum-v1: the torque itself (the env clips it), as a float64 array of one.
        np.testing.assert_array_equal(eg.ENVS["Pendulum-v1"].applied(pend, a), a)
        action = eg.ENVS["Pendulum-v1"].to_env(pend, a)
        assert action.dtype == np.float64 and action.shape == (1,) and action[0] == a[0]
        # Acrobot-v1: the index of the nearest of the torques (-1, 0, +1) (the first of two equally near).
        index = eg.ENVS["Acrobot-v1"].to_env(acro, a)
        nearest = {-2.5: 0, -0.7: 0, -0.5: 0, 0.0: 1, 0.4: 1, 1.9: 2}[float(a[0])]
        assert index == nearest
        np.testing.assert_array_equal(eg.ENVS["Acrobot-v1"].applied(acro, a), [acro.AVAIL_TORQUE[nearest]])
    assert eg.ENVS["Pendulum-v1"].metrics is None
    with pytest.raises(emp.EmpowermentError, match="supported: Pendulum-v1, Acrobot-v1"):
        eg.env_record("CartPole-v1")


# ------------------------------------------------------------------ one full env step

def test_one_pendulum_env_step_is_the_model_stepped_the_envs_way():
    # Semi-implicit Euler of dt with u clipped to ±max_torque and θ̇ clipped to ±max_speed, here
    # over states and actions that do engage both clips.
    rng = np.random.default_rng(3)
    xs = _pendulum_states(rng, N_STATES, v_max=8.0)
    us = rng.uniform(-3.0, 3.0, N_STATES)
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    u = env.unwrapped
    model = eg.matching_model(env)
    acc = np.asarray(_batched_vector_field(model)(xs, np.clip(us, -u.max_torque, u.max_torque)[:, None]))[:, 1]
    v_new = np.clip(xs[:, 1] + acc * u.dt, -u.max_speed, u.max_speed)
    expected = np.column_stack([xs[:, 0] + v_new * u.dt, v_new])
    got = []
    for x, a in zip(xs, us):
        u.state = x.copy()
        u.step(np.array([a]))
        got.append(np.array(u.state))
    env.close()
    assert np.mean(np.abs(v_new) == u.max_speed) > 0.01  # the velocity clip was exercised
    np.testing.assert_allclose(np.array(got), expected, rtol=0, atol=1e-12)


def test_one_acrobot_env_step_is_the_model_stepped_the_envs_way():
    # One RK4 step of dt = 0.2 s with the torque held, angles wrapped to [-π, π], velocities clipped.
    rng = np.random.default_rng(4)
    xs = _acrobot_states(rng, N_STATES)
    idx = rng.integers(0, 3, N_STATES)
    env = gym.make("Acrobot-v1")
    env.reset(seed=0)
    u = env.unwrapped
    torques = np.asarray(u.AVAIL_TORQUE, dtype=float)
    model = eg.matching_model(env)
    rk4 = jax.jit(jax.vmap(lambda x, a: emp.rk4_step(lambda y: model.vector_field(y, a, jnp.zeros(1)), x, u.dt)))
    y = np.array(rk4(xs, torques[idx][:, None]))
    y[:, 2] = np.clip(y[:, 2], -u.MAX_VEL_1, u.MAX_VEL_1)
    y[:, 3] = np.clip(y[:, 3], -u.MAX_VEL_2, u.MAX_VEL_2)
    got = []
    for x, i in zip(xs, idx):
        u.state = x.copy()
        u.step(int(i))
        got.append(np.array(u.state))
    got = np.array(got)
    env.close()
    assert np.all(np.abs(got[:, :2]) <= np.pi)
    ang = got[:, :2] - y[:, :2]
    np.testing.assert_allclose(np.angle(np.exp(1j * ang)), 0.0, atol=1e-10)  # equal modulo 2π
    np.testing.assert_allclose(got[:, 2:], y[:, 2:], rtol=1e-10, atol=1e-10)


# ------------------------------------------------------------------ the controller on the envs

def test_pendulum_v1_swings_up_from_hanging_with_the_defaults():
    # Measured: upright (< 0.2 rad) for good from 3.30 s; 16 starts perturbed by ±0.3 all by 3.6 s.
    # 4.5 s leaves room for rounding-level differences, not for a controller that merely swings.
    episode, summary = eg.run_controller("Pendulum-v1", duration=10.0)
    assert summary["info"]["env_id"] == "Pendulum-v1" and summary["x0"] == [np.pi, 0.0]
    assert summary["reached_at_s"] is not None and summary["reached_at_s"] <= 4.5
    assert summary["held_s"] >= 10.0 - 4.5
    assert summary["mean_abs_action_last_5s"] < 1e-3
    assert summary["settings"]["plant"]["decision_dt"] == 0.05
    assert np.max(np.abs(episode.actions)) <= 2.0 + 1e-12
    # The states are the env's own: each is one env step (semi-implicit Euler, clips) from the last.
    g, m, l, dt = 10.0, 1.0, 1.0, 0.05
    th, v = episode.states[:-1, 0], episode.states[:-1, 1]
    v_new = np.clip(v + (3 * g / (2 * l) * np.sin(th) + 3 / (m * l**2) * episode.actions[:, 0]) * dt, -8, 8)
    np.testing.assert_allclose(episode.states[1:, 1], v_new, rtol=0, atol=1e-12)
    np.testing.assert_allclose(episode.states[1:, 0], th + v_new * dt, rtol=0, atol=1e-12)


def test_acrobot_episode_uses_the_envs_torques_and_ends_at_termination_unless_asked():
    # Short settings to keep the compile small; start bent up so that the env's termination
    # condition (tip height > 1) holds at once: by default the episode ends after that first
    # step (Gymnasium's contract); with until_done=False stepping goes on.
    x0 = [np.pi - 0.1, 0.0, 0.0, 0.0]
    changes = {"horizon": 0.5, "lookahead": 0.2}
    ended, summary = eg.run_controller("Acrobot-v1", changes=changes, duration=1.0, x0=x0)
    assert ended.states.shape == (2, 4) and summary["terminated_at_s"] == pytest.approx(0.2)
    episode, summary = eg.run_controller("Acrobot-v1", changes=changes, duration=1.0, x0=x0, until_done=False)
    assert episode.states.shape == (6, 4) and episode.actions.shape == (5, 1)
    assert set(np.unique(episode.actions)) <= {-1.0, 0.0, 1.0}
    assert summary["env_terminated_at_s"] == 0.0
    assert summary["closest_to_upright_rad"] == pytest.approx(0.1, abs=1e-12)
    assert {"reached_at_s", "held_s", "mean_abs_action_last_5s", "goal", "wall_s", "settings"} <= set(summary)
    assert np.all(np.abs(episode.states[1:, :2]) <= np.pi)  # the env wrapped the angles


def test_unsupported_env_and_env_dt_are_refused():
    # CartPole-v1 has no matching model and its Discrete actions no continuous equivalent.
    with pytest.raises(emp.EmpowermentError, match=r"CartPole-v1's action space Discrete\(2\)"):
        eg.run_controller("CartPole-v1")
    with pytest.raises(emp.EmpowermentError, match="Pendulum-v1"):
        eg.matching_model("MountainCarContinuous-v0")
    with pytest.raises(emp.EmpowermentError, match="decision_dt"):
        eg.run_controller("Pendulum-v1", changes={"decision_dt": 0.01}, duration=1.0)
    assert eg.matching_model("gym:Pendulum-v1").name == "gym:Pendulum-v1"
    assert eg.torque_index([-1.0, 0.0, 1.0], 0.4) == 1 and eg.torque_index([-1.0, 0.0, 1.0], -0.7) == 0


# ------------------------------------------------------------------ the intrinsic reward

def test_empowerment_reward_wrapper_adds_scale_times_the_measure():
    scale = 0.25
    # The internal state (float64) here, for a comparison to rounding; the observation's float32
    # state is checked below.
    wrapped = eg.EmpowermentReward(gym.make("Pendulum-v1"), scale=scale, from_observation=False)
    plain = gym.make("Pendulum-v1")
    # The measure computed independently: the default Pendulum-v1 settings spelled out.
    model = emp.discretize(eg.matching_model("Pendulum-v1"), dt=0.1, method="rk4")

    def expected(x):
        return float(emp.generalized_empowerment(model, jnp.asarray(x), T_e=2, T_a=2, delta_T=0, power=40.0,
                                                 obs_noise=1.0, process_noise=1.0))

    obs_w, info = wrapped.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    np.testing.assert_array_equal(obs_w, obs_p)
    assert info["empowerment"] == pytest.approx(expected(wrapped.unwrapped.state), rel=1e-12)
    values = []
    for a in (2.0, -1.0, 0.5, 0.0):
        obs_w, r_w, term_w, trunc_w, info = wrapped.step(np.array([a], dtype=np.float32))
        obs_p, r_p, term_p, trunc_p, _ = plain.step(np.array([a], dtype=np.float32))
        np.testing.assert_array_equal(obs_w, obs_p)
        assert (term_w, trunc_w) == (term_p, trunc_p)
        value = info["empowerment"]
        assert value == pytest.approx(expected(wrapped.unwrapped.state), rel=1e-12)
        assert r_w == float(r_p) + scale * value
        values.append(value)
    assert len(set(values)) == len(values) and all(v > 0 for v in values)
    # scale 0 leaves the reward alone; another measure gives another value.
    quiet = eg.EmpowermentReward(gym.make("Pendulum-v1"), measure="kicked-cef")
    quiet.reset(seed=5)
    plain.reset(seed=5)
    _, r_q, _, _, info_q = quiet.step(np.array([1.0], dtype=np.float32))
    _, r_p, _, _, _ = plain.step(np.array([1.0], dtype=np.float32))
    assert r_q == r_p and info_q["empowerment"] != values[0]


def test_empowerment_reward_wrapper_passes_gymnasiums_env_checker():
    from gymnasium.utils.env_checker import check_env

    wrapped = eg.EmpowermentReward(gym.make("Acrobot-v1"), scale=0.1, horizon=0.3)
    with pytest.warns(UserWarning):  # check_env warns that the env is wrapped
        check_env(wrapped, skip_render_check=True)
    _, info = wrapped.reset(seed=0)
    _, reward, terminated, truncated, info = wrapped.step(1)
    assert np.isfinite(info["empowerment"]) and reward == -1.0 + 0.1 * info["empowerment"]
    assert not terminated and not truncated


@pytest.mark.parametrize("env_id", eg.SUPPORTED_ENVS)
def test_the_state_read_from_the_observation_gives_the_measure_of_the_internal_state(env_id):
    # Both envs' observations determine the state (cos, sin of the angles and the velocities);
    # they are float32, so the state and the measure agree to float32 rounding (~1e-7).
    by_obs = eg.EmpowermentReward(gym.make(env_id), horizon=0.4)
    by_state = eg.EmpowermentReward(gym.make(env_id), horizon=0.4, from_observation=False)
    (obs, a), (_, b) = by_obs.reset(seed=3), by_state.reset(seed=3)
    np.testing.assert_allclose(eg.state_from_observation(env_id, obs) % (2 * np.pi),
                               np.asarray(by_obs.unwrapped.state) % (2 * np.pi), rtol=1e-6, atol=1e-6)
    assert a["empowerment"] == pytest.approx(b["empowerment"], rel=1e-6)
    action = by_obs.action_space.sample() if env_id == "Acrobot-v1" else np.array([0.7], np.float32)
    (*_, a), (*_, b) = by_obs.step(action), by_state.step(action)
    assert a["empowerment"] == pytest.approx(b["empowerment"], rel=1e-6)
    with pytest.raises(emp.EmpowermentError, match="components"):
        eg.state_from_observation(env_id, np.zeros(7))


def test_vector_wrapper_equals_the_single_env_wrapper_per_sub_env():
    n, scale = 3, 0.5
    vec = eg.VectorEmpowermentReward(gym.make_vec("Pendulum-v1", num_envs=n, vectorization_mode="sync"), scale=scale)
    singles = [eg.EmpowermentReward(gym.make("Pendulum-v1"), scale=scale) for _ in range(n)]
    _, infos = vec.reset(seed=[10, 11, 12])
    first = [s.reset(seed=10 + k)[1]["empowerment"] for k, s in enumerate(singles)]
    np.testing.assert_allclose(infos["empowerment"], first, rtol=1e-12)
    actions = np.array([[0.5], [-1.0], [2.0]], np.float32)
    _, rewards, _, _, infos = vec.step(actions)
    stepped = [s.step(a) for s, a in zip(singles, actions)]
    np.testing.assert_allclose(infos["empowerment"], [st[4]["empowerment"] for st in stepped], rtol=1e-12)
    np.testing.assert_allclose(rewards, [st[1] for st in stepped], rtol=1e-6)  # the env's float32 rewards


def test_registered_intrinsic_envs_make_and_pass_the_env_checker():
    from gymnasium.utils.env_checker import check_env

    assert eg.register_envs() == ["empowerment/Pendulum-v1", "empowerment/Acrobot-v1"]
    assert eg.register_envs() == ["empowerment/Pendulum-v1", "empowerment/Acrobot-v1"]  # idempotent
    env = gym.make("empowerment/Pendulum-v1", scale=0.2, measure_changes={"horizon": 0.2})
    assert env.spec.max_episode_steps == gym.spec("Pendulum-v1").max_episode_steps
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    _, reward, *_, info2 = env.step(np.array([0.0], np.float32))
    assert info["empowerment"] > 0 and np.isfinite(reward) and "empowerment" in info2


# ------------------------------------------------------------------ the optional extra

def test_missing_gymnasium_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # "import gymnasium" now raises ImportError
    with pytest.raises(emp.EmpowermentError, match=r"empowerment\[gym\]"):
        eg.run_controller("Pendulum-v1")
    with pytest.raises(emp.EmpowermentError, match=r"empowerment\[gym\]"):
        eg.matching_model("Pendulum-v1")
    # The module itself imports without gymnasium; only the wrapper class needs it.
    monkeypatch.delitem(sys.modules, "empowerment.adapters.gym")
    import empowerment.adapters as adapters

    monkeypatch.setattr(adapters, "gym", eg)  # restored afterwards
    fresh = importlib.import_module("empowerment.adapters.gym")
    assert fresh is not eg and fresh.SUPPORTED_ENVS == ("Pendulum-v1", "Acrobot-v1")
    with pytest.raises(emp.EmpowermentError, match=r"empowerment\[gym\]"):
        fresh.EmpowermentReward
