"""MuJoCo through MJX (`adapters.mjx`): the pure-JAX system agrees with C MuJoCo step by step
and with the C black box (`adapters.mujoco`) measure by measure.

Compiling the measure through MJX takes tens of seconds (≈ 40 s for the pendulum, ≈ 60 s for
the cart-pole on 2 cores), so those checks are marked slow; the step check compiles one
vmapped step (a few seconds)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import EmpowermentError

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.mjx")

from empowerment.adapters import mjx as emx
from empowerment.adapters import mujoco as emj

MEASURE = {"T_e": 5, "power": 40.0, "process_noise": 1.0}


def _states(d, n=3, seed=0):
    rng = np.random.default_rng(seed)
    return np.vstack([np.zeros(d), rng.uniform(-2.0, 2.0, (n - 1, d))])


@pytest.fixture(scope="module")
def pendulum():
    return emx.mjx_system("pendulum", frame_skip=10)


def test_one_step_equals_mj_step(pendulum):
    states = _states(2, n=4)
    actions = np.random.default_rng(1).uniform(-0.9, 0.9, (4, 1))
    noise = np.random.default_rng(2).uniform(-0.05, 0.05, (4, 1))
    got = np.asarray(jax.jit(jax.vmap(pendulum.step, (0, 0, 0, None)))(states, actions, noise, None))
    assert got.dtype == np.float64
    model, _ = emj.load_model("pendulum")
    d = mujoco.MjData(model)
    for x, a, w, y in zip(states, actions, noise, got):
        mujoco.mj_resetData(model, d)
        d.qpos[:], d.qvel[:], d.ctrl[:] = x[:1], x[1:], a + w
        mujoco.mj_step(model, d, 10)
        np.testing.assert_allclose(y, np.concatenate([d.qpos, d.qvel]), rtol=1e-12, atol=1e-12)


def test_shipped_model_carries_the_builtin_task(pendulum):
    black = emj.load("pendulum", frame_skip=10)
    assert pendulum.name == "mjx:pendulum"
    assert pendulum.task == black.task and pendulum.task is not None
    assert pendulum.dt == pytest.approx(0.1) and pendulum.action_bound == black.action_bound == 1.0
    assert pendulum.state_names == ("theta", "theta_dot") and pendulum.state_units == ("rad", "rad/s")
    assert pendulum.noise_like_action and isinstance(pendulum, emp.DiscreteSystem)


_BALL = """<mujoco><worldbody><body><joint name="shoulder" type="ball"/><geom size="0.1" mass="1"/></body>
</worldbody><actuator><motor joint="shoulder" gear="1 0 0"/></actuator></mujoco>"""
_ACT = """<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1" mass="1"/></body></worldbody>
<actuator><general joint="j" dyntype="integrator" gainprm="1"/></actuator></mujoco>"""


@pytest.mark.parametrize("xml, words", [(_BALL, ["'shoulder'", "ball", "mujoco_system"]),
                                        (_ACT, ["na = 1", "mujoco_system"])])
def test_refuses_what_the_state_cannot_hold(xml, words):
    with pytest.raises(EmpowermentError) as info:
        emx.mjx_system(mujoco.MjModel.from_xml_string(xml))
    assert all(w in str(info.value) for w in words)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_refuses_a_bad_frame_skip(bad):
    with pytest.raises(EmpowermentError, match="frame_skip"):
        emx.mjx_system("pendulum", frame_skip=bad)


def _agree(name):
    system = emx.mjx_system(name, frame_skip=10)
    black = emj.load(name, frame_skip=10)
    states = _states(system.state_dim)
    got = emp.landscape(lambda x: emp.empowerment(system, x, **MEASURE), jnp.asarray(states))
    want = [float(emp.empowerment(black, x, **MEASURE)) for x in states]
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.slow
def test_pendulum_measure_equals_the_black_box():
    _agree("pendulum")


@pytest.mark.slow
def test_cart_pole_measure_equals_the_black_box():
    _agree("cart-pole")


def test_the_system_grammar_has_mjx_models():
    from empowerment import loading

    source = loading.parse("mjx:pendulum", frame_skip=10)
    assert isinstance(source, loading.Mjx) and str(source) == "mjx:pendulum" and source.frame_skip == 10
    assert loading.parse(str(source)) == loading.Mjx("pendulum")


@pytest.mark.slow  # MJX compiles the measure (about 40 s)
def test_the_cli_value_of_an_mjx_model_equals_the_black_boxs(capsys):
    import json

    from empowerment.cli.main import main

    flags = ["--frame-skip", "10", "--state", "0.5,0", "--power", "40", "--process-noise", "1", "--horizon", "0.5",
             "--dt", "0.1", "--json", "--quiet"]
    values = {}
    for prefix in ("mjx", "mujoco"):
        assert main(["value", f"{prefix}:pendulum", *flags]) == 0
        values[prefix] = json.loads(capsys.readouterr().out)["value"]
    # The black box's finite-difference Jacobians are good to about 1e-10 (measured 2e-10 here).
    assert values["mjx"] == pytest.approx(values["mujoco"], rel=1e-6)


@pytest.mark.slow  # MJX compiles the policy (one to three minutes)
def test_an_mjx_policy_on_the_mujoco_plant_acts_as_the_black_boxs():
    from empowerment.adapters import mujoco as emj

    controller = emp.control.default_controller(emj.load("pendulum"), lookahead=0.1, horizon=0.3)
    episodes = {}
    for backend in ("mujoco", "mjx"):
        plant = emj.host_plant("pendulum", controller, backend=backend)
        # Not from hanging at rest, where ±b score the same by symmetry and rounding picks one.
        episodes[backend], summary = emp.control.run(plant, x0=[2.5, 1.0], duration=0.2)
        assert summary["info"]["policy"] == backend
    # The same rule on the same physics; the scores differ by the black box's finite-difference
    # error (~1e-10 relative), which moves the parabola's vertex by far less than 1e-6.
    np.testing.assert_allclose(episodes["mjx"].actions, episodes["mujoco"].actions, rtol=0, atol=1e-6)
    np.testing.assert_allclose(episodes["mjx"].scores, episodes["mujoco"].scores, rtol=1e-6)
