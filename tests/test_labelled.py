"""Labelled results from Python: `Episode.to_xarray` and `labelled_landscape` give what the CLI
writes in `episode.nc` and `landscape.nc` (one function builds both), with the values of the
unlabelled arrays bit for bit. Tiny grids and short episodes: a few seconds each."""

import copy
import sys

import numpy as np
import pytest

import empowerment as emp
from empowerment import cli, control, controller
from empowerment.experiments import landscape_files

xr = pytest.importorskip("xarray")

SPEC = emp.MeasureSpec(horizon=0.5, dt=0.1)
#: The landscape of the CLI call below: `--grid 3x2` over the default ranges (±π rad, ±8 rad/s).
AXES = {0: np.linspace(-np.pi, np.pi, 3), 1: np.linspace(-8.0, 8.0, 2)}
#: Attributes of one run, not of what was computed: when and by which command, and how long.
RUN_ATTRS = {"history", "wall_s", "chunks", "resumed_chunks", "summary_wall_s"}


@pytest.fixture(scope="module")
def pendulum():
    return emp.systems.pendulum()


@pytest.fixture(scope="module")
def labelled(pendulum):
    values = emp.landscape(SPEC.bind(pendulum), emp.state_grid(AXES, [0.0, 0.0]))
    return values, emp.labelled_landscape(values, AXES, pendulum, SPEC)


def _assert_same_attrs(expected: dict, got: dict):
    """The same attributes, apart from those of one run (`RUN_ATTRS`); arrays compared by value."""
    expected, got = ({k: v for k, v in a.items() if k not in RUN_ATTRS} for a in (expected, got))
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        np.testing.assert_array_equal(value, got[key], err_msg=key)


def test_labelled_landscape_names_dims_coords_units_and_settings(labelled):
    values, da = labelled
    assert da.name == "empowerment" and da.dims == ("theta", "theta_dot") and da.shape == (3, 2)
    assert da["theta"].attrs == {"units": "rad", "state_index": 0}
    assert da["theta_dot"].attrs == {"units": "rad/s", "state_index": 1}
    np.testing.assert_array_equal(da["theta_dot"].values, AXES[1])
    assert da.attrs["units"] == "1" and da.attrs["information_unit"] == "nats"
    assert da.attrs["measure"] == "empowerment" and da.attrs["long_name"] == "empowerment [nats]"
    assert da.attrs["library_version"] == emp.__version__ and da.attrs["system"] == "pendulum"
    assert da.attrs["horizon_s"] == 0.5 and da.attrs["dt_s"] == 0.1 and da.attrs["T_e"] == 5
    assert da.attrs["power"] == SPEC.power and da.attrs["grid"] == [3, 2] and da.attrs["base_state"] == [0.0, 0.0]
    # The values are the unlabelled array's, bit for bit.
    assert da.values.dtype == values.dtype and da.values.tobytes() == values.tobytes()


def test_labelled_landscape_equals_the_cli_file(labelled, tmp_path):
    _, da = labelled
    argv = ["landscape", "pendulum", "--grid", "3x2", "--dt", "0.1", "--horizon", "0.5", "--no-progress",
            "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    with xr.open_dataset(tmp_path / "landscape.nc", engine="scipy") as ds:
        ds = ds.load()
    field = ds["empowerment"]
    assert field.dims == da.dims
    for name in da.dims:
        np.testing.assert_array_equal(field[name].values, da[name].values)
        assert field[name].attrs == da[name].attrs
    assert field.values.tobytes() == da.values.tobytes()
    # The file's variable and global attributes are the DataArray's (the variable's over the file's).
    _assert_same_attrs({**ds.attrs, **field.attrs}, da.attrs)


def test_the_cli_template_is_the_labelled_dataset(pendulum):
    # `compute_landscape` (the CLI's dataset) labels as `labelled_landscape` does.
    ds = landscape_files.compute_landscape(pendulum, SPEC, grid=(3, 2))
    da = emp.labelled_landscape(ds["empowerment"].values, AXES, pendulum, SPEC)
    xr.testing.assert_identical(ds.drop_attrs(), da.drop_attrs().to_dataset())
    _assert_same_attrs({**ds.attrs, **ds["empowerment"].attrs}, da.attrs)


def test_labelled_landscape_refuses_values_of_another_shape(pendulum):
    with pytest.raises(emp.EmpowermentError, match=r"values of shape \(2, 3\) do not match the grid"):
        emp.labelled_landscape(np.zeros((2, 3)), AXES, pendulum, SPEC)


@pytest.fixture(scope="module")
def cli_episode(tmp_path_factory, pendulum):
    """The CLI's `control ... --out` and the episode and result `control.run` gave it."""
    out = tmp_path_factory.mktemp("episode")
    seen = []
    run = control.run

    def spy(*args, **kwargs):
        episode, result = run(*args, **kwargs)
        seen.append((episode, copy.deepcopy(result)))
        return episode, result

    mp = pytest.MonkeyPatch()
    mp.setattr(control, "run", spy)
    try:
        assert cli.main(["control", "pendulum", "--duration", "0.05", "--out", str(out)]) == 0
    finally:
        mp.undo()
    (episode, result), = seen
    with xr.open_dataset(out / "episode.nc", engine="scipy") as ds:
        return ds.load(), episode, result


def _cli_settings(result: dict) -> dict:
    """The settings the CLI writes for a `control.run` result."""
    return {"controller": result["settings"], "x0": result["x0"], "duration_s": result["duration_s"],
            "seed": result["seed"]}


def test_to_xarray_labels_time_states_actions_and_scores(cli_episode, pendulum):
    _, episode, result = cli_episode
    ds = episode.to_xarray(pendulum, settings=_cli_settings(result), summary=result)
    assert ds["time"].attrs["units"] == "s" and ds["step"].attrs["units"] == "s"
    assert ds.sizes == {"time": 6, "step": 5}
    assert ds["theta"].dims == ("time",) and ds["theta"].attrs["units"] == "rad"
    assert ds["theta_dot"].attrs["units"] == "rad/s" and ds["action"].attrs["units"] == "N m"
    assert ds["score"].attrs["information_unit"] == "nats" and ds["score"].dims == ("step",)
    assert ds.attrs["library_version"] == emp.__version__ and ds.attrs["system"] == "pendulum"
    assert ds.attrs["controller_measure_power"] == 40.0 and ds.attrs["duration_s"] == 0.05
    # The values are the episode's arrays, bit for bit.
    for name, array in (("time", episode.times), ("theta", episode.states[:, 0]), ("theta_dot", episode.states[:, 1]),
                        ("action", episode.actions[:, 0]), ("score", episode.scores)):
        assert ds[name].values.tobytes() == np.asarray(array).tobytes(), name


def test_to_xarray_equals_the_cli_file(cli_episode, pendulum, tmp_path):
    written, episode, result = cli_episode
    ds = episode.to_xarray(pendulum, settings=_cli_settings(result), summary=result)
    # Written the same way (netCDF3 turns lists into arrays, booleans into 0/1) and read back.
    ds.to_netcdf(tmp_path / "python.nc", engine="scipy")
    with xr.open_dataset(tmp_path / "python.nc", engine="scipy") as again:
        again = again.load()
    xr.testing.assert_identical(written.drop_attrs(deep=False), again.drop_attrs(deep=False))
    _assert_same_attrs(written.attrs, again.attrs)


def test_to_xarray_without_a_system_and_of_a_batch(cli_episode):
    _, episode, _ = cli_episode
    ds = episode.to_xarray()
    assert list(ds.data_vars) == ["x0", "x1", "action", "score"] and ds["x0"].attrs["units"] == "1"
    assert ds.attrs["system"] == "none"
    batch = controller.Episode(*(np.stack([np.asarray(f)] * 2) for f in episode))
    with pytest.raises(emp.EmpowermentError, match="index a batch of episodes first"):
        batch.to_xarray()


def test_without_xarray_one_line_names_the_extra(monkeypatch, cli_episode, pendulum):
    _, episode, _ = cli_episode
    monkeypatch.setitem(sys.modules, "xarray", None)  # `import xarray` now raises ImportError
    for call in (episode.to_xarray, lambda: emp.labelled_landscape(np.zeros((3, 2)), AXES, pendulum, SPEC)):
        with pytest.raises(emp.EmpowermentError) as info:
            call()
        message = str(info.value)
        assert "\n" not in message and "pip install 'empowerment[plots]'" in message and "xarray" in message
