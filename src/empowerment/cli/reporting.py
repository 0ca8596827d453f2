"""How the command talks to its user: exit codes, the one-line error, and notes on stderr.

Nothing here is global state: `main` makes one `Reporter` from --quiet/--verbose and hands it
to the command it runs.
"""

from __future__ import annotations

import dataclasses
import sys

EXIT_USAGE = 2
EXIT_RUNTIME = 1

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
