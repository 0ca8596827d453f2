"""A landscape store proves its blocks, and commands never touch another command's files
(issue 23, part A).

Each fault is planted between an interruption and the rerun of the same `empowerment
landscape ... --out DIR` (called in-process), and each test asserts the exit code, the one
note or line that says what happened, and that the final `landscape.nc` holds a clean run's
values and coordinates bit for bit:

1. blocks that do not prove they belong to this run and this place (another run's block 0,
   blocks 0 and 1 swapped, a block without its digest) are recomputed;
2. array metadata this run would not write (fill value 0, `scale_factor` 2, float32) makes the
   store start afresh;
3. `control --out SAMEDIR` neither reads nor removes an unfinished landscape's record;
4. `--out` through a dangling symlink or a symlink loop, and a lock file that is a directory,
   are one line, exit 2, naming what the path is;
5. an `--out` path with a byte that is not UTF-8 completes.
"""

import errno
import json
import os
import shutil
import sys

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")
pytest.importorskip("matplotlib")

import jax

from empowerment import outputs
from empowerment.cli.main import main
from empowerment.experiments import landscape_files as lf
from empowerment.experiments import landscape_store

# Start JAX's backend now: the CLI's first in-process call would otherwise give it one device
# per core (`devices.use_cpu_cores` acts only before JAX starts), for every later test of this
# process; this file's tests hold with any number of devices.
jax.devices()

#: 35 states in blocks of 2 rows (10 states): 4 blocks, the last of one row.
LANDSCAPE = ["landscape", "pendulum", "--grid", "7x5", "--chunk", "10", "--dt", "0.1", "--horizon", "0.5",
             "--no-progress"]
VAR = "empowerment"


class Interrupted(Exception):
    """Stands for a kill while the grid is computed (an in-process CLI must not see a real one)."""


def landscape(out, *extra) -> int:
    return main([*LANDSCAPE, *extra, "--out", str(out)])


def values(out) -> dict:
    """The variable's and coordinates' dtype and bytes in `out/landscape.nc`: equal means bit for bit."""
    ds = xr.load_dataset(out / "landscape.nc", engine="scipy")
    return {k: (v.dtype.str, v.shape, np.ascontiguousarray(v.values).tobytes()) for k, v in ds.variables.items()}


def notes(capsys) -> list[str]:
    """The lines on stderr, each without its "empowerment: " (or "empowerment COMMAND: ") prefix."""
    return [line.split(": ", 1)[1] for line in capsys.readouterr().err.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    assert landscape(out) == 0
    return values(out)


def interrupted(out, monkeypatch, at_block=2):
    """Run the landscape into `out` and stop it as it is about to write block `at_block`
    (however many blocks one call computes): the store keeps the blocks before it, and no
    other file is written."""
    real = landscape_store.LandscapeStore.write_block

    def stopping(self, i, block):
        if i == at_block:
            raise Interrupted
        return real(self, i, block)

    with monkeypatch.context() as m:
        m.setattr(landscape_store.LandscapeStore, "write_block", stopping)
        assert landscape(out) == 1
    assert sorted(p.name for p in out.iterdir()) == [lf.STORE]
    return out / lf.STORE


def chunk(store, i):
    return store / VAR / "c" / str(i) / "0"


def digest(store, i):
    return store / VAR / landscape_store.DIGESTS / f"{i}.sha256"


def recompute_notes(lines):
    return [line for line in lines if "recomputing" in line]


# ------------------------------------------------------------------------------ 1. blocks prove themselves

def test_another_runs_block_is_recomputed(tmp_path, monkeypatch, capsys, clean):
    other = tmp_path / "power2"
    assert landscape(other, "--power", "2") == 0
    store = interrupted(tmp_path / "out", monkeypatch)
    for path in (chunk, digest):  # its data and its digest: a block that is sound, of another run
        shutil.copyfile(path(other / lf.STORE, 0), path(store, 0))
    capsys.readouterr()
    assert landscape(tmp_path / "out") == 0
    found = recompute_notes(notes(capsys))
    assert found == [(f"recomputing 1 of 4 blocks of {store}: 1 whose digest does not match "
                     "(another run's or another block's values)")], found
    assert values(tmp_path / "out") == clean


def test_swapped_blocks_are_recomputed(tmp_path, monkeypatch, capsys, clean):
    store = interrupted(tmp_path, monkeypatch)
    for path in (chunk, digest):  # each block with its own digest, in the other's place
        a, b = path(store, 0), path(store, 1)
        data = a.read_bytes()
        a.write_bytes(b.read_bytes())
        b.write_bytes(data)
    capsys.readouterr()
    assert landscape(tmp_path) == 0
    lines = notes(capsys)
    assert len(recompute_notes(lines)) == 1 and "recomputing 2 of 4 blocks" in recompute_notes(lines)[0]
    assert "2 whose digest does not match" in recompute_notes(lines)[0]
    assert not any("resuming" in line for line in lines)  # nothing else was done: nothing resumed
    assert values(tmp_path) == clean


def test_a_block_without_its_digest_is_recomputed(tmp_path, monkeypatch, capsys, clean):
    store = interrupted(tmp_path, monkeypatch)
    digest(store, 1).unlink()  # as a kill between the block's data and its digest leaves it
    capsys.readouterr()
    assert landscape(tmp_path) == 0
    lines = notes(capsys)
    assert recompute_notes(lines) == [
        f"recomputing 1 of 4 blocks of {store}: 1 without a digest"]
    assert any("resuming 1 of 4 chunks" in line for line in lines)  # block 0 is still proven
    assert values(tmp_path) == clean


def test_digest_binds_run_place_and_values():
    block = np.arange(10.0)
    d = landscape_store.block_digest("run", 0, block)
    assert len(d) == 64 and d == landscape_store.block_digest("run", 0, block.copy())
    assert d != landscape_store.block_digest("run2", 0, block)
    assert d != landscape_store.block_digest("run", 1, block)
    assert d != landscape_store.block_digest("run", 0, block.reshape(2, 5))
    assert d != landscape_store.block_digest("run", 0, np.r_[block[:-1], np.nextafter(9.0, 10.0)])


# ------------------------------------------------------------------------------ 2. metadata

def _edit(path, change):
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))


METADATA = {
    "fill value 0": (lambda m: m.update(fill_value=0.0), "empowerment's fill_value is 0.0, this run writes \"NaN\""),
    "scale_factor 2": (lambda m: m["attributes"].update(scale_factor=2),
                       "empowerment's attribute scale_factor is 2, this run writes null"),
    "float32": (lambda m: m.update(data_type="float32"), ("empowerment's data_type is \"float32\", this run writes "
                                                          "\"float64\"")),
}


@pytest.mark.parametrize("kind", list(METADATA))
def test_metadata_this_run_would_not_write_starts_afresh(tmp_path, monkeypatch, capsys, clean, kind):
    change, words = METADATA[kind]
    store = interrupted(tmp_path, monkeypatch)
    _edit(store / VAR / "zarr.json", change)
    capsys.readouterr()
    assert landscape(tmp_path) == 0
    lines = notes(capsys)
    assert lines == [(f"{store} has metadata this run would not write ({words}); "
                     "starting afresh")], lines
    assert values(tmp_path) == clean


def test_coordinates_other_than_this_runs_start_afresh(tmp_path, monkeypatch, capsys, clean):
    store = interrupted(tmp_path, monkeypatch)
    zarr = pytest.importorskip("zarr")
    theta = zarr.open_array(store, path="theta", mode="r+")
    theta[0] = theta[0] + 1e-12
    capsys.readouterr()
    assert landscape(tmp_path) == 0
    lines = notes(capsys)
    assert len(lines) == 1 and "theta's values_sha256 is" in lines[0] and "starting afresh" in lines[0]
    assert values(tmp_path) == clean


# ------------------------------------------------------------------------------ 3. one command's files

def _failing_replace(name):
    real = os.replace

    def replace(src, dst):
        if os.path.basename(dst) == name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst)
    return replace


def _unfinished_landscape(out, monkeypatch) -> tuple:
    """A landscape in `out` that failed writing its figure: its record (manifest) stays."""
    with monkeypatch.context() as m:
        m.setattr(os, "replace", _failing_replace("landscape.png"))
        assert landscape(out) == 1
    record = out / outputs.manifest_name(lf.LANDSCAPE_FILES)
    return record, record.read_bytes()


def _completes_without_force(out, record, capsys, clean):
    capsys.readouterr()
    assert landscape(out) == 0  # no --force: the landscape completes its own files from what it left
    lines = notes(capsys)
    assert lines[0] == (f"{out / 'landscape.nc'} was finished by an interrupted run of this command; completing "
                        "the other files"), lines
    assert not record.exists() and all((out / n).is_file() for n in lf.LANDSCAPE_FILES)
    assert not any(p.name.startswith(outputs.MANIFEST) for p in out.iterdir())
    assert values(out) == clean


def test_an_episode_in_the_same_folder_leaves_an_unfinished_landscape_alone(tmp_path, monkeypatch, capsys, clean):
    # What `control --out` does (its key, its targets checked, its files written), on a
    # two-step episode made by hand: fast; the command itself is the slow test below.
    from empowerment import systems
    from empowerment.controller import Episode
    from empowerment.experiments import episode_files

    record, kept = _unfinished_landscape(tmp_path, monkeypatch)
    episode = Episode(times=np.array([0.0, 0.1, 0.2]), states=np.array([[0.0, 0.0], [0.01, 0.1], [0.03, 0.2]]),
                      actions=np.array([[1.0], [1.0]]), scores=np.array([0.4, 0.4]))
    key = outputs.command_key("control", {"system": "pendulum", "duration": 0.2})
    with outputs.output_lock(tmp_path):
        outputs.check_targets(tmp_path, episode_files.EPISODE_FILES, key=key)
        episode_files.write_episode(systems.pendulum(), episode, {}, {}, tmp_path, key=key, gif=False)
    assert record.read_bytes() == kept  # neither read as its own, nor removed, nor rewritten
    _completes_without_force(tmp_path, record, capsys, clean)


@pytest.mark.slow
def test_control_in_the_same_folder_leaves_an_unfinished_landscape_alone(tmp_path, monkeypatch, capsys, clean):
    record, kept = _unfinished_landscape(tmp_path, monkeypatch)
    assert main(["control", "pendulum", "--duration", "0.2", "--dt", "0.1", "--horizon", "0.2", "--lookahead",
                 "0.1", "--quiet", "--out", str(tmp_path)]) == 0
    assert record.read_bytes() == kept and (tmp_path / "episode.gif").is_file()
    _completes_without_force(tmp_path, record, capsys, clean)


def test_each_output_set_has_its_own_manifest():
    from empowerment.experiments import episode_files, reproduce

    names = {outputs.manifest_name(s) for s in (lf.LANDSCAPE_FILES, episode_files.EPISODE_FILES, reproduce.targets())}
    assert len(names) == 3 and all(n.startswith(outputs.MANIFEST) and n.endswith(".json") for n in names)
    assert outputs.manifest_name(lf.LANDSCAPE_FILES).startswith(f"{outputs.MANIFEST}.landscape-")
    assert outputs.manifest_name(reversed(lf.LANDSCAPE_FILES)) == outputs.manifest_name(lf.LANDSCAPE_FILES)


# ------------------------------------------------------------------------------ 4. paths that cannot be used

def _one_line(capsys):
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_out_through_a_dangling_symlink_or_a_loop_is_named(tmp_path, capsys):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "loop").symlink_to("loop")
    cases = {tmp_path / "dangling": f"--out {tmp_path / 'dangling'} is a dangling symlink to {tmp_path / 'nowhere'}",
             tmp_path / "loop": f"--out {tmp_path / 'loop'} is a symlink loop",
             tmp_path / "dangling" / "sub": f"--out {tmp_path / 'dangling' / 'sub'}: {tmp_path / 'dangling'} is a "
                                            f"dangling symlink to {tmp_path / 'nowhere'}"}
    for out, words in cases.items():
        assert landscape(out) == 2, out
        assert _one_line(capsys) == f"empowerment landscape: error: {words}; remove the link or give another folder"
    assert not (tmp_path / "nowhere").exists()  # nothing was created through the link


def test_a_lock_file_that_is_a_directory_is_named(tmp_path, capsys):
    (tmp_path / outputs.LOCK).mkdir()
    assert landscape(tmp_path) == 2
    assert _one_line(capsys) == (f"empowerment landscape: error: the lock file {tmp_path / outputs.LOCK} is a "
                                 "directory: remove it")


# ------------------------------------------------------------------------------ 5. a path that is not UTF-8

def test_an_out_path_that_is_not_utf8_completes(tmp_path, monkeypatch, clean):
    out = tmp_path / os.fsdecode(b"x\xff")
    argv = [*LANDSCAPE, "--out", str(out)]
    monkeypatch.setattr(sys, "argv", ["empowerment", *argv])  # what the history attribute records
    assert main(argv) == 0
    history = xr.load_dataset(out / "landscape.nc", engine="scipy").attrs["history"]
    assert history.endswith(f"--out {tmp_path}/x\\xff")
    assert values(out) == clean
