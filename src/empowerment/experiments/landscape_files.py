"""Landscape files: a measure over a 2-D grid (or a 2-D slice of a larger state) as labelled
data, computed in chunks that are saved as they finish so an interrupted run resumes.

(`empowerment.landscape` evaluates any one-state function over states; this module turns
one `MeasureSpec` into a labelled dataset, its figure and its files.)

`compute_landscape` returns an `xarray.Dataset`; `write_landscape` writes it as netCDF with
its figure (PNG and PDF). Both are what `empowerment landscape` calls.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .. import outputs
from .._checks import EmpowermentError
from ..measure_spec import MeasureSpec
from ..systems import BlackBoxSystem, require_task

#: Default half-widths of a landscape axis by the unit of its state component.
DEFAULT_RANGES = {"rad": (-math.pi, math.pi), "rad/s": (-8.0, 8.0), "m": (-2.0, 2.0), "m/s": (-4.0, 4.0)}

PARTIAL = ".partial.npz"
LANDSCAPE_FILES = ("landscape.nc", "landscape.png", "landscape.pdf")


def default_range(unit: str) -> tuple[float, float]:
    return DEFAULT_RANGES.get(unit, (-1.0, 1.0))


class TextProgress:
    """A one-line textual progress bar on a stream (stderr by default): `bar(done, total)`."""

    def __init__(self, label: str = "", stream=None, width: int = 30):
        self.label, self.stream, self.width = label, stream or sys.stderr, width
        self.start = time.perf_counter()

    def __call__(self, done: int, total: int):
        frac = done / max(total, 1)
        n = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.start
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {done}/{total} "
                          f"{100 * frac:5.1f}%  {elapsed:6.1f} s elapsed, ~{eta:5.1f} s left")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def compute_landscape(system, spec: MeasureSpec = MeasureSpec(), *, axes: tuple[int, int] = (0, 1),
                      ranges=None, grid: tuple[int, int] = (201, 201), base_state=None,
                      chunk_size: int = 2048, partial_path=None,
                      progress: Callable[[int, int], None] | None = None):
    """The measure `spec` of `system` over a 2-D grid of states, as an `xarray.Dataset`.

    **Arguments:** `spec` the `MeasureSpec` (measure, horizon t_e [s], `dt` — None: 1 ms for
    a continuous system, a discrete system's own step —, power, noises, observation, units);
    `axes` the two state indices spanned (the other components are taken from `base_state`,
    default zeros: a slice as in the paper's Fig. 4); `ranges` ((lo, hi), (lo, hi)) in the
    state's units (default by unit: ±π rad, ±8 rad/s, ±2 m, ±4 m/s); `grid` points per axis;
    `chunk_size` states per compiled call; `partial_path` a file where finished chunks are
    kept (a rerun with the same settings resumes from it); `progress(done, total)` after each
    chunk.

    A `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`) keeps its own step (`dt` must
    be None or equal it) and is evaluated on the host one state at a time (`landscape(...,
    host=True)`), with progress within each chunk; its grid spans its own state coordinates.
    """
    import empowerment as emp

    xr = outputs.require("xarray")
    fn, dsys, settings = spec.bind(system), spec.model(system), spec.settings(system)
    measure, units = spec.measure, spec.units
    d = dsys.state_dim
    axes = tuple(int(i) for i in axes)
    if len(axes) != 2 or axes[0] == axes[1] or not all(0 <= i < d for i in axes):
        raise EmpowermentError(f"slice must name two different state indices in [0, {d}) "
                               f"({', '.join(dsys.state_names)}), got {axes}")
    grid = tuple(int(n) for n in grid)
    if len(grid) != 2 or min(grid) < 2:
        raise EmpowermentError(f"grid must be two sizes >= 2 (e.g. 201x201), got {grid}")
    if ranges is None:
        ranges = [default_range(dsys.state_units[i]) for i in axes]
    ranges = [tuple(float(v) for v in r) for r in ranges]
    if len(ranges) != 2 or any(len(r) != 2 or not r[0] < r[1] for r in ranges):
        raise EmpowermentError(f"range must be lo1,hi1,lo2,hi2 with lo < hi, got {ranges}")
    base = np.zeros(d) if base_state is None else np.asarray(base_state, dtype=float)
    if base.shape != (d,):
        raise EmpowermentError(f"base state needs {d} values, got {base.size}")
    coords = [np.linspace(lo, hi, n) for (lo, hi), n in zip(ranges, grid)]
    states = emp.state_grid({axes[0]: coords[0], axes[1]: coords[1]}, base)
    flat = states.reshape(-1, d)
    total = flat.shape[0]
    chunk_size = max(1, min(int(chunk_size), total))

    host = isinstance(dsys, BlackBoxSystem)  # stepped on the host: one state at a time
    params = repr(dsys.params) if not host else dsys.description
    key = json.dumps({"system": dsys.name, "params": params, "settings": settings, "axes": axes,
                      "ranges": ranges, "grid": grid, "base": base.tolist(), "chunk": chunk_size}, sort_keys=True)
    values, done = np.full(total, np.nan), np.zeros(total, bool)
    if partial_path is not None:
        resumed = outputs.load_partial(partial_path, key, (total,))
        if resumed is not None:
            values, done = resumed
    start = time.perf_counter()
    for lo in range(0, total, chunk_size):
        hi = min(lo + chunk_size, total)
        if not done[lo:hi].all():
            chunk = flat[lo:hi]
            if host:
                inner = None if progress is None else (lambda k, n, lo=lo: progress(lo + k, total))
                values[lo:hi] = emp.landscape(fn, chunk, host=True, progress=inner)
            else:
                if hi - lo < chunk_size:  # pad so every chunk has one shape: one compiled program
                    chunk = np.concatenate([chunk, np.repeat(chunk[-1:], chunk_size - (hi - lo), axis=0)])
                values[lo:hi] = emp.landscape(fn, chunk, chunk_size=chunk_size)[: hi - lo]
            done[lo:hi] = True
            if partial_path is not None:
                outputs.save_partial(partial_path, key, values, done)
            if host:  # the host path has reported its progress state by state
                continue
        if progress is not None:
            progress(hi, total)
    wall = time.perf_counter() - start

    names = [dsys.state_names[i] for i in axes]
    field = values.reshape(grid)
    ds = xr.Dataset(
        {measure.replace("-", "_"): ((names[0], names[1]), field,
                                     {"units": units, "long_name": measure, "measure": measure})},
        coords={n: (n, c, {"units": dsys.state_units[i] or "1", "state_index": i})
                for n, c, i in zip(names, coords, axes)},
    )
    ds.attrs.update({
        "title": f"{measure} landscape of {dsys.name}", "system": dsys.name, "measure": measure,
        "measure_units": units, "library": "empowerment", "library_version": emp.__version__,
        "state_names": ",".join(dsys.state_names), "state_units": ",".join(dsys.state_units),
        "slice_axes": list(axes), "base_state": base.tolist(), "grid": list(grid),
        "params": params, "wall_s": wall,
        "settings_json": json.dumps(settings),
        **{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in settings.items() if k not in ("measure", "units")},
    })
    return ds


def field_name(ds) -> str:
    return next(iter(ds.data_vars))


def write_landscape(ds, out_dir, *, force: bool = False, trajectories=(), title: str | None = None) -> list[Path]:
    """Write `landscape.nc`, `landscape.png` and `landscape.pdf` into `out_dir` atomically
    (refusing existing files unless `force`); `trajectories` as `plotting.landscape_axes`."""
    from .. import plotting

    out = outputs.check_targets(out_dir, LANDSCAPE_FILES, force)
    files = [outputs.write_netcdf(out / "landscape.nc", ds)]
    fig = plotting.landscape_figure(ds, trajectories=trajectories, title=title)
    files += [outputs.save_figure(fig, out / "landscape.png", dpi=150), outputs.save_figure(fig, out / "landscape.pdf")]
    plotting.close(fig)
    return files


def run_landscape(system, out_dir, spec: MeasureSpec = MeasureSpec(), *, force: bool = False,
                  progress: bool = True, trajectory_s: float = 0.0, seed: int = 0, **grid) -> dict:
    """`compute_landscape(system, spec, **grid)` resumable in `out_dir/.partial.npz`, then
    `write_landscape`; `grid` takes `compute_landscape`'s axes, ranges, grid, base_state and
    chunk_size.

    `trajectory_s` > 0 overlays an episode of that length of the system's default controller
    (with the same measure) from its task's start (hanging at rest).

    `system` may be a `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`): evaluated on
    the host one state at a time at its own step (a `dt` that differs is an error)."""
    if trajectory_s > 0 and isinstance(system, BlackBoxSystem):
        raise EmpowermentError("--trajectory overlays a JAX episode of a built-in system; for a black box run "
                               "the controller separately (adapters.mujoco.run_controller for a MuJoCo model)")
    out = outputs.check_targets(out_dir, LANDSCAPE_FILES, force)
    partial = out / PARTIAL
    bar = TextProgress(f"{spec.measure} landscape") if progress else None
    ds = compute_landscape(system, spec, partial_path=partial, progress=bar, **grid)
    trajectories = []
    if trajectory_s > 0:
        from .. import control

        require_task(system, "--trajectory (an episode from the task's start)")
        ctl = control.default_controller(system, measure=ds.attrs["measure"])
        ep, _ = control.run(system, ctl, duration=trajectory_s, seed=seed)
        trajectories.append((f"greedy {ds.attrs['measure']} controller, from hanging", np.asarray(ep.states)))
    files = write_landscape(ds, out, force=force, trajectories=trajectories)
    partial.unlink(missing_ok=True)
    field = ds[field_name(ds)]
    i = np.unravel_index(int(np.argmax(field.values)), field.shape)
    return {"files": [str(f) for f in files], "system": ds.attrs["system"], "measure": ds.attrs["measure"],
            "units": ds.attrs["measure_units"], "grid": ds.attrs["grid"], "wall_s": float(ds.attrs["wall_s"]),
            "max": float(field.values[i]), "argmax": {d: float(ds[d].values[k]) for d, k in zip(field.dims, i)},
            "min": float(np.min(field.values)), "version": ds.attrs["library_version"]}
