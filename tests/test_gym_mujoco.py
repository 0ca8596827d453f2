"""Gymnasium MuJoCo envs as their own MuJoCo model: the C model and MJX checked against the env's
own step, the measure against the env's own simulator, episodes ending where the env ends them,
and the CLI's `gym:ENV` / `mjx:gym:ENV`."""

import json

import numpy as np
import pytest

import empowerment as emp
from empowerment import loading
from empowerment.adapters import gym_mujoco, gym_plant

gym = pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")
pytest.importorskip("imageio")  # Gymnasium's MuJoCo envs import it (the extra gymnasium[mujoco])

#: A state of InvertedPendulum-v5 (slider [m], hinge [rad], their rates) away from zero.
STATE = np.array([0.1, 0.05, -0.2, 0.3])


def _env(env_id="InvertedPendulum-v5", **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    return env


def test_a_mujoco_env_is_its_own_model_in_c_mujoco():
    env = _env()
    system = gym_plant.env_system(env)
    assert isinstance(system, emp.BlackBoxSystem) and system.name == "gym:InvertedPendulum-v5"
    assert system.integrator == "mujoco-rk4x2" and system.dt == pytest.approx(env.unwrapped.dt)
    assert system.state_names == ("slider", "hinge", "slider_dot", "hinge_dot") and system.action_bound == 3.0
    own = gym_plant.env_system(env, backend="black-box")  # the env's own step, set_state ... step
    a = np.array([1.25])
    np.testing.assert_allclose(system.step(STATE, a), own.step(STATE, a), rtol=0, atol=1e-13)


def test_the_measure_on_the_model_is_the_measure_on_the_envs_own_step():
    # The env's own step differenced (float64 actions) against MuJoCo's tangent-space
    # differences of the same physics: both Jacobians are good to ~1e-9 relative (their
    # rounding, eps = 1e-6 and 6e-6), so the measures agree to ~1e-8; 1e-6 leaves room for the
    # log-det of a 4-D channel.
    env = _env()
    model = gym_plant.measure_function(env)
    own = gym_plant.measure_function(env, backend="black-box")
    for x in (STATE, np.zeros(4)):
        assert float(model(x)) == pytest.approx(float(own(x)), rel=1e-6)


def test_the_envs_configuration_reaches_the_model():
    env = _env(frame_skip=4)  # a constructor keyword: 4 x 0.02 s per step
    system = gym_plant.env_system(env)
    assert system.dt == pytest.approx(0.08) and system.integrator == "mujoco-rk4x4"
    default = gym_plant.env_system(_env())
    a = np.array([1.0])
    assert np.max(np.abs(system.step(STATE, a) - default.step(STATE, a))) > 1e-3


def test_an_env_whose_step_does_more_than_mj_step_keeps_its_own_step():
    from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv

    class Doubled(InvertedPendulumEnv):
        def step(self, action):
            return super().step(2.0 * np.asarray(action))

    env = Doubled()
    env.reset(seed=0)
    assert "as a black box of its own simulator" in gym_plant.env_system(env).description
    assert "differs from the env's own step" in gym_mujoco.step_mismatch(env, gym_mujoco.model_system(env))
    with pytest.raises(emp.EmpowermentError, match="backend='black-box'"):
        gym_plant.env_system(env, backend="mujoco")
    with pytest.raises(emp.EmpowermentError, match="needs a Gymnasium MuJoCo env"):
        gym_plant.env_system("Pendulum-v1", backend="mjx")
    with pytest.raises(emp.EmpowermentError, match="backend must be one of"):
        gym_plant.env_system(env, backend="c")


def test_an_episode_ends_where_the_env_terminates_it():
    # InvertedPendulum-v5 terminates when |hinge| > 0.2 rad. From 0.19 rad and falling, with
    # the short default horizon, the pole falls: the episode stops after that step.
    x0 = [0.0, 0.19, 0.0, 1.0]
    episode, summary = gym_plant.run_controller("InvertedPendulum-v5", x0=x0, duration=4.0)
    assert summary["terminated_at_s"] is not None and summary["ended_at_s"] == pytest.approx(summary["terminated_at_s"])
    assert episode.times[-1] == pytest.approx(summary["terminated_at_s"]) and abs(episode.states[-1, 1]) > 0.2
    assert summary["info"]["model"] == "mujoco" and summary["time_limit_s"] == pytest.approx(40.0)
    on, summary = gym_plant.run_controller("InvertedPendulum-v5", x0=x0, duration=1.0, until_done=False)
    assert on.times[-1] == pytest.approx(1.0) and summary["ended_at_s"] == pytest.approx(1.0)


def test_the_cli_measures_a_hopper_and_names_its_joints(tmp_path, capsys):
    from empowerment.cli import main

    x = "0,1.25,0,0,0,0,0,0,0,0,0,0"
    assert main(["value", "gym:Hopper-v5", "--state", x, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["system"] == "gym:Hopper-v5" and list(out["state"])[3] == "thigh_joint"
    assert out["settings"]["dt_s"] == pytest.approx(0.008) and np.isfinite(out["value"]) and out["value"] > 0
    code = main(["landscape", "gym:Hopper-v5", "--slice", "3,4", "--base", x, "--grid", "3x3",
                 "--range=-0.5,0.5,-0.5,0.5", "--out", str(tmp_path / "land"), "--no-progress", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["grid"] == [3, 3]


def test_the_cli_controls_an_env_without_a_matching_model_in_its_own_steps(capsys):
    # No task: the env's dt becomes the controller's steps, and the horizon 5 of them
    # (0.5 s is not a whole number of 0.04 s), as `empowerment value` would take it.
    from empowerment.cli import main

    assert main(["control", "gym:InvertedPendulum-v5", "--duration", "0.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["settings"]["plant"]["decision_dt"] == pytest.approx(0.04)
    assert out["settings"]["measure"]["horizon"] == pytest.approx(0.2) and out["info"]["model"] == "mujoco"


def test_mjx_gym_parses_and_round_trips():
    source = loading.parse("mjx:gym:Hopper-v5")
    assert source == loading.Gym("Hopper-v5", backend="mjx") and str(source) == "mjx:gym:Hopper-v5"
    assert loading.parse(str(source)) == source
    with pytest.raises(emp.EmpowermentError, match="frame_skip is the env's own"):
        loading.parse("mjx:gym:Hopper-v5", frame_skip=2)


def _converged(env):
    """The env's C model with its constraint solver run to convergence (tolerance 1e-12, up to
    200 iterations): MuJoCo's default tolerance, 1e-8, stops the solver early, and differences
    taken through it then carry that error (4e-5 of Hopper-v5's measure at its reset state,
    where a joint limit is active)."""
    import copy

    from empowerment.adapters import mujoco as emj

    model = copy.deepcopy(env.unwrapped.model)
    model.opt.tolerance, model.opt.iterations = 1e-12, 200
    return emj.mujoco_system(model, frame_skip=env.unwrapped.frame_skip)


@pytest.mark.slow  # MJX compiles the measure: 2-6 minutes on a loaded 2-core CPU
@pytest.mark.parametrize("env_id, x", [
    ("InvertedPendulum-v5", STATE),
    ("Hopper-v5", None),  # its reset state (seed 0): the thigh's joint limit is active
])
def test_mjx_measure_equals_the_finite_difference_one(env_id, x):
    pytest.importorskip("mujoco.mjx")
    env = _env(env_id)
    x = gym_plant.read_state(env.unwrapped) if x is None else x
    mjx_value = float(gym_plant.measure_function(env, backend="mjx")(x))
    spec = emp.control.default_controller(gym_plant.env_system(env), **gym_plant.env_settings(env)).measure
    c_value = float(spec.bind(_converged(env))(x))
    # Measured: 2e-11 (InvertedPendulum-v5), 3e-13 (Hopper-v5); the finite differences' error.
    assert mjx_value == pytest.approx(c_value, rel=1e-6)
