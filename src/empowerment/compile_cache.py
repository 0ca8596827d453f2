r"""A persistent compilation cache: JAX's own, in the user's cache folder (`enable`).

XLA's compilation is most of what a short command waits for (seconds to a minute per program).
JAX can store every compiled program in a folder and load it in a later process instead of
compiling it again (its persistent compilation cache). The `empowerment` command turns it on
before it compiles anything; `--no-cache` or `EMPOWERMENT_NO_CACHE=1` turn it off. A library
user turns it on with one call before the first compile: `emp.enable_compile_cache()`.

**Where.** `default_path()`: `$EMPOWERMENT_CACHE_DIR`, else `$XDG_CACHE_HOME/empowerment/jax`,
else `~/.cache/empowerment/jax`. The entries go into a folder of their own inside it, named
after this package's version, JAX's version and the machine's instruction set
(`cache_folder`, e.g. `empowerment-0.1.0-jax-0.10.2-x86_64-3f2a9c1e`), created readable and
writable by its owner only: JAX runs what it loads from there, so a folder that another user
can write to is refused.

**Keys.** JAX names each entry by a SHA-256 over: the program (its StableHLO with debug
locations stripped: every operation, shape, dtype and constant, so any change of the
computation, of a static argument or of a library's code that changes the program is a new
key), jaxlib's version, the backend (platform and its version), the XLA flags (`XLA_FLAGS` and
`--xla...` arguments), the compile options (the number of devices and their assignment,
partitions, debug options), the devices' kind and topology, and the compression. A program
equal in all of these is the same executable, whoever built it. What JAX's key leaves out is
in the folder's name: this package's version (an upgrade never reads entries of another, and
the old folder can be deleted whole), JAX's own version, and the host's CPU features (XLA
compiles for the host's instruction set; a cache folder shared by machines of different CPUs
keeps one folder per instruction set). The fast `sincos` programs are cached too: they name no
Python object in their HLO (`_fastmath`).

**Failures are notes.** A folder that cannot be created or written (a file where the folder
should be, no permission, a read-only disk) is one note on stderr and the run goes on
uncached. An entry that cannot be read (corrupt, truncated, written by an incompatible
build) is compiled again, with one note per process; JAX's own warnings about it are kept
off the screen. Nothing about the cache ever fails a computation.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import stat
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import jax

from ._version import __version__

#: The variable that names the cache's root folder instead of the user's cache folder.
ENV_DIR = "EMPOWERMENT_CACHE_DIR"
#: The variable that turns the cache off (any value but "", "0", "false", "no", "off").
ENV_OFF = "EMPOWERMENT_NO_CACHE"
#: Programs that compile faster than this are not stored (JAX's
#: `jax_persistent_cache_min_compile_time_secs`). 0: every one is, since a command's many small
#: programs (20-100 ms each to compile, a millisecond or two to load) add up to seconds.
MIN_COMPILE_TIME_SECS = 0.0

#: The start of JAX's warnings about an entry it could not read or write.
_JAX_WARNING = re.compile(r"Error (reading|writing) persistent compilation cache entry")
_OFF_WORDS = {"", "0", "false", "no", "off"}
#: An entry younger than this [s] may still be being written by another process.
_WRITING_S = 10.0


def disabled() -> bool:
    """Whether the environment turns the cache off (`EMPOWERMENT_NO_CACHE` set to a true value).

    **Returns:** True if `EMPOWERMENT_NO_CACHE` is set to anything but "", "0", "false", "no"
    or "off" (any case).
    """
    return os.environ.get(ENV_OFF, "").strip().lower() not in _OFF_WORDS


def default_path() -> Path:
    """The cache's root folder: `$EMPOWERMENT_CACHE_DIR`, else `$XDG_CACHE_HOME/empowerment/jax`,
    else `~/.cache/empowerment/jax` (nothing is created).

    **Returns:** the folder, as a `Path`; the entries go into `cache_folder(root)` inside it.
    May raise `RuntimeError` when none of the variables is set and there is no home directory.
    """
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "empowerment" / "jax"


def _cpu_features() -> str:
    """The host's instruction set, as the kernel lists it (`flags`/`Features` of /proc/cpuinfo),
    else the processor's name."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() in ("flags", "Features"):
                    return " ".join(sorted(value.split()))
    except OSError:
        pass
    return platform.processor()


def cache_folder(root: str | os.PathLike) -> Path:
    """The folder inside `root` that holds the entries of this package's version, JAX's version
    and this machine's instruction set (see the module docstring; nothing is created).

    **Arguments:**

    - `root`: the cache's root folder (e.g. `default_path()`).

    **Returns:** `root / "empowerment-VERSION-jax-VERSION-MACHINE-CPU"`, CPU a short hash of the
    host's CPU features.
    """
    machine = platform.machine() or "unknown"
    cpu = hashlib.sha256(f"{machine} {_cpu_features()}".encode()).hexdigest()[:8]
    return Path(root) / f"empowerment-{__version__}-jax-{jax.__version__}-{machine}-{cpu}"


def _stderr_note(text: str) -> None:
    try:
        print(f"empowerment: {text}", file=sys.stderr, flush=True)
    except (OSError, AttributeError, ValueError):  # stderr closed: nothing to tell
        pass


def _refusal(folder: Path) -> str | None:
    """Why `folder` cannot hold the cache (created here if missing), or None: it must be a
    folder this process can write to, owned by this user and writable by no one else."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
        info = folder.stat()
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    if hasattr(os, "getuid") and (info.st_uid != os.getuid() or info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)):
        return "another user owns it or may write to it (a cache folder's programs are run as they are)"
    return None


#: Where JAX's warnings about entries go while the cache is on (`_on_warning`).
_WARNINGS: dict = {"note": _stderr_note, "folder": None, "told": False, "previous": None}


def _remove_entries(folder: Path, module: str) -> bool:
    """Remove the entries of the program `module` (JAX names a file `MODULE-SHA256-cache`): the
    one that could not be read is among them, and JAX writes a good one after compiling (it
    never replaces a file that exists). An entry written in the last `_WRITING_S` seconds stays:
    another process may be writing it still (JAX writes in place, so a reader can find it half
    written). Returns whether one stayed."""
    pattern = re.compile(re.escape(module) + r"-[0-9a-f]{64}-cache")
    fresh = False
    try:
        for entry in folder.iterdir():
            if pattern.fullmatch(entry.name):
                if time.time() - entry.stat().st_mtime < _WRITING_S:
                    fresh = True
                else:
                    entry.unlink(missing_ok=True)
    except OSError:  # gone, or not ours to remove: compiled again next time too, nothing worse
        pass
    return fresh


def _on_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """`warnings.showwarning` while the cache is on: JAX's warnings about an entry become one
    note per process (an unreadable entry is removed, see `_remove_entries`; one that another
    process may be writing is no note); every other warning is shown as before."""
    text = str(message)
    found = _JAX_WARNING.match(text)
    if found is None:
        return _WARNINGS["previous"](message, category, filename, lineno, file, line)
    folder = _WARNINGS["folder"]
    reading = found.group(1) == "reading"
    module = re.match(r"[^']*'([^']+)'", text)
    if reading and module is not None and folder is not None and _remove_entries(folder, module.group(1)):
        return None  # most likely half written by another process this moment: compiled here, no note
    if not _WARNINGS["told"]:
        _WARNINGS["told"] = True
        what = "an entry could not be read (removed; compiled again)" if reading else "an entry could not be written"
        _WARNINGS["note"](f"compilation cache {folder}: {what}: {text.split(': ', 1)[-1]}; the run goes on (turn "
                          f"the cache off with --no-cache or {ENV_OFF}=1)")
    return None


def _watch_warnings(folder: Path, note: Callable[[str], None]) -> None:
    """Route JAX's warnings about cache entries to `_on_warning`, with `note` and `folder`."""
    _WARNINGS.update(note=note, folder=folder)
    # Every one reaches `_on_warning` (an "error" filter, e.g. PYTHONWARNINGS=error, would make it a failure).
    warnings.filterwarnings("always", message=_JAX_WARNING.pattern, category=UserWarning)
    if _WARNINGS["previous"] is None:
        _WARNINGS["previous"] = warnings.showwarning
        warnings.showwarning = _on_warning


def enable(path: str | os.PathLike | None = None, *,
           note: Callable[[str], None] | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache for this process (see the module docstring).

    Call it before the first compile: JAX opens its cache once, at the first compile after a
    folder is set. The `empowerment` command calls it for every run but one with `--no-cache`.

    **Arguments:**

    - `path`: the cache's root folder; `None` (default) for `default_path()`. The entries go into
      `cache_folder(path)` inside it.
    - `note`: called with one line of text when the cache cannot be used, or once when an entry
      cannot be read or written; `None` (default) prints `empowerment: TEXT` on stderr.

    **Returns:** the folder the entries go into, or None: turned off by `EMPOWERMENT_NO_CACHE`
    (silently), or a folder that cannot be used (after the note; nothing is cached).

    **Example:**

        folder = emp.enable_compile_cache()   # later processes load what this one compiles
    """
    note = _stderr_note if note is None else note
    if disabled():
        return None
    try:
        folder = cache_folder(default_path() if path is None else path)
    except RuntimeError as exc:  # no home directory and no variable naming a folder
        note(f"compilation cache off: {exc}; set {ENV_DIR} to a folder")
        return None
    refused = _refusal(folder)
    if refused is not None:
        note(f"compilation cache off: cannot use {folder}: {refused}; running without it")
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_SECS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)  # every size: no override
    jax.config.update("jax_raise_persistent_cache_errors", False)  # a bad entry is a warning, never an error
    _watch_warnings(folder, note)
    return folder
