"""Writing results so they are never lost, never half-written and never silently overwritten.

- every file is written to a temporary name in its target folder (prefix `TMP_PREFIX`) and
  moved into place with `os.replace` (atomic on one file system), so a crash leaves the old
  file or none, never half; the temporary is removed on any error (KeyboardInterrupt too), and
  temporaries a killed run left behind are removed by the next run that locks the folder;
- an `OSError` while writing (disk full, read-only file system, no permission) becomes one
  `OutputWriteError` naming the file and the reason;
- `output_lock` keeps two runs from writing into one folder at the same time;
- `check_targets` refuses existing targets unless `force=True`; `begin_outputs` records in
  the folder (`MANIFEST`) which run is writing it, so a rerun of the same run (same `key`)
  completes the outputs an interrupted one left, without `force`;
- `save_partial` / `load_partial` keep the finished chunks of a long computation so an
  interrupted run resumes from them; a resume file that is not exactly what this run would
  have written (other settings, other inputs, corrupted) is ignored with a note.

netCDF is written by xarray's scipy engine (no netCDF4 library needed); install the `plots` extra.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import inspect
import json
import os
import re
import secrets
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from ._checks import EmpowermentError

#: Every temporary file starts with this (then a random part, then the target's name).
TMP_PREFIX = ".empowerment-tmp."
#: The lock file in an output folder while a run writes into it.
LOCK = ".empowerment.lock"
#: The record of an unfinished run's outputs (removed when the run completes).
MANIFEST = ".empowerment-run.json"

_LEGACY_TMP = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp(\.[^.]*)?$")  # before TMP_PREFIX


class OutputExistsError(EmpowermentError):
    """A target file exists and `--force` was not given."""


class OutputWriteError(EmpowermentError):
    """A file could not be written (disk full, read-only file system, no permission, ...).

    The message names the file and the reason; `path` and `errno` hold them. The temporary
    file is removed; files this run already finished stay, with its `MANIFEST`, so a rerun of
    the same command completes them."""

    def __init__(self, path, reason: str, errno: int | None = None):
        super().__init__(f"cannot write {path}: {reason}")
        self.path, self.reason, self.errno = str(path), reason, errno


class OutputLockedError(EmpowermentError):
    """Another run holds the output folder's lock (the message says which: pid, host, since)."""


def note_stderr(message: str) -> None:
    """The default `note`: one line on stderr."""
    print(f"empowerment: {message}", file=sys.stderr, flush=True)


def require(module: str):
    """Import an optional dependency, or fail with a message naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise EmpowermentError(f"{module} is needed for figures, netCDF and zarr output; "
                               "install it with: pip install 'empowerment[plots]'") from None


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def ensure_folder(out_dir) -> Path:
    """Create `out_dir` (a usable, writable folder) and return it as a Path."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EmpowermentError(f"--out {out} cannot be created: {_reason(exc)}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise EmpowermentError(f"--out {out} is not writable")
    return out


# ------------------------------------------------------------------------------ content keys

def file_sha256(path) -> str:
    """The sha256 of a file's content (hex)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise EmpowermentError(f"cannot read input {path}: {_reason(exc)}") from None
    return h.hexdigest()


def tree_sha256(tree) -> str:
    """The sha256 of a pytree of arrays and numbers (its structure, dtypes, shapes and bytes):
    the content of a system's `params`, where `repr` abbreviates large arrays."""
    import jax

    leaves, treedef = jax.tree_util.tree_flatten(tree)
    h = hashlib.sha256(str(treedef).encode())
    for leaf in leaves:
        try:
            a = np.asarray(leaf)
        except Exception:  # not an array (an opaque object): its repr is all there is
            h.update(repr(leaf).encode())
            continue
        if a.dtype == object:
            h.update(repr(leaf).encode())
        else:
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _package_dir() -> Path:
    return Path(__file__).resolve().parent


def _source_files(system) -> list[Path]:
    """The files (outside this library) that define the functions of `system`'s fields: a
    user's model's own source, whose edits a version number does not show."""
    files = set()
    if not dataclasses.is_dataclass(system):
        return []
    for f in dataclasses.fields(system):
        fn = getattr(system, f.name, None)
        if not callable(fn) or isinstance(fn, type):
            continue
        while hasattr(fn, "func"):  # functools.partial
            fn = fn.func
        try:
            fn = inspect.unwrap(fn)
            src = inspect.getsourcefile(fn) or inspect.getsourcefile(type(fn))
        except (TypeError, ValueError):
            continue
        if not src:
            continue
        path = Path(src).resolve()
        if path.is_file() and _package_dir() not in path.parents:
            files.add(path)
    return sorted(files)


def _mujoco_model_sha256(system) -> str | None:
    """The sha256 of a MuJoCo black box's compiled model (every included file's content is in
    it), or None when `system` is not one (or MuJoCo is not installed)."""
    model = getattr(getattr(getattr(system, "step", None), "__self__", None), "m", None)
    if model is None or type(model).__name__ != "MjModel":
        return None
    try:
        import mujoco

        buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
        mujoco.mj_saveModel(model, None, buf)
    except Exception:  # pragma: no cover - an MjModel without mujoco, or another API
        return None
    return hashlib.sha256(buf.tobytes()).hexdigest()


def _described_model_file(system) -> Path | None:
    """The model file named in a MuJoCo black box's description ("MuJoCo model PATH: ...")."""
    m = re.match(r"MuJoCo model (.+?): nq=", getattr(system, "description", "") or "")
    if m and Path(m.group(1)).is_file():
        return Path(m.group(1))
    return None


def content_fingerprint(system=None, inputs: Sequence = ()) -> dict:
    """What a result depends on beyond its settings, by content: the library version, the
    sha256 of each file in `inputs` (a model's source or MJCF files, as the caller knows them),
    of the source files defining `system`'s functions (when outside this library), of a MuJoCo
    black box's compiled model and model file. File names do not enter, only contents."""
    import empowerment

    fp = {"version": empowerment.__version__,
          "inputs": [file_sha256(p) for p in inputs]}
    if system is not None:
        fp["sources"] = sorted({file_sha256(p) for p in _source_files(system)})
        mj = _mujoco_model_sha256(system)
        if mj is not None:
            fp["mujoco_model"] = mj
        described = _described_model_file(system)
        if described is not None:
            fp["model_file"] = file_sha256(described)
    return fp


def run_key(obj, *, system=None, inputs: Sequence = ()) -> str:
    """A short key (sha256 hex) for a run: `obj` (its settings, JSON-able) and
    `content_fingerprint(system, inputs)`. Equal keys: the same run."""
    text = json.dumps({"run": obj, "content": content_fingerprint(system, inputs)}, sort_keys=True,
                      default=_jsonable)
    return hashlib.sha256(text.encode()).hexdigest()


def command_key(command: str, options: dict, *, inputs: Sequence = (),
                ignore: Iterable[str] = ("out", "force", "wait", "json", "no_progress", "config", "quiet",
                                         "verbose")) -> str:
    """`run_key` of a command line: the command's name and its parsed `options` (e.g.
    `vars(args)`), less those in `ignore` (where to write, how to report) and any callables
    (argparse's handlers), with the contents of the files in `inputs`."""
    skip = set(ignore)
    opts = {k: v for k, v in options.items() if k not in skip and not callable(v)}
    return run_key({"command": command, "options": opts}, inputs=inputs)


# ------------------------------------------------------------------------------ atomic files

def _new_temporary(path: Path) -> str:
    """A new, empty file beside `path` with the usual mode (0o666 less the process umask, as
    the OS applies it: no need to read or change the umask). Its name starts with `TMP_PREFIX`
    and ends with `path`'s name (so writers that look at the suffix see the right one)."""
    for _ in range(100):
        tmp = path.parent / f"{TMP_PREFIX}{secrets.token_hex(6)}.{path.name}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return str(tmp)
        except FileExistsError:
            continue
    raise EmpowermentError(f"could not create a temporary file beside {path}")  # pragma: no cover


def atomic_write(path, write: Callable[[str], None]) -> Path:
    """Call `write(tmp_path)` and move the temporary file onto `path`.

    On any exception (KeyboardInterrupt included) the temporary is removed; an `OSError`
    (disk full, read-only, no permission) is raised as `OutputWriteError` naming `path`."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _new_temporary(path)
        write(tmp)
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        _remove_quietly(tmp)
        raise OutputWriteError(path, _reason(exc), exc.errno) from exc
    except BaseException:
        _remove_quietly(tmp)
        raise
    return path


def _remove_quietly(tmp) -> None:
    if tmp is None:
        return
    with contextlib.suppress(OSError):
        os.remove(tmp)


def is_temporary(name: str) -> bool:
    """Whether a file name is one of this library's temporaries (or an older version's)."""
    return name.startswith(TMP_PREFIX) or bool(_LEGACY_TMP.match(name))


def remove_stale_temporaries(folder, older_than: float) -> list[Path]:
    """Remove this library's temporary files in `folder` last modified before `older_than`
    (a `time.time()`): what a killed run left. Call it holding the folder's `output_lock`."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        try:
            if is_temporary(e.name) and e.is_file(follow_symlinks=False) and e.stat().st_mtime < older_than:
                os.remove(e.path)
                removed.append(Path(e.path))
        except OSError:
            continue
    return removed


def write_text(path, text: str) -> Path:
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return atomic_write(path, w)


def write_json(path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, default=_jsonable) + "\n")


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


def write_npz(path, **arrays) -> Path:
    def w(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return atomic_write(path, w)


#: Where the method comes from, for the `references` attribute of every netCDF file.
REFERENCE = ("Tiomkin, Nemenman, Polani & Tishby, Intrinsic Motivation in Dynamical Control Systems "
             "(linear-response generalized empowerment)")


def cf_global_attributes(title: str) -> dict:
    """The global attributes the CF conventions ask of a netCDF file: `Conventions`, `title`,
    `source` (this library and its version), `history` (when and by which command) and
    `references`.

    **Arguments:**

    - `title`: what the file holds, one line.

    **Returns:** a dict of string attributes."""
    import datetime
    import sys

    import empowerment as emp

    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    command = " ".join(["empowerment" if sys.argv[0].endswith(("empowerment", "cli.py")) else Path(sys.argv[0]).name,
                        *sys.argv[1:]])
    return {"Conventions": "CF-1.10", "title": title, "source": f"empowerment {emp.__version__}",
            "history": f"{now}: {command}", "references": REFERENCE}


def flat_attributes(settings: dict, prefix: str = "") -> dict:
    """Nested settings as netCDF attributes, one per setting: keys joined by "_" (a nested
    `{"measure": {"power": 40}}` is `measure_power = 40.0`), numbers and strings as they are,
    booleans as 0/1, None as "none", lists of numbers as 1-D arrays, a matrix flattened with its
    shape in `<key>_shape`.

    **Arguments:**

    - `settings`: the (nested) dict.
    - `prefix`: put before every key (default none).

    **Returns:** a flat dict of netCDF-writable attributes."""
    out = {}
    for key, value in settings.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_attributes(value, f"{name}_"))
        elif value is None:
            out[name] = "none"
        elif isinstance(value, (bool, np.bool_)):
            out[name] = int(value)
        elif isinstance(value, (int, float, np.integer, np.floating, str)):
            out[name] = value
        else:
            arr = np.asarray(value)
            if arr.dtype.kind in "biuf" and arr.size:
                out[name] = arr.astype(float).ravel() if arr.ndim else float(arr)
                if arr.ndim > 1:
                    out[f"{name}_shape"] = np.asarray(arr.shape, dtype=np.int32)
            else:
                out[name] = json.dumps(value, default=str)
    return out


def write_netcdf(path, dataset) -> Path:
    """Write an xarray Dataset as netCDF (scipy engine, netCDF3 64-bit)."""
    require("scipy")
    return atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="scipy"))


def save_figure(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically; the format is taken from the target's suffix."""
    fmt = Path(path).suffix.lstrip(".")
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, **kw))


# ------------------------------------------------------------------------------ resume files

def save_partial(path, key: str, values: np.ndarray, done: np.ndarray) -> Path:
    """Keep a computation's finished chunks: `values` with a boolean `done` mask, tagged by
    `key` (a string naming every setting and input) so a resume never mixes different runs."""
    return write_npz(path, key=np.array(key), values=values, done=done)


def load_partial(path, key: str, shape, note: Callable[[str], None] | None = None,
                 dtype=np.float64) -> tuple[np.ndarray, np.ndarray] | None:
    """The `(values, done)` of a partial file written with the same `key`, else None.

    Checked before use: `values` of `shape` and `dtype`, `done` a boolean mask of `shape`,
    every done value finite. A file that fails (other settings, truncated, wrong arrays, NaN
    where done, not an npz at all) is ignored with one line through `note` (default: stderr)."""
    path = Path(path)
    if not path.exists():
        return None
    say = note or note_stderr
    shape = tuple(shape)
    try:
        z = np.load(path, allow_pickle=False)
        if not hasattr(z, "files"):  # a bare .npy array
            raise ValueError("not an npz archive")
        with z:
            if not {"key", "values", "done"} <= set(z.files):
                raise ValueError("not a resume file (arrays key, values, done missing)")
            stored = z["key"]
            if stored.shape != () or stored.dtype.kind != "U" or str(stored) != key:
                say(f"not resuming from {path}: it holds another run's chunks (other settings, inputs "
                    "or library version); starting afresh")
                return None
            values, done = z["values"], z["done"]
            if values.shape != shape or values.dtype != np.dtype(dtype):
                raise ValueError(f"values are {values.dtype}{values.shape}, expected {np.dtype(dtype)}{shape}")
            if done.shape != shape or done.dtype != np.bool_:
                raise ValueError(f"done is {done.dtype}{done.shape}, expected bool{shape}")
            if not np.isfinite(values[done]).all():
                raise ValueError("non-finite values in finished chunks")
            return values.copy(), done.copy()
    except Exception as exc:  # truncated, not a zip, pickled objects, wrong arrays: start afresh
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "pickled" in detail:  # np.load's word for "no npz magic number": not an npz at all
            detail = "not an npz archive"
        say(f"ignoring the resume file {path} ({detail}); starting afresh")
        return None


# ------------------------------------------------------------------------------ one run per folder

_HELD: dict = {}
_HELD_GUARD = threading.Lock()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _holder(text: str) -> dict:
    try:
        info = json.loads(text)
        return info if isinstance(info, dict) else {}
    except ValueError:
        return {}


def _describe(info: dict) -> str:
    if not info:
        return "another run (no details in the lock file yet)"
    cmd = info.get("command") or ""
    if len(cmd) > 120:
        cmd = cmd[:117] + "..."
    return (f"pid {info.get('pid', '?')} on {info.get('host', '?')} since {info.get('since', '?')}"
            + (f" ({cmd})" if cmd else ""))


def _read_fd(fd) -> str:
    with contextlib.suppress(OSError):
        os.lseek(fd, 0, os.SEEK_SET)
        chunks = []
        while True:
            b = os.read(fd, 65536)
            if not b:
                break
            chunks.append(b)
        return b"".join(chunks).decode("utf-8", "replace")
    return ""


def _lock_error(out: Path, info: dict) -> OutputLockedError:
    return OutputLockedError(f"{out} is in use by {_describe(info)}; wait for it to finish "
                             "(--wait, or wait=True) or write elsewhere")


def _wait_for(out: Path, holder: dict, wait: bool, waiting: bool, say, poll_s: float) -> bool:
    """One round of waiting for another run's lock: refuse at once unless `wait`, say once
    whom we wait for, then sleep. Returns that the wait has been announced."""
    if not wait:
        raise _lock_error(out, holder) from None
    if not waiting:
        say(f"waiting for {out}: in use by {_describe(holder)}")
    time.sleep(poll_s)
    return True


def _acquire_flock(fcntl, out: Path, info: dict, wait: bool, say, poll_s: float) -> int:
    path = out / LOCK
    waiting = False
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputWriteError(path, _reason(exc), exc.errno) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(_read_fd(fd))
            os.close(fd)
            waiting = _wait_for(out, holder, wait, waiting, say, poll_s)
            continue
        except OSError:  # no flock on this file system
            os.close(fd)
            raise
        try:  # the file we locked may have been removed by its last holder meanwhile
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        stale = _holder(_read_fd(fd))
        if stale and stale.get("pid") != os.getpid():
            say(f"taking over the lock of {out} from a run that ended without releasing it "
                f"({_describe(stale)})")
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, json.dumps(info).encode())
        except OSError as exc:
            os.close(fd)
            raise OutputWriteError(path, _reason(exc), exc.errno) from None
        return fd


def _acquire_exclusive(out: Path, info: dict, wait: bool, say, poll_s: float) -> None:
    """Without flock: an O_CREAT|O_EXCL lock file; one from a dead pid on this host is stale."""
    path = out / LOCK
    waiting = False
    while True:
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            try:
                holder = _holder(path.read_text(encoding="utf-8", errors="replace"))
            except FileNotFoundError:
                continue
            if holder.get("host") == info["host"] and isinstance(holder.get("pid"), int) \
                    and not _alive(holder["pid"]):
                say(f"taking over the lock of {out} from a run that ended without releasing it "
                    f"({_describe(holder)})")
                aside = out / f"{LOCK}.{secrets.token_hex(6)}"
                with contextlib.suppress(FileNotFoundError):
                    os.replace(path, aside)
                    os.remove(aside)
                continue
            waiting = _wait_for(out, holder, wait, waiting, say, poll_s)
            continue
        except OSError as exc:
            raise OutputWriteError(path, _reason(exc), exc.errno) from None
        try:
            os.write(fd, json.dumps(info).encode())
        finally:
            os.close(fd)
        return


@contextlib.contextmanager
def output_lock(out_dir, *, wait: bool = False, command: str | None = None,
                note: Callable[[str], None] | None = None, poll_s: float = 0.2):
    """Hold the lock of the output folder `out_dir` (created if need be) for the block.

    The lock is `out_dir/.empowerment.lock` (with `fcntl.flock` where available, released by
    the OS when the process dies), holding the pid, host, start time and `command` (default:
    this process's command line). A second run fails at once with `OutputLockedError` saying
    who holds it, or with `wait=True` waits for it (one line through `note`, default stderr).
    A lock left by a dead process is taken over. Re-entrant in one thread: an inner
    `output_lock` of the same folder (e.g. `write_episode` inside a CLI command that already
    holds it) just goes on. On entering, temporaries that killed runs left in the folder are
    removed. Yields the folder as a Path."""
    out = ensure_folder(out_dir)
    say = note or note_stderr
    ident = (str(out.resolve()), threading.get_ident())
    with _HELD_GUARD:
        nested = ident in _HELD
        if nested:
            _HELD[ident] += 1
    if nested:
        try:
            yield out
        finally:
            with _HELD_GUARD:
                _HELD[ident] -= 1
        return
    started = time.time()
    if command is None:
        command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else ""
    info = {"pid": os.getpid(), "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)), "command": command}
    fd = None
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    if fcntl is not None:
        try:
            fd = _acquire_flock(fcntl, out, info, wait, say, poll_s)
        except OSError:  # pragma: no cover - a file system without flock
            fd = None
            _acquire_exclusive(out, info, wait, say, poll_s)
    else:  # pragma: no cover
        _acquire_exclusive(out, info, wait, say, poll_s)
    with _HELD_GUARD:
        _HELD[ident] = 1
    try:
        removed = remove_stale_temporaries(out, older_than=started)
        if removed:
            say(f"removed {len(removed)} temporary file(s) an interrupted run left in {out}")
        yield out
    finally:
        with _HELD_GUARD:
            _HELD.pop(ident, None)
        with contextlib.suppress(OSError):  # remove before release: a waiter then retries
            os.remove(out / LOCK)
        if fd is not None:
            os.close(fd)


# ------------------------------------------------------------------------------ targets and manifest

def _read_manifest(out: Path) -> dict | None:
    try:
        m = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or not isinstance(m.get("key"), str):
        return None
    if not isinstance(m.get("files"), dict):
        m["files"] = {}
    if not isinstance(m.get("names"), list):
        m["names"] = []
    return m


def check_targets(out_dir, names: Iterable[str], force: bool = False, *, key: str | None = None) -> Path:
    """Create `out_dir` and make sure none of `names` exists in it (unless `force`).

    With `key` (see `run_key`): files that an unfinished run with the same key left (its
    `MANIFEST` is still in the folder) are this run's own and may be completed; files from
    other settings are still refused."""
    out = ensure_folder(out_dir)
    names = list(names)
    existing = [n for n in names if (out / n).exists()]
    manifest = _read_manifest(out) if existing else None
    if key is not None and manifest is not None and manifest["key"] == key:
        own = set(manifest["names"])
        existing = [n for n in existing if n not in own]
    if existing and not force:
        other = (" (left by an unfinished run with other settings or inputs)"
                 if key is not None and manifest is not None and manifest["key"] != key else "")
        raise OutputExistsError(f"{', '.join(str(out / n) for n in existing)} already exist(s){other}; "
                                "give --force to overwrite")
    return out


class OutputSet:
    """One run's outputs in one folder, recorded in `MANIFEST` while they are written.

    `start()` before the first file is written (writes the manifest: from then on a rerun with
    the same key may complete the set); `recorded(name)`: this run (or an interrupted run with
    the same key) finished that file and it is unchanged (sha256); `record(path)` after
    writing a file; `finish()` when all are written (removes the manifest)."""

    def __init__(self, out: Path, names: Sequence[str], key: str, files: dict | None = None):
        self.out, self.names, self.key = out, list(names), key
        self.files = dict(files or {})
        self.started = False

    def start(self) -> None:
        write_json(self.out / MANIFEST, {"key": self.key, "names": self.names, "files": self.files,
                                         "pid": os.getpid(), "updated": time.strftime("%Y-%m-%d %H:%M:%S")})
        self.started = True

    def recorded(self, name: str) -> bool:
        sha = self.files.get(name)
        path = self.out / name
        if sha is None or not path.is_file():
            return False
        try:
            return file_sha256(path) == sha
        except EmpowermentError:
            return False

    def record(self, *paths) -> None:
        for p in paths:
            p = Path(p)
            self.files[p.name] = file_sha256(p)
        self.start()

    def finish(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.out / MANIFEST)


def begin_outputs(out_dir, names: Sequence[str], *, key: str, force: bool = False, start: bool = True) -> OutputSet:
    """`check_targets(out_dir, names, force, key=key)`, then (with `start`, else at the
    returned set's `start()`) record in `out_dir/MANIFEST` that a run with `key` is writing
    `names`. Call it holding `output_lock(out_dir)`."""
    out = check_targets(out_dir, names, force, key=key)
    previous = _read_manifest(out)
    files = previous["files"] if previous is not None and previous["key"] == key and not force else {}
    files = {k: v for k, v in files.items() if k in names}
    outs = OutputSet(out, names, key, files)
    if start:
        outs.start()
    return outs
