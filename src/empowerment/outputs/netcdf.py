"""CF netCDF files: the global attributes the CF conventions ask for, settings as one
attribute each, and the atomic write.

netCDF is written by xarray's scipy engine (netCDF3 64-bit; no netCDF4 library needed);
install the `plots` extra.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._version import __version__
from ._common import require
from .atomic import atomic_write

#: Where the method comes from, for the `references` attribute of every netCDF file.
REFERENCE = ("Tiomkin, Nemenman, Polani & Tishby, Intrinsic Motivation in Dynamical Control Systems "
             "(linear-response generalized empowerment)")


def cf_global_attributes(title: str) -> dict:
    """The global attributes the CF conventions ask of a netCDF file: `Conventions`, `title`,
    `source` (this library and its version), `history` (when and by which command) and
    `references`.

    **Arguments:**

    - `title`: what the file holds, one line.

    **Returns:** a dict of string attributes."""
    import datetime
    import sys

    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    command = " ".join(_representable(a) for a in ["empowerment" if Path(sys.argv[0]).as_posix().endswith(
        ("empowerment", "empowerment/__main__.py", "empowerment/cli/__main__.py")) else Path(sys.argv[0]).name,
                        *sys.argv[1:]])
    return {"Conventions": "CF-1.10", "title": title, "source": f"empowerment {__version__}",
            "history": f"{now}: {command}", "references": REFERENCE}


def _representable(text: str) -> str:
    r"""`text` as valid Unicode, which a netCDF attribute must be: the bytes of an argument that
    are not UTF-8 (which Python keeps as lone surrogates, `os.fsdecode`'s surrogateescape) and
    any other lone surrogate as backslash escapes (the byte 0xff as the four characters \xff)."""
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:  # a surrogate that no byte escapes
        raw = text.encode("utf-8", "backslashreplace")
    return raw.decode("utf-8", "backslashreplace")


def flat_attributes(settings: dict, prefix: str = "") -> dict:
    """Nested settings as netCDF attributes, one per setting: keys joined by "_" (a nested
    `{"measure": {"power": 40}}` is `measure_power = 40.0`), numbers and strings as they are,
    booleans as 0/1, None as "none", lists of numbers as 1-D arrays, a matrix flattened with its
    shape in `<key>_shape`.

    **Arguments:**

    - `settings`: the (nested) dict.
    - `prefix`: put before every key (default none).

    **Returns:** a flat dict of netCDF-writable attributes."""
    out = {}
    for key, value in settings.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_attributes(value, f"{name}_"))
        elif value is None:
            out[name] = "none"
        elif isinstance(value, (bool, np.bool_)):
            out[name] = int(value)
        elif isinstance(value, (int, float, np.integer, np.floating, str)):
            out[name] = value
        else:
            arr = np.asarray(value)
            if arr.dtype.kind in "biuf" and arr.size:
                out[name] = arr.astype(float).ravel() if arr.ndim else float(arr)
                if arr.ndim > 1:
                    out[f"{name}_shape"] = np.asarray(arr.shape, dtype=np.int32)
            else:
                out[name] = json.dumps(value, default=str)
    return out


def write_netcdf(path, dataset) -> Path:
    """Write an xarray Dataset as netCDF (scipy engine, netCDF3 64-bit) to `path` atomically."""
    require("scipy")
    return atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="scipy"))
