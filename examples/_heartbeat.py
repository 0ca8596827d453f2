"""The examples' progress lines (a helper, not an example): never silent for long.

`beat = Heartbeat()` watches stdout and stderr; `beat.step("compiling the measure ...")` prints
the line on stderr at once, and while nothing else is printed (no result, no progress bar) a
background thread says it again with the time it has taken, every `quiet_s` seconds, until the
next `step` or `done()`. XLA's compiles and JAX's computations release the GIL, so the thread
speaks while they run, on an idle machine or a loaded one alike.
"""

import atexit
import sys
import threading
import time


class _Watched:
    """A stream that tells the heartbeat when something was written through it."""

    def __init__(self, stream, beat):
        self._stream, self._beat = stream, beat

    def write(self, text):
        self._beat.last = time.monotonic()
        return self._stream.write(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


class Heartbeat:
    def __init__(self, quiet_s: float = 3.0):
        self.quiet_s, self.message, self.since = quiet_s, None, time.monotonic()
        self.last = self.since
        sys.stdout, sys.stderr = _Watched(sys.stdout, self), _Watched(sys.stderr, self)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        atexit.register(self._close)  # the thread stops before the interpreter shuts down

    def _close(self):
        self._stop.set()
        self._thread.join()

    def step(self, message: str) -> None:
        """Say what is being done now (on stderr: stdout keeps the results)."""
        self.message, self.since = message, time.monotonic()
        print(message, file=sys.stderr, flush=True)

    def done(self) -> None:
        """Nothing long is going on: stop repeating the last step."""
        self.message = None

    def _run(self):
        while not self._stop.wait(0.25):
            now, message = time.monotonic(), self.message
            if message is not None and now - self.last >= self.quiet_s:
                print(f"  ... {message.rstrip(' .')} ({now - self.since:.0f} s)", file=sys.stderr, flush=True)
