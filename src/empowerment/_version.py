"""The library's version, `__version__`: the installed package's (its metadata), or "0+unknown"
when running from a source tree that is not installed.

A module of its own so that modules inside the package read the version from here
(`from ._version import __version__`), not by importing the package root.
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("empowerment")
except _metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"
