"""The command line and the bad-input contract: clear errors that name the parameter, exit 2."""

import json
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
import hostile_cases  # tests/hostile_cases.py: the table of malformed inputs
from empowerment.cli import main
from hostile_cases import USER_FILE  # a user's model file: objects that fail to load, and `good`


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "empowerment.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def pend():
    return emp.discretize(emp.systems.pendulum(), dt=1e-2)


def test_value_json_reports_value_units_and_settings(capsys):
    rc = main(["value", "pendulum", "--state", "0.0,0.0", "--measure", "empowerment", "--horizon", "0.5",
               "--dt", "0.01", "--power", "1", "--obs-noise", "1", "--process-noise", "0", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["units"] == "nats" and out["measure"] == "empowerment"
    assert out["settings"]["T_e"] == 50 and out["settings"]["T_a"] == 50 and out["settings"]["delta_T"] == 0
    # The CLI must give the library's number for the same settings.
    ref = emp.empowerment(emp.discretize(emp.systems.pendulum(), dt=0.01), jnp.zeros(2), T_e=50, power=1.0)
    assert out["value"] == pytest.approx(float(ref), rel=1e-12)


def test_value_bits_and_measures(capsys):
    vals = {}
    for m in emp.MEASURES:
        for units in ("nats", "bits"):
            assert main(["value", "pendulum", "--state", "0.5,0.1", "--measure", m, "--dt", "0.01", "--units", units, "--json"]) == 0
            vals[m, units] = json.loads(capsys.readouterr().out)["value"]
        assert vals[m, "bits"] == pytest.approx(vals[m, "nats"] / np.log(2), rel=1e-12)
    assert main(["value", "pendulum", "--state", "0.5,0.1", "--dt", "0.01"]) == 0
    line = capsys.readouterr().out
    assert "nats" in line and "pendulum" in line


def test_user_system_from_file(tmp_path, capsys):
    f = tmp_path / "mysys.py"
    f.write_text(textwrap.dedent("""
        import jax.numpy as jnp
        import empowerment as emp
        system = emp.ControlSystem(drift=lambda x, p: -p * x, gain=lambda x, p: jnp.ones((1, 1)),
                                   params=2.0, state_dim=1, action_dim=1, name="decay")
    """))
    assert main(["value", f"{f}:system", "--state", "0.3", "--dt", "0.01", "--horizon", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # Closed form: final-state Gramian of dx = -2x dt + da is (1 - e^{-4t})/4; C = ½ ln(1 + P G).
    # Discretization error is O(dt) = 1e-2 relative.
    G = (1 - np.exp(-4.0)) / 4
    assert out["value"] == pytest.approx(0.5 * np.log1p(G), rel=2e-2)


def test_cli_subprocess_has_no_traceback():
    r = run_cli("value", "pendulum", "--state", "0,0", "--dt", "-1")
    assert r.returncode == 2 and "dt" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("kw, needle", [
    (dict(T_e=0, T_a=1), "T_e"),
    (dict(T_e=10, T_a=11), "T_a"),
    (dict(T_e=10, T_a=0), "T_a"),
    (dict(T_e=10, T_a=5, delta_T=-1), "delta_T"),
    (dict(T_e=10, T_a=5, delta_T=6), r"T_a \+ delta_T"),
    (dict(T_e=10.5, T_a=5), "T_e"),
    (dict(T_e=10, T_a=5, power=-0.1), "power"),
    (dict(T_e=10, T_a=5, power=float("nan")), "power"),
    (dict(T_e=10, T_a=5, obs_noise=0.0), "obs_noise"),
    (dict(T_e=10, T_a=5, obs_noise=np.ones((3, 3))), "obs_noise"),
    (dict(T_e=10, T_a=5, obs_noise=np.array([[1.0, 1.0], [1.0, 1.0]])), "singular"),
    (dict(T_e=10, T_a=5, process_noise=-1.0), "process_noise"),
    (dict(T_e=10, T_a=5, units="bytes"), "units"),
    (dict(T_e=10, T_a=5, method="magic"), "method"),
    (dict(T_e=10, T_a=5, delta_T=2, method="gramian"), "single observed step"),
])
def test_library_errors_name_the_parameter(pend, kw, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        emp.generalized_empowerment(pend, jnp.zeros(2), **kw)


@pytest.mark.parametrize("state, needle", [
    (jnp.zeros(3), "shape"), (jnp.zeros((2, 1)), "shape"), (jnp.array([np.nan, 0.0]), "finite"),
    (jnp.array([np.inf, 0.0]), "finite"),
])
def test_bad_state(pend, state, needle):
    with pytest.raises(emp.EmpowermentError, match=needle):
        emp.empowerment(pend, state, T_e=10)


def test_continuous_system_must_be_discretized():
    with pytest.raises(emp.EmpowermentError, match="discretize"):
        emp.empowerment(emp.systems.pendulum(), jnp.zeros(2), T_e=10)


def test_bad_discretization():
    with pytest.raises(emp.EmpowermentError, match="dt"):
        emp.discretize(emp.systems.pendulum(), dt=0.0)
    with pytest.raises(emp.EmpowermentError, match="method"):
        emp.discretize(emp.systems.pendulum(), dt=0.1, method="leapfrog")
    with pytest.raises(emp.EmpowermentError, match="substeps"):
        emp.discretize(emp.systems.pendulum(), dt=0.1, substeps=0)


def blowup_system():
    # dx/dt = x², from x0 = 1 it reaches infinity at t = 1 s: step 10 of dt = 0.1 (Euler) overflows.
    return emp.discretize(emp.ControlSystem(drift=lambda x, p: jnp.where(x > 1e3, jnp.nan, x**2),
                                            gain=lambda x, p: jnp.ones((1, 1)), params=None,
                                            state_dim=1, action_dim=1), dt=0.1, method="euler")


def test_nonfinite_dynamics_says_at_which_step():
    sys_ = blowup_system()
    with pytest.raises(emp.NonFiniteDynamicsError, match=r"at step \d+ \(t = "):
        emp.empowerment(sys_, jnp.ones(1), T_e=30)
    # A short horizon that stays finite works.
    assert np.isfinite(float(emp.empowerment(sys_, jnp.ones(1), T_e=3)))


def test_landscape_reports_nonfinite_state():
    sys_ = blowup_system()
    states = np.array([[0.0], [1.0]])
    with pytest.raises(emp.NonFiniteDynamicsError, match="step"):
        emp.landscape(lambda x: emp.empowerment(sys_, x, T_e=30), states)


def test_unknown_system_name():
    with pytest.raises(emp.EmpowermentError, match="unknown system"):
        emp.systems.get("pendel")


def test_bad_observation():
    with pytest.raises(emp.EmpowermentError, match="observation"):
        emp.systems.pendulum(observation=(0, 5))
    with pytest.raises(emp.EmpowermentError, match="observation"):
        emp.systems.pendulum(observation=np.ones((1, 3)))


def test_as_black_box_refuses_a_different_noise_gain():
    sys_ = emp.discretize(emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((1, 1)),
                                            noise_gain=lambda x, p: 2.0 * jnp.ones((1, 1)), params=None,
                                            state_dim=1, action_dim=1), dt=0.1)
    with pytest.raises(emp.EmpowermentError, match="noise"):
        emp.as_black_box(sys_)


# ------------------------------------------------------------------------------- TOML settings

def test_config_file_gives_the_same_value_as_flags_and_flags_win(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text(textwrap.dedent("""
        system = "pendulum"
        json = true
        [value]
        state = [0.5, 0.1]
        measure = "kicked-cef"
        dt = 0.01
        obs-noise = [[1.0, 0.0], [0.0, 2.0]]
    """))
    assert main(["value", "--config", str(cfg)]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert main(["value", "pendulum", "--state", "0.5,0.1", "--measure", "kicked-cef", "--dt", "0.01",
                 "--obs-noise", "1,0;0,2", "--json"]) == 0
    from_flags = json.loads(capsys.readouterr().out)
    assert from_file["value"] == from_flags["value"] and from_file["measure"] == "kicked-cef"
    # A flag on the command line overrides the file.
    assert main(["value", "--config", str(cfg), "--measure", "empowerment"]) == 0
    assert json.loads(capsys.readouterr().out)["measure"] == "empowerment"


def test_shipped_example_settings_file_runs(capsys):
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[1] / "examples" / "settings.toml"
    assert main(["value", "--config", str(cfg), "--dt", "0.01", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["system"] == "pendulum" and out["config_file"] == str(cfg)


def test_control_gym_pendulum_from_the_command_line(tmp_path, capsys):
    pytest.importorskip("gymnasium")
    out = tmp_path / "gym"
    assert main(["control", "gym:Pendulum-v1", "--duration", "6", "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    # Gymnasium's own Pendulum-v1 (|u| <= 2 N m, dt 0.05 s) is upright for good well before 6 s.
    assert r["system"] == "gym:Pendulum-v1" and r["reached_at_s"] is not None and r["reached_at_s"] < 4.5
    assert r["settings"]["plant"]["decision_dt"] == 0.05
    assert {p.name for p in out.iterdir()} >= {"episode.nc", "episode.json", "episode.png", "episode.gif"}


def test_config_top_level_keys_are_shared_by_the_commands_that_take_them(tmp_path, capsys):
    # `system` at the top level is for the commands that take it; `systems` skips it (inside the
    # [systems] table it is an error: a case of tests/hostile_cases.py).
    cfg = tmp_path / "run.toml"
    cfg.write_text('system = "pendulum"\n[control]\nduration = 0.5\nmeasure = "kicked-cef"\n')
    assert main(["systems", "--config", str(cfg), "--json"]) == 0
    assert "pendulum" in json.loads(capsys.readouterr().out)
    assert main(["control", "--config", str(cfg), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["duration_s"] == 0.5 and r["settings"]["measure"]["measure"] == "kicked-cef" and r["system"] == "pendulum"


def test_control_of_a_renamed_builtin_from_a_file_equals_the_builtin(tmp_path, capsys):
    # The task travels with the system object: a user's file holding a renamed copy swings up
    # exactly as the built-in does (same start, defaults and goal).
    f = tmp_path / "mine.py"
    f.write_text('import empowerment as emp\nsystem = emp.systems.pendulum().replace(name="my-pendulum")\n')
    results = []
    for spec in ("pendulum", f"{f}:system"):
        # 30 s: the length of tests/test_control.py's swing-up, whose program the run's cache then holds.
        assert main(["control", spec, "--duration", "30", "--json"]) == 0
        results.append(json.loads(capsys.readouterr().out))
    builtin, mine = results
    assert mine["system"] == "my-pendulum" and mine["x0"] == builtin["x0"] == [np.pi, 0.0]
    for key in ("reached_at_s", "held_s", "action_energy", "mean_abs_action_last_5s", "closest_to_upright_rad"):
        assert mine[key] == builtin[key], key
    assert builtin["reached_at_s"] is not None


def test_frame_skip_sets_a_mujoco_models_step(capsys):
    pytest.importorskip("mujoco")
    from empowerment.adapters import mujoco as emj

    argv = ["value", "mujoco:pendulum", "--frame-skip", "10", "--state", "0.5,0", "--horizon", "0.5",
            "--power", "40", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    ref = emp.empowerment(emj.load("pendulum", frame_skip=10), np.array([0.5, 0.0]), T_e=5, power=40.0)
    assert out["settings"]["dt_s"] == pytest.approx(0.1) and out["value"] == pytest.approx(float(ref), rel=1e-12)


def test_version_flag_prints_the_package_version():
    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"empowerment {emp.__version__}"


def test_ctrl_c_is_one_line_and_exit_1(tmp_path):
    import signal
    import time

    # A landscape of 4·10⁶ states at Δt = 1 ms (2·10⁹ state-steps: a minute of computing on this
    # machine, whatever the compilation cache holds), interrupted 3 s into the command. The child
    # says when the package is imported (on a loaded machine that alone may take 5 s; an
    # interrupt during the import is Python's own, before the command runs). A job started in
    # the background inherits SIGINT ignored (and Python then keeps it ignored), so the child
    # installs Python's own handler first, as a terminal's foreground process has it.
    argv = ["empowerment", "landscape", "pendulum", "--grid", "2000x2000", "--quiet", "--out", str(tmp_path / "ls")]
    child = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
             "import empowerment.cli; print('imported', flush=True); "
             f"sys.argv = {argv!r}; runpy.run_module('empowerment.cli', run_name='__main__')")
    p = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "imported"
    time.sleep(3)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 1 and err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err


# ---------------------------------------------------------------- hostile but fair input (issues 9, 18)

@pytest.mark.parametrize("case", hostile_cases.CASES, ids=[c.id for c in hostile_cases.CASES])
def test_hostile_input_is_one_line_exit_2(case, tmp_path):
    # The one campaign of malformed input (tests/hostile_cases.py, also bench/hostile_inputs.py):
    # exit 2, one error line naming the case's words, no traceback, nothing written, at once.
    if case.needs:
        pytest.importorskip(case.needs)
    hostile_cases.prepare(tmp_path)
    outcome = hostile_cases.run(case, tmp_path)
    wrong = hostile_cases.problems(case, outcome, tmp_path)
    assert not wrong, (wrong, outcome.stderr)


def test_the_hostile_table_has_each_case_once():
    # The same flags in another order, or another fresh --out folder, are the same case.
    keys = [hostile_cases.key(c) for c in hostile_cases.CASES]
    assert len(set(keys)) == len(keys)
    assert all(c.words for c in hostile_cases.CASES)


def test_a_wrong_gain_shape_is_refused_by_the_library_too():
    bad = emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((1, 3)), params={}, state_dim=2,
                            action_dim=1)
    with pytest.raises(emp.EmpowermentError, match=r"gain g\(x, params\) must return shape \(2, 1\)"):
        emp.discretize(bad, 0.1)


def test_a_config_files_system_path_is_relative_to_the_config(tmp_path, monkeypatch, capsys):
    # The TOML names `user.py:good`; run from another folder, the file next to the config is loaded.
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "user.py").write_text(USER_FILE)
    (tmp_path / "cfg" / "s.toml").write_text("system = 'user.py:good'\nstate = [0.5, 0]\ndt = 0.1\n")
    monkeypatch.chdir(tmp_path)
    assert main(["value", "--config", str(tmp_path / "cfg" / "s.toml"), "--json"]) == 0
    captured = capsys.readouterr()
    assert str(tmp_path / "cfg" / "user.py") in captured.err and json.loads(captured.out)["value"] > 0


def test_an_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    import dataclasses

    from empowerment import cli

    def boom(args, report):
        raise ZeroDivisionError("a bug of ours")

    monkeypatch.setitem(cli.COMMANDS, "systems", dataclasses.replace(cli.COMMANDS["systems"], run=boom))
    monkeypatch.delenv("EMPOWERMENT_DEBUG", raising=False)
    assert main(["systems"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: a bug of ours" in err


def test_default_horizon_works_for_every_builtin(capsys):
    # 0.5 s, or 5 steps where a model's own step does not divide it (the Hénon map: 1 s steps).
    for name in emp.systems.names():
        s = emp.systems.get(name)
        state = ",".join(["0.1"] * s.state_dim)
        dt = [] if isinstance(s, emp.DiscreteSystem) else ["--dt", "0.05"]
        assert main(["value", name, "--state", state, *dt, "--json"]) == 0, name
        r = json.loads(capsys.readouterr().out)
        assert r["settings"]["horizon_s"] == (5.0 if name == "henon" else 0.5)


def test_systems_lists_units_of_actions_and_parameters(capsys):
    assert main(["systems"]) == 0
    out = capsys.readouterr().out
    assert "action: 1 component [N m], |a| <= 1 N m" in out and "g = 9.81 m/s^2" in out
    assert "I1 = 1 kg m^2" in out and "unbounded; a map, one step per 1 s" in out


def test_quiet_prints_the_result_only_and_verbose_adds_settings(tmp_path, capsys):
    f = tmp_path / "user.py"
    f.write_text(USER_FILE)
    argv = ["value", f"{f}:good", "--state", "0.5,0", "--dt", "0.1"]
    assert main(argv + ["--quiet"]) == 0
    quiet = capsys.readouterr()
    assert quiet.err == "" and "nats" in quiet.out
    assert main(argv + ["--verbose"]) == 0
    loud = capsys.readouterr()
    assert "running the code of" in loud.err and "settings {" in loud.err and "wall" in loud.err
    assert loud.out == quiet.out


# ---------------------------------------------------- issue 18: the SYSTEM grammar and the library's defaults

def test_the_system_grammar_is_parsed_once_into_a_record(tmp_path):
    from pathlib import Path

    from empowerment import loading

    assert loading.parse("pendulum") == loading.Builtin("pendulum")
    assert loading.parse("gym:Pendulum-v1") == loading.Gym("Pendulum-v1")
    assert loading.parse("mujoco:pendulum", frame_skip=10) == loading.Mujoco("pendulum", 10)
    mine = loading.parse("models/mine.py:system")
    assert mine == loading.PythonFile("models/mine.py", "system") and mine.input_files == [Path("models/mine.py")]
    for text in ("pendulum", "gym:Acrobot-v1", "mujoco:x.xml", "models/mine.py:system", "a:b"):
        assert str(loading.parse(text)) == text  # the record gives back the text it was parsed from
    # A config file's relative path is taken from the config's folder; absolute paths and names stay.
    assert str(mine.relative_to(tmp_path)) == f"{tmp_path / 'models/mine.py'}:system"
    assert loading.parse("/abs/mine.py:system").relative_to(tmp_path) == loading.parse("/abs/mine.py:system")
    assert loading.parse("pendulum").relative_to(tmp_path) == loading.Builtin("pendulum")
    # Only a model file that exists is an input whose content keys a run; a shipped name is not.
    xml = tmp_path / "m.xml"
    xml.write_text("<mujoco/>")
    assert loading.parse(f"mujoco:{xml}").input_files == [xml]
    assert loading.parse("mujoco:pendulum").input_files == [] and loading.parse("pendulum").input_files == []
    with pytest.raises(emp.EmpowermentError, match="frame_skip is for mujoco:MODEL"):
        loading.parse("pendulum", frame_skip=3)
    with pytest.raises(emp.EmpowermentError, match="unknown SYSTEM 'pendel'"):
        loading.load("pendel")


def test_loading_a_file_says_which_file_runs_and_gives_its_system(tmp_path):
    from empowerment import loading

    f = tmp_path / "user.py"
    f.write_text(USER_FILE)
    notes = []
    system = loading.load(f"{f}:good", note=notes.append)
    assert isinstance(system, emp.ControlSystem) and system.state_dim == 2
    assert notes == [f"running the code of {f.resolve()} to load 'good'"]
    with pytest.raises(emp.EmpowermentError, match="needs_args\\(\\) must take no arguments"):
        loading.load(f"{f}:needs_args")
    with pytest.raises(emp.EmpowermentError, match="has no object named 'nothing'"):
        loading.load(f"{f}:nothing")


def test_the_plant_of_control_comes_from_the_same_record():
    from empowerment import control, loading

    pend = loading.parse("pendulum")
    system = pend.load()
    assert pend.plant(system, control.default_controller(system)) is system  # compiled episodes
    henon = loading.parse("henon")
    with pytest.raises(emp.EmpowermentError, match="control needs a continuous-time system"):
        henon.plant(henon.load(), None)


def test_the_default_horizon_is_the_librarys():
    from empowerment.measure_spec import default_horizon

    assert default_horizon(emp.systems.pendulum()) == 0.5
    assert default_horizon(emp.systems.pendulum(), dt=0.1, integrator="euler") == 0.5
    assert default_horizon(emp.systems.get("henon")) == 5.0  # 5 of its 1 s steps: 1 s does not divide 0.5 s
    with pytest.raises(emp.EmpowermentError, match="horizon"):
        default_horizon(emp.systems.pendulum(), dt=0.003)  # as a horizon given as 0.5 s


def test_the_default_grid_is_the_librarys():
    from empowerment.experiments import landscape_files

    assert landscape_files.default_grid(2) == (201, 201)
    assert landscape_files.default_grid(4) == (41, 41, 41, 41)


def test_no_hidden_verbosity_state_between_runs(tmp_path, capsys):
    # The verbosity is the Reporter of one run: a --quiet run leaves nothing behind for the next.
    f = tmp_path / "user.py"
    f.write_text(USER_FILE)
    argv = ["value", f"{f}:good", "--state", "0.5,0", "--dt", "0.1"]
    assert main(argv + ["--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert main(argv) == 0
    assert "running the code of" in capsys.readouterr().err
    from empowerment import cli

    assert not hasattr(cli, "_VERBOSITY")


# ---------------------------------------------------------------- numbers that make nonsense (issue 23)

def _episode(states):
    from empowerment.controller import Episode

    states = np.asarray(states, dtype=float)
    n = len(states) - 1
    return Episode(np.arange(n + 1) * 0.01, states, np.zeros((n, 1)), np.zeros(n))


@pytest.mark.parametrize("states, needle", [
    ([[np.pi, 0.0], [np.nan, 0.0], [0.0, 0.0]], r"not finite from t = 0.01 s \(step 1\)"),
    ([[np.pi, 0.0], [np.inf, np.inf], [0.0, 0.0]], "not finite from t = 0.01 s"),
    # 1e149 rad wraps to whatever rounding gives: never "upright", whatever the wrap says.
    ([[np.pi, 0.0], [2.2e146, 4.4e148], [0.0, 0.0]], "link angle beyond 9.01e\\+14 rad"),
])
def test_an_episode_that_blew_up_is_not_summarized(states, needle):
    from empowerment.controller import default_controller, summarize

    pend = emp.systems.pendulum()
    with pytest.raises(emp.EmpowermentError, match=needle):
        summarize(pend, _episode(states), default_controller(pend))
    # A sound episode still ends upright at its last state.
    assert summarize(pend, _episode([[np.pi, 0.0], [0.0, 0.0]]), default_controller(pend))["reached_at_s"] == 0.01


def test_the_json_result_never_holds_a_non_finite_number():
    from empowerment.cli.commands import finite_result

    def fake(args, report):
        return {"value": 1.0, "sweep": [{"rho": 0.5}, {"rho": float("nan")}]}

    with pytest.raises(emp.EmpowermentError, match=r"sweep.1.rho is not finite \(nan\)"):
        finite_result(fake)(None, None)
    assert finite_result(lambda a, r: {"value": 1.0, "none": None})(None, None) == {"value": 1.0, "none": None}


def test_a_dashed_number_list_says_how_to_write_it():
    from empowerment.cli.parser import dashed_value_hint

    said = "argument --state: expected one argument (see empowerment value --help)"
    assert dashed_value_hint(["value", "pendulum", "--state", "-1,0"], said) == (
        "argument --state: expected one argument; a value starting with '-' must be joined to its flag: write "
        "--state=-1,0 (see empowerment value --help)")
    # A missing value (the next word is an option) gets no hint, nor does another error.
    assert dashed_value_hint(["value", "--state", "--json"], said) == said
    assert dashed_value_hint(["value", "--state", "-1,0"], "argument --state: invalid") == "argument --state: invalid"


def test_an_equilibrium_typed_to_five_digits_is_accepted_and_a_slope_is_not():
    from empowerment import stability

    pend = emp.systems.pendulum()
    assert stability.equilibrium_residual(pend, [np.pi, 0.0])[1] < 1e-14  # round-off of sin(π)
    assert stability.equilibrium_residual(pend, [3.14159, 0.0])[1] < stability.EQUILIBRIUM_RTOL
    stability.require_equilibrium(pend, [3.14159, 0.0])
    with pytest.raises(emp.EmpowermentError, match=r"at = \(0.1, 0\) is not an equilibrium of pendulum"):
        stability.require_equilibrium(pend, [0.1, 0.0])


def test_config_refuses_a_fifo_without_waiting(tmp_path):
    import os
    import time

    if not hasattr(os, "mkfifo"):
        pytest.skip("no named pipes here")
    fifo = tmp_path / "settings.toml"
    os.mkfifo(fifo)
    start = time.perf_counter()
    with pytest.raises(emp.cli.UsageError, match="is not a regular file"):
        emp.cli.config_defaults(fifo, "value")
    assert time.perf_counter() - start < 5
