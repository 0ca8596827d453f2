"""One function per command: load what the flags name, call the library's public functions and
return the result (what --json prints). Every default and every decision is the library's:
the SYSTEM grammar and the plant (`empowerment.loading`), the default horizon
(`measure_spec.default_horizon`), the default grid (`landscape_files.default_grid`).

Each takes the parsed flags and the `Reporter` that prints notes and progress.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time

from .. import loading
from .._checks import EmpowermentError
from .._version import __version__
from .options import CONTROLLER, SIM_NOISE
from .reporting import Reporter, UsageError


def _source(args) -> loading.SystemSource:
    """The SYSTEM of the command line, with --frame-skip where the command takes it."""
    source = loading.parse(args.system)
    frame_skip = getattr(args, "frame_skip", None)
    if frame_skip is not None:
        if not isinstance(source, loading.Mujoco):
            raise UsageError("--frame-skip is for mujoco:MODEL and mjx:MODEL systems (MuJoCo steps per step)")
        source = dataclasses.replace(source, frame_skip=frame_skip)
    return source


def _measure(args, system):
    """The `MeasureSpec` of the measure flags for `system`; without --horizon, the library's
    default for the system's step (`measure_spec.default_horizon`)."""
    from ..measure_spec import DEFAULT_HORIZON_S, MeasureSpec, default_horizon

    spec = MeasureSpec(measure=args.measure, horizon=DEFAULT_HORIZON_S if args.horizon is None else args.horizon,
                       dt=args.dt, integrator=args.integrator, power=args.power, obs_noise=args.obs_noise,
                       process_noise=args.process_noise, units=args.units)
    if args.horizon is None:
        spec = spec.replace(horizon=default_horizon(system, spec.dt, spec.integrator))
    return spec


def _at_state(args, model) -> dict:
    """--state checked against `model`, as the result's `state` and `state_units`."""
    if len(args.state) != model.state_dim:
        raise UsageError(f"--state needs {model.state_dim} comma-separated values for {model.name} "
                         f"({', '.join(model.state_names)}), got {len(args.state)}")
    return {"state": dict(zip(model.state_names, args.state)),
            "state_units": dict(zip(model.state_names, model.state_units))}


def _controller(args, system, source=None):
    """The system's default controller with the source's own defaults (a Gymnasium env's time
    step) and the controller flags given on the line."""
    from .. import control

    flags = [o.dest for o in (*CONTROLLER, SIM_NOISE)]
    own = {} if source is None else source.controller_defaults(system)
    changes = {**own, **{k: getattr(args, k) for k in flags if getattr(args, k, None) is not None}}
    if getattr(args, "catch", None) is not None:  # its one choice, "lqr"
        from ..catch import LQRCatch

        changes["catch"] = LQRCatch()
    return control.default_controller(system, **changes)


def _vector(args, flag: str, system):
    """--x0 or --at (None when not given) as an array of the system's state size."""
    import numpy as np

    given = getattr(args, flag)
    if given is None:
        return None
    x = np.array(given)
    if x.shape != (system.state_dim,):
        raise UsageError(f"--{flag} needs {system.state_dim} values ({', '.join(system.state_names)}), got {x.size}")
    return x


def _non_finite(value, where: str = "") -> str | None:
    """The path of the first NaN or ±inf number in a result (nested dicts and lists), or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return where or "the result"
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = enumerate(value)
    else:
        return None
    for k, v in items:
        found = _non_finite(v, f"{where}.{k}" if where else str(k))
        if found is not None:
            return found
    return None


def finite_result(command):
    """`command` whose result is refused, one line naming the number, if it holds a NaN or ±inf
    (JSON has none, and a non-finite number reports nothing)."""
    @functools.wraps(command)
    def run(args, report: Reporter) -> dict:
        result = command(args, report)
        where = _non_finite(result)
        if where is not None:
            raise EmpowermentError(f"{where} is not finite ({_lookup(result, where)}): the computation overflowed "
                                   "at these settings, so nothing is reported")
        return result
    return run


def _lookup(result, where: str):
    for k in where.split("."):
        result = result[int(k)] if isinstance(result, list) else result[k]
    return result


# ------------------------------------------------------------------------------- the commands

@finite_result
def value(args, report: Reporter) -> dict:
    import numpy as np

    system = _source(args).load(report.note)
    spec = _measure(args, system)
    model = spec.model(system)
    state = _at_state(args, model)
    start = time.perf_counter()
    result = float(spec.bind(system)(np.array(args.state)))
    return {"value": result, "units": args.units, "measure": args.measure, "system": model.name, **state,
            "settings": spec.settings(system), "wall_s": time.perf_counter() - start, "version": __version__}


@finite_result
def validate(args, report: Reporter) -> dict:
    import numpy as np

    from ..nonlinear import nonlinear_channel

    system = _source(args).load(report.note)
    spec = _measure(args, system)
    model = spec.model(system)
    state = _at_state(args, model)
    check = nonlinear_channel(system, np.array(args.state), spec, samples=args.samples, batches=args.batches,
                                  noise_paths=args.noise_paths, seed=args.seed)
    gap = check.relative_gap  # NaN where the linear capacity is 0: there is no relative gap
    return {**check.to_dict(), "relative_gap": gap if math.isfinite(gap) else None, "measure": args.measure, "system": model.name, **state,
            "seed": args.seed, "settings": spec.settings(system), "version": __version__}


def systems(args, report: Reporter) -> dict:
    import numpy as np

    from .. import systems as builtins

    out = {}
    for name in builtins.names():
        s = builtins.get(name)
        params = s.params._asdict() if hasattr(s.params, "_asdict") else s.params
        units = getattr(type(s.params), "UNITS", {})
        out[name] = {
            "kind": type(s).__name__, "description": s.description, "dt_s": getattr(s, "dt", None),
            "state": [f"{n} [{u}]" if u else n for n, u in zip(s.state_names, s.state_units)],
            "action_dim": s.action_dim, "action_bound": s.action_bound,
            "action_units": s.action_units,
            "params": {k: float(np.asarray(v)) for k, v in params.items()} if isinstance(params, dict) else str(params),
            "param_units": {k: units.get(k, "") for k in params} if isinstance(params, dict) else {},
        }
    return out


@finite_result
def control(args, report: Reporter) -> dict:
    from .. import outputs
    from ..experiments.episode_files import EPISODE_FILES

    source = _source(args)
    system = source.load(report.note)
    ctl = _controller(args, system, source)
    x0 = _vector(args, "x0", system)
    if args.out is None:
        return _episode(args, report, source, system, ctl, x0, None)
    # The folder is locked for the whole command; a rerun of an interrupted one (same key)
    # completes its files without --force.
    key = outputs.command_key("control", vars(args), inputs=source.input_files)
    with outputs.output_lock(args.out, wait=args.wait, note=report.note):
        # Refuse an existing or unusable target before the episode runs (or a simulator opens).
        outputs.check_targets(args.out, EPISODE_FILES, args.force, key=key)
        return _episode(args, report, source, system, ctl, x0, key)


def _episode(args, report: Reporter, source, system, ctl, x0, key) -> dict:
    """The episode of `control` on the source's plant (a simulator made here is closed by
    `control.run`), its files written under `key` when --out is given."""
    from .. import control as control_

    plant = source.plant(system, ctl)
    episode, result = control_.run(plant, ctl, x0=x0, duration=args.duration, seed=args.seed,
                                   progress=report.progress)
    if args.out is not None:
        from ..experiments import episode_files

        settings = {"controller": result["settings"], "x0": result["x0"], "duration_s": result["duration_s"],
                    "seed": result["seed"]}
        files = episode_files.write_episode(getattr(plant, "system", plant), episode, result, settings, args.out,
                                            force=args.force, key=key, wait=args.wait, note=report.note,
                                            progress=report.progress)
        result["files"] = [str(f) for f in files]
    return result


@finite_result
def stability(args, report: Reporter) -> dict:
    from .. import stability as stability_
    from ..systems import ControlSystem

    system = _source(args).load(report.note)
    if not isinstance(system, ControlSystem):
        raise UsageError("stability needs a continuous-time JAX model (a built-in, a path/to/file.py:object "
                         "ControlSystem or gym:ENV's matching model)")
    at = _vector(args, "at", system)
    if at is not None:
        stability_.require_equilibrium(system, at, "--at")
    ctl = _controller(args, system)
    if not ctl.rule.compiled and args.rule is None:  # the system's default rule runs on the host
        report.note(f"stability: {system.name}'s default rule {ctl.rule.name!r} re-solves a plan by IPOPT "
                    "iterations and has no closed-form linearization; analysing the receding-horizon planner "
                    "(--rule plan) instead")
        args.rule = "plan"
        ctl = _controller(args, system)
    start = time.perf_counter()
    if args.sweep:
        rows = stability_.stability_sweep(system, ctl, at=at, **_sweep_grid(args.sweep))
        return {"system": system.name, "sweep": rows, "settings": ctl.settings(), "wall_s": time.perf_counter() - start,
                "version": __version__}
    result = stability_.closed_loop_stability(system, ctl, at=at)
    return {"system": system.name, **result.to_dict(), "state_names": list(system.state_names),
            "settings": ctl.settings(), "wall_s": time.perf_counter() - start, "version": __version__}


def _sweep_grid(sweeps: list[tuple[str, list]]) -> dict[str, list]:
    """The repeated --sweep NAME=V1,V2 as one {name: values}; a name given twice is refused (the
    second would silently replace the first)."""
    grid: dict[str, list] = {}
    for name, vals in sweeps:
        if name in grid:
            raise UsageError(f"--sweep {name} is given twice ({name}={','.join(map(str, grid[name]))} and "
                             f"{name}={','.join(map(str, vals))}); give each setting once with all its values")
        grid[name] = vals
    return grid


def _ranges(args, axes) -> list | None:
    """--range's flat lo,hi,lo,hi,... as one (lo, hi) per axis."""
    if args.range is None:
        return None
    if len(args.range) != 2 * len(axes):
        raise UsageError(f"--range needs {2 * len(axes)} values lo,hi for each of the {len(axes)} axes, got "
                         f"{len(args.range)}")
    return [args.range[2 * k:2 * k + 2] for k in range(len(axes))]


def landscape(args, report: Reporter) -> dict:
    from ..experiments import landscape_files

    source = _source(args)
    system = source.load(report.note)
    axes = args.slice
    if args.grid is not None and len(args.grid) not in (1, len(axes)):
        raise UsageError(f"--grid gives {len(args.grid)} sizes for the {len(axes)} axes of --slice "
                         f"{','.join(map(str, axes))}; give one size per axis (e.g. {'x'.join(['41'] * len(axes))})")
    ranges = _ranges(args, axes)
    spec = _measure(args, system)
    # Everything that can be refused is refused by run_landscape before the grid is computed.
    return landscape_files.run_landscape(
        system, args.out, spec, force=args.force, progress=not args.no_progress and report.progress,
        trajectory_s=args.trajectory, seed=args.seed, axes=axes, ranges=ranges, grid=args.grid,
        base_state=args.base, chunk_size=args.chunk, inputs=source.input_files, wait=args.wait, note=report.note)


def reproduce(args, report: Reporter) -> dict:
    from ..experiments import reproduce as reproduce_

    return reproduce_.reproduce(args.out, quick=args.quick, force=args.force, seed=args.seed, wait=args.wait,
                                note=report.note, progress=None if report.progress else open(os.devnull, "w"))
