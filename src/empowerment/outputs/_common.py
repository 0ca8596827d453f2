"""What every part of `outputs` shares: the default `note`, optional imports, OSError reasons."""

from __future__ import annotations

import sys

from .._checks import EmpowermentError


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


def failure_reason(exc: OSError) -> str:
    """An OSError's reason in words ("No space left on device"), for messages."""
    return exc.strerror or str(exc) or type(exc).__name__
