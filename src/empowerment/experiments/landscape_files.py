"""Landscape files: a measure over a 2-D grid (or a 2-D slice of a larger state) as labelled
data, computed in chunks that are saved as they finish so an interrupted run resumes.

(`empowerment.landscape` evaluates any one-state function over states; this module turns
one `MeasureSpec` into a labelled dataset, its figure and its files.)

`compute_landscape` returns an `xarray.Dataset`; `write_landscape` writes it as netCDF with
its figure (PNG and PDF). `run_landscape`, what `empowerment landscape` calls, does both under
the output folder's lock (`outputs.output_lock`), resuming from the finished chunks of an
interrupted run with the same settings and inputs, and completing the files such a run left.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .. import outputs
from .. import _checks
from .._checks import EmpowermentError
from ..measure_spec import MeasureSpec
from ..progress import Progress
from ..systems import BlackBoxSystem, require_task

#: Default half-widths of a landscape axis by the unit of its state component.
DEFAULT_RANGES = {"rad": (-math.pi, math.pi), "rad/s": (-8.0, 8.0), "m": (-2.0, 2.0), "m/s": (-4.0, 4.0)}

PARTIAL = ".partial.npz"
LANDSCAPE_FILES = ("landscape.nc", "landscape.png", "landscape.pdf")


def default_range(unit: str) -> tuple[float, float]:
    return DEFAULT_RANGES.get(unit, (-1.0, 1.0))


@dataclasses.dataclass
class _Plan:
    """A landscape's settings, checked, with the states to evaluate and the resume key."""

    fn: Callable
    dsys: object
    settings: dict
    axes: tuple
    grid: tuple
    base: np.ndarray
    coords: list
    flat: np.ndarray
    chunk_size: int
    host: bool
    params: str
    key: str


def _plan(system, spec: MeasureSpec, *, axes=(0, 1), ranges=None, grid=(201, 201), base_state=None,
          chunk_size: int = 2048, inputs: Sequence = ()) -> _Plan:
    import empowerment as emp

    fn, dsys, settings = spec.bind(system), spec.model(system), spec.settings(system)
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
    chunk_size = min(_checks.step_count("chunk_size", chunk_size, 1), flat.shape[0])

    host = isinstance(dsys, BlackBoxSystem)  # stepped on the host: one state at a time
    params = repr(dsys.params) if not host else dsys.description
    # The key names every setting and, by content, every input: the library version, the
    # parameters' arrays (repr abbreviates large ones), a user model's source files and the
    # files in `inputs`, a MuJoCo model as compiled. A resume with any of them changed starts afresh.
    key = json.dumps({"system": dsys.name, "params": params,
                      "params_sha256": None if host else outputs.tree_sha256(dsys.params),
                      "settings": settings, "axes": axes, "ranges": ranges, "grid": grid,
                      "base": base.tolist(), "chunk": chunk_size,
                      "content": outputs.content_fingerprint(system, inputs)}, sort_keys=True)
    return _Plan(fn, dsys, settings, axes, grid, base, coords, flat, chunk_size, host, params, key)


def compute_landscape(system, spec: MeasureSpec = MeasureSpec(), *, axes: tuple[int, int] = (0, 1),
                      ranges=None, grid: tuple[int, int] = (201, 201), base_state=None,
                      chunk_size: int = 2048, partial_path=None,
                      progress: Callable[[int, int], None] | None = None, inputs: Sequence = (),
                      note: Callable[[str], None] | None = None):
    """The measure `spec` of `system` over a 2-D grid of states, as an `xarray.Dataset`.

    **Arguments:** `spec` the `MeasureSpec` (measure, horizon t_e [s], `dt` — None: 1 ms for
    a continuous system, a discrete system's own step —, power, noises, observation, units);
    `axes` the two state indices spanned (the other components are taken from `base_state`,
    default zeros: a slice as in the paper's Fig. 4); `ranges` ((lo, hi), (lo, hi)) in the
    state's units (default by unit: ±π rad, ±8 rad/s, ±2 m, ±4 m/s); `grid` points per axis;
    `chunk_size` states per compiled call; `partial_path` a file where finished chunks are
    kept (a rerun with the same settings and inputs resumes from it); `progress(done, total)`
    after each chunk (states finished so far, resumed ones included); `inputs` files the
    system was made from (a model's `.py` source, an MJCF file and the files it includes):
    their contents enter the resume key, so an edited file is never resumed from; `note`
    receives one-line notes (default: stderr).

    A resume file is checked before use (same key, shapes and dtypes, finite where done);
    one that fails is ignored with a note. Resumed chunks are announced — by
    `progress.resume(done, total, message)` when the progress object has it (`progress.Progress`
    does, and then estimates the time left from new work only), else through `note` — and
    counted in `ds.attrs["resumed_chunks"]` (of `ds.attrs["chunks"]`).

    A `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`) keeps its own step (`dt` must
    be None or equal it) and is evaluated on the host one state at a time (`landscape(...,
    host=True)`), with progress within each chunk; its grid spans its own state coordinates.
    A MuJoCo black box's compiled model enters the key by content (with the files it includes).
    """
    plan = _plan(system, spec, axes=axes, ranges=ranges, grid=grid, base_state=base_state,
                 chunk_size=chunk_size, inputs=inputs)
    return _compute(plan, spec, partial_path, progress, note)


def _compute(plan: _Plan, spec: MeasureSpec, partial_path, progress, note):
    import empowerment as emp

    xr = outputs.require("xarray")
    say = note or outputs.note_stderr
    dsys, flat, chunk_size, host = plan.dsys, plan.flat, plan.chunk_size, plan.host
    measure, units = spec.measure, spec.units
    total = flat.shape[0]
    starts = range(0, total, chunk_size)
    values, done = np.full(total, np.nan), np.zeros(total, bool)
    if partial_path is not None:
        resumed = outputs.load_partial(partial_path, plan.key, (total,), note=say)
        if resumed is not None:
            values, done = resumed
    resumed_chunks = sum(bool(done[lo:lo + chunk_size].all()) for lo in starts)
    done_states = sum(min(chunk_size, total - lo) for lo in starts if done[lo:lo + chunk_size].all())
    if resumed_chunks:
        message = (f"resuming {resumed_chunks} of {len(starts)} chunks ({done_states} of {total} states) "
                   f"from {partial_path}")
        if hasattr(progress, "resume"):
            progress.resume(done_states, total, message)
        else:
            say(message)
        if progress is not None:
            progress(done_states, total)
    start = time.perf_counter()
    for lo in starts:
        hi = min(lo + chunk_size, total)
        if done[lo:hi].all():
            continue
        chunk = flat[lo:hi]
        if host:
            inner = None if progress is None else (lambda k, n, b=done_states: progress(b + k, total))
            values[lo:hi] = emp.landscape(plan.fn, chunk, host=True, progress=inner)
        else:
            if hi - lo < chunk_size:  # pad so every chunk has one shape: one compiled program
                chunk = np.concatenate([chunk, np.repeat(chunk[-1:], chunk_size - (hi - lo), axis=0)])
            values[lo:hi] = emp.landscape(plan.fn, chunk, chunk_size=chunk_size)[: hi - lo]
        done[lo:hi] = True
        done_states += hi - lo
        if partial_path is not None:
            outputs.save_partial(partial_path, plan.key, values, done)
        if progress is not None and not host:  # the host path has reported its progress state by state
            progress(done_states, total)
    wall = time.perf_counter() - start

    axes, grid, base, settings = plan.axes, plan.grid, plan.base, plan.settings
    names = [dsys.state_names[i] for i in axes]
    field = values.reshape(grid)
    ds = xr.Dataset(
        {measure.replace("-", "_"): ((names[0], names[1]), field,
                                     # CF: information is dimensionless ("1"); its unit is named apart.
                                     {"units": "1", "information_unit": units, "long_name": f"{measure} [{units}]",
                                      "measure": measure})},
        coords={n: (n, c, {"units": dsys.state_units[i] or "1", "state_index": i})
                for n, c, i in zip(names, plan.coords, axes)},
    )
    ds.attrs.update({
        **outputs.cf_global_attributes(f"{measure} landscape of {dsys.name}"),
        "system": dsys.name, "measure": measure,
        "measure_units": units, "library": "empowerment", "library_version": emp.__version__,
        "state_names": ",".join(dsys.state_names), "state_units": ",".join(dsys.state_units),
        "slice_axes": list(axes), "base_state": base.tolist(), "grid": list(grid),
        "params": plan.params, "wall_s": wall, "chunks": len(starts), "resumed_chunks": resumed_chunks,
        **outputs.flat_attributes({k: v for k, v in settings.items() if k not in ("measure", "units")}),
    })
    return ds


def field_name(ds) -> str:
    return next(iter(ds.data_vars))


#: Attributes that differ between runs of the same computation (not part of what was computed).
_RUN_ATTRS = ("wall_s", "chunks", "resumed_chunks")


def _dataset_key(ds, trajectories, title) -> str:
    attrs = {k: v for k, v in ds.attrs.items() if k not in _RUN_ATTRS}
    data = {k: outputs.tree_sha256(np.asarray(v.values)) for k, v in ds.variables.items()}
    trajs = [(str(label), outputs.tree_sha256(np.asarray(x))) for label, x in trajectories]
    return outputs.run_key({"landscape_dataset": attrs, "data": data, "trajectories": trajs, "title": title})


def _write_files(ds, run: outputs.OutputSet, names, trajectories, title) -> list[Path]:
    """Write those of LANDSCAPE_FILES in `names`, recording each in `run` as it is finished."""
    from .. import plotting

    out = run.out
    run.start()  # from here a rerun of the same command may complete the files
    if "landscape.nc" in names:
        run.record(outputs.write_netcdf(out / "landscape.nc", ds))
    figures = [n for n in LANDSCAPE_FILES if n != "landscape.nc" and n in names]
    if figures:
        fig = plotting.landscape_figure(ds, trajectories=trajectories, title=title)
        try:
            for n in figures:
                run.record(outputs.save_figure(fig, out / n, **({"dpi": 150} if n.endswith(".png") else {})))
        finally:
            plotting.close(fig)
    return [out / n for n in LANDSCAPE_FILES]


def write_landscape(ds, out_dir, *, force: bool = False, trajectories=(), title: str | None = None,
                    wait: bool = False, note=None) -> list[Path]:
    """Write `landscape.nc`, `landscape.png` and `landscape.pdf` into `out_dir` atomically
    (refusing existing files unless `force`); `trajectories` as `plotting.landscape_axes`.

    Holds the folder's `outputs.output_lock` (`wait`, `note` as there); when an earlier call with the
    same dataset was interrupted, the files it left are completed without `force`."""
    with outputs.output_lock(out_dir, wait=wait, note=note) as out:
        run = outputs.begin_outputs(out, LANDSCAPE_FILES, key=_dataset_key(ds, trajectories, title), force=force,
                                    start=False)
        files = _write_files(ds, run, [n for n in LANDSCAPE_FILES if not run.recorded(n)], trajectories, title)
        run.finish()
    return files


def _load_written(path):
    """The dataset an interrupted run of the same command wrote, as the run had it."""
    xr = outputs.require("xarray")
    ds = xr.load_dataset(path, engine="scipy")
    for k in ("slice_axes", "grid", "base_state"):
        if k in ds.attrs:
            ds.attrs[k] = np.atleast_1d(ds.attrs[k]).tolist()
    return ds


def run_landscape(system, out_dir, spec: MeasureSpec = MeasureSpec(), *, force: bool = False,
                  progress: bool = True, trajectory_s: float = 0.0, seed: int = 0, inputs: Sequence = (),
                  wait: bool = False, note: Callable[[str], None] | None = None, **grid) -> dict:
    """`compute_landscape(system, spec, **grid)` resumable in `out_dir/.partial.npz`, then
    `write_landscape`; `grid` takes `compute_landscape`'s axes, ranges, grid, base_state and
    chunk_size.

    `trajectory_s` > 0 overlays an episode of that length of the system's default controller
    (with the same measure) from its task's start (hanging at rest).

    `system` may be a `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`): evaluated on
    the host one state at a time at its own step (a `dt` that differs is an error).

    Faults and reruns: the run holds `out_dir`'s lock (`outputs.output_lock`; another run
    there raises `outputs.OutputLockedError` at once, or is waited for with `wait=True`).
    `inputs` (files the system was made from) enter the resume key by content, as in
    `compute_landscape`. A rerun of an interrupted run with the same settings and inputs
    resumes its chunks (returned as `resumed_chunks` of `chunks`) and completes the files it
    left (a finished `landscape.nc` is reused), without `force`; files of other settings are
    refused. A file that cannot be written raises `outputs.OutputWriteError` ("cannot write
    PATH: REASON"), leaving no temporary and a manifest so that the rerun completes. `note`
    receives one-line notes (default: stderr). The result's `kept` names the files an
    interrupted run had finished and this one kept."""
    if trajectory_s > 0 and isinstance(system, BlackBoxSystem):
        raise EmpowermentError("--trajectory overlays a JAX episode of a built-in system; for a black box run "
                               "the controller separately (adapters.mujoco.run_controller for a MuJoCo model)")
    say = note or outputs.note_stderr
    plan = _plan(system, spec, inputs=inputs, **grid)  # every setting checked before the folder is touched
    with outputs.output_lock(out_dir, wait=wait, note=say) as out:
        key = outputs.run_key({"landscape": plan.key, "trajectory_s": float(trajectory_s), "seed": int(seed)})
        run = outputs.begin_outputs(out, LANDSCAPE_FILES, key=key, force=force, start=False)
        partial = out / PARTIAL
        reused = run.recorded("landscape.nc")
        if reused:
            ds = _load_written(out / "landscape.nc")
            say(f"{out / 'landscape.nc'} was finished by an interrupted run of this command; "
                "completing the other files")
        else:
            bar = Progress(f"{spec.measure} landscape") if progress else None
            ds = _compute(plan, spec, partial, bar, say)
        missing = [n for n in LANDSCAPE_FILES if not run.recorded(n)]
        trajectories = []
        if trajectory_s > 0 and any(n != "landscape.nc" for n in missing):
            from .. import control

            require_task(system, "--trajectory (an episode from the task's start)")
            ctl = control.default_controller(system, measure=ds.attrs["measure"])
            ep, _ = control.run(system, ctl, duration=trajectory_s, seed=seed)
            trajectories.append((f"greedy {ds.attrs['measure']} controller, from hanging", np.asarray(ep.states)))
        files = _write_files(ds, run, missing, trajectories, None)
        partial.unlink(missing_ok=True)
        run.finish()
    field = ds[field_name(ds)]
    i = np.unravel_index(int(np.argmax(field.values)), field.shape)
    return {"files": [str(f) for f in files], "system": ds.attrs["system"], "measure": ds.attrs["measure"],
            "units": ds.attrs["measure_units"], "grid": [int(g) for g in ds.attrs["grid"]],
            "wall_s": float(ds.attrs["wall_s"]),
            "max": float(field.values[i]), "argmax": {d: float(ds[d].values[k]) for d, k in zip(field.dims, i)},
            "min": float(np.min(field.values)), "version": ds.attrs["library_version"],
            "chunks": int(ds.attrs.get("chunks", 0)), "resumed_chunks": int(ds.attrs.get("resumed_chunks", 0)),
            "kept": [n for n in LANDSCAPE_FILES if n not in missing]}
