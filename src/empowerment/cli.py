"""The `empowerment` command line: argument parsing over the public functions, no logic of its own.

Each command's options are declared once, in `OPTIONS`; argparse and the TOML settings file
(`--config`) are both built from that table, and a file's settings become the parser's
defaults before the command line is parsed, so flags given on the line win.

    empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 --dt 0.001 --json
    empowerment systems
    empowerment landscape pendulum --grid 201x201 --out runs/pend
    empowerment control pendulum --out runs/swing
    empowerment reproduce --quick --out runs/quick
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Callable

EXIT_USAGE = 2
EXIT_RUNTIME = 1

#: -1 with --quiet (results only), 0 by default (results, progress and notes), 1 with --verbose.
_VERBOSITY = {"level": 0}


def note(text: str, level: int = 0) -> None:
    """A line on stderr for the user (progress, which file runs, what was resumed), shown when
    the verbosity is at least `level` (0: by default; 1: with --verbose; --quiet hides all)."""
    if _VERBOSITY["level"] >= level:
        print(f"empowerment: {text}", file=sys.stderr, flush=True)


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def _floats(text: str) -> list[float]:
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


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _nonnegative(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def _seed(text: str) -> int:
    """A random seed: an integer in [0, 2^32 - 1], what NumPy, JAX and Gymnasium all accept."""
    from ._checks import SEED_MAX

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected a seed in [0, {SEED_MAX}], got {text!r}")
    return v


def _noise(text: str):
    """A scalar variance, or a covariance matrix as rows separated by ';' (e.g. '1,0;0,2')."""
    rows = [r for r in text.split(";") if r.strip()]
    if len(rows) <= 1 and "," not in text:
        return _number(text)
    mat = [_floats(r) for r in rows]
    if len({len(r) for r in mat}) != 1:
        raise argparse.ArgumentTypeError(f"matrix rows must have equal length, got {text!r}")
    return mat



def load_system(spec: str, frame_skip: int | None = None):
    """A built-in system by name, `path/to/file.py:object` (a system or a zero-argument
    function returning one), `gym:ENV_ID` (the environment's matching model) or
    `mujoco:MODEL` (a shipped MJCF model's name or a model file, as a black box, with
    `frame_skip` MuJoCo steps per step)."""
    from . import systems

    if frame_skip is not None and not spec.startswith("mujoco:"):
        raise UsageError("--frame-skip is for mujoco:MODEL systems (MuJoCo steps per step of the black box)")
    if spec.startswith("gym:"):
        from .adapters import gym

        return gym.matching_model(spec[len("gym:"):])
    if spec.startswith("mujoco:"):
        from .adapters import mujoco

        return mujoco.load(spec[len("mujoco:"):], **({} if frame_skip is None else {"frame_skip": frame_skip}))
    kinds = (systems.ControlSystem, systems.DiscreteSystem, systems.BlackBoxSystem)
    if ":" in spec and spec.split(":", 1)[0].endswith(".py"):
        path, name = spec.split(":", 1)
        file = Path(path)
        if not file.is_file():
            raise UsageError(f"SYSTEM file not found: {path}")
        # A SYSTEM file is Python code and runs with the user's rights: say which file, always.
        note(f"running the code of {file.resolve()} to load {name!r}")
        module_spec = importlib.util.spec_from_file_location(file.stem, file)
        module = importlib.util.module_from_spec(module_spec)
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # the user's file failed to import
            raise UsageError(f"could not import {path}: {type(exc).__name__}: {exc}") from None
        if not hasattr(module, name):
            raise UsageError(f"{path} has no object named {name!r}")
        obj = getattr(module, name)
        if callable(obj) and not isinstance(obj, kinds):
            try:
                obj = obj()
            except TypeError as exc:
                raise UsageError(f"{spec}: {name}() must take no arguments and return a system ({exc})") from None
            except Exception as exc:  # the user's function failed
                raise UsageError(f"{spec}: calling {name}() raised {type(exc).__name__}: {exc}") from None
        if not isinstance(obj, kinds):
            raise UsageError(f"{spec} is a {type(obj).__name__}, not a ControlSystem, DiscreteSystem or BlackBoxSystem")
        return obj
    if spec not in systems.names():
        raise UsageError(f"unknown SYSTEM {spec!r}; built-in systems: {', '.join(systems.names())}, "
                         "or give path/to/file.py:object")
    return systems.get(spec)


def input_files(spec: str) -> list[Path]:
    """The files a SYSTEM spec reads (a `file.py:object`'s Python file, a `mujoco:` model file),
    whose contents key a resumable run."""
    if spec.startswith("mujoco:"):
        path = Path(spec[len("mujoco:"):])
        return [path] if path.suffix in (".xml", ".mjb") and path.is_file() else []
    if ":" in spec and spec.split(":", 1)[0].endswith(".py"):
        return [Path(spec.split(":", 1)[0])]
    return []


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _folder(text: str) -> Path:
    """An output folder: any path but the empty one (which would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty path")
    return Path(text)


#: --horizon when none is given: 0.5 s, or DEFAULT_HORIZON_STEPS steps of a model whose own step
#: (a map, a MuJoCo model's frame) does not divide 0.5 s.
DEFAULT_HORIZON_S, DEFAULT_HORIZON_STEPS = 0.5, 5


def _spec(args, system, **overrides):
    """The `MeasureSpec` of the measure flags for `system` (the default horizon depends on its step)."""
    from .measure_spec import MeasureSpec

    horizon = DEFAULT_HORIZON_S if args.horizon is None else args.horizon
    spec = MeasureSpec(measure=args.measure, horizon=horizon, dt=args.dt, integrator=args.integrator,
                       power=args.power, obs_noise=args.obs_noise, process_noise=args.process_noise,
                       units=args.units, **overrides)
    if args.horizon is None:
        dt = spec.model(system).dt
        ratio = DEFAULT_HORIZON_S / dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            spec = spec.replace(horizon=DEFAULT_HORIZON_STEPS * dt)
    return spec


# ------------------------------------------------------------------------------- commands

def cmd_value(args) -> dict:
    import numpy as np

    import empowerment as emp

    system = load_system(args.system, args.frame_skip)
    spec = _spec(args, system)
    model = spec.model(system)
    if len(args.state) != model.state_dim:
        raise UsageError(f"--state needs {model.state_dim} comma-separated values for {model.name} "
                         f"({', '.join(model.state_names)}), got {len(args.state)}")
    start = time.perf_counter()
    value = float(spec.bind(system)(np.array(args.state)))
    return {
        "value": value,
        "units": args.units,
        "measure": args.measure,
        "system": model.name,
        "state": dict(zip(model.state_names, args.state)),
        "state_units": dict(zip(model.state_names, model.state_units)),
        "settings": spec.settings(system),
        "wall_s": time.perf_counter() - start,
        "version": emp.__version__,
    }


def cmd_validate(args) -> dict:
    import numpy as np

    import empowerment as emp

    system = load_system(args.system)
    spec = _spec(args, system)
    model = spec.model(system)
    if len(args.state) != model.state_dim:
        raise UsageError(f"--state needs {model.state_dim} comma-separated values for {model.name} "
                         f"({', '.join(model.state_names)}), got {len(args.state)}")
    check = emp.nonlinear_channel(system, np.array(args.state), spec, samples=args.samples, batches=args.batches,
                                  noise_paths=args.noise_paths, seed=args.seed)
    return {**check.to_dict(), "measure": args.measure, "system": model.name,
            "state": dict(zip(model.state_names, args.state)),
            "state_units": dict(zip(model.state_names, model.state_units)),
            "seed": args.seed, "settings": spec.settings(system), "version": emp.__version__}


def _format_validate(r: dict) -> str:
    s = r["settings"]
    state = ", ".join(f"{k}={v:g} {r['state_units'][k]}".strip() for k, v in r["state"].items())
    return (f"{r['measure']} of {r['system']} at ({state}): linear response {r['linear']:.6g} {r['units']}, "
            f"nonlinear channel {r['nonlinear']:.6g} ± {r['stderr']:.2g} {r['units']} "
            f"(relative gap {r['relative_gap']:+.3g}; contrastive lower estimate {r['lower']:.6g}; "
            f"{r['samples']} samples in {r['batches']} batches, {r['wall_s']:.2f} s)  "
            f"[t_e={s['horizon_s']:g} s, dt={s['dt_s']:g} s ({s['integrator']}), P={s['power']:g}, "
            f"obs noise={s['obs_noise']}, process noise={s['process_noise']}]")


def _format_value(r: dict) -> str:
    s = r["settings"]
    state = ", ".join(f"{k}={v:g} {r['state_units'][k]}".strip() for k, v in r["state"].items())
    return (f"{r['measure']} of {r['system']} at ({state}): {r['value']:.6g} {r['units']}  "
            f"[t_e={s['horizon_s']:g} s, dt={s['dt_s']:g} s ({s['integrator']}), T_e={s['T_e']}, T_a={s['T_a']}, "
            f"ΔT={s['delta_T']}, P={s['power']:g}, obs noise={s['obs_noise']}, process noise={s['process_noise']}]")


def cmd_systems(args) -> dict:
    import numpy as np

    from . import systems

    out = {}
    for name in systems.names():
        s = systems.get(name)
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


CONTROLLER_FLAGS = ("measure", "horizon", "dt", "power", "obs_noise", "process_noise", "observation",
                    "lookahead", "rule", "plan_horizon", "plan_segments", "plan_objective", "sim_noise")


def _controller(args, system):
    """The system's default controller with the controller flags given on the line."""
    from . import control

    changes = {k: getattr(args, k) for k in CONTROLLER_FLAGS if getattr(args, k, None) is not None}
    if getattr(args, "catch", None) is not None:
        from .catch import LQRCatch

        changes["catch"] = LQRCatch()
    return control.default_controller(system, **changes)


def cmd_control(args) -> dict:
    import numpy as np

    from . import outputs

    system = load_system(args.system)
    ctl = _controller(args, system)
    x0 = None if args.x0 is None else np.array(args.x0)
    if x0 is not None and x0.shape != (system.state_dim,):
        raise UsageError(f"--x0 needs {system.state_dim} values ({', '.join(system.state_names)}), got {x0.size}")
    if args.out is None:
        return _control_episode(args, system, ctl, x0, None)
    from .experiments.episode_files import EPISODE_FILES

    # The folder is locked for the whole command; a rerun of an interrupted one (same key)
    # completes its files without --force.
    key = outputs.command_key("control", vars(args), inputs=input_files(args.system))
    with outputs.output_lock(args.out, wait=args.wait, note=note):
        # Refuse an existing or unusable target before the episode runs (or a simulator opens).
        outputs.check_targets(args.out, EPISODE_FILES, args.force, key=key)
        return _control_episode(args, system, ctl, x0, key)


def _control_episode(args, system, ctl, x0, key) -> dict:
    """The episode of `control` (a simulator made here is closed by `control.run`), its files
    written under `key` when --out is given."""
    from . import control, systems

    prefix, _, name = args.system.partition(":")
    if prefix == "gym":
        from .adapters import gym

        plant = gym.host_plant(name, ctl)
    elif prefix == "mujoco":
        from .adapters import mujoco

        plant = mujoco.host_plant(name, ctl)
    elif isinstance(system, systems.ControlSystem):
        plant = system
    else:
        raise UsageError("control needs a continuous-time system (a ControlSystem), gym:ENV or mujoco:MODEL")
    drawn = getattr(plant, "system", plant)
    episode, result = control.run(plant, ctl, x0=x0, duration=args.duration, seed=args.seed,
                                  progress=_VERBOSITY["level"] >= 0)
    if args.out is not None:
        from .experiments import episode_files

        settings = {"controller": result["settings"], "x0": result["x0"], "duration_s": result["duration_s"],
                    "seed": result["seed"]}
        files = episode_files.write_episode(drawn, episode, result, settings, args.out, force=args.force, key=key,
                                            wait=args.wait, note=note, progress=_VERBOSITY["level"] >= 0)
        result["files"] = [str(f) for f in files]
    return result


def _sweep(text: str) -> tuple[str, list]:
    """One swept controller setting, `name=v1,v2,...` (numbers, or words such as measure names)."""
    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    items = [v.strip() for v in values.split(",")]
    if not sep or not name or not values.strip() or any(v == "" for v in items):
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2 (e.g. horizon=0.5,1,2), got {text!r}")
    out = []
    for v in items:
        try:
            number = float(v)
        except ValueError:
            out.append(v)
            continue
        if not math.isfinite(number):
            raise argparse.ArgumentTypeError(f"expected finite values in {text!r}")
        out.append(int(number) if number.is_integer() else number)  # counts must be ints; 1 == 1.0 elsewhere
    return name, out


def cmd_stability(args) -> dict:
    import numpy as np

    import empowerment as emp
    from . import stability, systems

    system = load_system(args.system)
    if not isinstance(system, systems.ControlSystem):
        raise UsageError("stability needs a continuous-time JAX model (a built-in, a path/to/file.py:object "
                         "ControlSystem or gym:ENV's matching model)")
    ctl = _controller(args, system)
    at = None if args.at is None else np.array(args.at)
    if at is not None and at.shape != (system.state_dim,):
        raise UsageError(f"--at needs {system.state_dim} values ({', '.join(system.state_names)}), got {at.size}")
    start = time.perf_counter()
    if args.sweep:
        grid = dict(args.sweep)
        rows = stability.stability_sweep(system, ctl, at=at, **grid)
        return {"system": system.name, "sweep": rows, "settings": ctl.settings(), "wall_s": time.perf_counter() - start,
                "version": emp.__version__}
    report = stability.closed_loop_stability(system, ctl, at=at)
    return {"system": system.name, **report.to_dict(), "state_names": list(system.state_names),
            "settings": ctl.settings(), "wall_s": time.perf_counter() - start, "version": emp.__version__}


def _format_stability(r: dict) -> str:
    if "sweep" in r:
        names = [k for k in r["sweep"][0] if k not in ("spectral_radius", "coupled_spectral_radius",
                                                        "open_loop_spectral_radius", "holds", "growth_per_s")]
        lines = [f"{r['system']}: closed-loop spectral radius per decision step across settings",
                 "  ".join(f"{n:>14}" for n in (*names, "rho", "open-loop rho", "holds"))]
        for row in r["sweep"]:
            lines.append("  ".join(f"{str(row[n]):>14}" for n in names)
                         + f"  {row['spectral_radius']:>14.6f}  {row['open_loop_spectral_radius']:>14.6f}"
                         + f"  {'yes' if row['holds'] else 'no':>14}")
        return "\n".join(lines)
    at = ", ".join(f"{n}={v:g}" for n, v in zip(r["state_names"], r["at"]))
    verdict = ("holds it" if r["holds"] else "cannot hold it")
    grow = r["growth_per_s"]
    rate = (f"offsets decay by e every {-1 / grow:.3g} s" if grow < 0 else
            f"offsets grow by e every {1 / grow:.3g} s" if grow > 0 else "offsets neither grow nor decay")
    gain = ", ".join(f"{v:.4g}" for v in r["gain"][0])
    marginal = (f", {r['marginal']} marginal mode(s) at 1 (coordinates nothing depends on), the others "
                f"{r['coupled_spectral_radius']:.6f}" if r["marginal"] else "")
    return (f"{r['system']} at ({at}), rule {r['rule']}: closed-loop rho = {r['spectral_radius']:.6f} per "
            f"{r['decision_dt_s']:g} s decision step{marginal} ({verdict}; {rate}); open loop rho = "
            f"{r['open_loop_spectral_radius']:.6f}; gain da/dx = [{gain}]")


def _grid(text: str) -> tuple[int, ...]:
    parts = text.lower().replace("×", "x").replace(",", "x").split("x")
    try:
        sizes = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a grid like 201x201 or 41x41x41x41, got {text!r}") from None
    if min(sizes) < 2:
        raise argparse.ArgumentTypeError(f"expected sizes >= 2 like 201x201 or 41x41x41x41, got {text!r}")
    return sizes


def _pair(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two or more state indices like 0,1, got {text!r}") from None
    if len(vals) < 2:
        raise argparse.ArgumentTypeError(f"expected two or more state indices like 0,1 or 0,1,2,3, got {text!r}")
    return vals


def cmd_landscape(args) -> dict:
    from .experiments import landscape_files

    from . import _checks
    from .systems._base import BlackBoxSystem

    system = load_system(args.system, args.frame_skip)
    axes = args.slice
    if args.grid is None:
        grid = (201, 201) if len(axes) == 2 else (41,) * len(axes)
    else:
        grid = args.grid * len(axes) if len(args.grid) == 1 else args.grid
    if len(grid) != len(axes):
        raise UsageError(f"--grid gives {len(grid)} sizes for the {len(axes)} axes of --slice "
                         f"{','.join(map(str, axes))}; give one size per axis (e.g. {'x'.join(['41'] * len(axes))})")
    ranges = None
    if args.range is not None:
        if len(args.range) != 2 * len(axes):
            raise UsageError(f"--range needs {2 * len(axes)} values lo,hi for each of the {len(axes)} axes, got "
                             f"{len(args.range)}")
        ranges = [args.range[2 * k:2 * k + 2] for k in range(len(axes))]
    spec = _spec(args, system)
    # Everything that can be refused is refused before the grid is computed.
    if args.trajectory > 0:
        if isinstance(system, BlackBoxSystem):
            raise UsageError("--trajectory overlays a JAX episode of a built-in system; for a black box run the "
                             "controller separately (adapters.mujoco.run_controller for a MuJoCo model)")
        if len(axes) != 2:
            raise UsageError(f"--trajectory is drawn on a 2-D landscape; --slice names {len(axes)} axes")
        landscape_files.require_task(system, "--trajectory (an episode from the task's start)")
        _checks.steps_from_seconds("--trajectory", args.trajectory, 0.01)
    return landscape_files.run_landscape(
        system, args.out, spec, force=args.force, progress=not args.no_progress and _VERBOSITY["level"] >= 0,
        trajectory_s=args.trajectory, seed=args.seed, axes=axes, ranges=ranges, grid=grid,
        base_state=args.base, chunk_size=args.chunk, inputs=input_files(args.system), wait=args.wait, note=note)


def _format_landscape(r: dict) -> str:
    at = ", ".join(f"{k}={v:.3g}" for k, v in r["argmax"].items())
    return (f"{r['measure']} landscape of {r['system']} on {'x'.join(map(str, r['grid']))}: "
            f"max {r['max']:.4g} {r['units']} at ({at}), min {r['min']:.4g} {r['units']} "
            f"[{r['wall_s']:.1f} s]; wrote {', '.join(r['files'])}"
            + (f" ({r['resumed_chunks']} of {r['chunks']} chunks resumed)" if r.get("resumed_chunks") else "")
            + (f" (kept from the interrupted run: {', '.join(r['kept'])})" if r.get("kept") else ""))


def cmd_reproduce(args) -> dict:
    from .experiments import reproduce

    return reproduce.reproduce(args.out, quick=args.quick, force=args.force, seed=args.seed, wait=args.wait,
                               note=note, progress=None if _VERBOSITY["level"] >= 0 else open(os.devnull, "w"))


def _format_reproduce(r: dict) -> str:
    return (f"reproduced {', '.join(r['figures'])} in {r['wall_s']:.1f} s"
            f"{' (--quick)' if r['quick'] else ''}; report: {r['report']}")


def _format_control(r: dict) -> str:
    reached = "never" if r["reached_at_s"] is None else f"at {r['reached_at_s']:.2f} s"
    return (f"{r['system']}: upright {reached}, held {r['held_s']:.2f} s, mean |a| over the last 5 s "
            f"{r['mean_abs_action_last_5s']:.3g}  [{r['settings']['measure']['measure']}, rule "
            f"{r['settings']['decision']['rule']}, {r['duration_s']:g} s episode, "
            f"seed {r['seed']}, {r['wall_s']:.2f} s wall]")


def _format_systems(r: dict) -> str:
    lines = []
    for name, s in r.items():
        if not isinstance(s, dict):  # e.g. config_file
            continue
        unit = f" [{s['action_units']}]" if s["action_units"] else ""
        bound = (f"|a| <= {s['action_bound']:g}{' ' + s['action_units'] if s['action_units'] else ''}"
                 if s["action_bound"] is not None else "unbounded")
        step = f"; a map, one step per {s['dt_s']:g} s" if s["kind"] == "DiscreteSystem" else ""
        lines.append(f"{name}: {s['description']}")
        lines.append(f"    state: {', '.join(s['state'])}")
        lines.append(f"    action: {s['action_dim']} component{'s' if s['action_dim'] > 1 else ''}{unit}, {bound}{step}")
        params = ", ".join(f"{k} = {v:g}" + (f" {s['param_units'].get(k)}" if s["param_units"].get(k, "1") != "1"
                                              else "") for k, v in s["params"].items())
        lines.append(f"    params: {params}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------- the option table

@dataclasses.dataclass(frozen=True)
class Option:
    """One command-line option (or the positional SYSTEM): how argparse and the TOML file read it.

    `kind`: "value" (parsed by `type`), "flag" (true/false), "append" (repeatable) or
    "positional"."""

    name: str
    help: str
    type: Callable[[str], Any] | None = None
    default: Any = None
    choices: tuple | None = None
    kind: str = "value"
    required: bool = False
    metavar: str | None = None

    @property
    def dest(self) -> str:
        return self.name.replace("-", "_")


def _measure_options(default_dt_help: str):
    from .measures import MEASURES

    return [
        Option("measure", "which measure (default: empowerment)", choices=MEASURES, default="empowerment"),
        Option("horizon", "t_e, the horizon in seconds (default 0.5 s, or 5 steps of a map or MuJoCo model "
                          "whose step does not divide 0.5 s)", _number),
        Option("dt", default_dt_help, _number),
        Option("integrator", "discretization (default rk4)", choices=("rk4", "euler"), default="rk4"),
        Option("power", "action energy budget P = ∫|a|² dt (default 1)", _number, 1.0),
        Option("obs-noise", "observation-noise variance, or a covariance '1,0;0,1' (default 1)", _noise, 1.0),
        Option("process-noise", "process-noise (Wiener) intensity, or a covariance (default 0)", _noise, 0.0),
        Option("units", "information units (default nats)", choices=("nats", "bits"), default="nats"),
        Option("frame-skip", "MuJoCo steps per step of a mujoco:MODEL system (default: the model's own timestep)",
               _positive_int),
    ]


def _indices(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected state indices like 0,1, got {text!r}") from None
    if any(v < 0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected non-negative state indices, got {text!r}")
    return vals


def _controller_options() -> list[Option]:
    """The controller flags shared by `control` and `stability`: the measure's and the rule's."""
    from .controller import PLAN_OBJECTIVES, RULES

    from .measures import MEASURES

    return [
        Option("measure", "the measure the controller climbs (default: the system's)", choices=MEASURES),
        Option("horizon", "t_e of the measure [s]", _number),
        Option("dt", "Δt of the measure's discretization [s]", _number),
        Option("power", "action energy budget P of the measure", _number),
        Option("obs-noise", "observation-noise variance of the measure", _number),
        Option("process-noise", "process-noise intensity Q of the measure", _number),
        Option("observation", "state indices the measure observes, e.g. 0,1 (default: the whole state)", _indices),
        Option("lookahead", "Δt', how long a candidate is held before scoring [s] (greedy rules)", _number),
        Option("rule", "decision rule: the paper's greedy rules (grid, parabola, gradient) or the receding-"
                       "horizon planner (plan, an extension)", choices=RULES),
        Option("plan-horizon", "the planner's horizon K·τ [s] (rule plan; default 2)", _number),
        Option("plan-segments", "K, the planner's action segments (rule plan; default 20; τ is the decision "
                                "step)", _positive_int),
        Option("plan-objective", "sum: the measure summed over the segment ends (default); end: the last only",
               choices=PLAN_OBJECTIVES),
    ]


def _options() -> dict[str, list[Option]]:
    system_help = ("a built-in name (see `empowerment systems`), path/to/file.py:object (runs that file's "
                   "Python code) or mujoco:MODEL")
    out_json = Option("json", "print JSON with every setting used", kind="flag", default=False)
    return {
        "value": [
            Option("system", system_help + " (or gym:ENV, its matching model)", kind="positional", metavar="SYSTEM"),
            Option("state", "the state, comma-separated (e.g. 0.0,0.0)", _floats, required=True),
            *_measure_options("time step Δt in seconds (default 0.001 for continuous systems)"),
            out_json,
        ],
        "validate": [
            Option("system", "a built-in name, path/to/file.py:object or gym:ENV (a JAX model; not mujoco:)",
                   kind="positional", metavar="SYSTEM"),
            Option("state", "the state, comma-separated (e.g. 0.0,0.0)", _floats, required=True),
            *[o for o in _measure_options("time step Δt in seconds (default 0.001 for continuous systems)")
              if o.name != "frame-skip"],
            Option("samples", "N, input sequences drawn in all (default 4096)", _positive_int, 4096),
            Option("batches", "independent batches the N samples are split into, for the standard error "
                              "(default 8)", _positive_int, 8),
            Option("noise-paths", "K, process-noise paths averaged in p(y|a) (with --process-noise; default 16)",
                   _positive_int, 16),
            Option("seed", "random seed, an integer in [0, 2^32-1] (default 0)", _seed, 0),
            out_json,
        ],
        "control": [
            Option("system", "a built-in name, path/to/file.py:object, gym:Pendulum-v1, gym:Acrobot-v1 or "
                             "mujoco:MODEL", kind="positional", metavar="SYSTEM"),
            Option("duration", "episode length in seconds (default 30)", _number, 30.0),
            Option("seed", "random seed, an integer in [0, 2^32-1] (default 0)", _seed, 0),
            Option("x0", "initial state (default: the task's start, hanging at rest)", _floats),
            *_controller_options(),
            Option("sim-noise", "process-noise intensity of the true plant", _number),
            Option("catch", "optional extension, not the paper's rule: a clipped LQR takes over inside its "
                            "estimated region of attraction around upright (systems whose task has a "
                            "calibrated level; see empowerment.catch)", choices=("lqr",)),
            Option("out", "write episode.nc, episode.json, episode.png/.pdf and episode.gif into DIR", _folder,
                   metavar="DIR"),
            Option("wait", "if another run holds the output folder, wait for it instead of stopping", kind="flag",
                   default=False),
            Option("force", "overwrite existing files in --out", kind="flag", default=False),
            out_json,
        ],
        "stability": [
            Option("system", "a built-in name, path/to/file.py:object or gym:ENV (a JAX model)", kind="positional",
                   metavar="SYSTEM"),
            Option("at", "the equilibrium, comma-separated (default: the task's goal, upright)", _floats),
            *_controller_options(),
            Option("sweep", "sweep a controller setting, NAME=V1,V2,... (repeat for a grid), e.g. "
                            "--sweep horizon=0.5,1,2 --sweep power=1,40", _sweep, metavar="NAME=VALUES",
                   kind="append"),
            out_json,
        ],
        "landscape": [
            Option("system", system_help + " (or gym:ENV, its matching model)", kind="positional", metavar="SYSTEM"),
            *_measure_options("Δt [s] (default 0.001 for continuous systems)"),
            Option("grid", "points per axis, one size per --slice axis (e.g. 41x41x41x41) or one size for all "
                           "(default 201x201; 41 per axis for three or more)", _grid),
            Option("slice", "the state indices spanned, two or more (default 0,1; 0,1,2,3 for the whole state "
                            "of a 4-D system)", _pair, (0, 1)),
            Option("range", "lo,hi per axis in state units (default ±π rad, ±8 rad/s, ±2 m, ±4 m/s); "
                            "write --range=-1,1,-4,4", _floats),
            Option("base", "the other state components (default 0)", _floats),
            Option("trajectory", "overlay an episode of the system's default controller from its task's start "
                                 "(default: none)", _nonnegative, 0.0, metavar="SECONDS"),
            Option("seed", "seed of the overlaid episode, in [0, 2^32-1] (default 0)", _seed, 0),
            Option("chunk", "about how many states per block: whole rows of the first axis, one compiled call "
                            "per process and one write to the store", _positive_int, 16384),
            Option("processes", "run as N local processes on JAX's distributed runtime, the cores shared out "
                                "(default 1; under SLURM or with EMPOWERMENT_COORDINATOR set, the processes come "
                                "from there)", _positive_int, 1, metavar="N"),
            Option("no-progress", "no progress bar on stderr", kind="flag", default=False),
            Option("out", "output folder", _folder, required=True, metavar="DIR"),
            Option("wait", "if another run holds the output folder, wait for it instead of stopping", kind="flag",
                   default=False),
            Option("force", "overwrite existing files in DIR", kind="flag", default=False),
            Option("json", "print JSON", kind="flag", default=False),
        ],
        "reproduce": [
            Option("quick", "coarse grids and short episodes (about 2 minutes)", kind="flag", default=False),
            Option("seed", "random seed, an integer in [0, 2^32-1] (default 0)", _seed, 0),
            Option("out", "output folder", _folder, required=True, metavar="DIR"),
            Option("wait", "if another run holds the output folder, wait for it instead of stopping", kind="flag",
                   default=False),
            Option("force", "overwrite existing files in DIR", kind="flag", default=False),
            Option("json", "print JSON", kind="flag", default=False),
        ],
        "systems": [Option("json", "print JSON", kind="flag", default=False)],
    }


COMMANDS = {
    "value": dict(run=cmd_value, fmt=_format_value, help="the value of a measure at one state",
                  description="Compute empowerment, kicked CEF or the controlled Lyapunov measure at one state.",
                  examples=["empowerment value pendulum --state 0,0 --json",
                            "empowerment value pendulum --state 3.14159,0 --measure kicked-cef --horizon 0.5 --dt 0.001",
                            "empowerment value my_system.py:system --state 1,0,0 --power 2 --units bits",
                            "empowerment value mujoco:pendulum --frame-skip 10 --state 0,0 --power 40"]),
    "validate": dict(run=cmd_validate, fmt=_format_validate,
                     help="check the linear response against the true nonlinear channel at one state",
                     description="Drive the true nonlinear discretized system with the linear channel's optimal "
                                 "Gaussian input and estimate the mutual information between actions and "
                                 "observations by nested Monte Carlo (empowerment.nonlinear). Prints the linear-"
                                 "response value (the measure), the nonlinear estimate with its standard error "
                                 "over independent batches, and their relative gap.",
                     examples=["empowerment validate pendulum --state 0,0 --power 1 --horizon 0.5 --dt 0.001 "
                               "--integrator euler --obs-noise 1 --process-noise 0 --json",
                               "empowerment validate pendulum --state 3.14159,0 --power 100 --samples 8192 --seed 1",
                               "empowerment validate cart-pole --state 0,0,0,0 --measure kicked-cef --dt 0.01"]),
    "control": dict(run=cmd_control, fmt=_format_control,
                    help="swing up a system with the empowerment-maximizing controller",
                    description="Run one episode of the empowerment-maximizing controller from the task's start "
                                "(hanging at rest) and report when the system reaches upright. The rule is the "
                                "paper's greedy one (eq. EmpOptAction; --rule parabola) or, where the system's "
                                "default says so (the double pendulum), the receding-horizon planner (--rule plan, "
                                "an extension: the measure summed along a plan, no reward).",
                    examples=["empowerment control pendulum --json",
                              "empowerment control pendulum --measure kicked-cef --duration 30 --seed 3",
                              "empowerment control gym:Pendulum-v1 --json            (Gymnasium steps the pendulum)",
                              "empowerment control mujoco:pendulum --out runs/mj     (MuJoCo's physics; or "
                              "mujoco:path/to/model.xml)",
                              "empowerment control double-pendulum --x0 0.005,0,0,0 --duration 20   (the planner)",
                              "empowerment control double-pendulum --rule parabola   (the paper's greedy rule)",
                              "empowerment control cart-pole --measure empowerment --rule plan --plan-horizon 2 "
                              "--plan-segments 20",
                              "empowerment control --config examples/settings.toml --seed 1   (flags override the file)"]),
    "stability": dict(run=cmd_stability, fmt=_format_stability,
                      help="can the controller hold an equilibrium? its linearized closed loop",
                      description="Linearize the closed loop of the controller (the same flags as control) at an "
                                  "equilibrium (default: upright) and report the spectral radius rho per decision "
                                  "step (rho < 1: it holds small offsets; rho > 1: it cannot hold them), the "
                                  "eigenvalues, the feedback gain da/dx and the open loop's rho.",
                      examples=["empowerment stability pendulum",
                                "empowerment stability double-pendulum --rule parabola --json",
                                "empowerment stability double-pendulum --sweep horizon=0.5,1,2 --sweep lookahead=0.1,0.4",
                                "empowerment stability cart-pole --measure empowerment --rule plan"]),
    "landscape": dict(run=cmd_landscape, fmt=_format_landscape, help="a measure over a grid of states, 2-D or more (zarr, netCDF + figure)",
                      description="Compute a measure over a 2-D grid of states, or a 2-D slice through a larger state "
                                  "with the other components at --base (default 0), as in the paper's Fig. 4. Writes "
                                  "DIR/landscape.zarr (blocks written as they finish), DIR/landscape.nc (labelled "
                                  "netCDF, where it fits in memory), DIR/landscape.png and DIR/landscape.pdf (with "
                                  "three or more axes: each pair of axes' maximum over the others). An interrupted "
                                  "run, rerun with the same command and any --processes, resumes from the store.",
                      examples=["empowerment landscape pendulum --grid 201x201 --out runs/pend",
                                "empowerment landscape pendulum --measure kicked-cef --dt 0.1 --power 40 "
                                "--process-noise 1 --trajectory 20 --out runs/cef",
                                "empowerment landscape double-pendulum --slice 0,1 --grid 101x101 --dt 0.1 --out runs/dp01",
                                "empowerment landscape double-pendulum --slice 0,1,2,3 --grid 41x41x41x41 --dt 0.1 "
                                "--power 40 --processes 2 --out runs/dp4",
                                "empowerment landscape pendulum --range=-1,1,-4,4 --grid 51x51 --out runs/zoom --force",
                                "empowerment landscape mujoco:pendulum --frame-skip 10 --grid 21x21 --out runs/mj"]),
    "reproduce": dict(run=cmd_reproduce, fmt=_format_reproduce, help="regenerate the paper's figures and a report",
                      description="Regenerate Figs. 2-5 of the paper and the validation of the linear response against the "
                                  "nonlinear channel (validation.png) into DIR, with DIR/report.md setting each figure "
                                  "beside the paper's claim and the numbers measured.",
                      examples=["empowerment reproduce --quick --out runs/quick", "empowerment reproduce --out runs/full"]),
    "systems": dict(run=cmd_systems, fmt=_format_systems, help="list the built-in systems and their parameters",
                    description="List the built-in systems, their state, action and parameters.",
                    examples=["empowerment systems", "empowerment systems --json"]),
}


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one `UsageError` line (no usage block)."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")

    def _get_values(self, action, arg_strings):
        # Python 3.11's argparse drops a "--" given as an option's value (`--measure=--`) and
        # returns [] without its type or choices ever seeing it; refuse it instead.
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def build_parser(defaults: dict[str, dict] | None = None) -> argparse.ArgumentParser:
    """The parser of every command; `defaults` (command → {dest: value}, e.g. from a TOML
    file) replace the built-in defaults, and make a required option or SYSTEM optional."""
    defaults = defaults or {}
    p = _Parser(prog="empowerment",
                description="Linear-response generalized empowerment for dynamical control systems.",
                epilog="Example: empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 "
                       "--dt 0.001 --json")
    from . import __version__

    p.add_argument("--version", action="version", version=f"empowerment {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for command, info in COMMANDS.items():
        c = sub.add_parser(command, help=info["help"], description=info["description"],
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog="examples:\n" + "".join(f"  {e}\n" for e in info["examples"]))
        given = defaults.get(command, {})
        for o in OPTIONS[command]:
            default = given.get(o.dest, o.default)
            if o.kind == "positional":
                c.add_argument(o.dest, metavar=o.metavar, help=o.help, nargs="?" if o.dest in given else None,
                               default=default)
            elif o.kind == "flag":
                c.add_argument(f"--{o.name}", dest=o.dest, action="store_true", default=default, help=o.help)
            elif o.kind == "append":
                c.add_argument(f"--{o.name}", dest=o.dest, type=o.type, action="append", default=default,
                               metavar=o.metavar, help=o.help)
            else:
                c.add_argument(f"--{o.name}", dest=o.dest, type=o.type, choices=o.choices, default=default,
                               required=o.required and o.dest not in given, metavar=o.metavar, help=o.help)
        c.add_argument("--config", type=Path, default=None, metavar="FILE.toml",
                       help="read settings from a TOML file (keys are the flag names; flags given here win)")
        loud = c.add_mutually_exclusive_group()
        loud.add_argument("--quiet", "-q", action="store_true", default=given.get("quiet", False),
                          help="print the result only: no progress, no notes")
        loud.add_argument("--verbose", "-v", action="store_true", default=given.get("verbose", False),
                          help="also print every setting used, the devices and the wall time on stderr")
        c.set_defaults(run=info["run"], fmt=info["fmt"])
    return p


# ------------------------------------------------------------------------------- TOML settings

def _config_text(value) -> str:
    """A TOML value as the text its command-line flag takes: lists comma-separated, a matrix
    (list of lists) with rows separated by ';'."""
    if isinstance(value, list):
        if value and all(isinstance(v, list) for v in value):
            return ";".join(",".join(str(x) for x in row) for row in value)
        return ",".join(str(v) for v in value)
    return str(value)


def _load_config(path: Path, command: str) -> tuple[dict, dict]:
    """Settings for `command` from a TOML file: `(shared, own)`, the top-level keys (shared by
    every command) and those of a table named after the command (e.g. `[control]`), which win.
    Keys are flag names without the dashes (`obs-noise` or `obs_noise`)."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise UsageError(f"--config file not found: {path}") from None
    except OSError as exc:
        raise UsageError(f"--config {path} cannot be read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"--config {path} is not valid TOML (UTF-8): {exc}") from None
    except (ValueError, RecursionError) as exc:  # an integer of > 4300 digits, arrays nested thousands deep
        raise UsageError(f"--config {path} cannot be read as settings: {type(exc).__name__}: "
                         f"{str(exc).splitlines()[0][:200]}") from None
    shared = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = [k for k, v in data.items() if isinstance(v, dict) and k not in COMMANDS]
    if tables:
        raise UsageError(f"--config {path}: [{tables[0]}] is not a command; tables are named after commands "
                         f"({', '.join(COMMANDS)}) and {tables[0]!r} takes one value, not a table")
    own = data.get(command, {})
    if not isinstance(own, dict):
        raise UsageError(f"--config {path}: [{command}] must be a table")
    return shared, own


def _convert(option: Option, key: str, value, path: Path):
    """A TOML value through the same parser as its flag."""
    if option.kind == "flag":
        if not isinstance(value, bool):
            raise UsageError(f"--config {path}: {key} must be true or false, got {value!r}")
        return value
    if option.kind == "append":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise UsageError(f"--config {path}: {key} must be a list of strings like [\"horizon=0.5,1\"]")
        try:
            return [option.type(v) for v in value]
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--config {path}: {key}: {exc}") from None
    if isinstance(value, dict):
        raise UsageError(f"--config {path}: {key} must be a value, not a table")
    if isinstance(value, list) and option.type not in _LIST_TYPES:
        raise UsageError(f"--config {path}: {key} takes one value, not a list")
    if option.dest == "system" and isinstance(value, str):
        value = _relative_to_config(value, path)
    text = _config_text(value)
    try:
        converted = option.type(text) if option.type is not None else text
    except (argparse.ArgumentTypeError, ValueError) as exc:
        raise UsageError(f"--config {path}: {key}: {exc}") from None
    if option.choices is not None and converted not in option.choices:
        raise UsageError(f"--config {path}: {key} must be one of {', '.join(map(str, option.choices))}, "
                         f"got {converted!r}")
    return converted


def _relative_to_config(system: str, path: Path) -> str:
    """A `file.py:object` SYSTEM named in a config file, its relative path taken from the
    config file's folder (not the working directory)."""
    if ":" not in system or not system.split(":", 1)[0].endswith(".py"):
        return system
    file, name = system.split(":", 1)
    if Path(file).is_absolute():
        return system
    return f"{Path(path).parent / file}:{name}"


def config_defaults(path: Path, command: str) -> dict[str, dict]:
    """The settings of a TOML file as parser defaults for `command`: top-level keys apply to
    every command that takes them (a typo no command takes is refused), the command's own
    table (e.g. `[control]`) wins and may hold only the command's options."""
    shared, own = _load_config(path, command)
    options = {o.dest: o for o in OPTIONS[command] + VERBOSITY_OPTIONS}
    anywhere = {o.dest for opts in OPTIONS.values() for o in opts} | {"config", "quiet", "verbose"}
    for key in shared:
        if key.replace("-", "_") not in anywhere:
            raise UsageError(f"--config {path}: unknown setting {key!r} (no command takes it)")
    values = {}
    for key, value in {**{k: v for k, v in shared.items() if k.replace("-", "_") in options}, **own}.items():
        option = options.get(key.replace("-", "_"))
        if option is None:
            allowed = ", ".join(sorted(o.name for o in OPTIONS[command]))
            raise UsageError(f"--config {path}: unknown setting {key!r} for this command; allowed: {allowed}")
        values[option.dest] = _convert(option, key, value, path)
    return {command: values}


def _file_defaults(argv: list[str]) -> dict[str, dict]:
    """If `--config FILE` is among `argv`, its settings as parser defaults for the command."""
    pre = _Parser(prog="empowerment", add_help=False)  # its errors are one UsageError line too
    pre.add_argument("--config", type=Path, default=None)
    known, _ = pre.parse_known_args(argv)
    if known.config is None:
        return {}
    command = next((t for t in argv if not t.startswith("-")), None)  # the first word is the command
    if command not in COMMANDS:
        raise UsageError(f"--config needs a command ({', '.join(COMMANDS)})")
    return config_defaults(known.config, command)


OPTIONS = _options()
#: --quiet and --verbose, which every command takes (as flags, or keys of a config file).
VERBOSITY_OPTIONS = [Option("quiet", "results only", kind="flag"), Option("verbose", "more detail", kind="flag")]
#: The flag types that read a comma-separated list, so a TOML list may stand for them.
_LIST_TYPES = (_floats, _noise, _indices, _grid, _pair)


def _one_line(exc: BaseException) -> str:
    """An exception's message as one line (a simulator's multi-line message joined)."""
    return " ".join(part.strip() for part in str(exc).splitlines() if part.strip())


def main(argv: list[str] | None = None) -> int:
    from . import distributed
    from .devices import use_cpu_cores

    try:
        in_group = distributed.initialize()  # one of several processes (launched, SLURM): joins them
    except Exception as exc:
        print(f"empowerment: error: cannot join the distributed run: {_one_line(exc)}", file=sys.stderr)
        return EXIT_RUNTIME
    if not in_group:
        use_cpu_cores()
    import jax

    jax.config.update("jax_enable_x64", True)
    from ._checks import EmpowermentError
    from .outputs import OutputWriteError

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(_file_defaults(argv)).parse_args(argv)
        if getattr(args, "system", "") is None:
            raise UsageError("the following arguments are required: SYSTEM (on the command line or in --config)")
    except UsageError as exc:
        print(f"empowerment: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    _VERBOSITY["level"] = -1 if args.quiet else (1 if args.verbose else 0)
    if args.quiet and args.verbose:
        print("empowerment: error: --quiet and --verbose exclude each other", file=sys.stderr)
        return EXIT_USAGE
    start = time.perf_counter()
    if getattr(args, "processes", 1) > 1 and not in_group:
        cores = os.cpu_count() or 1
        if args.processes > cores:
            print(f"empowerment {args.command}: error: --processes {args.processes} is more than this machine's "
                  f"{cores} cores; on a cluster start one process per task (srun, or EMPOWERMENT_* variables)",
                  file=sys.stderr)
            return EXIT_USAGE
        # Launch N copies of this command line; they join one another (distributed.initialize).
        try:
            return distributed.launch(argv, args.processes)
        except KeyboardInterrupt:  # the processes are stopped; the store keeps their finished blocks
            print(f"empowerment {args.command}: interrupted; rerun the same command to resume", file=sys.stderr)
            return EXIT_RUNTIME
    try:
        result = args.run(args)
    except OutputWriteError as exc:  # the file system refused a write (full, read-only, no permission)
        print(f"empowerment {args.command}: error: {_one_line(exc)}; rerun the same command to complete the "
              "outputs", file=sys.stderr)
        return EXIT_RUNTIME
    except (UsageError, EmpowermentError) as exc:
        if jax.process_index() == 0:  # in a distributed run every process has the same input: one reports
            print(f"empowerment {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # the file system refused a read or a write: not the user's input
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"empowerment {args.command}: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_RUNTIME
    except MemoryError:
        print(f"empowerment {args.command}: error: out of memory; use a coarser grid, fewer samples or a shorter "
              "horizon", file=sys.stderr)
        return EXIT_RUNTIME
    except Exception as exc:  # a failure of ours: one line, the traceback on request
        if os.environ.get("EMPOWERMENT_DEBUG"):
            raise
        print(f"empowerment {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(rerun with EMPOWERMENT_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        print(f"empowerment {args.command}: interrupted; rerun the same command to start again "
              "(a landscape resumes from its finished chunks)", file=sys.stderr)
        sys.stderr.flush()
        # Leave at once: the interpreter's teardown under an interrupted XLA compile segfaulted
        # (exit -11 after this line). Every file is written atomically, so nothing half-written stays.
        os._exit(EXIT_RUNTIME)
    if args.config is not None:
        result["config_file"] = str(args.config)
    if _VERBOSITY["level"] >= 1:
        note(f"{args.command}: devices {', '.join(str(d) for d in jax.devices())}; "
             f"wall {time.perf_counter() - start:.2f} s", level=1)
        if "settings" in result:
            note(f"{args.command}: settings {json.dumps(result['settings'], default=str)}", level=1)
    if jax.process_index() != 0:  # the other processes of a distributed run: process 0 reports
        return 0
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(args.fmt(result))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
