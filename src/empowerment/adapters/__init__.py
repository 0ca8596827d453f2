"""Adapters to simulators our users already have: Gymnasium environments (`adapters.gym`) and
MuJoCo models (`adapters.mujoco`).

Each depends on an optional extra, imported only when the adapter is used, so
`import empowerment` never needs them. A missing extra raises an `EmpowermentError` that
names the extra to install.
"""

from __future__ import annotations

import importlib

from .._checks import EmpowermentError


def require(module: str, extra: str):
    """Import `module`, or raise an error naming the pip extra that provides it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise EmpowermentError(
            f"this needs the optional package {module!r} ({exc}); install it with "
            f"pip install 'empowerment[{extra}]'") from None
