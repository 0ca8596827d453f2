"""The output folder's lock: one run writes into a folder at a time.

`output_lock(out_dir)` holds `out_dir/LOCK` for a block: with `fcntl.flock` where the file
system has it (the OS releases it when the process dies), else an `O_CREAT | O_EXCL` lock file
whose holder, a dead pid on this host, is stale. The lock file holds the holder's pid, host,
start time and command, so a second run can say who is writing (`OutputLockedError`) or wait
for it. The lock is re-entrant within one thread.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from .._checks import EmpowermentError
from ._common import failure_reason, file_problem, note_stderr
from .atomic import OutputWriteError, remove_stale_temporaries
from .targets import ensure_folder

#: The lock file in an output folder while a run writes into it.
LOCK = ".empowerment.lock"


class OutputLockedError(EmpowermentError):
    """Another run holds the output folder's lock (the message says which: pid, host, since)."""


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


def _open_error(path: Path, exc: OSError) -> EmpowermentError:
    """The error of a lock file that cannot be opened: the user's to fix when the path itself
    is wrong (a directory, a dangling symlink, a symlink loop: `EmpowermentError` saying so),
    else the file system's refusal (`OutputWriteError`)."""
    problem = file_problem(path)
    if problem is not None:
        return EmpowermentError(f"the lock file {problem}: remove it")
    return OutputWriteError(path, failure_reason(exc), exc.errno)


def _acquire_flock(fcntl, out: Path, info: dict, wait: bool, say, poll_s: float) -> int:
    path = out / LOCK
    waiting = False
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise _open_error(path, exc) from None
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
            raise OutputWriteError(path, failure_reason(exc), exc.errno) from None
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
            raise _open_error(path, exc) from None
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
