"""How the command talks to its user: exit codes, the one-line error, and notes on stderr.

Nothing here is global state: `main` makes one `Reporter` from --quiet/--verbose and hands it
to the command it runs. Two functions set up the process when `empowerment` runs as a program
(`main()` without arguments), never for a call of `main(argv)` from Python:
`tolerant_streams` (printing never fails on an encoding) and `exit_on_signals` (Ctrl-C,
`kill`, a closed terminal end the run at once with one line).
"""

from __future__ import annotations

import dataclasses
import gc
import os
import signal
import sys
import threading
from collections.abc import Callable

from ..distributed import STOP_SIGNALS

EXIT_USAGE = 2
EXIT_RUNTIME = 1
#: The reader of standard output went away (`| head`): the process ends quietly with the code
#: a shell gives a filter that SIGPIPE ended (128 + 13), as `cat` or `seq` would.
EXIT_PIPE = 141

#: Verbosity levels: --quiet (results only), the default (results, progress and notes), --verbose.
QUIET, DEFAULT, VERBOSE = -1, 0, 1


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def one_line(exc: BaseException) -> str:
    """An exception's message as one line (a simulator's multi-line message joined)."""
    return " ".join(part.strip() for part in str(exc).splitlines() if part.strip())


@dataclasses.dataclass(frozen=True)
class Reporter:
    """What a command prints besides its result, at `level` (`QUIET`, `DEFAULT` or `VERBOSE`)."""

    level: int = DEFAULT

    @classmethod
    def of(cls, quiet: bool, verbose: bool) -> Reporter:
        return cls(QUIET if quiet else (VERBOSE if verbose else DEFAULT))

    @property
    def progress(self) -> bool:
        """Whether progress bars are shown (not with --quiet)."""
        return self.level >= DEFAULT

    def note(self, text: str, level: int = DEFAULT) -> None:
        """A line on stderr for the user (progress, which file runs, what was resumed), shown when
        the verbosity is at least `level` (0: by default; 1: with --verbose; --quiet hides all)."""
        if self.level >= level:
            print(f"empowerment: {text}", file=sys.stderr, flush=True)


#: A note at the default verbosity, for callers outside a command.
note = Reporter().note


def tolerant_streams() -> None:
    """Let stdout and stderr write any text: a character their encoding lacks (`ΔT` under
    `LC_ALL=C` or `PYTHONIOENCODING=ascii`) is written as a backslash escape, not an error."""
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def stop_words(signum: int) -> str:
    """What a signal that ends a run did, in the one line that says so."""
    words = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated", getattr(signal, "SIGHUP", -1): "hung up"}
    return words.get(signum) or f"stopped by {signal.Signals(signum).name}"


def stopped_line(signum: int) -> str:
    """The one line of a run that a signal ended (without the `empowerment COMMAND: ` prefix)."""
    return f"{stop_words(signum)}; rerun the same command to start again (a landscape resumes from its finished chunks)"


def _watched(signum, frame) -> None:
    """The Python-level handler of a signal `exit_on_signals` watches: nothing (its watcher
    thread acts)."""


def exit_on_signals(line: Callable[[int], str], signals: tuple[int, ...] = STOP_SIGNALS) -> Callable[[], None]:
    """End the process with the one line `line(signum)` on stderr and exit code 1 as soon as
    one of `signals` (default: SIGINT, SIGTERM, SIGHUP) arrives; call it from the main thread.
    A signal the process inherited as ignored (`nohup`, a background job's SIGINT) stays
    ignored. Only on POSIX systems (elsewhere Python's own handling stays).

    The C-level handler writes the signal's number to a pipe (`signal.set_wakeup_fd`) that a
    daemon thread reads, so the line comes at once even while the main thread is inside XLA,
    and nothing can swallow it (a KeyboardInterrupt raised inside a garbage-collection
    callback is only printed as "Exception ignored"). The process leaves with `os._exit`:
    every file is written atomically and the landscape store keeps its finished blocks, so
    nothing is left half-written (and the interpreter's teardown under an interrupted XLA
    compile once segfaulted).

    **Returns:** the function that hands the signals back (their old handlers, no wake-up
    pipe), for code that handles them itself (`distributed.launch`); outside the main thread
    nothing is done, and it does nothing.
    """
    if os.name != "posix" or threading.current_thread() is not threading.main_thread():
        return lambda: None
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)
    old = {s: signal.getsignal(s) for s in signals if signal.getsignal(s) is not signal.SIG_IGN}
    for signum in old:
        signal.signal(signum, _watched)
    old_fd = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(read_end, line, tuple(old)), daemon=True,
                     name="empowerment-signals").start()

    def release() -> None:
        signal.set_wakeup_fd(old_fd)
        for signum, handler in old.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)

    return release


def _watch(read_end: int, line: Callable[[int], str], signals: tuple) -> None:
    """The watcher thread of `exit_on_signals`: wait for a watched signal, then end the process."""
    while True:
        for signum in os.read(read_end, 64):
            if signum in signals:
                # No garbage collection from here on: a collection this thread triggered would run
                # the process's gc callbacks (JAX's, a user's) here, and one that blocks would hold
                # the exit.
                gc.disable()
                _leave(line(signum), EXIT_RUNTIME)


def _leave(text: str, code: int) -> None:
    """Print `text` on stderr (after any partial progress line) and end the process now."""
    try:
        sys.stderr.flush()
        print(text, file=sys.stderr, flush=True)
    except (OSError, AttributeError, ValueError):  # stderr closed or gone: the exit code says it
        pass
    os._exit(code)
