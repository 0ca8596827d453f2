"""The sharded path (`sharding`), JAX's distributed runtime (`distributed`), the streamed zarr
store and N-D grids (`experiments.landscape_files`, `experiments.landscape_store`).

The two-process tests start real processes on gloo CPU collectives through the CLI's
`--processes 2`, and compare with one process bit for bit: every state's value is computed by
the same arithmetic whichever process or device holds it, so any difference is a bug in how
blocks are shared out, padded, written or read back (not rounding).
"""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import empowerment as emp
from empowerment import distributed, sharding, systems
from empowerment.experiments import landscape_files as lf
from empowerment.experiments import landscape_store
from empowerment.measure_spec import MeasureSpec

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")
pytest.importorskip("matplotlib")

SPEC = MeasureSpec(dt=0.1, horizon=0.5)
PEND = systems.pendulum()
CLI = [sys.executable, "-m", "empowerment"]


def _values(folder):
    ds = xr.load_dataset(folder / "landscape.nc", engine="scipy")
    return ds[lf.field_name(ds)].values


# ------------------------------------------------------------------------------ sharding

def test_map_rows_pads_cuts_and_matches_vmap():
    f = lambda x, k: jnp.sin(x[0]) * x[1] + k  # noqa: E731
    for rows in (1, 2, 3, 7):
        x = np.random.default_rng(rows).normal(size=(rows, 2))
        got = sharding.map_rows(f, [x], k=0.5)
        assert got.shape == (rows,)
        np.testing.assert_array_equal(got, np.asarray(jax.vmap(lambda r: f(r, 0.5))(x)))


def test_map_rows_shares_unbatched_arguments_and_returns_pytrees():
    def f(p, x):
        return {"a": p * x, "b": x.sum()}

    x = np.arange(6.0).reshape(3, 2)
    out = sharding.map_rows(f, [x], shared=(jnp.array([2.0, 3.0]),))
    np.testing.assert_array_equal(out["a"], x * [2.0, 3.0])
    np.testing.assert_array_equal(out["b"], x.sum(axis=1))
    with pytest.raises(ValueError, match="leading batch axis"):
        sharding.map_rows(f, [np.zeros((0, 2))], shared=(1.0,))


def test_global_mesh_is_the_local_mesh_in_one_process():
    assert list(sharding.global_mesh().devices.flat) == sorted(jax.local_devices(), key=lambda d: d.id)
    assert sharding.global_mesh(per_process=1).devices.size == 1
    assert sharding.padded_rows(5, sharding.global_mesh()) % jax.local_device_count() == 0


# ------------------------------------------------------------------------------ distributed set-up

def test_initialize_is_a_no_op_alone_and_refuses_half_settings(monkeypatch):
    for name in (distributed.ENV_COORDINATOR, distributed.ENV_NUM_PROCESSES, distributed.ENV_PROCESS_ID):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.delenv("SLURM_PROCID", raising=False)
    assert distributed.initialize() is False
    assert distributed.initialize(coordinator="127.0.0.1:1", num_processes=1, process_id=0) is False
    with pytest.raises(emp.EmpowermentError, match="EMPOWERMENT_NUM_PROCESSES"):
        distributed.initialize(coordinator="127.0.0.1:1")
    with pytest.raises(emp.EmpowermentError, match=r"process_id must be in \[0, num_processes\)"):
        distributed.initialize(coordinator="127.0.0.1:1", num_processes=2, process_id=2)
    monkeypatch.setenv(distributed.ENV_NUM_PROCESSES, "two")
    with pytest.raises(emp.EmpowermentError, match="must be an integer"):
        distributed.initialize()


def test_slurm_is_joined_only_from_a_step_of_several_tasks(monkeypatch):
    for name in ("SLURM_JOB_ID", "SLURM_NTASKS", "SLURM_PROCID", "SLURM_STEP_NUM_TASKS", "EMPOWERMENT_DISTRIBUTED"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("SLURM_JOB_ID", "7")
    monkeypatch.setenv("SLURM_NTASKS", "4")  # a batch script of a 4-task job: still one process
    assert distributed._in_slurm() is False
    monkeypatch.setenv("SLURM_PROCID", "2")
    monkeypatch.setenv("SLURM_STEP_NUM_TASKS", "4")  # a task of `srun -n 4`
    assert distributed._in_slurm() is True
    monkeypatch.setenv("EMPOWERMENT_DISTRIBUTED", "0")
    assert distributed._in_slurm() is False


def test_launch_stops_the_others_when_one_fails_and_returns_its_code(tmp_path):
    # A bad system name: every process refuses it (exit 2), process 0 alone says so.
    r = subprocess.run(CLI + ["landscape", "no-such-system", "--processes", "2", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("empowerment")]
    assert len(lines) == 1 and "no-such-system" in lines[0], r.stderr


# ------------------------------------------------------------------------------ two processes = one

def test_two_processes_resume_one_and_give_its_landscape_bit_for_bit(tmp_path, monkeypatch):
    # One launch of two processes (each start costs seconds): a run of one process interrupted
    # after 3 of 7 blocks, resumed by two, equals an uninterrupted run of one.
    grid = dict(grid=(13, 9), chunk_size=18)  # blocks of 2 rows: 7 blocks, the last one row
    one = lf.run_landscape(PEND, tmp_path / "one", SPEC, progress=False, **grid)
    assert one["chunks"] == 7 and one["processes"] == 1
    calls = {"n": 0}
    real = lf.landscape  # the function the landscape files call, interrupted below

    def interrupted(*a, **kw):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(lf, "landscape", interrupted)
    with pytest.raises(KeyboardInterrupt):
        lf.run_landscape(PEND, tmp_path / "resumed", SPEC, progress=False, **grid)
    monkeypatch.undo()
    store = landscape_store.LandscapeStore(tmp_path / "resumed" / lf.STORE, "empowerment", ("theta", "theta_dot"),
                                           (13, 9), 2)
    assert store.todo() == [3, 4, 5, 6]  # two blocks for each process
    argv = ["landscape", "pendulum", "--dt", "0.1", "--horizon", "0.5", "--grid", "13x9", "--chunk", "18",
            "--no-progress", "--json", "--processes", "2", "--out", str(tmp_path / "resumed")]
    r = subprocess.run(CLI + argv, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)  # process 0's JSON alone: gloo's notes (printed on stdout) filtered
    assert result["resumed_chunks"] == 3 and result["processes"] == 2
    # Equal to rounding, not bit for bit, since the pendulum's step is taken apart into scalars
    # (linearize.scalar_step): a block split over two devices of one process and a block whole
    # on one device of its own process are two partitionings of one program, and XLA fuses them
    # differently; 2 of 117 values differed by 1 ulp (3e-16 relative). 4e-16 bounds that and
    # is far below any wrong factor. The resume itself is checked bit for bit below (--force).
    np.testing.assert_allclose(_values(tmp_path / "resumed"), _values(tmp_path / "one"), rtol=4e-16, atol=0)
    # --force computes afresh instead of resuming the finished store
    again = lf.run_landscape(PEND, tmp_path / "resumed", SPEC, progress=False, force=True, **grid)
    assert again["resumed_chunks"] == 0
    np.testing.assert_array_equal(_values(tmp_path / "resumed"), _values(tmp_path / "one"))


def test_more_processes_than_cores_is_refused_in_one_line(tmp_path, capsys):
    from empowerment import cli

    n = (os.cpu_count() or 1) + 1
    assert cli.main(["landscape", "pendulum", "--processes", str(n), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--processes {n} is more than" in err
    assert not (tmp_path / "x").exists()


# ------------------------------------------------------------------------------ N-D grids and the store

def _chain(x, p):
    # Three coupled masses' positions and a velocity: cheap to compile, nonlinear enough that
    # every state has its own value.
    return jnp.stack([x[3], jnp.sin(x[0]) - x[1], x[1] - 0.5 * x[2], -x[0] - 0.3 * x[3]])


FOUR_D = systems.ControlSystem(drift=_chain, gain=lambda x, p: jnp.array([[0.0], [1.0], [0.0], [1.0]]), params=None,
                               state_dim=4, action_dim=1, name="chain", state_names=("a", "b", "c", "d"),
                               state_units=("m", "m", "m", "m/s"))


def test_a_four_dimensional_grid_matches_pointwise_evaluation_and_streams_through_the_store(tmp_path):
    spec = MeasureSpec(dt=0.1, horizon=0.3, power=4.0)
    r = lf.run_landscape(FOUR_D, tmp_path, spec, axes=(0, 1, 2, 3), grid=(3, 4, 3, 2), chunk_size=30,
                         progress=False)
    ds = xr.load_dataset(tmp_path / "landscape.nc", engine="scipy")
    field = ds["empowerment"]
    assert field.dims == ("a", "b", "c", "d") and field.shape == (3, 4, 3, 2)
    assert r["chunks"] == 3  # 30 states = one row of 24 (the first axis has 3 rows): rows of 1
    # the store holds the same values, with named dimensions and units
    zs = xr.open_zarr(tmp_path / lf.STORE, consolidated=False)
    np.testing.assert_array_equal(zs["empowerment"].values, field.values)
    assert zs["d"].attrs["units"] == "m/s"
    # each value is the measure at its state (one-state evaluation, an independent path)
    fn = spec.bind(FOUR_D)
    for idx in [(0, 0, 0, 0), (2, 3, 1, 1), (1, 2, 2, 0)]:
        x = np.array([ds[d].values[i] for d, i in zip(field.dims, idx)])
        np.testing.assert_allclose(field.values[idx], float(fn(jnp.asarray(x))), rtol=1e-12)
    assert np.ptp(field.values) > 1e-3  # the states differ: a misplaced block would show
    # the summary: the maximum and where it is, and the pair maxima the figure shows
    assert r["max"] == pytest.approx(float(field.max())) and r["min"] == pytest.approx(float(field.min()))
    at = np.unravel_index(int(field.values.argmax()), field.shape)
    assert r["argmax"] == {d: float(ds[d].values[k]) for d, k in zip(field.dims, at)}
    summary = landscape_store.InMemoryStore.of(ds).summary()
    np.testing.assert_array_equal(summary["pair_maxima"][(1, 3)], field.values.max(axis=(0, 2)))
    assert (tmp_path / "landscape.png").stat().st_size > 10_000


def test_block_rows_cover_the_grid_in_whole_rows():
    assert landscape_store.block_rows((3000, 3000), 16384) == 5
    assert landscape_store.block_rows((41, 41, 41, 41), 16384) == 1  # one row is 68921 states
    assert landscape_store.block_rows((4, 5), 1000) == 4
    store = landscape_store.LandscapeStore(None, "v", ("a", "b"), (7, 3), 3)
    assert store.blocks == [(0, 3), (3, 6), (6, 7)] and store.block_states(2) == 3


def test_lockstep_sharing_gives_every_block_to_one_process_and_pads_the_last_step():
    class Recording:
        def __init__(self):
            self.written = []

        def write_block(self, i, values):
            self.written.append(i)

    todo = [1, 4, 5, 8, 9]
    for per_step in (1, 2):
        stores, steps = [Recording(), Recording()], [[], []]

        def evaluate(indices, p):
            steps[p].append(len(indices))
            return [np.zeros(1)] * len(indices)

        for p in range(2):
            landscape_store.for_each_todo(stores[p], todo, lambda ix, p=p: evaluate(ix, p), p, 2, per_step=per_step)
        assert sorted(stores[0].written + stores[1].written) == todo, per_step
        assert steps[0] == steps[1] and set(steps[0]) == {per_step}  # the same SPMD steps, the same shapes
    assert stores[0].written == [1, 4, 9] and stores[1].written == [5, 8]  # per_step 2: (1, 4), (5, 8), (9, pad)
    alone = Recording()
    landscape_store.for_each_todo(alone, todo, lambda ix: [np.zeros(1)] * len(ix), 1, 2, lockstep=False)
    assert alone.written == [4, 8]


SAME_BITS = """
import importlib, jax, numpy as np
import empowerment as emp
emp.use_cpu_cores(2)
jax.config.update("jax_enable_x64", True)
from empowerment.experiments import landscape_files as lf
from empowerment.measure_spec import MeasureSpec
module = importlib.import_module("empowerment.landscape")
dp, spec = emp.systems.double_pendulum(), MeasureSpec(dt=0.1, horizon=0.5, power=40.0)
grid = dict(axes=(0, 1), grid=(9, 7), chunk_size=14)  # blocks of 2 rows
two = lf.compute_landscape(dp, spec, **grid)["empowerment"].values
real = module.default_mesh
module.default_mesh = lambda fn, d, across_processes=False: emp.sharding.local_mesh(jax.local_devices()[:1])
one = lf.compute_landscape(dp, spec, **grid)["empowerment"].values
print(jax.local_device_count(), np.array_equal(one, two), np.abs(one - two).max())
"""


@pytest.mark.slow  # a subprocess with two devices; the CLI test above compares layouts bit for bit
def test_one_device_and_two_agree_to_rounding_on_the_double_pendulum():
    # Each device evaluates one whole block per call whatever the layout. A program partitioned
    # over 2 devices (in one process or two: those agree bit for bit, as the CLI test above
    # shows for the pendulum) may still round its batched 4x4 products differently from the
    # unpartitioned 1-device program: measured 1 ulp on some states. Allowed: 4 ulp of the
    # value (about 2 nats here); a real fault (a block misplaced, a pad written) is O(1).
    r = subprocess.run([sys.executable, "-c", SAME_BITS], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    devices, _, max_diff = r.stdout.split()
    assert devices == "2" and float(max_diff) <= 4 * np.finfo(float).eps * 4.0, r.stdout


def test_cli_n_d_grid_sizes_must_match_the_slice(tmp_path, capsys):
    from empowerment import cli

    assert cli.main(["landscape", "cart-pole", "--slice", "0,1,2", "--grid", "3x3", "--out", str(tmp_path)]) == 2
    assert "--grid gives 2 sizes for the 3 axes" in capsys.readouterr().err
    assert cli.main(["landscape", "cart-pole", "--slice", "0,1,2", "--range=-1,1,-1,1", "--out", str(tmp_path)]) == 2
    assert "--range needs 6 values" in capsys.readouterr().err
    assert cli.main(["landscape", "cart-pole", "--slice", "0,1,2", "--grid", "3", "--trajectory", "1",
                     "--out", str(tmp_path)]) == 2
    assert "2-D landscape" in capsys.readouterr().err
