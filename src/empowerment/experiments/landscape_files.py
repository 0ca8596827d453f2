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
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from jax.typing import ArrayLike

from .. import _checks, outputs
from .._checks import EmpowermentError
from ..landscape import landscape, landscape_dataset, model_description, state_grid
from ..measure_spec import MeasureSpec
from ..progress import Progress
from ..systems import BlackBoxSystem, ControlSystem, DiscreteBase, require_task
from . import landscape_store

#: Default half-widths of a landscape axis by the unit of its state component.
DEFAULT_RANGES = {"rad": (-math.pi, math.pi), "rad/s": (-8.0, 8.0), "m": (-2.0, 2.0), "m/s": (-4.0, 4.0)}

STORE = "landscape.zarr"
LANDSCAPE_FILES = ("landscape.nc", "landscape.png", "landscape.pdf")
#: Default states per block (one compiled call per process, one zarr region write).
BLOCK_STATES = 16384


def default_range(unit: str) -> tuple[float, float]:
    return DEFAULT_RANGES.get(unit, (-1.0, 1.0))


@dataclasses.dataclass
class _Plan:
    """A landscape's settings, checked, with the grid's coordinates and the resume key; the
    states themselves are made one block at a time (`states`), never all at once."""

    fn: Callable
    dsys: object
    settings: dict
    axes: tuple
    grid: tuple
    base: np.ndarray
    coords: list
    rows: int
    host: bool
    params: str
    key: str

    @property
    def total(self) -> int:
        return math.prod(self.grid)

    def states(self, r0: int, r1: int) -> np.ndarray:
        """The states of rows [r0, r1) of the first grid axis, (n, d_x) in C order of the grid."""
        axes = {self.axes[0]: self.coords[0][r0:r1], **{a: c for a, c in zip(self.axes[1:], self.coords[1:])}}
        return state_grid(axes, self.base).reshape(-1, self.base.size)


def default_grid(n_axes: int) -> tuple[int, ...]:
    """Points per axis when none are given: 201x201 for a 2-D landscape, 41 per axis for three
    or more (41^4 = 2.8 million states for a 4-D state)."""
    return (201, 201) if n_axes == 2 else (41,) * n_axes


def _grid(grid, axes: tuple) -> tuple[int, ...]:
    """The grid's sizes, one per axis (None: `default_grid`; one size: the same for every axis)."""
    grid = default_grid(len(axes)) if grid is None else tuple(int(n) for n in grid)
    if len(grid) == 1:
        grid = grid * len(axes)
    if len(grid) != len(axes) or min(grid) < 2:
        raise EmpowermentError(f"grid must give one size >= 2 per sliced axis ({len(axes)} here, e.g. "
                               f"{'x'.join(['41'] * len(axes))}), got {grid}")
    return grid


def _ranges(ranges, axes: tuple, units) -> list[tuple[float, float]]:
    """One (lo, hi) per axis (None: `default_range` of each axis's unit), lo < hi, hi - lo finite."""
    if ranges is None:
        ranges = [default_range(units[i]) for i in axes]
    ranges = [tuple(float(v) for v in r) for r in ranges]
    if len(ranges) != len(axes) or any(len(r) != 2 or not r[0] < r[1] for r in ranges):
        raise EmpowermentError(f"range must be lo,hi for each of the {len(axes)} sliced axes with lo < hi, "
                               f"got {ranges}")
    wide = [r for r in ranges if not np.isfinite(r[1] - r[0])]
    if wide:  # the grid's spacing would overflow: every coordinate inf or nan
        raise EmpowermentError(f"range {wide[0][0]:g},{wide[0][1]:g} is wider than a float can hold (hi - lo "
                               "overflows); choose a narrower range")
    return ranges


def _check_sizes(grid: tuple, d: int, chunk_size: int) -> int:
    """Refuse a grid whose coordinates or one block of rows would not fit in memory, before
    anything is allocated; returns the rows of a block."""
    text = "x".join(map(str, grid))
    rows = landscape_store.block_rows(grid, chunk_size)
    per_block = rows * math.prod(grid[1:])
    # A block's states, values and the program's work arrays (a few dozen numbers per state).
    _checks.fits_in_memory("grid", f"{text} (one block of rows)", per_block * (d + 64) * 8)
    _checks.fits_in_memory("grid", f"{text} (its coordinates)", sum(grid) * 8)
    return rows


def _plan(system, spec: MeasureSpec, *, axes=(0, 1), ranges=None, grid=None, base_state=None,
          chunk_size: int = BLOCK_STATES, inputs: Sequence = ()) -> _Plan:
    fn, dsys, settings = spec.bind(system), spec.model(system), spec.settings(system)
    d = dsys.state_dim
    axes = tuple(int(i) for i in axes)
    if len(axes) < 2 or len(set(axes)) != len(axes) or not all(0 <= i < d for i in axes):
        raise EmpowermentError(f"slice must name two or more different state indices in [0, {d}) "
                               f"({', '.join(dsys.state_names)}), got {axes}")
    grid = _grid(grid, axes)
    ranges = _ranges(ranges, axes, dsys.state_units)
    base = np.zeros(d) if base_state is None else np.asarray(base_state, dtype=float)
    if base.shape != (d,):
        raise EmpowermentError(f"base state needs {d} values, got {base.size}")
    chunk_size = _checks.step_count("chunk_size", chunk_size, 1)
    rows = _check_sizes(grid, d, chunk_size)
    coords = [np.linspace(lo, hi, n) for (lo, hi), n in zip(ranges, grid)]

    host = isinstance(dsys, BlackBoxSystem)  # stepped on the host: one state at a time
    params = model_description(dsys)
    # The key names every setting and, by content, every input: the library version, the
    # parameters' arrays (repr abbreviates large ones), a user model's source files and the
    # files in `inputs`, a MuJoCo model as compiled. A resume with any of them changed starts afresh.
    key = json.dumps({"system": dsys.name, "params": params,
                      "params_sha256": None if host else outputs.tree_sha256(dsys.params),
                      "settings": settings, "axes": axes, "ranges": ranges, "grid": grid,
                      "base": base.tolist(), "block_rows": rows,
                      "content": outputs.content_fingerprint(system, inputs)}, sort_keys=True)
    return _Plan(fn, dsys, settings, axes, grid, base, coords, rows, host, params, key)


def compute_landscape(system, spec: MeasureSpec = MeasureSpec(), *, axes: tuple[int, ...] = (0, 1),
                      ranges=None, grid: tuple[int, ...] | None = None, base_state=None,
                      chunk_size: int = BLOCK_STATES, store_path=None,
                      progress: Callable[[int, int], None] | None = None, inputs: Sequence = (),
                      note: Callable[[str], None] | None = None):
    """The measure `spec` of `system` over a grid of states (2-D or more), as an `xarray.Dataset`.

    **Arguments:** `spec` the `MeasureSpec` (measure, horizon t_e [s], `dt` — None: 1 ms for
    a continuous system, a discrete system's own step —, power, noises, observation, units);
    `axes` the state indices spanned, two or more (the other components are taken from
    `base_state`, default zeros: a slice as in the paper's Fig. 4; every index for the full
    state space); `ranges` one (lo, hi) per axis in the state's units (default by unit: ±π rad,
    ±8 rad/s, ±2 m, ±4 m/s); `grid` points per axis (one number: the same for every axis; None:
    `default_grid`, 201x201 in 2-D and 41 per axis for three or more; a grid whose coordinates
    or one block of rows would not fit in memory is refused before anything is allocated);
    `chunk_size` about how many states make a block (whole rows of the first axis: one compiled
    call per process and one region write); `store_path` a zarr store
    (`landscape_store.LandscapeStore`) that receives each block as it finishes, from which a
    rerun with the same settings and inputs resumes, with any number of processes (None: in
    memory only); `progress(done, total)` after each block (states finished so far, resumed
    ones included); `inputs` files the system was made from (a model's `.py` source, an MJCF
    file and the files it includes): their contents enter the resume key, so an edited file is
    never resumed from; `note` receives one-line notes (default: stderr).

    **Processes.** Under JAX's distributed runtime (`empowerment.distributed.initialize`) every
    process calls this with the same arguments and a shared `store_path`: the blocks are shared
    out, each process evaluates its own on its devices (one SPMD program over
    `sharding.global_mesh`) and writes them; process 0 makes the store. All return the dataset.

    A store made for another key (or damaged) is replaced, with a note. Resumed blocks are
    announced — by `progress.resume(done, total, message)` when the progress object has it
    (`progress.Progress` does, and then estimates the time left from new work only), else
    through `note` — and counted in `ds.attrs["resumed_chunks"]` (of `ds.attrs["chunks"]`).

    **Returns:** the Dataset: in memory without a store; with one, read lazily from it (values
    load on access).

    A `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`) keeps its own step (`dt` must
    be None or equal it) and is evaluated on the host one state at a time (`landscape(...,
    host=True)`), with progress within each block; its grid spans its own state coordinates.
    A MuJoCo black box's compiled model enters the key by content (with the files it includes).
    """
    plan = _plan(system, spec, axes=axes, ranges=ranges, grid=grid, base_state=base_state,
                 chunk_size=chunk_size, inputs=inputs)
    ds, _ = _compute(plan, spec, store_path, progress, note)
    return ds


def _template(plan: _Plan, spec: MeasureSpec | None = None):
    """The landscape's Dataset with every value NaN (a zero-stride broadcast: no memory), labelled
    by `landscape.landscape_dataset`, as `labelled_landscape` labels a Python landscape. (`spec`
    is the plan's own, kept in `plan.settings`; the argument is accepted and unused.)"""
    return landscape_dataset(np.broadcast_to(np.nan, plan.grid), dict(zip(plan.axes, plan.coords)), plan.dsys,
                             plan.settings, plan.base)


def labelled_landscape(values: ArrayLike, axes: Mapping[int, ArrayLike], system: ControlSystem | DiscreteBase,
                       spec: MeasureSpec, *, base_state: ArrayLike | None = None) -> Any:
    """The values of `landscape` on a `state_grid` as a labelled `xarray.DataArray`: what
    `empowerment landscape` writes in `landscape.nc`, from Python (needs the `plots` extra).

    **Arguments:**

    - `values`: the measure on the grid, shape (len(axes[i0]), len(axes[i1]), ...) [nats or
      bits, `spec.units`], e.g. `landscape(spec.bind(system), state_grid(axes, base_state))`;
      kept bit for bit (not copied).
    - `axes`: the `{state index: 1-D coordinates}` the grid was made from (in the state's
      units, in the grid's axis order).
    - `system`: the system the measure was bound to (continuous, discrete or a black box).
    - `spec`: the `MeasureSpec` that gave the values.
    - `base_state`: the full state (d_x,) the grid took its other components from (default
      zeros, as `state_grid`'s caller chose).

    **Returns:** the DataArray named by the measure ("-" as "_"), with the state names as
    dimensions, one coordinate per axis with its `units` and `state_index`, and as attributes
    the variable's own (`units` "1", `information_unit`, `long_name`, `measure`) over the file's
    global ones (`landscape.landscape_dataset`: the CF attributes, `system`, `measure_units`, `base_state`,
    `grid`, `params`, `library_version` and every setting). `.to_dataset()` and `.to_netcdf()`
    apply. A `values` of another shape than the grid's is refused (`EmpowermentError`).

    **Example:**

        spec = emp.MeasureSpec(horizon=0.5, dt=0.1, power=1.0)
        pend = emp.systems.pendulum()
        axes = {0: np.linspace(-np.pi, np.pi, 3), 1: np.linspace(-2.0, 2.0, 2)}
        values = emp.landscape(spec.bind(pend), emp.state_grid(axes, [0.0, 0.0]))
        da = emp.labelled_landscape(values, axes, pend, spec)
        da.dims                              # ('theta', 'theta_dot')
        da["theta"].attrs["units"]           # 'rad'
    """
    model = spec.model(system)
    base = np.zeros(model.state_dim) if base_state is None else base_state
    ds = landscape_dataset(values, axes, model, spec.settings(system), base)
    name = next(iter(ds.data_vars))
    da = ds[name].copy(deep=False)
    da.attrs = {**ds.attrs, **ds[name].attrs}
    return da


def _evaluator(plan: _Plan, processes: int):
    """`(evaluate, k)`: `evaluate(list of block row ranges)` → their values, and k, the blocks
    this process evaluates per step. Every device gets exactly one whole block (the last one
    padded) in one compiled SPMD call over the mesh: the program each device runs has the same
    shape however many devices and processes share the work, so the values do not depend on
    the layout (programs of other batch shapes may round differently). The host path takes one
    block at a time."""
    from .. import sharding
    from ..landscape import default_mesh

    full = plan.rows * math.prod(plan.grid[1:])
    if plan.host:
        def evaluate_host(ranges, inner=None):
            return [landscape(plan.fn, plan.states(r0, r1), host=True, progress=inner) for r0, r1 in ranges]

        return evaluate_host, 1
    mesh = default_mesh(plan.fn, plan.base.size, across_processes=processes > 1)
    k = sharding.padded_rows(1, mesh)  # this process's devices in the mesh

    def evaluate(ranges, inner=None):
        parts = []
        for r0, r1 in ranges:
            states = plan.states(r0, r1)
            parts.append(np.concatenate([states, np.repeat(states[-1:], full - states.shape[0], axis=0)]))
        values = landscape(plan.fn, np.concatenate(parts), chunk_size=full * len(ranges), mesh=mesh)
        return [values[j * full:j * full + (r1 - r0) * math.prod(plan.grid[1:])]
                for j, (r0, r1) in enumerate(ranges)]

    return evaluate, k


def _compute(plan: _Plan, spec: MeasureSpec, store_path, progress, note, fresh: bool = False):
    """Evaluate the plan's blocks into its store (created or resumed), this process's share;
    returns (Dataset, store)."""
    from .. import distributed

    say = note or outputs.note_stderr
    process, processes = distributed.process_index(), distributed.process_count()
    template = _template(plan)
    name = next(iter(template.data_vars))
    if store_path is None:
        if processes > 1:
            raise EmpowermentError("a landscape in several processes needs a store (store_path) to write to")
        store = landscape_store.InMemoryStore(template, name, plan.rows)
    else:
        store = landscape_store.LandscapeStore(store_path, name, template[name].dims, plan.grid, plan.rows, plan.key)
        if process == 0:
            why = None if fresh else store.unusable(template, plan.key)
            if fresh or why is not None:
                if not fresh and store.path.exists():
                    say(f"{store.path} {why}; starting afresh")
                store.create(template, plan.key)
        distributed.barrier("landscape-store-ready")
    todo, damaged = store.audit()
    distributed.barrier("landscape-todo-read")  # nobody writes before everyone has read what is done
    blocks = store.blocks
    total = plan.total
    if damaged and process == 0:
        say(_damage_note(store_path, damaged, len(blocks)))
    resumed_chunks = len(blocks) - len(todo)
    done_states = total - sum(store.block_states(i) for i in todo)
    if resumed_chunks and process == 0:
        message = (f"resuming {resumed_chunks} of {len(blocks)} chunks ({done_states} of {total} states) "
                   f"from {store_path}")
        if hasattr(progress, "resume"):
            progress.resume(done_states, total, message)
        else:
            say(message)
        if progress is not None:
            progress(done_states, total)
    evaluate, per_step = _evaluator(plan, processes)
    report = progress is not None and process == 0
    counted = [done_states]

    def on_block(i):
        # Process 0 sees its own blocks; the others' progress is taken to match.
        counted[0] = min(total, counted[0] + store.block_states(i) * processes)
        if report and not plan.host:
            progress(counted[0], total)

    def run(indices):
        inner = None
        if report and plan.host:
            inner = lambda k, n, b=counted[0]: progress(b + k, total)  # noqa: E731
        return evaluate([blocks[i] for i in indices], inner)

    start = time.perf_counter()
    landscape_store.for_each_todo(store, todo, run, process, processes, on_block, lockstep=not plan.host,
                                  per_step=per_step)
    distributed.barrier("landscape-blocks-written")
    wall = time.perf_counter() - start
    if report and counted[0] < total:
        progress(total, total)
    ds = store.dataset()
    ds.attrs.update({"wall_s": wall, "chunks": len(blocks), "resumed_chunks": resumed_chunks})
    return ds, store


def _damage_note(store_path, damaged, n_blocks: int) -> str:
    """The one note on the blocks of a store that failed their check and are computed again."""
    reasons = ", ".join(f"{n} {landscape_store.DAMAGE[why]}" for why, n in sorted(damaged.items()))
    return f"recomputing {sum(damaged.values())} of {n_blocks} blocks of {store_path}: {reasons}"


def field_name(ds) -> str:
    return next(iter(ds.data_vars))


#: Attributes that differ between runs of the same computation (not part of what was computed).
_RUN_ATTRS = ("wall_s", "chunks", "resumed_chunks")


def _dataset_key(ds, trajectories, title) -> str:
    attrs = {k: v for k, v in ds.attrs.items() if k not in _RUN_ATTRS}
    data = {k: outputs.tree_sha256(np.asarray(v.values)) for k, v in ds.variables.items()}
    trajs = [(str(label), outputs.tree_sha256(np.asarray(x))) for label, x in trajectories]
    return outputs.run_key({"landscape_dataset": attrs, "data": data, "trajectories": trajs, "title": title})


def _fits_in_memory(ds, copies: int = 3) -> bool:
    """Whether the dataset's values, `copies` times over (load, encode, write), take at most
    half of the available memory."""
    free = _checks.available_memory()
    nbytes = sum(v.size * 8 for v in ds.data_vars.values())
    return free is None or copies * nbytes <= 0.5 * free


def _figure(ds, store, trajectories, title):
    from .. import plotting

    if ds[field_name(ds)].ndim == 2:
        return plotting.landscape_figure(ds, trajectories=trajectories, title=title)
    summary = store.summary() if store is not None else None
    return plotting.landscape_pairs_figure(ds, None if summary is None else summary["pair_maxima"], title=title)


def _write_files(ds, run: outputs.OutputSet, names, trajectories, title, store=None) -> list[Path]:
    """Write those of LANDSCAPE_FILES in `names`, recording each in `run` as it is finished."""
    from .. import plotting

    out = run.out
    run.start()  # from here a rerun of the same command may complete the files
    if "landscape.nc" in names:
        run.record(outputs.write_netcdf(out / "landscape.nc", ds.load()))
    figures = [n for n in LANDSCAPE_FILES if n != "landscape.nc" and n in names]
    if figures:
        fig = _figure(ds, store, trajectories, title)
        try:
            for n in figures:
                run.record(outputs.save_figure(fig, out / n, **({"dpi": 150} if n.endswith(".png") else {})))
        finally:
            plotting.close(fig)
    return [out / n for n in names]


def write_landscape(ds, out_dir, *, force: bool = False, trajectories=(), title: str | None = None,
                    wait: bool = False, note=None) -> list[Path]:
    """Write `landscape.nc`, `landscape.png` and `landscape.pdf` into `out_dir` atomically
    (refusing existing files unless `force`); `trajectories` as `plotting.landscape_axes`
    (2-D landscapes; one of more dimensions is drawn as its pairs of axes' maxima).

    Holds the folder's `outputs.output_lock` (`wait`, `note` as there); when an earlier call with the
    same dataset was interrupted, the files it left are completed without `force`."""
    with outputs.output_lock(out_dir, wait=wait, note=note) as out:
        run = outputs.begin_outputs(out, LANDSCAPE_FILES, key=_dataset_key(ds, trajectories, title), force=force,
                                    start=False)
        store = landscape_store.InMemoryStore.of(ds) if ds[field_name(ds)].ndim > 2 else None
        _write_files(ds, run, [n for n in LANDSCAPE_FILES if not run.recorded(n)], trajectories, title, store)
        run.finish()
    return [out / n for n in LANDSCAPE_FILES]


def _load_written(path):
    """The dataset an interrupted run of the same command wrote, as the run had it."""
    xr = outputs.require("xarray")
    ds = xr.load_dataset(path, engine="scipy")
    for k in ("slice_axes", "grid", "base_state"):
        if k in ds.attrs:
            ds.attrs[k] = np.atleast_1d(ds.attrs[k]).tolist()
    return ds


def _check_trajectory(system, spec: MeasureSpec, trajectory_s: float, n_axes: int) -> None:
    """Refuse an overlaid episode (`trajectory_s` > 0) that cannot be drawn, before the grid is
    computed: a black box, a landscape of more than two axes, a system without a task, a
    length that is not a whole number of the controller's decision steps."""
    if trajectory_s <= 0:
        return
    if isinstance(system, BlackBoxSystem):
        raise EmpowermentError("--trajectory overlays a JAX episode of a built-in system; for a black box run "
                               "the controller separately (adapters.mujoco.run_controller for a MuJoCo model)")
    if n_axes != 2:
        raise EmpowermentError(f"--trajectory is drawn on a 2-D landscape; --slice names {n_axes} axes")
    require_task(system, "--trajectory (an episode from the task's start)")
    from .. import control

    decision_dt = control.default_controller(system, measure=spec.measure).decision_dt
    _checks.steps_from_seconds("--trajectory", trajectory_s, decision_dt)


def run_landscape(system, out_dir, spec: MeasureSpec = MeasureSpec(), *, force: bool = False,
                  progress: bool = True, trajectory_s: float = 0.0, seed: int = 0, inputs: Sequence = (),
                  wait: bool = False, note: Callable[[str], None] | None = None, **grid) -> dict:
    """`compute_landscape(system, spec, **grid)` streamed to `out_dir/landscape.zarr`, then
    `landscape.nc` (where it fits in memory) and its figure; `grid` takes
    `compute_landscape`'s axes, ranges, grid, base_state and chunk_size.

    The zarr store is kept: it is the result of a grid too large for memory, readable with
    `xarray.open_zarr`. A 2-D landscape's figure is the map itself; one of three or more
    dimensions is drawn as the maximum over the other axes for every pair of axes.

    `trajectory_s` > 0 overlays an episode of that length of the system's default controller
    (with the same measure) from its task's start (hanging at rest), on a 2-D landscape.

    `system` may be a `BlackBoxSystem` (e.g. `adapters.mujoco.load("pendulum")`): evaluated on
    the host one state at a time at its own step (a `dt` that differs is an error).

    **Processes.** Under JAX's distributed runtime (`empowerment ... --processes N`, or N
    processes started by a cluster manager, see `empowerment.distributed`) every process calls
    this with the same arguments and output folder (on a file system they share): all compute
    their share of the blocks into the store; process 0 alone holds the folder's lock, makes the
    store and writes the files. The others return the same summary.

    Faults and reruns: the run holds `out_dir`'s lock (`outputs.output_lock`; another run
    there raises `outputs.OutputLockedError` at once, or is waited for with `wait=True`).
    `inputs` (files the system was made from) enter the resume key by content, as in
    `compute_landscape`. A rerun of an interrupted run with the same settings and inputs
    resumes its finished blocks from the store, with any number of processes (returned as
    `resumed_chunks` of `chunks`), and completes the files it left (a finished `landscape.nc`
    is reused), without `force`; files of other settings are refused. A file that cannot be
    written raises `outputs.OutputWriteError` ("cannot write PATH: REASON"), leaving no temporary
    and a manifest so that the rerun completes. `note` receives one-line notes (default:
    stderr). The result's `kept` names the files an interrupted run had finished and this one
    kept."""
    from .. import distributed

    _check_trajectory(system, spec, trajectory_s, len(grid.get("axes", (0, 1))))
    say = note or outputs.note_stderr
    plan = _plan(system, spec, inputs=inputs, **grid)  # every setting checked before the folder is touched
    _checks.fits_on_disk("grid", "x".join(map(str, plan.grid)), plan.total * 8, out_dir)
    key = outputs.run_key({"landscape": plan.key, "trajectory_s": float(trajectory_s), "seed": int(seed)})
    if distributed.process_index() == 0:
        with outputs.output_lock(out_dir, wait=wait, note=say) as out:
            result = _run_in(plan, spec, out, key, force, progress, trajectory_s, seed, say, system)
        return result
    out = Path(out_dir)
    return _run_in(plan, spec, out, key, force, False, trajectory_s, seed, lambda m: None, system)


def _run_in(plan, spec, out: Path, key: str, force, progress, trajectory_s, seed, say, system) -> dict:
    from .. import distributed

    lead = distributed.process_index() == 0
    run = outputs.begin_outputs(out, LANDSCAPE_FILES, key=key, force=force, start=False) if lead else None
    store = None
    reused = bool(lead and run.recorded("landscape.nc"))
    reused = _agree(reused)
    if reused:
        ds = _load_written(out / "landscape.nc")
        say(f"{out / 'landscape.nc'} was finished by an interrupted run of this command; completing the other files")
    else:
        bar = Progress(f"{spec.measure} landscape") if progress else None
        ds, store = _compute(plan, spec, out / STORE, bar, say, fresh=force)  # --force: computed afresh
    if store is None:
        store = landscape_store.InMemoryStore.of(ds)
    summary = store.summary()
    if lead:
        names = [n for n in LANDSCAPE_FILES if n != "landscape.nc" or reused or _fits_in_memory(ds)]
        if "landscape.nc" not in names:
            say(f"landscape.nc is left out: the grid's values do not fit in memory; the result is {out / STORE} "
                "(xarray.open_zarr)")
        missing = [n for n in names if not run.recorded(n)]
        trajectories = []
        if trajectory_s > 0 and any(n != "landscape.nc" for n in missing):
            from .. import control

            ctl = control.default_controller(system, measure=ds.attrs["measure"])
            ep, _ = control.run(system, ctl, duration=trajectory_s, seed=seed)
            trajectories.append((f"greedy {ds.attrs['measure']} controller, from hanging", np.asarray(ep.states)))
        _write_files(ds, run, missing, trajectories, None, store)
        run.finish()
        files = [out / n for n in names] + ([out / STORE] if (out / STORE).exists() else [])
    else:
        files, missing = [], []
    distributed.barrier("landscape-files-written")
    dims = list(ds[field_name(ds)].dims)
    at = summary["argmax_index"]
    return {"files": [str(f) for f in files], "system": ds.attrs["system"], "measure": ds.attrs["measure"],
            "units": ds.attrs["measure_units"], "grid": [int(g) for g in ds.attrs["grid"]],
            "wall_s": float(ds.attrs.get("wall_s", 0.0)), "max": summary["max"],
            "argmax": {d: float(ds[d].values[k]) for d, k in zip(dims, at)}, "min": summary["min"],
            "version": ds.attrs["library_version"], "chunks": int(ds.attrs.get("chunks", 0)),
            "resumed_chunks": int(ds.attrs.get("resumed_chunks", 0)),
            "processes": distributed.process_count(),
            "kept": [n for n in LANDSCAPE_FILES if lead and run.recorded(n) and n not in missing]}


def _agree(flag: bool) -> bool:
    """Process 0's `flag`, in every process (itself with one process)."""
    import jax

    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(multihost_utils.broadcast_one_to_all(np.array(flag)))
