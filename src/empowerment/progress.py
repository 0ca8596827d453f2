"""Progress bars for the long steps (landscapes, each figure of `reproduce`, GIFs), through tqdm.

`Progress` is the one callable the long steps report to, `bar(done, total)`, with
`bar.resume(done, total, message)` for work taken over from an interrupted run: that work is
the bar's starting point (tqdm's `initial`), so the rate and the time left count only new work.
A bar that is not `enabled` draws nothing (the CLI's `--quiet` and `--no-progress`).
"""

from __future__ import annotations

import sys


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

    def _open(self, total: int):
        from tqdm.auto import tqdm

        self._bar = tqdm(total=total, initial=self._initial, desc=self.label, unit=self.unit, file=self.stream,
                         dynamic_ncols=True, leave=True, mininterval=0.2, smoothing=0.0)
        # smoothing 0: the rate is the new work over the time since this run started, so the
        # time left neither counts resumed work nor jumps with one slow chunk.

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
