"""The value of each kind of flag: text → a checked value, or `argparse.ArgumentTypeError`.

argparse and the TOML settings file (`config.py`) read a flag through the same function, so a
value is refused with the same message wherever it is given.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def floats(text: str) -> list[float]:
    """Finite comma-separated numbers (a state, a range)."""
    items = text.replace(" ", "").split(",")
    if any(v == "" for v in items):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers with none left out, got {text!r}")
    try:
        vals = [float(v) for v in items]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite comma-separated numbers, got {text!r}")
    return vals


def number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def nonnegative(text: str) -> float:
    v = number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def _whole_number(text: str, low: int, expected: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if v < low:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    return _whole_number(text, 1, "a positive integer")


def nonnegative_int(text: str) -> int:
    return _whole_number(text, 0, "a whole number >= 0")


def seed(text: str) -> int:
    """A random seed: an integer in [0, 2^32 - 1], what NumPy, JAX and Gymnasium all accept."""
    from .._checks import SEED_MAX

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected a seed in [0, {SEED_MAX}], got {text!r}")
    return v


def noise(text: str):
    """A scalar variance, or a covariance matrix as rows separated by ';' (e.g. '1,0;0,2')."""
    rows = [r for r in text.split(";") if r.strip()]
    if len(rows) <= 1 and "," not in text:
        return number(text)
    mat = [floats(r) for r in rows]
    if len({len(r) for r in mat}) != 1:
        raise argparse.ArgumentTypeError(f"matrix rows must have equal length, got {text!r}")
    return mat


def folder(text: str) -> Path:
    """An output folder: any path but the empty one (which would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty path")
    return Path(text)


def indices(text: str) -> tuple[int, ...]:
    """State indices, e.g. 0,1 (what the measure observes)."""
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected state indices like 0,1, got {text!r}") from None
    if any(v < 0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected non-negative state indices, got {text!r}")
    return vals


def axes(text: str) -> tuple[int, ...]:
    """Two or more state indices, the axes of a landscape (--slice)."""
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two or more state indices like 0,1, got {text!r}") from None
    if len(vals) < 2:
        raise argparse.ArgumentTypeError(f"expected two or more state indices like 0,1 or 0,1,2,3, got {text!r}")
    return vals


def grid(text: str) -> tuple[int, ...]:
    """Points per axis, e.g. 201x201 or 41x41x41x41 (or one size for every axis)."""
    parts = text.lower().replace("×", "x").replace(",", "x").split("x")
    try:
        sizes = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a grid like 201x201 or 41x41x41x41, got {text!r}") from None
    if min(sizes) < 2:
        raise argparse.ArgumentTypeError(f"expected sizes >= 2 like 201x201 or 41x41x41x41, got {text!r}")
    return sizes


def sweep(text: str) -> tuple[str, list]:
    """One swept controller setting, `name=v1,v2,...` (numbers, or words such as measure names)."""
    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    items = [v.strip() for v in values.split(",")]
    if not sep or not name or not values.strip() or any(v == "" for v in items):
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2 (e.g. horizon=0.5,1,2), got {text!r}")
    out = []
    for v in items:
        try:
            value = float(v)
        except ValueError:
            out.append(v)
            continue
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected finite values in {text!r}")
        out.append(int(value) if value.is_integer() else value)  # counts must be ints; 1 == 1.0 elsewhere
    return name, out


#: The kinds that read a comma-separated list, so that a TOML list may stand for them.
LISTS = (floats, noise, indices, grid, axes)
