"""Faults and concurrency of the output files (issue 9): stale or corrupted resume files, left-
over temporaries and half-written output sets, two runs into one folder, resume reporting, and
a disk that is full or read-only. Faults are simulated by monkeypatching (the suite runs as
root, where permission bits do not stop a write)."""

import errno
import json
import os
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("matplotlib")

import empowerment as emp  # noqa: E402
from empowerment import outputs, systems  # noqa: E402
from empowerment.experiments import episode_files, reproduce  # noqa: E402
from empowerment.experiments import landscape_files as lf  # noqa: E402
from empowerment.measure_spec import MeasureSpec  # noqa: E402

SPEC = MeasureSpec(dt=0.1, horizon=0.5)
GRID = dict(grid=(7, 5), chunk_size=10)  # 35 states: blocks of 2 rows (10 states), 10, 10, 5
PEND = systems.pendulum()  # one object: its bound measure (and compiled program) is reused
LANDSCAPE_MANIFEST = outputs.manifest_name(lf.LANDSCAPE_FILES)  # the landscape's own record of its files


@pytest.fixture(scope="module")
def fresh():
    return lf.compute_landscape(PEND, SPEC, **GRID)["empowerment"].values


class Counting:
    """`landscape` as the landscape files call it, counting its calls (blocks computed),
    optionally interrupted at call `stop`."""

    def __init__(self, monkeypatch, stop=None):
        self.n, self.stop, self.original = 0, stop, lf.landscape
        monkeypatch.setattr(lf, "landscape", self)

    def __call__(self, fn, states, **kw):
        self.n += 1
        if self.stop is not None and self.n == self.stop:
            raise KeyboardInterrupt
        return self.original(fn, states, **kw)


def interrupted_store(tmp_path, monkeypatch, **kw):
    """A `landscape.zarr` with the first 2 of 4 blocks done (a run interrupted at the 3rd)."""
    store = tmp_path / lf.STORE
    shutil.rmtree(store, ignore_errors=True)
    counter = Counting(monkeypatch, stop=3)
    with pytest.raises(KeyboardInterrupt):
        lf.compute_landscape(PEND, SPEC, store_path=store, note=lambda m: None, **GRID, **kw)
    monkeypatch.setattr(lf, "landscape", counter.original)
    assert np.isfinite(open_store(store)[:]).sum() == 20
    return store


def open_store(path):
    zarr = pytest.importorskip("zarr")
    return zarr.open_array(path, path="empowerment", mode="r+")


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if outputs.is_temporary(p.name))


# ------------------------------------------------------------------------------ 1. stale resume

def test_resume_is_keyed_on_the_library_version(tmp_path, monkeypatch, fresh):
    monkeypatch.setattr(emp._version, "__version__", "0.0.old")
    store = interrupted_store(tmp_path, monkeypatch)
    monkeypatch.undo()
    notes, counter = [], Counting(monkeypatch)
    ds = lf.compute_landscape(PEND, SPEC, store_path=store, note=notes.append, **GRID)
    assert counter.n == 4 and ds.attrs["resumed_chunks"] == 0  # all recomputed
    assert len(notes) == 1 and "another run" in notes[0]
    np.testing.assert_array_equal(ds["empowerment"].values, fresh)


def test_resume_is_keyed_on_the_contents_of_input_files(tmp_path, monkeypatch, fresh):
    model = tmp_path / "model.xml"
    model.write_text("<mujoco/>")
    store = interrupted_store(tmp_path, monkeypatch, inputs=[model])
    counter = Counting(monkeypatch)
    ds = lf.compute_landscape(PEND, SPEC, store_path=store, inputs=[model], note=lambda m: None, **GRID)
    assert counter.n == 2 and ds.attrs["resumed_chunks"] == 2  # unchanged input: resumed
    store = interrupted_store(tmp_path, monkeypatch, inputs=[model])
    model.write_text("<mujoco><!-- edited --></mujoco>")
    counter = Counting(monkeypatch)
    ds = lf.compute_landscape(PEND, SPEC, store_path=store, inputs=[model], note=lambda m: None, **GRID)
    assert counter.n == 4 and ds.attrs["resumed_chunks"] == 0  # edited input: afresh
    np.testing.assert_array_equal(ds["empowerment"].values, fresh)
    # the name does not matter, only the content
    moved = tmp_path / "moved.xml"
    moved.write_text(model.read_text())
    assert lf._plan(PEND, SPEC, inputs=[model], **GRID).key == lf._plan(PEND, SPEC, inputs=[moved], **GRID).key


USER_MODEL = '''
import jax.numpy as jnp
import empowerment as emp

def drift(x, p):
    return jnp.array([x[1], {k} * jnp.sin(x[0])])

def gain(x, p):
    return jnp.array([[0.0], [1.0]])

system = emp.ControlSystem(drift=drift, gain=gain, params=None, state_dim=2, action_dim=1)
'''


def _load_user_model(path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"user_model_{time.time_ns()}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.system


def test_resume_is_keyed_on_a_user_models_source(tmp_path):
    # Without `inputs`: the file defining the system's functions is found and hashed.
    path = tmp_path / "my_model.py"
    path.write_text(USER_MODEL.format(k="9.81"))
    key = lf._plan(_load_user_model(path), SPEC, **GRID).key
    assert key == lf._plan(_load_user_model(path), SPEC, **GRID).key
    path.write_text(USER_MODEL.format(k="9.80"))  # same names, same repr(params): other physics
    assert lf._plan(_load_user_model(path), SPEC, **GRID).key != key


def test_params_enter_by_content_not_only_repr():
    a, b = np.zeros(5000), np.zeros(5000)
    b[2500] = 1.0
    assert repr(a) == repr(b)  # numpy abbreviates large arrays
    assert outputs.tree_sha256({"M": a}) != outputs.tree_sha256({"M": b})
    assert outputs.tree_sha256({"M": a}) == outputs.tree_sha256({"M": a.copy()})
    heavy = lf._plan(systems.pendulum(m=2.0), SPEC, **GRID).key
    assert heavy != lf._plan(PEND, SPEC, **GRID).key


def test_mujoco_model_enters_by_content_with_its_includes(tmp_path):
    pytest.importorskip("mujoco")
    from empowerment.adapters import mujoco as emj

    main = tmp_path / "pend.xml"
    shipped = emj.shipped_model_path("pendulum").read_text()
    body = shipped[shipped.index("<worldbody>"):shipped.index("</worldbody>") + len("</worldbody>")]
    (tmp_path / "body.xml").write_text(f"<mujoco>{body}</mujoco>")
    main.write_text(shipped.replace(body, '<include file="body.xml"/>'))
    fp = outputs.content_fingerprint(emj.load(str(main)))
    assert "mujoco_model" in fp and "model_file" in fp
    assert outputs.content_fingerprint(emj.load(str(main))) == fp
    heavier = body.replace('mass="1"', 'mass="2"')
    assert heavier != body
    (tmp_path / "body.xml").write_text(f"<mujoco>{heavier}</mujoco>")
    changed = outputs.content_fingerprint(emj.load(str(main)))  # only the included file changed
    assert changed["mujoco_model"] != fp["mujoco_model"] and changed["model_file"] == fp["model_file"]


def _planted(kind, path, key):
    """A store with this run's key and block 0 done (value 1), then damaged as `kind` says."""
    import shutil

    shutil.rmtree(path, ignore_errors=True)
    plan = lf._plan(PEND, SPEC, **GRID)
    template = lf._template(plan, SPEC)
    store = lf.landscape_store.LandscapeStore(path, "empowerment", template["empowerment"].dims, plan.grid, plan.rows)
    store.create(template, key)
    store.write_block(0, np.ones(10))
    chunk = next(p for p in (path / "empowerment").rglob("*") if p.is_file() and p.name != "zarr.json")
    if kind == "truncated chunk":
        data = chunk.read_bytes()
        chunk.write_bytes(data[: len(data) // 2])
    elif kind == "garbage chunk":
        chunk.write_bytes(b"\x00garbage" * 7)
    elif kind == "empty chunk":
        chunk.write_bytes(b"")
    elif kind == "NaN where done":
        store.write_block(0, np.r_[np.ones(9), np.nan])
    elif kind == "inf where done":
        store.write_block(0, np.r_[np.ones(9), np.inf])
    elif kind == "metadata garbage":
        (path / "empowerment" / "zarr.json").write_text("{not json")
    elif kind == "group metadata removed":
        (path / "zarr.json").unlink()
    elif kind == "other key":
        store.create(template, key + "x")
        store.write_block(0, np.ones(10))
    elif kind == "a file, not a store":
        shutil.rmtree(path)
        path.write_text("hello, I am not a store\n")
    elif kind == "wrong shape":
        other = lf._plan(PEND, SPEC, grid=(7, 4), chunk_size=8)
        t = lf._template(other, SPEC)
        lf.landscape_store.LandscapeStore(path, "empowerment", t["empowerment"].dims, other.grid, other.rows).create(t, key)


KINDS = ["truncated chunk", "garbage chunk", "empty chunk", "NaN where done", "inf where done", "metadata garbage",
         "group metadata removed", "other key", "a file, not a store", "wrong shape"]


def test_planted_or_corrupted_stores_never_reach_the_output(tmp_path, fresh):
    # The planted stores carry this run's own key (but one): only the checks on their content stop them.
    key = lf._plan(PEND, SPEC, **GRID).key
    for kind in KINDS:
        store = tmp_path / f"{kind.replace(' ', '_').replace(',', '')}.zarr"
        _planted(kind, store, key)
        ds = lf.compute_landscape(PEND, SPEC, store_path=store, note=lambda m: None, **GRID)
        np.testing.assert_array_equal(ds["empowerment"].values, fresh, err_msg=kind)
        assert ds.attrs["resumed_chunks"] == 0, kind
    # ... and a sound one with this key is used
    store = tmp_path / "sound.zarr"
    _planted("sound", store, key)
    ds = lf.compute_landscape(PEND, SPEC, store_path=store, note=lambda m: None, **GRID)
    assert ds.attrs["resumed_chunks"] == 1 and np.all(ds["empowerment"].values[:2] == 1.0)


def test_corrupted_store_in_a_run_is_one_note_not_a_traceback(tmp_path, capsys, fresh):
    (tmp_path / lf.STORE).mkdir()
    (tmp_path / lf.STORE / "zarr.json").write_bytes(b"PK\x03\x04 garbage")
    r = lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("starting afresh") == 1
    assert r["resumed_chunks"] == 0
    xr = pytest.importorskip("xarray")
    np.testing.assert_array_equal(xr.load_dataset(tmp_path / "landscape.nc", engine="scipy")["empowerment"].values,
                                  fresh)


# ------------------------------------------------------------------------------ 2. leftovers

@pytest.mark.parametrize("fault", [KeyboardInterrupt, RuntimeError, MemoryError])
def test_atomic_write_removes_its_temporary_on_any_exception(tmp_path, fault):
    target = tmp_path / "x.nc"
    target.write_text("old")

    def fail(tmp):
        assert os.path.basename(tmp).startswith(outputs.TMP_PREFIX) and tmp.endswith(".x.nc")
        with open(tmp, "w") as f:
            f.write("half")
        raise fault()

    with pytest.raises(fault):
        outputs.atomic_write(target, fail)
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["x.nc"]


def test_interrupt_at_the_replace_leaves_no_temporary(tmp_path, monkeypatch):
    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_text(tmp_path / "a.txt", "text")
    assert list(tmp_path.iterdir()) == []


def test_a_later_run_removes_stale_temporaries_only(tmp_path):
    stale = [tmp_path / f"{outputs.TMP_PREFIX}0123456789ab.landscape.nc",
             tmp_path / ".landscape.pdf.0123456789ab.tmp.pdf"]  # an older version's name
    recent = tmp_path / f"{outputs.TMP_PREFIX}ba9876543210.landscape.png"  # newer than the run: not ours to judge
    mine = tmp_path / "notes.tmp.txt"  # a user's file that only looks similar
    for p in stale + [recent, mine]:
        p.write_text("x")
    old = time.time() - 3600
    for p in stale + [mine]:
        os.utime(p, (old, old))
    os.utime(recent, (time.time() + 3600,) * 2)
    notes = []
    with outputs.output_lock(tmp_path, note=notes.append):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([recent.name, mine.name])
    assert len(notes) == 1 and "removed 2 temporary" in notes[0]


def test_rerun_completes_outputs_of_a_run_killed_between_netcdf_and_figures(tmp_path, monkeypatch, fresh):
    real = outputs.save_figure

    def killed(fig, path, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "save_figure", killed)
    with pytest.raises(KeyboardInterrupt):
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted([LANDSCAPE_MANIFEST, "landscape.nc", lf.STORE]), names  # no lock, no temporary

    # other settings: the files are not theirs
    monkeypatch.setattr(outputs, "save_figure", real)
    with pytest.raises(outputs.OutputExistsError, match="other settings"):
        lf.run_landscape(PEND, tmp_path, SPEC.replace(power=2.0), progress=False, **GRID)
    # the same command: completes without --force, reusing the finished netCDF (nothing computed)
    counter = Counting(monkeypatch)
    r = lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    assert counter.n == 0 and r["kept"] == ["landscape.nc"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*lf.LANDSCAPE_FILES, lf.STORE])
    assert r["grid"] == [7, 5] and json.dumps(r)
    np.testing.assert_allclose(r["max"], fresh.max())
    # complete now: a third run is refused as before
    with pytest.raises(outputs.OutputExistsError, match="--force"):
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)


def test_rerun_after_a_kill_during_the_netcdf_write_resumes_every_block_from_the_store(tmp_path, monkeypatch):
    real = outputs.write_netcdf

    def half_then_killed(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise KeyboardInterrupt

    def killed(path, ds):
        return outputs.atomic_write(path, half_then_killed)

    monkeypatch.setattr(outputs, "write_netcdf", killed)
    with pytest.raises(KeyboardInterrupt):
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([LANDSCAPE_MANIFEST, lf.STORE])
    monkeypatch.setattr(outputs, "write_netcdf", real)
    counter = Counting(monkeypatch)
    r = lf.run_landscape(PEND, tmp_path, SPEC, progress=False, note=lambda m: None, **GRID)
    assert counter.n == 0 and r["resumed_chunks"] == r["chunks"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*lf.LANDSCAPE_FILES, lf.STORE])


# ------------------------------------------------------------------------------ 3. two runs, one folder

HOLDER = """
import sys
from empowerment import outputs
with outputs.output_lock(sys.argv[1], command="empowerment landscape pendulum --out held"):
    print("ready", flush=True)
    sys.stdin.readline()
"""


@pytest.fixture
def held(tmp_path):
    """A second process holding `tmp_path`'s lock until its stdin is closed."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    p = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "ready", p.stderr.read()
    yield p
    if p.poll() is None:
        p.stdin.close()
        p.wait(timeout=30)


def test_second_run_into_a_locked_folder_fails_at_once_saying_who(tmp_path, held, monkeypatch):
    counter = Counting(monkeypatch)
    t0 = time.perf_counter()
    with pytest.raises(outputs.OutputLockedError) as info:
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    msg = str(info.value)
    assert f"pid {held.pid}" in msg and "since" in msg and "--out held" in msg and "\n" not in msg
    assert time.perf_counter() - t0 < 5 and counter.n == 0
    with pytest.raises(outputs.OutputLockedError, match=f"pid {held.pid}"):
        reproduce.reproduce(tmp_path, quick=True, figures=["fig2"])
    with pytest.raises(outputs.OutputLockedError, match=f"pid {held.pid}"):
        episode_files.write_episode(PEND, None, {}, {}, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [outputs.LOCK]  # nothing written


def test_wait_true_waits_for_the_holder(tmp_path, held):
    notes = []
    threading.Timer(1.0, held.stdin.close).start()
    t0 = time.perf_counter()
    with outputs.output_lock(tmp_path, wait=True, note=notes.append, poll_s=0.05):
        waited = time.perf_counter() - t0
        info = json.loads((tmp_path / outputs.LOCK).read_text())
    assert waited > 0.5 and info["pid"] == os.getpid()
    assert len(notes) == 1 and f"pid {held.pid}" in notes[0] and "waiting" in notes[0]
    assert not (tmp_path / outputs.LOCK).exists()


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.Popen(["true"])
    dead.wait()
    (tmp_path / outputs.LOCK).write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename,
                                                     "since": "2000-01-01 00:00:00", "command": "killed"}))
    notes = []
    with outputs.output_lock(tmp_path, note=notes.append):
        assert json.loads((tmp_path / outputs.LOCK).read_text())["pid"] == os.getpid()
    assert any("taking over" in n and f"pid {dead.pid}" in n for n in notes)
    assert not (tmp_path / outputs.LOCK).exists()


def test_lock_is_reentrant_in_one_thread_and_exclusive_across_threads(tmp_path):
    errors = []

    def other():
        try:
            with outputs.output_lock(tmp_path):
                pass
        except outputs.OutputLockedError as exc:
            errors.append(str(exc))

    with outputs.output_lock(tmp_path):
        with outputs.output_lock(tmp_path):  # e.g. the CLI around write_episode
            pass
        assert (tmp_path / outputs.LOCK).exists()  # the inner exit does not release
        t = threading.Thread(target=other)
        t.start()
        t.join()
    assert len(errors) == 1 and f"pid {os.getpid()}" in errors[0]
    with outputs.output_lock(tmp_path):  # released: free again
        pass


# ------------------------------------------------------------------------------ 4. resume is not silent

def test_resumed_chunks_are_reported(tmp_path, monkeypatch, capsys):
    interrupted_store(tmp_path, monkeypatch)
    counter = Counting(monkeypatch)
    r = lf.run_landscape(PEND, tmp_path, SPEC, progress=True, **GRID)
    assert counter.n == 2 and r["resumed_chunks"] == 2 and r["chunks"] == 4
    err = capsys.readouterr().err
    assert "resuming 2 of 4 chunks (20 of 35 states)" in err
    # without a progress bar: still said, through the note
    interrupted_store(tmp_path / "b", monkeypatch)
    notes = []
    ds = lf.compute_landscape(PEND, SPEC, store_path=tmp_path / "b" / lf.STORE, note=notes.append, **GRID)
    assert ds.attrs["resumed_chunks"] == 2 and ds.attrs["chunks"] == 4
    assert notes == [f"resuming 2 of 4 chunks (20 of 35 states) from {tmp_path / 'b' / lf.STORE}"]


def test_progress_estimate_counts_only_new_work():
    # The resumed 50 states are the bar's start (tqdm's `initial`): after 10 new states in 10 s
    # the rate is 1 state/s and the 40 left take 40 s, not the 10 s that 60 % done would suggest.
    import io

    from empowerment.progress import Progress

    stream = io.StringIO()
    bar = Progress("x", stream=stream)
    bar.resume(50, 100, "resuming 5 of 10 chunks")
    bar(50, 100)
    bar._bar.start_t -= 10.0  # ten seconds since this run started
    bar(60, 100)
    info = bar._bar.format_dict
    assert info["initial"] == 50 and info["n"] == 60
    line = bar._bar.format_meter(**info)
    assert "00:40" in line and "60/100" in line
    assert stream.getvalue().startswith("x: resuming 5 of 10 chunks\n")
    bar(100, 100)
    assert bar._bar is None  # closed at the end
    silent = Progress("y", enabled=False, stream=stream)
    silent(5, 10)
    assert silent._bar is None


# ------------------------------------------------------------------------------ 5. disk full, read-only

def _replace_failing_for(name, err):
    real = os.replace

    def replace(src, dst):
        if os.path.basename(dst) == name:
            raise OSError(err, os.strerror(err))
        return real(src, dst)
    return replace


def test_disk_full_is_one_clear_error_and_the_rerun_completes(tmp_path, monkeypatch):
    out = tmp_path / "x"
    monkeypatch.setattr(os, "replace", _replace_failing_for("landscape.pdf", errno.ENOSPC))
    with pytest.raises(outputs.OutputWriteError) as info:
        lf.run_landscape(PEND, out, SPEC, progress=False, **GRID)
    assert str(info.value) == f"cannot write {out / 'landscape.pdf'}: No space left on device"
    assert info.value.errno == errno.ENOSPC and isinstance(info.value.__cause__, OSError)
    assert leftovers(out) == [] and not (out / outputs.LOCK).exists()
    assert (out / LANDSCAPE_MANIFEST).exists() and not (out / "landscape.pdf").exists()
    monkeypatch.undo()
    counter = Counting(monkeypatch)
    r = lf.run_landscape(PEND, out, SPEC, progress=False, **GRID)  # no --force needed
    assert counter.n == 0 and r["kept"] == ["landscape.nc", "landscape.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*lf.LANDSCAPE_FILES, lf.STORE])


@pytest.mark.parametrize("err", [errno.EROFS, errno.EACCES, errno.ENOSPC, errno.EDQUOT])
def test_oserror_at_any_step_of_a_write_becomes_output_write_error(tmp_path, monkeypatch, err):
    def at_create(path):
        raise OSError(err, os.strerror(err))

    def in_writer(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise OSError(err, os.strerror(err), tmp)

    for step in ("create", "write", "replace"):
        target = tmp_path / step / "f.json"
        target.parent.mkdir()
        with monkeypatch.context() as m:
            if step == "create":
                m.setattr(outputs.atomic, "_new_temporary", at_create)
            elif step == "replace":
                m.setattr(os, "replace", _replace_failing_for("f.json", err))
            with pytest.raises(outputs.OutputWriteError) as info:
                if step == "write":
                    outputs.atomic_write(target, in_writer)
                else:
                    outputs.write_json(target, {"a": 1})
        assert str(info.value) == f"cannot write {target}: {os.strerror(err)}", step
        assert list(target.parent.iterdir()) == [], step


def test_disk_full_while_writing_a_block_to_the_store(tmp_path, monkeypatch):
    zarr = pytest.importorskip("zarr")
    real = zarr.storage.LocalStore.set

    async def full(self, key, value, *a, **kw):
        if key.startswith("empowerment/c"):  # a chunk file, not the metadata
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return await real(self, key, value, *a, **kw)

    monkeypatch.setattr(zarr.storage.LocalStore, "set", full)
    with pytest.raises(outputs.OutputWriteError, match=f"cannot write .*{lf.STORE}: No space left"):
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    assert leftovers(tmp_path) == [] and not (tmp_path / outputs.LOCK).exists()


def test_cli_reports_an_unwritable_output_in_one_line(tmp_path, monkeypatch, capsys):
    from empowerment import cli

    monkeypatch.setattr(os, "replace", _replace_failing_for("landscape.nc", errno.EROFS))
    argv = ["landscape", "pendulum", "--grid", "5x5", "--dt", "0.1", "--horizon", "0.5", "--no-progress",
            "--out", str(tmp_path)]
    assert cli.main(argv) != 0
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert f"cannot write {tmp_path / 'landscape.nc'}: Read-only file system" in err
    assert leftovers(tmp_path) == []


def test_a_run_interrupted_while_computing_leaves_only_its_store(tmp_path, monkeypatch):
    Counting(monkeypatch, stop=3)
    with pytest.raises(KeyboardInterrupt):
        lf.run_landscape(PEND, tmp_path, SPEC, progress=False, **GRID)
    assert sorted(p.name for p in tmp_path.iterdir()) == [lf.STORE]


def test_episode_rerun_completes_an_interrupted_write(tmp_path, monkeypatch):
    from empowerment import control

    # 0.5 s at lookahead 0.1 s: the episode of tests/test_figures.py's `control --out`, whose
    # program the run's shared compilation cache then holds.
    ctl = control.default_controller(PEND, lookahead=0.1)
    ep, summary = control.run(PEND, ctl, duration=0.5, seed=0)
    settings = {"controller": summary["settings"], "seed": 0}
    real = outputs.save_figure

    def killed(fig, path, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "save_figure", killed)
    with pytest.raises(KeyboardInterrupt):
        episode_files.write_episode(PEND, ep, summary, settings, tmp_path, gif=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["episode.nc", "episode.json", outputs.manifest_name(episode_files.EPISODE_FILES)])
    monkeypatch.setattr(outputs, "save_figure", real)
    with pytest.raises(outputs.OutputExistsError):  # another run's key: refused
        episode_files.write_episode(PEND, ep, summary, settings, tmp_path, gif=False, key="another run")
    files = episode_files.write_episode(PEND, ep, summary, settings, tmp_path, gif=False)  # same: completes
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f.name for f in files)
    with pytest.raises(outputs.OutputExistsError):  # complete: refused as before
        episode_files.write_episode(PEND, ep, summary, settings, tmp_path, gif=False)


def test_an_interrupted_control_run_completes_under_quiet_or_verbose_too():
    # How a run reports (--quiet, --verbose, --json) is not part of what it computes: the key of
    # an interrupted `control --out` is the same, so a rerun with -q completes its files.
    from empowerment import outputs

    base = {"system": "pendulum", "duration": 1.0, "seed": 0, "quiet": False, "verbose": False, "json": False}
    assert outputs.command_key("control", base) == outputs.command_key("control", {**base, "quiet": True})
    assert outputs.command_key("control", base) == outputs.command_key("control", {**base, "verbose": True})
    assert outputs.command_key("control", base) != outputs.command_key("control", {**base, "seed": 1})
