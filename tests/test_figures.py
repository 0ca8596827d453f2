"""Figures and output files: labelled netCDF, refusal to overwrite, atomic writes, resume,
reproducibility, and a smoke run of `reproduce --quick` (slow)."""

import json

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
pytest.importorskip("matplotlib")

from empowerment import cli, control, outputs, systems  # noqa: E402
from empowerment.experiments import landscape_files as landscapes  # noqa: E402
from empowerment.measure_spec import MeasureSpec  # noqa: E402

ARGS = ["landscape", "pendulum", "--grid", "6x5", "--dt", "0.05", "--horizon", "0.5", "--no-progress"]


def run_cli(argv):
    return cli.main(argv)


def test_landscape_netcdf_contents_and_attrs(tmp_path, capsys):
    assert run_cli(ARGS + ["--measure", "kicked-cef", "--power", "2", "--out", str(tmp_path)]) == 0
    for name in landscapes.LANDSCAPE_FILES:
        assert (tmp_path / name).stat().st_size > 0
    ds = xr.open_dataset(tmp_path / "landscape.nc", engine="scipy")
    store = xr.open_zarr(tmp_path / landscapes.STORE, consolidated=False)  # the streamed store: the same data
    np.testing.assert_array_equal(store["kicked_cef"].values, ds["kicked_cef"].values)
    assert store["kicked_cef"].attrs["information_unit"] == "nats" and store.attrs["power"] == 2.0
    field = ds["kicked_cef"]
    assert field.dims == ("theta", "theta_dot") and field.shape == (6, 5)
    # CF: information is dimensionless, units "1", with its unit named apart.
    assert field.attrs["units"] == "1" and field.attrs["information_unit"] == "nats"
    assert field.attrs["measure"] == "kicked-cef"
    assert ds["theta"].attrs["units"] == "rad" and ds["theta_dot"].attrs["units"] == "rad/s"
    np.testing.assert_allclose(ds["theta"].values[[0, -1]], [-np.pi, np.pi])
    np.testing.assert_allclose(ds["theta_dot"].values[[0, -1]], [-8, 8])
    a = ds.attrs
    assert a["system"] == "pendulum" and a["measure_units"] == "nats" and a["library_version"]
    assert a["power"] == 2.0 and a["dt_s"] == 0.05 and a["T_e"] == 10 and a["T_a"] == 1
    # CF global attributes, and the settings one attribute each (a matrix with its shape).
    assert a["Conventions"] == "CF-1.10" and a["source"].startswith("empowerment ") and "Tiomkin" in a["references"]
    assert a["horizon_s"] == 0.5 and list(a["observation"]) == [1, 0, 0, 1] and list(a["observation_shape"]) == [2, 2]
    assert "settings_json" not in a
    # the numbers are the library's own value at a grid point
    import empowerment as emp

    x = np.array([ds["theta"].values[2], ds["theta_dot"].values[3]])
    pend = emp.discretize(systems.pendulum(), dt=0.05)
    np.testing.assert_allclose(field.values[2, 3], emp.kicked_cef(pend, x, T_e=10, power=2.0), rtol=1e-12)
    ds.close()


def test_refuses_existing_without_force(tmp_path, capsys):
    (tmp_path / "landscape.nc").write_bytes(b"precious")
    assert run_cli(ARGS + ["--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "landscape.nc").read_bytes() == b"precious"
    assert run_cli(ARGS + ["--out", str(tmp_path), "--force"]) == 0
    assert (tmp_path / "landscape.nc").read_bytes() != b"precious"


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "x.nc"
    target.write_text("old")

    def fail(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        outputs.atomic_write(target, fail)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.nc"]


SPEC = MeasureSpec(measure="empowerment", horizon=0.5, dt=0.05)
SETTINGS = dict(grid=(7, 6), chunk_size=8)


def test_resume_from_the_store_gives_same_numbers(tmp_path, monkeypatch):
    pend = systems.pendulum()
    fresh = landscapes.compute_landscape(pend, SPEC, **SETTINGS)["empowerment"].values
    store = tmp_path / landscapes.STORE
    calls = {"n": 0}
    original = landscapes.landscape  # the function the landscape files call, interrupted below

    def interrupted(fn, states, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(fn, states, **kw)

    monkeypatch.setattr(landscapes, "landscape", interrupted)
    with pytest.raises(KeyboardInterrupt):
        landscapes.compute_landscape(pend, SPEC, store_path=store, **SETTINGS)
    values = xr.open_zarr(store, consolidated=False)["empowerment"].values
    assert np.isfinite(values).sum() == 12 and np.isfinite(values[:2]).all()  # blocks of one row of 6

    calls["n"] = -100  # no more interruptions; count the blocks actually computed
    resumed = landscapes.compute_landscape(pend, SPEC, store_path=store, **SETTINGS)["empowerment"].values
    assert calls["n"] == -100 + 7 - 2  # 7 rows, one block each, 2 already done
    np.testing.assert_array_equal(resumed, fresh)


def test_store_of_other_settings_is_ignored(tmp_path):
    pend = systems.pendulum()
    path = tmp_path / landscapes.STORE
    plan = landscapes._plan(pend, SPEC, **SETTINGS)
    template = landscapes._template(plan, SPEC)
    other = landscapes.landscape_store.LandscapeStore(path, "empowerment", template["empowerment"].dims, plan.grid,
                                                      plan.rows)
    other.create(template, "other run")
    for i in range(len(other.blocks)):
        other.write_block(i, np.zeros(other.block_states(i)))
    out = landscapes.compute_landscape(pend, SPEC, store_path=path, note=lambda m: None, **SETTINGS)
    assert np.all(out["empowerment"].values > 0) and out.attrs["resumed_chunks"] == 0


def test_same_command_and_seed_same_numbers(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert run_cli(ARGS + ["--out", str(d)]) == 0
    va = xr.open_dataset(a / "landscape.nc", engine="scipy")["empowerment"].values
    vb = xr.open_dataset(b / "landscape.nc", engine="scipy")["empowerment"].values
    np.testing.assert_array_equal(va, vb)


def test_double_pendulum_slice(tmp_path):
    ds = landscapes.compute_landscape(systems.double_pendulum(), MeasureSpec(horizon=0.2, dt=0.1), axes=(0, 1),
                                      grid=(3, 4))
    f = ds["empowerment"]
    assert f.dims == ("theta1", "theta2") and list(ds.attrs["slice_axes"]) == [0, 1]
    assert list(ds.attrs["base_state"]) == [0, 0, 0, 0]


def test_control_out_writes_episode(tmp_path):
    out = tmp_path / "ep"
    argv = ["control", "pendulum", "--duration", "0.5", "--lookahead", "0.1", "--out", str(out)]
    assert run_cli(argv) == 0
    for name in ("episode.nc", "episode.json", "episode.png", "episode.pdf", "episode.gif"):
        assert (out / name).stat().st_size > 0, name
    ds = xr.open_dataset(out / "episode.nc", engine="scipy")
    assert ds["theta"].attrs["units"] == "rad" and ds["action"].attrs["units"] == "N m"
    assert ds.attrs["Conventions"] == "CF-1.10" and ds["score"].attrs["information_unit"] == "nats"
    assert ds.attrs["controller_measure_power"] == 40.0 and ds.attrs["duration_s"] == 0.5
    assert ds.attrs["summary_reached_at_s"] == "none" and ds.attrs["seed"] == 0
    assert ds.sizes["time"] == 51 and ds.sizes["step"] == 50
    first = ds["theta"].values.copy()
    ds.close()
    assert run_cli(argv) == 2  # refuses to overwrite
    assert run_cli(argv + ["--force"]) == 0
    again = xr.open_dataset(out / "episode.nc", engine="scipy")["theta"].values
    np.testing.assert_array_equal(first, again)


@pytest.mark.slow
def test_reproduce_quick(tmp_path):
    assert run_cli(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    for n in ("fig2", "fig3", "fig4", "fig5", "validation"):
        assert (tmp_path / f"{n}.png").exists() and f"{n}.png" in report
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    assert numbers["figures"]["fig2"]["empowerment"]["reached_at_s"] is not None


def test_fig3_convergence_orders():
    # Fourfold refinement: Euler (the paper's discretization) is first order, changes shrink ≈ 4×;
    # RK4's Gramian is a Riemann sum with O(Δt²) error, ≈ 16×. Bands of ±25% allow the higher-order
    # terms at Δt = 0.016 s while telling the orders apart (and failing for a wrong Δt vs √Δt scaling).
    from empowerment.experiments import fig3

    rows = {r["integrator"]: np.abs(np.diff(r["values"])) for r in fig3.compute(quick=True)["rows"]}
    euler, rk4 = rows["euler"][:-1] / rows["euler"][1:], rows["rk4"][:-1] / rows["rk4"][1:]
    assert np.all((euler > 3.0) & (euler < 5.0)), euler
    assert np.all((rk4 > 12.0) & (rk4 < 20.0)), rk4


@pytest.mark.parametrize("name, expected", [("theta_dot", r"$\dot{\theta}$"), ("theta1_dot", r"$\dot{\theta}_1$"),
                                            ("q_dot", r"$\dot{q}$"), ("my_var_dot", r"$\dot{my\_var}$"),
                                            ("x0", "$x0$")])
def test_axis_symbols_of_any_state_name_are_valid_mathtext(name, expected):
    # A user's state names (examples/own_system.py has q, q_dot) must render, not crash savefig.
    from matplotlib.mathtext import MathTextParser

    from empowerment import plotting

    assert plotting.symbol(name) == expected
    MathTextParser("agg").parse(plotting.symbol(name))


def test_plotting_draws_on_given_axes_and_leaves_matplotlib_settings_alone():
    # A user composes the library's drawings into a figure of their own (ax= / axes=), and
    # importing or drawing changes no global matplotlib setting.
    import matplotlib
    import matplotlib.figure

    from empowerment import plotting

    before = dict(matplotlib.rcParams)
    ds = landscapes.compute_landscape(systems.pendulum(), SPEC, grid=(4, 3))
    fig = matplotlib.figure.Figure()
    axes = fig.subplots(2, 2)
    assert plotting.landscape_figure(ds, ax=axes[0, 0]) is fig
    # 0.5 s: the length of `test_control_out_writes_episode`'s episode (the same program).
    ep, _ = control.run(systems.pendulum(), control.default_controller(systems.pendulum(), lookahead=0.1),
                        duration=0.5)
    trio = [axes[0, 1], axes[1, 0], axes[1, 1]]
    assert plotting.episode_figure(ep, systems.pendulum(), axes=trio) is fig
    assert all(a.has_data() for a in axes.flat)
    assert dict(matplotlib.rcParams) == before
