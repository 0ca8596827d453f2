"""A user's model file is imported as `python file.py` would run it, and every file of the
user's code it imports keys a resumable run (issue 23).

Planted: a `model.py` that does `from helper import K` with `helper.py` beside it (not on the
import path otherwise), then an edit of `helper.py` only. The truth each test checks against is
the closed form of the model (a discrete linear system, whose one-step response is exactly B)
or the identity of the key's inputs, not another run of the same code.
"""

import sys

import jax
import numpy as np
import pytest

import empowerment as emp
from empowerment import loading, outputs
from empowerment.cli.main import main

# JAX's backend started before the in-process `main` call below, whose `use_cpu_cores` would
# otherwise set this worker's device count for the test files that follow it.
jax.devices()

MODEL = '''
import jax.numpy as jnp
import empowerment as emp
from helper import K

def step(x, a, w, p):
    return x + K * a          # x' = x + K a: the one-step channel's gain is K^2

system = emp.DiscreteSystem(step, {}, 1, 1, 0.1, name="helped")
'''


@pytest.fixture
def user_folder(tmp_path, monkeypatch):
    """A folder with `model.py` importing `helper.py` beside it; the import path restored after."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    (tmp_path / "model.py").write_text(MODEL)
    (tmp_path / "helper.py").write_text("K = 2.0\n")
    yield tmp_path
    sys.modules.pop("helper", None)


DT = 0.1  # the model's step [s]


def _closed_form(K: float) -> float:
    """One step, one action of energy P = 1 spread over Δt (power P/Δt per step), unit
    observation noise: the channel's one gain is K²/Δt, C = ½ ln(1 + K² P/Δt) nats."""
    return 0.5 * np.log(1 + K ** 2 * 1.0 / DT)


def _value(system) -> float:
    return float(emp.empowerment(system, np.zeros(1), T_e=1, power=1.0))


def test_a_model_file_imports_the_module_beside_it(user_folder, capsys):
    code = main(["value", f"{user_folder / 'model.py'}:system", "--state", "0", "--horizon", "0.1", "--power", "1",
                 "--json", "--quiet"])
    assert code == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    import json

    assert json.loads(out)["value"] == pytest.approx(_closed_form(2.0), rel=1e-12)


def test_the_key_covers_every_user_file_the_import_loaded(user_folder):
    source = loading.parse(f"{user_folder / 'model.py'}:system")
    system = source.load()
    assert _value(system) == pytest.approx(_closed_form(2.0), rel=1e-12)
    files = source.input_files
    assert files[0] == (user_folder / "model.py").resolve() and (user_folder / "helper.py").resolve() in files
    # Nothing of this library, the standard library or an installed package is a user file.
    assert all(user_folder.resolve() in f.parents for f in files), files
    before = outputs.content_fingerprint(system, files)
    key_before = outputs.command_key("landscape", {"power": 1}, inputs=files)  # what the CLI keys a run by

    (user_folder / "helper.py").write_text("K = 3.0\n")  # only the helper changes
    system = source.load()
    assert _value(system) == pytest.approx(_closed_form(3.0), rel=1e-12)  # imported afresh
    after = outputs.content_fingerprint(system, source.input_files)
    assert after != before
    assert outputs.command_key("landscape", {"power": 1}, inputs=source.input_files) != key_before


def test_a_helper_on_the_import_path_elsewhere_is_user_code_too(tmp_path, monkeypatch):
    # The tester's case: the helper's folder on PYTHONPATH, not beside the model.
    monkeypatch.setattr(sys, "path", list(sys.path))
    lib, models = tmp_path / "lib", tmp_path / "models"
    lib.mkdir(), models.mkdir()
    (lib / "helper.py").write_text("K = 2.0\n")
    (models / "model.py").write_text(MODEL)
    sys.path.insert(0, str(lib))
    try:
        source = loading.parse(f"{models / 'model.py'}:system")
        source.load()
        assert (lib / "helper.py").resolve() in source.input_files
    finally:
        sys.modules.pop("helper", None)


@pytest.mark.parametrize("body, words", [
    ("import sys\nsys.exit(0)\n", "called sys.exit(0)"),
    ("raise GeneratorExit('x')\n", "could not import .*: GeneratorExit: x"),
    ("def system():\n    raise SystemExit(3)\n", "called sys.exit(3)"),
])
def test_user_code_that_ends_the_program_is_one_error(tmp_path, body, words):
    (tmp_path / "bad.py").write_text(body)
    with pytest.raises(emp.EmpowermentError, match=words.replace("(", r"\(").replace(")", r"\)")):
        loading.load(f"{tmp_path / 'bad.py'}:system")


def test_a_black_box_step_that_raises_is_named(tmp_path):
    (tmp_path / "box.py").write_text(
        "import empowerment as emp\n"
        "def step(x, a):\n    raise RuntimeError('simulator crashed')\n"
        "system = emp.BlackBoxSystem(step, 1, 1, 0.1)\n")
    system = loading.load(f"{tmp_path / 'box.py'}:system")
    with pytest.raises(emp.EmpowermentError, match=r"step\(x, a\) raised RuntimeError: simulator crashed"):
        emp.empowerment(system, np.zeros(1), T_e=1)
    # The run key still finds the user's step in its own file (functools.wraps).
    assert (tmp_path / "box.py").resolve() in outputs.keys._source_files(system)


def test_a_drift_returning_complex_numbers_is_refused_by_name():
    import jax.numpy as jnp

    system = emp.ControlSystem(drift=lambda x, p: x.astype(jnp.complex128), gain=lambda x, p: jnp.ones((1, 1)),
                               params={}, state_dim=1, action_dim=1)
    with pytest.raises(emp.EmpowermentError, match=r"drift f\(x, params\) must return real numbers.*complex128"):
        emp.systems.check_shapes(system)


def test_a_gymnasium_env_in_a_model_file_is_its_own_plant_as_configured(tmp_path):
    # `empowerment control file.py:env`: the env object as the user configured it (g = 5), not
    # a fresh default one; the model is built from its parameters and the plant steps it.
    gymnasium = pytest.importorskip("gymnasium")
    from empowerment.adapters import gym_plant
    from empowerment.control import HostPlant
    from empowerment.controller import default_controller

    (tmp_path / "envs.py").write_text("import gymnasium\nenv = gymnasium.make('Pendulum-v1', g=5.0)\n")
    source = loading.parse(f"{tmp_path / 'envs.py'}:env")
    system = source.load()
    assert float(system.params.g) == 5.0
    expected = gym_plant.env_system(gymnasium.make("Pendulum-v1", g=5.0))
    assert system.params == expected.params
    plant = source.plant(system, default_controller(system))
    assert isinstance(plant, HostPlant)
