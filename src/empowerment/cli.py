"""The `empowerment` command line: argument parsing over the public functions, no logic of its own.

    empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 --dt 0.001 --json
    empowerment systems
    empowerment landscape pendulum --grid 201x201 --out runs/pend
    empowerment control pendulum --out runs/swing
    empowerment reproduce --quick --out runs/quick
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import time
import tomllib
from pathlib import Path

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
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


def _noise(text: str):
    """A scalar variance, or a covariance matrix as rows separated by ';' (e.g. '1,0;0,2')."""
    rows = [r for r in text.split(";") if r.strip()]
    if len(rows) <= 1 and "," not in text:
        return _number(text)
    mat = [_floats(r) for r in rows]
    if len({len(r) for r in mat}) != 1:
        raise argparse.ArgumentTypeError(f"matrix rows must have equal length, got {text!r}")
    return mat


def load_system(spec: str):
    """A built-in system by name, `path/to/file.py:object` (a system or a zero-argument
    function returning one), `gym:ENV_ID` (the environment's matching model) or
    `mujoco:MODEL` (a shipped MJCF model's name or a model file, as a black box)."""
    from . import systems

    if spec.startswith("gym:"):
        from .adapters import gym

        return gym.matching_model(spec[len("gym:"):])
    if spec.startswith("mujoco:"):
        from .adapters import mujoco

        return mujoco.load(spec[len("mujoco:"):])
    if ":" in spec and spec.split(":", 1)[0].endswith(".py"):
        path, name = spec.split(":", 1)
        file = Path(path)
        if not file.is_file():
            raise UsageError(f"SYSTEM file not found: {path}")
        module_spec = importlib.util.spec_from_file_location(file.stem, file)
        module = importlib.util.module_from_spec(module_spec)
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # the user's file failed to import
            raise UsageError(f"could not import {path}: {type(exc).__name__}: {exc}") from None
        if not hasattr(module, name):
            raise UsageError(f"{path} has no object named {name!r}")
        obj = getattr(module, name)
        if callable(obj) and not isinstance(obj, (systems.ControlSystem, systems.DiscreteSystem, systems.BlackBoxSystem)):
            obj = obj()
        if not isinstance(obj, (systems.ControlSystem, systems.DiscreteSystem, systems.BlackBoxSystem)):
            raise UsageError(f"{spec} is a {type(obj).__name__}, not a ControlSystem, DiscreteSystem or BlackBoxSystem")
        return obj
    if spec not in systems.names():
        raise UsageError(f"unknown SYSTEM {spec!r}; built-in systems: {', '.join(systems.names())}, "
                         "or give path/to/file.py:object")
    return systems.get(spec)


def _discrete(system, dt, integrator):
    import empowerment as emp

    if isinstance(system, emp.ControlSystem):
        return emp.discretize(system, dt=dt, method=integrator)
    if dt is not None and abs(dt - system.dt) > 1e-12 * system.dt:
        raise UsageError(f"--dt {dt} differs from the discrete system's own step dt = {system.dt}")
    return system


def cmd_value(args) -> dict:
    import numpy as np

    import empowerment as emp

    system = load_system(args.system)
    dt = args.dt if args.dt is not None else (None if not isinstance(system, emp.ControlSystem) else 1e-3)
    dsys = _discrete(system, dt, args.integrator)
    T_e = emp._checks.steps_from_seconds("--horizon", args.horizon, dsys.dt)
    T_a, delta_T = emp.named_window(args.measure, T_e)
    if len(args.state) != dsys.state_dim:
        raise UsageError(f"--state needs {dsys.state_dim} comma-separated values for {dsys.name} "
                         f"({', '.join(dsys.state_names)}), got {len(args.state)}")
    start = time.perf_counter()
    value = emp.generalized_empowerment(
        dsys, np.array(args.state), T_e=T_e, T_a=T_a, delta_T=delta_T, power=args.power,
        obs_noise=np.array(args.obs_noise), process_noise=np.array(args.process_noise), units=args.units,
    )
    value = float(value)
    return {
        "value": value,
        "units": args.units,
        "measure": args.measure,
        "system": dsys.name,
        "state": dict(zip(dsys.state_names, args.state)),
        "state_units": dict(zip(dsys.state_names, dsys.state_units)),
        "settings": {
            "horizon_s": args.horizon, "dt_s": dsys.dt, "integrator": dsys.integrator,
            "T_e": T_e, "T_a": T_a, "delta_T": delta_T, "power": args.power,
            "power_units": f"({dsys.action_units or 'action'})^2 s", "obs_noise": args.obs_noise,
            "process_noise": args.process_noise, "observation": np.asarray(dsys.observation).tolist(),
        },
        "wall_s": time.perf_counter() - start,
        "version": emp.__version__,
    }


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
        out[name] = {
            "kind": type(s).__name__, "description": s.description,
            "state": [f"{n} [{u}]" if u else n for n, u in zip(s.state_names, s.state_units)],
            "action_dim": s.action_dim, "action_bound": s.action_bound,
            "action_units": s.action_units,
            "params": {k: float(np.asarray(v)) for k, v in params.items()} if isinstance(params, dict) else str(params),
        }
    return out


def _controller_changes(args) -> dict:
    return {k: getattr(args, k) for k in ("measure", "horizon", "dt", "power", "lookahead", "rule", "sim_noise",
                                          "catch") if getattr(args, k, None) is not None}


def _control_simulator(args) -> dict:
    """`control gym:ENV` / `control mujoco:MODEL`: the simulator itself is the plant."""
    import numpy as np

    import empowerment as emp
    from . import systems

    prefix, name = args.system.split(":", 1)
    x0 = None if args.x0 is None else np.array(args.x0)
    if prefix == "gym":
        from .adapters import gym as adapter

        system = adapter.matching_model(name)  # names and units of the env's state, for the outputs
        builtin = adapter.BUILTIN[adapter._env_id(name)]
    else:
        from .adapters import mujoco as adapter

        system = adapter.load(name)
        builtin = adapter.builtin_name(name)
    episode, result = adapter.run_controller(name, changes=_controller_changes(args), duration=args.duration,
                                             seed=args.seed, x0=x0)
    result.setdefault("system", args.system)
    result.setdefault("duration_s", args.duration)
    result.setdefault("seed", args.seed)
    result.setdefault("version", emp.__version__)
    if args.out is not None:
        from .experiments import episodes

        # The animation draws the matching built-in system, in its own coordinates.
        animate_as = None
        if builtin is not None:
            states = (adapter.to_builtin(name, episode.states) if prefix == "gym"
                      else np.asarray(episode.states)[:, :systems.get(builtin).state_dim])
            animate_as = (systems.get(builtin), episode._replace(states=states))
        files = episodes.write_episode(system, episode, result, {"controller": result["settings"],
                                       "x0": result.get("x0"), "duration_s": args.duration, "seed": args.seed},
                                       args.out, force=args.force, animate_as=animate_as)
        result["files"] = [str(f) for f in files]
    return result


def cmd_control(args) -> dict:
    import jax
    import numpy as np

    import empowerment as emp
    from empowerment import control

    if args.system.startswith(("gym:", "mujoco:")):
        return _control_simulator(args)
    system = load_system(args.system)
    if not isinstance(system, emp.ControlSystem):
        raise UsageError("control needs a continuous-time system (a ControlSystem), gym:ENV or mujoco:MODEL")
    ctl = control.default_controller(system.name, **_controller_changes(args))
    if args.x0 is not None:
        x0 = np.array(args.x0)
    elif system.name in control.HANGING:
        x0 = np.array(control.HANGING[system.name])
    else:
        raise UsageError(f"give --x0 for {system.name!r} (no built-in hanging state)")
    if x0.shape != (system.state_dim,):
        raise UsageError(f"--x0 needs {system.state_dim} values ({', '.join(system.state_names)}), got {x0.size}")
    start = time.perf_counter()
    episode = control.run_episode(system, x0, ctl, duration=args.duration, seed=args.seed)
    jax.block_until_ready(episode)
    wall = time.perf_counter() - start
    result = control.summarize(system, episode, ctl) if system.name in control.GOAL_TOLERANCE else \
        control.episode_metrics(episode, np.zeros(len(episode.times), bool), ctl.decision_dt)
    result.update({"system": system.name, "x0": x0.tolist(), "duration_s": args.duration, "seed": args.seed,
                   "wall_s": wall, "settings": ctl.settings(), "version": emp.__version__})
    if args.out is not None:
        from .experiments import episodes

        files = episodes.write_episode(system, episode, result, {"controller": ctl.settings(), "x0": x0.tolist(),
                                       "duration_s": args.duration, "seed": args.seed}, args.out, force=args.force)
        result["files"] = [str(f) for f in files]
    return result


def _grid(text: str) -> tuple[int, int]:
    parts = text.lower().replace("×", "x").replace(",", "x").split("x")
    try:
        sizes = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a grid like 201x201, got {text!r}") from None
    if len(sizes) == 1:
        sizes = sizes * 2
    if len(sizes) != 2 or min(sizes) < 2:
        raise argparse.ArgumentTypeError(f"expected two sizes >= 2 like 201x201, got {text!r}")
    return sizes


def _pair(text: str) -> tuple[int, int]:
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two state indices like 0,1, got {text!r}") from None
    if len(vals) != 2:
        raise argparse.ArgumentTypeError(f"expected two state indices like 0,1, got {text!r}")
    return vals


def cmd_landscape(args) -> dict:
    from .experiments import landscapes

    system = load_system(args.system)
    ranges = None
    if args.range is not None:
        if len(args.range) != 4:
            raise UsageError(f"--range needs four values lo1,hi1,lo2,hi2, got {len(args.range)}")
        ranges = (args.range[:2], args.range[2:])
    return landscapes.run_landscape(
        system, args.out, force=args.force, progress=not args.no_progress, trajectory_s=args.trajectory,
        seed=args.seed, measure=args.measure, axes=args.slice, ranges=ranges, grid=args.grid,
        base_state=args.base, horizon=args.horizon, dt=args.dt, integrator=args.integrator, power=args.power,
        obs_noise=args.obs_noise, process_noise=args.process_noise, units=args.units, chunk_size=args.chunk)


def _format_landscape(r: dict) -> str:
    at = ", ".join(f"{k}={v:.3g}" for k, v in r["argmax"].items())
    return (f"{r['measure']} landscape of {r['system']} on {r['grid'][0]}x{r['grid'][1]}: "
            f"max {r['max']:.4g} {r['units']} at ({at}), min {r['min']:.4g} {r['units']} "
            f"[{r['wall_s']:.1f} s]; wrote {', '.join(r['files'])}")


def cmd_reproduce(args) -> dict:
    from .experiments import reproduce

    return reproduce.reproduce(args.out, quick=args.quick, force=args.force, seed=args.seed)


def _format_reproduce(r: dict) -> str:
    return (f"reproduced {', '.join(r['figures'])} in {r['wall_s']:.1f} s"
            f"{' (--quick)' if r['quick'] else ''}; report: {r['report']}")


def _format_control(r: dict) -> str:
    reached = "never" if r["reached_at_s"] is None else f"at {r['reached_at_s']:.2f} s"
    return (f"{r['system']}: upright {reached}, held {r['held_s']:.2f} s, mean |a| over the last 5 s "
            f"{r['mean_abs_action_last_5s']:.3g}  [{r['settings']['measure']}, {r['duration_s']:g} s episode, "
            f"seed {r['seed']}, {r['wall_s']:.2f} s wall]")


def _format_systems(r: dict) -> str:
    lines = []
    for name, s in r.items():
        if not isinstance(s, dict):  # e.g. config_file
            continue
        lines.append(f"{name}: {s['description']}")
        lines.append(f"    state: {', '.join(s['state'])}; action: {s['action_dim']} "
                     f"[{s['action_units']}], bound {s['action_bound']}")
        lines.append(f"    params: {s['params']}")
    return "\n".join(lines)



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
    shared = {k: v for k, v in data.items() if not isinstance(v, dict)}
    own = data.get(command, {})
    if not isinstance(own, dict):
        raise UsageError(f"--config {path}: [{command}] must be a table")
    return shared, own


def _apply_config(subparser: argparse.ArgumentParser, shared: dict, own: dict, path: Path) -> None:
    """Make the file's settings the subcommand's defaults, so flags given on the command line
    still override them. Each value goes through the same parser its flag uses. A top-level
    key the command does not take is skipped (it is for another command); an unknown key in the
    command's own table is an error."""
    actions = {a.dest: a for a in subparser._actions if a.dest not in ("help", "config")}
    defaults = {}
    settings = {**{k: v for k, v in shared.items() if k.replace("-", "_") in actions}, **own}
    for key, value in settings.items():
        dest = key.replace("-", "_")
        action = actions.get(dest)
        if action is None:
            allowed = ", ".join(sorted(d.replace("_", "-") for d in actions))
            raise UsageError(f"--config {path}: unknown setting {key!r} for this command; allowed: {allowed}")
        if isinstance(action, argparse._StoreTrueAction):
            if not isinstance(value, bool):
                raise UsageError(f"--config {path}: {key} must be true or false, got {value!r}")
            defaults[dest] = value
            continue
        text = _config_text(value)
        try:
            converted = action.type(text) if action.type is not None else text
        except (argparse.ArgumentTypeError, ValueError) as exc:
            raise UsageError(f"--config {path}: {key}: {exc}") from None
        if action.choices is not None and converted not in action.choices:
            raise UsageError(f"--config {path}: {key} must be one of {', '.join(map(str, action.choices))}, "
                             f"got {converted!r}")
        defaults[dest] = converted
        action.required = False  # the file provides it
        if action.nargs is None and not action.option_strings:
            action.nargs = "?"  # a positional (SYSTEM) given by the file may be left out on the line
    subparser.set_defaults(**defaults)


def _config_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None, metavar="FILE.toml",
                        help="read settings from a TOML file (keys are the flag names; flags given here win)")


def build_parser() -> argparse.ArgumentParser:
    from .measures import MEASURES

    p = argparse.ArgumentParser(
        prog="empowerment",
        description="Linear-response generalized empowerment for dynamical control systems.",
        epilog="Example: empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 --dt 0.001 --json",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    v = sub.add_parser(
        "value", help="the value of a measure at one state",
        description="Compute empowerment, kicked CEF or the controlled Lyapunov measure at one state.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
               "  empowerment value pendulum --state 0,0 --json\n"
               "  empowerment value pendulum --state 3.14159,0 --measure kicked-cef --horizon 0.5 --dt 0.001\n"
               "  empowerment value my_system.py:system --state 1,0,0 --power 2 --units bits\n",
    )
    v.add_argument("system", metavar="SYSTEM", help="a built-in name (see `empowerment systems`) or path/to/file.py:object")
    v.add_argument("--state", type=_floats, required=True, help="the state, comma-separated (e.g. 0.0,0.0)")
    v.add_argument("--measure", choices=MEASURES, default="empowerment", help="which measure (default: empowerment)")
    v.add_argument("--horizon", type=_number, default=0.5, help="t_e, the horizon in seconds (default 0.5)")
    v.add_argument("--dt", type=_number, default=None, help="time step Δt in seconds (default 0.001 for continuous systems)")
    v.add_argument("--integrator", choices=("rk4", "euler"), default="rk4", help="discretization (default rk4)")
    v.add_argument("--power", type=_number, default=1.0, help="action energy budget P = ∫|a|² dt (default 1)")
    v.add_argument("--obs-noise", type=_noise, default=1.0, help="observation-noise variance, or a covariance '1,0;0,1' (default 1)")
    v.add_argument("--process-noise", type=_noise, default=0.0, help="process-noise (Wiener) intensity, or a covariance (default 0)")
    v.add_argument("--units", choices=("nats", "bits"), default="nats", help="information units (default nats)")
    v.add_argument("--json", action="store_true", help="print JSON with every setting used")
    _config_option(v)
    v.set_defaults(run=cmd_value, fmt=_format_value)

    c = sub.add_parser(
        "control", help="swing up a system with the empowerment-maximizing controller",
        description="Run one episode of the greedy empowerment-maximizing controller (eq. EmpOptAction) "
                    "from the hanging state and report when the system reaches upright.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
               "  empowerment control pendulum --json\n"
               "  empowerment control pendulum --measure kicked-cef --duration 30 --seed 3\n"
               "  empowerment control gym:Pendulum-v1 --json            (Gymnasium steps the pendulum)\n"
               "  empowerment control mujoco:pendulum --out runs/mj     (MuJoCo's physics; or mujoco:path/to/model.xml)\n"
               "  empowerment control --config examples/settings.toml --seed 1   (flags override the file)\n",
    )
    c.add_argument("system", metavar="SYSTEM",
                   help="a built-in name, path/to/file.py:object, gym:Pendulum-v1, gym:Acrobot-v1 or mujoco:MODEL")
    c.add_argument("--measure", choices=MEASURES, default=None, help="the measure to climb (default: the system's)")
    c.add_argument("--duration", type=_number, default=30.0, help="episode length in seconds (default 30)")
    c.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    c.add_argument("--x0", type=_floats, default=None, help="initial state (default: hanging at rest)")
    c.add_argument("--horizon", type=_number, default=None, help="t_e of the measure [s]")
    c.add_argument("--dt", type=_number, default=None, help="Δt of the measure's discretization [s]")
    c.add_argument("--power", type=_number, default=None, help="action energy budget P of the measure")
    c.add_argument("--lookahead", type=_number, default=None, help="Δt', how long a candidate is held before scoring [s]")
    c.add_argument("--rule", choices=("grid", "parabola", "gradient"), default=None, help="candidate rule")
    c.add_argument("--sim-noise", dest="sim_noise", type=_number, default=None, help="process-noise intensity of the true plant")
    c.add_argument("--catch", choices=("lqr",), default=None,
                   help="optional extension, not the paper's rule: a clipped LQR takes over inside its estimated "
                        "region of attraction around upright (built-in systems only; see empowerment.catch)")
    c.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write episode.nc, episode.json, episode.png/.pdf and episode.gif into DIR")
    c.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    c.add_argument("--json", action="store_true", help="print JSON with every setting used")
    _config_option(c)
    c.set_defaults(run=cmd_control, fmt=_format_control)

    la = sub.add_parser(
        "landscape", help="a measure over a 2-D grid of states (netCDF + figure)",
        description="Compute a measure over a 2-D grid of states, or a 2-D slice through a larger state with the "
                    "other components at --base (default 0), as in the paper's Fig. 4. Writes DIR/landscape.nc "
                    "(labelled netCDF), DIR/landscape.png and DIR/landscape.pdf. Finished chunks are kept in "
                    "DIR/.partial.npz: an interrupted run, rerun with the same command, resumes from them.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
               "  empowerment landscape pendulum --grid 201x201 --out runs/pend\n"
               "  empowerment landscape pendulum --measure kicked-cef --dt 0.1 --power 40 --process-noise 1 "
               "--trajectory 20 --out runs/cef\n"
               "  empowerment landscape double-pendulum --slice 0,1 --grid 101x101 --dt 0.1 --out runs/dp01\n"
               "  empowerment landscape pendulum --range=-1,1,-4,4 --grid 51x51 --out runs/zoom --force\n",
    )
    la.add_argument("system", metavar="SYSTEM", help="a built-in name or path/to/file.py:object")
    la.add_argument("--measure", choices=MEASURES, default="empowerment", help="which measure (default: empowerment)")
    la.add_argument("--grid", type=_grid, default=(201, 201), help="points per axis, e.g. 201x201 (default)")
    la.add_argument("--slice", type=_pair, default=(0, 1), help="the two state indices spanned (default 0,1)")
    la.add_argument("--range", type=_floats, default=None,
                    help="lo1,hi1,lo2,hi2 in state units (default ±π rad, ±8 rad/s, ±2 m, ±4 m/s); "
                         "write --range=-1,1,-4,4")
    la.add_argument("--base", type=_floats, default=None, help="the other state components (default 0)")
    la.add_argument("--horizon", type=_number, default=0.5, help="t_e [s] (default 0.5)")
    la.add_argument("--dt", type=_number, default=None, help="Δt [s] (default 0.001 for continuous systems)")
    la.add_argument("--integrator", choices=("rk4", "euler"), default="rk4", help="discretization (default rk4)")
    la.add_argument("--power", type=_number, default=1.0, help="action energy budget P (default 1)")
    la.add_argument("--obs-noise", type=_noise, default=1.0, help="observation-noise variance (default 1)")
    la.add_argument("--process-noise", type=_noise, default=0.0, help="process-noise intensity (default 0)")
    la.add_argument("--units", choices=("nats", "bits"), default="nats", help="information units (default nats)")
    la.add_argument("--trajectory", type=_number, default=0.0, metavar="SECONDS",
                    help="overlay an episode of the system's default controller from hanging (default: none)")
    la.add_argument("--seed", type=int, default=0, help="seed of the overlaid episode (default 0)")
    la.add_argument("--chunk", type=int, default=2048, help="states per compiled call and per saved chunk")
    la.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    la.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    la.add_argument("--force", action="store_true", help="overwrite existing files in DIR")
    la.add_argument("--json", action="store_true", help="print JSON")
    _config_option(la)
    la.set_defaults(run=cmd_landscape, fmt=_format_landscape)

    r = sub.add_parser(
        "reproduce", help="regenerate the paper's figures and a report",
        description="Regenerate Figs. 2-5 of the paper into DIR, with DIR/report.md setting each figure beside "
                    "the paper's claim and the numbers measured.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  empowerment reproduce --quick --out runs/quick\n  empowerment reproduce --out runs/full\n",
    )
    r.add_argument("--quick", action="store_true", help="coarse grids and short episodes (under 2 minutes)")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    r.add_argument("--force", action="store_true", help="overwrite existing files in DIR")
    r.add_argument("--json", action="store_true", help="print JSON")
    _config_option(r)
    r.set_defaults(run=cmd_reproduce, fmt=_format_reproduce)

    s = sub.add_parser("systems", help="list the built-in systems and their parameters",
                       description="List the built-in systems, their state, action and parameters.",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  empowerment systems\n  empowerment systems --json\n")
    s.add_argument("--json", action="store_true", help="print JSON")
    _config_option(s)
    s.set_defaults(run=cmd_systems, fmt=_format_systems)
    return p


def _settings_from_file(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """If `--config FILE` is among `argv`, load it into the chosen subcommand's defaults."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", type=Path, default=None)
    known, _ = pre.parse_known_args(argv)
    if known.config is None:
        return
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = next((t for t in argv if t in subparsers.choices), None)
    if command is None:
        raise UsageError("--config needs a command (value, control, landscape, reproduce, systems)")
    shared, own = _load_config(known.config, command)
    known_anywhere = {a.dest for sp in subparsers.choices.values() for a in sp._actions}
    typos = [k for k in shared if k.replace("-", "_") not in known_anywhere]
    if typos:
        raise UsageError(f"--config {known.config}: unknown setting {typos[0]!r} (no command takes it)")
    _apply_config(subparsers.choices[command], shared, own, known.config)


def main(argv: list[str] | None = None) -> int:
    from .landscape import use_cpu_cores

    use_cpu_cores()
    import jax

    jax.config.update("jax_enable_x64", True)
    from ._checks import EmpowermentError

    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        _settings_from_file(parser, argv)
    except UsageError as exc:
        print(f"empowerment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    args = parser.parse_args(argv)  # exits with code 2 on malformed input
    try:
        result = args.run(args)
    except (UsageError, EmpowermentError) as exc:
        print(f"empowerment {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if getattr(args, "config", None) is not None:
        result["config_file"] = str(args.config)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(args.fmt(result))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
