"""CF netCDF files: the global attributes the CF conventions ask for and settings as one
attribute each (`landscape.cf_global_attributes`, `landscape.flat_attributes`, shared with the
labelled results of the Python API), and the atomic write.

netCDF is written by xarray's scipy engine (netCDF3 64-bit; no netCDF4 library needed);
install the `plots` extra.
"""

from __future__ import annotations

from pathlib import Path

# The attribute conventions live with the labelled results (`landscape.labelled_landscape`,
# `controller.Episode.to_xarray`), which come before `outputs` in the layout; re-exported here.
from ..landscape import REFERENCE, cf_global_attributes, flat_attributes
from ._common import require
from .atomic import atomic_write

__all__ = ["REFERENCE", "cf_global_attributes", "flat_attributes", "write_netcdf"]


def write_netcdf(path, dataset) -> Path:
    """Write an xarray Dataset as netCDF (scipy engine, netCDF3 64-bit) to `path` atomically."""
    require("scipy")
    return atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="scipy"))
