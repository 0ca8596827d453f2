"""Progress for the long steps: tqdm bars, and notes of what JAX is preparing.

`Progress` is the one callable the long steps report to, `bar(done, total)`, with
`bar.resume(done, total, message)` for work taken over from an interrupted run: that work is
the bar's starting point (tqdm's `initial`), so the rate and the time left count only new work.
A bar that is not `enabled` draws nothing (the CLI's `--quiet` and `--no-progress`).

**Computation only.** JAX traces, lowers and compiles a program the first time it is called,
inside the call that a bar times. `preparation_seconds()` is the process's wall time spent
so (from JAX's own monitoring events, nested spans counted once), and a bar leaves it out: its
rate, elapsed time and time left count computation only, so a first chunk that compiled for a
minute neither shows as "35191563 state/s" nor stretches the time left.

**What is happening.** `preparing_notes(label)` (the command line wraps every command in it)
says so on stderr when a preparation has run for `after_s` seconds (default 1) with nothing
said: "compiling (first run; later runs load it from the cache)", "loading its compiled
programs from the cache" (a large program's read takes seconds too), or "tracing its
programs". Which of the two a backend compile is comes from JAX's own record of a persistent
cache miss (its DEBUG line "PERSISTENT COMPILATION CACHE MISS", caught within the block by a
handler of ours on the `jax` logger; a root logger's handlers see what they saw before).
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: JAX's monitoring events that open (a scalar, the start time) and close (a duration) one
#: preparation span each: tracing to a jaxpr, lowering to MLIR, the backend's compile (which
#: also covers a read of the persistent cache).
_TRACE = "/jax/core/compile/jaxpr_trace_duration"
_LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"
_COMPILE = "/jax/core/compile/backend_compile_duration"
_MISS_TEXT = "PERSISTENT COMPILATION CACHE MISS"


class _MissHandler(logging.Handler):
    """Tells the clock of a persistent-cache miss (JAX logs it before it compiles), and passes
    on to the root logger's handlers what they would have had anyway (records at or above
    `forward_from`, the `jax` logger's level before the block lowered it)."""

    def __init__(self, clock, forward_from: int | None):
        super().__init__(logging.DEBUG)
        self.clock, self.forward_from = clock, forward_from

    def emit(self, record: logging.LogRecord) -> None:
        if str(record.msg).startswith(_MISS_TEXT):
            self.clock.missed()
        if self.forward_from is not None and record.levelno >= self.forward_from:
            logging.getLogger().handle(record)


class _PreparationClock:
    """The process's wall time inside JAX's preparation spans (nested spans count once), and the
    span open now: its kind and start. Fed by JAX's monitoring listeners from any thread."""

    def __init__(self):
        self._lock = threading.Lock()
        self._depth = 0
        self._opened = 0.0
        self._spent = 0.0
        self._compiling = 0
        self._compile_opened = 0.0
        self._missed = False
        self._registered = False

    def register(self) -> None:
        """Listen to JAX's events (once per process)."""
        with self._lock:
            if self._registered:
                return
            from jax import monitoring

            monitoring.register_scalar_listener(self._opens)
            monitoring.register_event_duration_secs_listener(self._closes)
            self._registered = True

    def missed(self) -> None:
        with self._lock:
            self._missed = True

    def _opens(self, event: str, value: float, **_) -> None:
        if event not in (_TRACE, _LOWER, _COMPILE):
            return
        now = time.time()
        with self._lock:
            if self._depth == 0:
                self._opened = now
            self._depth += 1
            if event == _COMPILE:
                self._compiling += 1
                self._compile_opened, self._missed = now, False

    def _closes(self, event: str, seconds: float, **_) -> None:
        if event not in (_TRACE, _LOWER, _COMPILE):
            return
        now = time.time()
        with self._lock:
            if self._depth == 0:  # opened before the listeners were registered
                return
            self._depth -= 1
            if self._depth == 0:
                self._spent += now - self._opened
            if event == _COMPILE and self._compiling:
                self._compiling -= 1

    def spent(self) -> float:
        """Seconds of preparation so far, the span open now included up to now."""
        with self._lock:
            return self._spent + (time.time() - self._opened if self._depth else 0.0)

    def open_span(self, cached: bool) -> tuple[str, float] | None:
        """`(kind, seconds open)` of the preparation under way, or None: kind "compiling", or
        "loading" (a backend compile with the persistent cache on and no miss recorded: a
        read), or "tracing"."""
        now = time.time()
        with self._lock:
            if self._compiling:
                return ("loading" if cached and not self._missed else "compiling"), now - self._compile_opened
            if self._depth:
                return "tracing", now - self._opened
            return None


_CLOCK = _PreparationClock()


def preparation_seconds() -> float:
    """Wall seconds this process has spent in JAX's tracing, lowering and compiling (a read of
    the persistent cache included) since the first bar or `preparing_notes` asked for it.

    **Returns:** the seconds, nested spans counted once."""
    _CLOCK.register()
    return _CLOCK.spent()


def _say(stream, text: str) -> None:
    from tqdm.auto import tqdm

    tqdm.write(text, file=stream)  # above a bar that is drawn, not through it
    stream.flush()


@contextmanager
def preparing_notes(label: str, *, enabled: bool = True, cached: bool = True, after_s: float = 1.0,
                    stream=None) -> Iterator[None]:
    """Within the block, say on `stream` what JAX is preparing once a preparation has run for
    `after_s` seconds (tracing: `after_s` seconds of it in all since the block began): once for
    each kind (compiling, loading from the cache, tracing).

    **Arguments:**

    - `label`: what prepares, before the note (e.g. "empowerment control").
    - `enabled`: say anything at all (default True; the CLI's `--quiet` turns it off).
    - `cached`: whether the persistent compilation cache is on (the note says what a later run
      does: load the programs, or compile them again).
    - `after_s`: seconds of one preparation before it is said (default 1: a small program loaded from
      the cache takes a fraction of that, and says nothing).
    - `stream`: where to write (default stderr).

    **Returns:** a context manager."""
    if not enabled:
        yield
        return
    stream = stream or sys.stderr
    _CLOCK.register()
    later = "first run; later runs load it from the cache" if cached else "the compilation cache is off"
    words = {"compiling": f"{label}: compiling ({later})", "tracing": f"{label}: tracing its programs",
             "loading": f"{label}: loading its compiled programs from the cache"}
    said: set[str] = set()
    done = threading.Event()

    base = _CLOCK.spent()

    def watch():
        while not done.wait(0.25):
            span = _CLOCK.open_span(cached)
            if span is None or span[0] in said:
                continue
            # Tracing comes as many short spans: their sum since the block began is what waits.
            waited = _CLOCK.spent() - base if span[0] == "tracing" else span[1]
            if waited >= after_s:
                said.add(span[0])
                _say(stream, words[span[0]])

    watcher = threading.Thread(target=watch, name="empowerment-preparing-notes", daemon=True)
    with _misses_reported():
        watcher.start()
        try:
            yield
        finally:
            done.set()
            watcher.join()


@contextmanager
def _misses_reported() -> Iterator[None]:
    """Within the block, JAX's persistent-cache misses reach the clock: a handler on the `jax`
    logger. Where no level was set on it, its level is lowered to DEBUG and its records stop
    there, the handler passing on those at the level they had before; all is restored after."""
    logger = logging.getLogger("jax")
    level, propagate = logger.level, logger.propagate
    lowered = level == logging.NOTSET
    handler = _MissHandler(_CLOCK, logger.getEffectiveLevel() if lowered and propagate else None)
    logger.addHandler(handler)
    if lowered:
        logger.setLevel(logging.DEBUG)
        logger.propagate = False
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


class Progress:
    """A tqdm bar on stderr fed with absolute counts: `bar(done, total)`.

    **Arguments:**

    - `label`: what is counted, shown before the bar (e.g. "empowerment landscape").
    - `unit`: the unit of the counts (default "state").
    - `enabled`: draw the bar (default True); False makes every call a no-op.
    - `stream`: where to draw (default stderr).
    """

    def __init__(self, label: str = "", unit: str = "state", enabled: bool = True, stream=None):
        self.label, self.unit, self.enabled = label, unit, enabled
        self.stream = stream or sys.stderr
        self._bar = None
        self._initial = 0
        self._prepared = 0.0

    def _open(self, total: int):
        from tqdm.auto import tqdm

        self._bar = tqdm(total=total, initial=self._initial, desc=self.label, unit=self.unit, file=self.stream,
                         dynamic_ncols=True, leave=True, mininterval=0.2, smoothing=0.0)
        # smoothing 0: the rate is the new work over the time since this run started, so the
        # time left neither counts resumed work nor jumps with one slow chunk.
        self._prepared = preparation_seconds()

    def _leave_out_preparation(self) -> None:
        """Move the bar's start on by the preparation (tracing, compiling) since the last call:
        its rate and time left count computation only."""
        now = preparation_seconds()
        self._bar.start_t += now - self._prepared
        self._prepared = now

    def resume(self, done: int, total: int, message: str | None = None) -> None:
        """Say that `done` of `total` were finished before (resumed): the bar starts there,
        and `message` is printed on its own line first."""
        if not self.enabled:
            return
        if message:
            self.stream.write(f"{self.label}: {message}\n" if self.label else f"{message}\n")
            self.stream.flush()
        self._initial = int(done)
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            self._open(int(total))
        self._leave_out_preparation()
        self._bar.update(int(done) - self._bar.n)
        if done >= total:
            self.close()

    def describe(self, text: str, done: int, total: int) -> None:
        """Show `text` beside the bar (e.g. which figure is being made), at `done` of `total`."""
        if not self.enabled:
            return
        if self._bar is None:
            self._open(int(total))
        self._bar.set_postfix_str(text)
        self(done, total)

    def close(self) -> None:
        """Finish the bar (also when the work stopped early)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
