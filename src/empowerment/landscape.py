r"""A measure over many states: grids, slices, batching over devices.

`landscape(fn, states)` evaluates a one-state function (e.g.
`lambda x: emp.empowerment(sys, x, T_e=500)`) on an array of states of shape (..., d_x) in
one compiled, vmapped SPMD call per chunk, sharded over a mesh of the devices
`devices.devices_for` allows (`sharding.map_rows`).
On CPU, JAX sees one device unless asked for more before it starts: the CLI and the benchmarks
call `devices.use_cpu_cores()` for one per core.

Labelled results: `landscape_dataset` names a grid's values as `landscape.nc` holds them (state
names as dimensions, units, the measure and every setting as attributes; the CLI's file and
`experiments.landscape_files.labelled_landscape`); `flat_attributes` and `cf_global_attributes`
are the attribute conventions every labelled result shares (`controller.Episode.to_xarray` and
the `outputs` netCDF files too), here because both come before `outputs` in the layout. xarray is
optional: the `plots` extra (`require_xarray`).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from . import sharding
from ._checks import EmpowermentError, finite_array, step_count
from ._version import __version__
from .devices import devices_for
from .systems import BlackBoxSystem, DiscreteBase


def state_grid(axes: Mapping[int, ArrayLike], base_state: ArrayLike) -> np.ndarray:
    """States on a grid: `axes` maps a state index to its 1-D values; the other components are
    taken from `base_state`.

    **Arguments:**

    - `axes`: `{state index: 1-D values}` (in the state's units), one entry per grid axis, in
      the order the grid's axes should have.
    - `base_state`: the full state (d_x,) that supplies the components not on an axis.

    **Returns:** a NumPy array of shape (len(axes[i0]), len(axes[i1]), ..., d_x), in the order
    the axes are given (`indexing="ij"`).

    **Refused** (`EmpowermentError` naming the argument): a `base_state` that is not 1-D or has
    a NaN or ±inf entry, an axis that is not a state index, and axis values that are not 1-D
    or not finite. The grid is built with NumPy on the host, so the inputs are always concrete
    (a tracer cannot be turned into a NumPy grid and raises JAX's own error).

    **Example:**

        grid = emp.state_grid({0: np.linspace(-np.pi, np.pi, 5), 1: np.linspace(-2, 2, 3)},
                              base_state=[0.0, 0.0])
        grid.shape                  # (5, 3, 2): θ along axis 0, θ̇ along axis 1
    """
    base = np.asarray(base_state, dtype=float)
    if base.ndim != 1:
        raise EmpowermentError(f"base_state must be 1-D, got shape {base.shape}")
    dims = list(axes)
    for i in dims:
        if not 0 <= i < base.size:
            raise EmpowermentError(f"grid axis {i} is not a state index in [0, {base.size})")
    finite_array("base_state", base)
    values = [np.asarray(axes[i], dtype=float) for i in dims]
    for i, v in zip(dims, values):
        if v.ndim != 1:
            raise EmpowermentError(f"axes[{i}] must be 1-D values, got shape {v.shape}")
        finite_array(f"axes[{i}]", v)
    mesh = np.meshgrid(*values, indexing="ij")
    out = np.broadcast_to(base, mesh[0].shape + (base.size,)).copy()
    for i, m in zip(dims, mesh):
        out[..., i] = m
    return out


@functools.lru_cache(maxsize=64)
def _batched(fn):
    # The batched program as `devices_for` inspects it (lowered, never run).
    return jax.jit(jax.vmap(fn))


@functools.lru_cache(maxsize=64)
def _devices(fn, state_dim: int, dtype) -> tuple:
    return tuple(devices_for(_batched(fn), np.zeros((2, state_dim), dtype)))


def default_mesh(fn: Callable, state_dim: int, *, across_processes: bool = False):
    """The mesh `landscape` runs `fn` on: this process's devices that `devices.devices_for`
    allows (all, or the first alone when `fn` calls LAPACK); `across_processes=True` takes as
    many devices of every process (`sharding.global_mesh`)."""
    devices = _devices(fn, state_dim, jnp.result_type(float))
    if across_processes:
        return sharding.global_mesh(per_process=len(devices))
    return sharding.local_mesh(devices)


def landscape(fn: Callable[[jax.Array], ArrayLike], states: ArrayLike, *, chunk_size: int = 65536,
              devices: Sequence[jax.Device] | None = None, progress: Callable[[int, int], None] | None = None,
              host: bool = False, mesh: "jax.sharding.Mesh | None" = None) -> np.ndarray:
    """Evaluate `fn` (one state → scalar) on `states` of shape (..., d_x); returns (...).

    States are flattened and cut into chunks of at most `chunk_size`; each chunk is one global
    array sharded over the mesh's devices and evaluated by one compiled SPMD program
    (`sharding.map_rows`). The default mesh is `default_mesh`: this process's devices, or the
    first alone when `fn` calls LAPACK (`devices.devices_for`).
    `progress(done, total)` is called after each chunk. A non-finite value is re-evaluated
    eagerly at its state, so the error says which state and why.

    `host=True` is the path for a function JAX cannot trace (a measure of a `BlackBoxSystem`,
    e.g. a MuJoCo model): `fn` is called on one state at a time on the host, with
    `progress(done, total)` after every `max(1, total // 100)` states, and an error names
    the state it was raised at.

    **Arguments:**

    - `fn`: the one-state function, (d_x,) → scalar; JAX-traceable unless `host=True`. Keep
      the same function object across calls to reuse its compiled program.
    - `states`: an array of states, shape (..., d_x).
    - `chunk_size`: the most states per compiled call (default 65536).
    - `devices`: the local devices to shard each chunk over; `None` (default) for
      `default_mesh`.
    - `progress`: `None` (default) or a callback `progress(done, total)` (numbers of states).
    - `host`: evaluate `fn` eagerly, one state at a time, on the host (default `False`);
      `chunk_size`, `devices` and `mesh` are then unused.
    - `mesh`: a 1-D `jax.sharding.Mesh` to shard over instead of `devices` (e.g.
      `sharding.global_mesh()` under the distributed runtime: each process then passes its own
      states and gets their values).

    **Returns:** a NumPy float array of shape (...), one value per state; raises
    `EmpowermentError` if any value is not finite.

    **Example:**

        pend = emp.discretize(emp.systems.pendulum(), dt=0.1)
        fn = lambda x: emp.empowerment(pend, x, T_e=5)           # keep it to reuse the program
        grid = emp.state_grid({0: np.linspace(-np.pi, np.pi, 9), 1: np.linspace(-3, 3, 7)}, [0.0, 0.0])
        values = emp.landscape(fn, grid)                         # (9, 7) [nats]
    """
    states = np.asarray(states, dtype=float)
    if states.ndim < 1:
        raise EmpowermentError("states must have shape (..., d_x)")
    chunk_size = step_count("chunk_size", chunk_size, 1)
    shape = states.shape[:-1]
    flat = states.reshape(-1, states.shape[-1])
    if host:
        return _landscape_host(fn, flat, progress).reshape(shape)
    if mesh is None:
        mesh = default_mesh(fn, flat.shape[-1]) if devices is None else sharding.local_mesh(devices)
    out = np.empty(flat.shape[0])
    total = flat.shape[0]
    for start in range(0, total, chunk_size):
        chunk = flat[start:start + chunk_size]
        out[start:start + len(chunk)] = sharding.map_rows(fn, [chunk], mesh)
        if progress is not None:
            progress(start + len(chunk), total)
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        x = flat[bad[0]]
        fn(jnp.asarray(x))  # eager: raises an error that names the cause
        raise EmpowermentError(f"{bad.size} of {total} states gave a non-finite value, first at state {x.tolist()}")
    return out.reshape(shape)


def _landscape_host(fn, flat, progress):
    total = flat.shape[0]
    out = np.empty(total)
    every = max(1, total // 100)
    for i, x in enumerate(flat):
        try:
            out[i] = float(fn(x))
        except EmpowermentError as exc:
            raise type(exc)(f"at state {x.tolist()} (grid point {i} of {total}): {exc}") from None
        if progress is not None and ((i + 1) % every == 0 or i + 1 == total):
            progress(i + 1, total)
    bad = np.flatnonzero(~np.isfinite(out))
    if bad.size:
        raise EmpowermentError(f"{bad.size} of {total} states gave a non-finite value, first at state "
                               f"{flat[bad[0]].tolist()}")
    return out


# ---------------------------------------------------------------------------- labelled results

#: Where the method comes from, for the `references` attribute of every labelled result.
REFERENCE = ("Tiomkin, Nemenman, Polani & Tishby, Intrinsic Motivation in Dynamical Control Systems "
             "(linear-response generalized empowerment)")


def require_xarray() -> Any:
    """The `xarray` module, or a one-line `EmpowermentError` naming the `plots` extra that
    provides it (labelled results and netCDF files need it; nothing else does)."""
    try:
        import xarray
    except ImportError:
        raise EmpowermentError("labelled results (Episode.to_xarray, labelled_landscape, netCDF files) need "
                               "xarray; install it with: pip install 'empowerment[plots]'") from None
    return xarray


def cf_global_attributes(title: str) -> dict:
    """The global attributes the CF conventions ask of a netCDF file: `Conventions`, `title`,
    `source` (this library and its version), `history` (when [UTC] and by which command) and
    `references`.

    **Arguments:**

    - `title`: what the file holds, one line.

    **Returns:** a dict of string attributes."""
    import datetime
    import sys

    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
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


def model_description(model: DiscreteBase) -> str:
    """The `params` attribute of a landscape of `model`: its parameters' repr, or a black
    box's own description (its parameters live in its simulator)."""
    return model.description if isinstance(model, BlackBoxSystem) else repr(model.params)


def landscape_dataset(values: ArrayLike, axes: Mapping[int, ArrayLike], model: DiscreteBase, settings: dict,
                      base_state: ArrayLike) -> Any:
    """A measure's values on a grid of states as the `xarray.Dataset` of `landscape.nc`.

    **Arguments:**

    - `values`: the values, shape (len(axes[i0]), len(axes[i1]), ...) [`settings["units"]`,
      nats or bits], as `landscape` returns them for `state_grid(axes, base_state)`; kept as
      they are (not copied).
    - `axes`: `{state index: 1-D coordinates}` in the state's units, in the grid's axis order.
    - `model`: the discrete system the measure was computed on (`MeasureSpec.model`): its
      state names become the dimensions, its units the coordinates' `units`.
    - `settings`: `MeasureSpec.settings(system)`: `measure` and `units` label the variable,
      the others become one attribute each (`flat_attributes`).
    - `base_state`: the full state (d_x,) that supplies the components off the grid.

    **Returns:** the Dataset: one variable named by the measure ("-" as "_") with `units` "1"
    (CF: information is dimensionless), `information_unit`, `long_name` and `measure`; one
    coordinate per axis with `units` ("1" for none) and `state_index`; global attributes: the
    CF ones (`cf_global_attributes`), `system`, `measure`, `measure_units`, `library`,
    `library_version`, `state_names`, `state_units`, `slice_axes`, `base_state`, `grid`,
    `params` (`model_description`) and every other setting."""
    xr = require_xarray()
    index = [int(i) for i in axes]
    coords = [np.asarray(axes[i], dtype=float) for i in axes]
    grid = tuple(c.size for c in coords)
    values = np.asarray(values, dtype=float)
    if values.shape != grid:
        raise EmpowermentError(f"values of shape {values.shape} do not match the grid of the axes {grid}")
    measure, units = settings["measure"], settings["units"]
    names = [model.state_names[i] for i in index]
    ds = xr.Dataset(
        {measure.replace("-", "_"): (tuple(names), values,
                                     # CF: information is dimensionless ("1"); its unit is named apart.
                                     {"units": "1", "information_unit": units, "long_name": f"{measure} [{units}]",
                                      "measure": measure})},
        coords={n: (n, c, {"units": model.state_units[i] or "1", "state_index": i})
                for n, c, i in zip(names, coords, index)},
    )
    ds.attrs.update({
        **cf_global_attributes(f"{measure} landscape of {model.name}"),
        "system": model.name, "measure": measure,
        "measure_units": units, "library": "empowerment", "library_version": __version__,
        "state_names": ",".join(model.state_names), "state_units": ",".join(model.state_units),
        "slice_axes": index, "base_state": np.asarray(base_state, dtype=float).tolist(), "grid": list(grid),
        "params": model_description(model),
        **flat_attributes({k: v for k, v in settings.items() if k not in ("measure", "units")}),
    })
    return ds
