"""MuJoCo models as black boxes, against independent truths:

* MuJoCo's `mjd_transitionFD` against our own central differences of `mj_step` (and the
  adapter's tangent-space differences, used for RK4 models, against `mjd_transitionFD`);
* the shipped models against the built-in JAX systems: one step, the linearization and the
  measures, under the identity coordinate map the models are built for;
* ball and free joints (nq != nv): the tangent space of size 2nv + na;
* the controller in MuJoCo's physics, the landscape on the host, the lazy import.
"""

import sys

import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import empowerment as emp  # noqa: E402
from conftest import explicit_linearization  # noqa: E402
from empowerment.adapters import mujoco as emj  # noqa: E402
from test_black_box import explicit_value  # noqa: E402  (conftest's independent construction)

BUILTIN = {"pendulum": "pendulum", "acrobot": "double-pendulum", "cart-pole": "cart-pole"}
RNG = np.random.default_rng(7)

#: A ball-joint pendulum with a hinged arm and a filtered actuator (na = 1), and a free body:
#: nq = 4 + 1 + 7 = 12, nv = 3 + 1 + 6 = 10, tangent 2 nv + na = 21, state 23.
BALL_FREE = """<mujoco model="ball-free">
  <option timestep="0.01" integrator="Euler"><flag contact="disable"/></option>
  <worldbody>
    <body name="bob">
      <joint name="sph" type="ball" damping="0.1"/>
      <inertial pos="0 0 -1" mass="1" diaginertia="0.01 0.02 0.03"/>
      <body name="arm" pos="0 0 -1">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0.3 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
      </body>
    </body>
    <body name="free" pos="2 0 0">
      <freejoint name="fb"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.2 0.3"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="m0" joint="sph" gear="0 1 0 0 0 0" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="m1" joint="hinge" ctrllimited="true" ctrlrange="-2 2"/>
    <general name="m2" joint="hinge" dyntype="filter" dynprm="0.1" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"""


def _ball_free_state(model):
    x = np.concatenate([model.qpos0, np.zeros(model.nv + model.na)])
    c, s = np.cos(0.2), np.sin(0.2)
    x[:4] = [c, 0.6 * s, 0.8 * s, 0.0]
    x[4] = 0.3
    x[model.nq:model.nq + model.nv] = np.linspace(-0.5, 0.5, model.nv)
    x[-1] = 0.2
    return x


def _euler(name):
    model = emj.load_model(name)[0]
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    return model


# ---------------------------------------------------------------- (a) MuJoCo's derivatives

@pytest.mark.parametrize("name", ["pendulum", "acrobot", "cart-pole"])
@pytest.mark.parametrize("frame_skip", [1, 4])
def test_transition_fd_matches_our_central_differences_of_mj_step(name, frame_skip):
    # Hinge and slide joints only: the tangent space is the state itself, so plain central
    # differences of step(x, a) (the generic black-box code, h ≈ 6e-6 relative) are an
    # independent truth for mjd_transitionFD chained over the frame skip.
    model = _euler(name)
    sys_ = emj.mujoco_system(model, frame_skip=frame_skip, derivatives="transitionFD")
    plain = emp.BlackBoxSystem(step=sys_.step, state_dim=sys_.state_dim, action_dim=1, dt=sys_.dt)
    for _ in range(3):
        x = RNG.uniform(-2, 2, sys_.state_dim)
        a = RNG.uniform(-0.5, 0.5, 1)
        x_next, A, B = sys_.jacobians(x, a)
        np.testing.assert_array_equal(x_next, sys_.step(x, a))  # the Jacobians do not disturb the step
        J = emp.finite_difference_jacobian(lambda z: sys_.step(z[:-1], z[-1:]), np.concatenate([x, a]),
                                           plain.fd_step)
        # both are central differences: eps 1e-6 (MuJoCo) and 6e-6 (ours), errors ~1e-10 |x'|
        np.testing.assert_allclose(A, J[:, :-1], rtol=0, atol=1e-8 * max(1, np.abs(x_next).max()))
        np.testing.assert_allclose(B, J[:, -1:], rtol=0, atol=1e-8 * max(1, np.abs(x_next).max()))


@pytest.mark.parametrize("frame_skip", [1, 3])
def test_adapter_tangent_differences_match_transition_fd_with_ball_and_free_joints(frame_skip):
    # The adapter's own tangent-space differences (what RK4 models use) against MuJoCo's, on a
    # model where tangent and coordinates differ (quaternions) and with an activation state.
    model = mujoco.MjModel.from_xml_string(BALL_FREE)
    mj = emj.mujoco_system(model, frame_skip=frame_skip, derivatives="transitionFD")
    own = emj.mujoco_system(model, frame_skip=frame_skip, derivatives="fd")
    x, a = _ball_free_state(model), np.array([0.1, -0.2, 0.3])
    x1, A1, B1 = mj.jacobians(x, a)
    x2, A2, B2 = own.jacobians(x, a)
    assert A1.shape == (21, 21) and B1.shape == (21, 3)
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_allclose(A2, A1, rtol=0, atol=1e-8)
    np.testing.assert_allclose(B2, B1, rtol=0, atol=1e-8)
    assert np.abs(A1 - np.eye(21)).max() > 1e-3  # not a trivial identity


def test_rk4_refuses_transition_fd():
    with pytest.raises(emp.EmpowermentError, match="RK4"):
        emj.load("pendulum", derivatives="transitionFD")
    assert "derivatives fd" in emj.load("pendulum").description  # "auto" picks our differences


# ---------------------------------------------------------------- (b) shipped models = built-ins

@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_shipped_model_step_equals_the_builtin_rk4_step(name):
    # MuJoCo's RK4 without constraints is the classical RK4 on (q, v); the models are written
    # so that (qpos, qvel) are the built-in's state: equal to rounding (the 1e-12 kg m² that
    # stands for a point mass's zero inertia changes m l² by ≤ 4e-11 relative).
    sys_ = emj.load(name)
    ref = emp.discretize(emp.systems.get(BUILTIN[name]), dt=0.01, method="rk4")
    assert sys_.dt == 0.01 and sys_.state_names == ref.state_names and sys_.action_bound == 1.0
    for _ in range(10):
        x = RNG.uniform(-3, 3, sys_.state_dim)
        a = RNG.uniform(-1, 1, 1)
        expected = np.asarray(ref(jnp.asarray(x), jnp.asarray(a)))
        np.testing.assert_allclose(sys_.step(x, a), expected, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name,x0", [("pendulum", [2.5, 0.3]), ("cart-pole", [0.1, 2.5, 0.2, -0.3]),
                                     ("acrobot", [2.5, 0.2, 0.1, -0.3])])
def test_shipped_model_measures_equal_the_builtins(name, x0):
    # Both sides step the same RK4 (frame_skip 2 = 2 substeps of 0.01 s); the MuJoCo side's
    # Jacobians are central differences with eps = 1e-6 (error ~1e-10, see the adapter's
    # docstring), the built-in's exact: the measures agree to ~1e-8 relative; 1e-6 asserted.
    fs = 2  # (the landscape test below uses 10; tracing 10 RK4 substeps of the 4-d models is slow)
    sys_ = emj.load(name, frame_skip=fs)
    ref = emp.discretize(emp.systems.get(BUILTIN[name]), dt=0.01 * fs, substeps=fs)
    x0 = np.array(x0)
    lin = emp.linearize(sys_, x0, 3)
    xs, As, Bs, _ = explicit_linearization(ref, x0, 3)
    np.testing.assert_allclose(np.asarray(lin.states), xs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(lin.A), As, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(lin.B), Bs, rtol=0, atol=1e-8)
    for measure in emp.MEASURES:
        T_a, dT = emp.named_window(measure, 10)
        kw = dict(T_e=10, T_a=T_a, delta_T=dT, power=40.0, obs_noise=1.0, process_noise=1.0)
        value = float(emp.generalized_empowerment(sys_, x0, **kw))
        assert value == pytest.approx(explicit_value(ref, x0, **kw), rel=1e-6)
        assert value > 1e-2


# ---------------------------------------------------------------- (c) nq != nv

def test_ball_and_free_joints_give_the_tangent_space():
    model = mujoco.MjModel.from_xml_string(BALL_FREE)
    sys_ = emj.mujoco_system(model, frame_skip=2)
    assert (model.nq, model.nv, model.na, model.nu) == (12, 10, 1, 3)
    assert sys_.state_dim == 23 and sys_.tangent_dim == 21 and sys_.action_bound == 1.0
    assert sys_.state_names[:5] == ("sph_qw", "sph_qx", "sph_qy", "sph_qz", "hinge")
    x = _ball_free_state(model)
    lin = emp.linearize(sys_, x, 4)
    assert lin.states.shape == (5, 23) and lin.A.shape == (4, 21, 21) and lin.B.shape == (4, 21, 3)
    for f in (emp.empowerment, emp.kicked_cef, emp.controlled_lyapunov):
        v = float(f(sys_, x, T_e=4, power=1.0, process_noise=0.1))
        assert np.isfinite(v) and v > 0
    # Observing the hinge angle and the free body's position deviations: tangent indices.
    part = emj.mujoco_system(model, frame_skip=2, observation=(3, 4, 5, 6))
    assert 0 < float(emp.empowerment(part, x, T_e=4)) < float(emp.empowerment(sys_, x, T_e=4))
    with pytest.raises(emp.EmpowermentError, match=r"\(d_y, 21\).*tangent space of size 21"):
        emj.mujoco_system(model, observation=np.ones((2, 23)))
    with pytest.raises(emp.EmpowermentError, match=r"nq \+ nv \+ na = 23"):
        sys_.step(np.zeros(21), np.zeros(3))


# ---------------------------------------------------------------- loading

def test_load_names_files_and_errors(tmp_path):
    assert emj.load("cart-pole").name == "mujoco:cart-pole"
    assert emj.load("double-pendulum").name == "mujoco:acrobot"
    path = emj.shipped_model_path("pendulum")
    assert path.is_file() and emj.builtin_name(str(path)) == "pendulum"
    copy = tmp_path / "mine.xml"
    copy.write_text(path.read_text())
    assert emj.load(str(copy), frame_skip=5).name == "mujoco:mine" and emj.builtin_name(str(copy)) is None
    with pytest.raises(emp.EmpowermentError, match="not found.*pendulum, acrobot, cart-pole"):
        emj.load("no/such/model.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='hinge'/></body></worldbody></mujoco>")
    with pytest.raises(emp.EmpowermentError, match="could not load"):
        emj.load(str(bad))
    with pytest.raises(emp.EmpowermentError, match="frame_skip"):
        emj.load("pendulum", frame_skip=0)


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now raises ImportError
    with pytest.raises(emp.EmpowermentError, match=r"empowerment\[mujoco\]"):
        emj.load("pendulum")


# ---------------------------------------------------------------- control and landscape

def test_run_controller_short_episode():
    ep, s = emj.run_controller("pendulum", duration=0.5, seed=1)
    assert ep.states.shape == (51, 2) and ep.actions.shape == (50, 1)
    assert np.all(np.abs(ep.actions) <= 1.0) and np.abs(ep.actions).max() > 0.5  # it pumps
    assert s["goal"] == "upright within 0.2 rad" and s["reached_at_s"] is None
    # As control.make_policy: the measure is one RK4 step of dt = 0.1 s, the rollout and the
    # plant MuJoCo's own 0.01 s steps.
    info = {k: v for k, v in s["info"].items() if k != "model"}
    assert info == {"matches_builtin": "pendulum", "timestep_s": 0.01, "integrator": "mujoco-rk4",
                    "plant_frame_skip": 1, "rollout_frame_skip": 1, "measure_timestep_s": 0.1,
                    "measure_frame_skip": 1, "derivatives": "fd", "policy": "mujoco"}
    assert s["x0"] == [np.pi, 0.0] and s["settings"]["measure"]["measure"] == "empowerment"
    # The plant is MuJoCo's step: replaying the actions reproduces the states.
    plant = emj.load("pendulum")
    x = np.array(s["x0"])
    for a in ep.actions[:10]:
        x = plant.step(x, a)
    np.testing.assert_array_equal(x, ep.states[10])
    with pytest.raises(emp.EmpowermentError, match="decision_dt = 0.015 s is not a whole number of MuJoCo timesteps"):
        emj.run_controller("pendulum", changes={"decision_dt": 0.015}, duration=0.3)


def test_landscape_on_a_mujoco_model_matches_the_builtin():
    pytest.importorskip("xarray")
    from empowerment.experiments import landscape_files

    spec = emp.MeasureSpec(horizon=0.5, power=40.0, process_noise=1.0)
    mj = landscape_files.compute_landscape(emj.load("pendulum", frame_skip=10), spec, grid=(3, 4))
    ref = landscape_files.compute_landscape(emp.discretize(emp.systems.pendulum(), dt=0.1, substeps=10), spec,
                                            grid=(3, 4))
    np.testing.assert_allclose(mj["empowerment"].values, ref["empowerment"].values, rtol=1e-6)
    assert list(mj.coords) == ["theta", "theta_dot"] and mj.attrs["integrator"] == "mujoco-rk4x10"
