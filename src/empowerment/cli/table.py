"""Every command in one entry: its options, the function that runs it, the function that prints
its result, its help and its examples. argparse, the TOML settings and `main` read this table.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from ..experiments.landscape_files import BLOCK_STATES
from ..nonlinear import DEFAULT_BATCHES, DEFAULT_NOISE_PATHS, DEFAULT_SAMPLES
from . import commands, formatting, options, values
from .options import Option


@dataclasses.dataclass(frozen=True)
class Command:
    """One command: `options` in the order --help lists them, `run(args, reporter)` → the result
    dict, `format(result)` → the text printed without --json."""

    help: str
    description: str
    examples: tuple[str, ...]
    options: tuple[Option, ...]
    run: Callable
    format: Callable[[dict], str]


_VALUE_DT = "time step Δt in seconds (default 0.001 for continuous systems)"

VALUE = Command(
    help="the value of a measure at one state",
    description="Compute empowerment, kicked CEF or the controlled Lyapunov measure at one state.",
    examples=("empowerment value pendulum --state 0,0 --json",
              "empowerment value pendulum --state 3.14159,0 --measure kicked-cef --horizon 0.5 --dt 0.001",
              "empowerment value my_system.py:system --state 1,0,0 --power 2 --units bits",
              "empowerment value mujoco:pendulum --frame-skip 10 --state 0,0 --power 40"),
    options=(options.system(options.ANY_SYSTEM), options.STATE, *options.measure(_VALUE_DT), options.JSON_SETTINGS),
    run=commands.value, format=formatting.value)

VALIDATE = Command(
    help="check the linear response against the true nonlinear channel at one state",
    description="Drive the true nonlinear discretized system with the linear channel's optimal Gaussian input and "
                "estimate the mutual information between actions and observations by nested Monte Carlo "
                "(empowerment.nonlinear). Prints the linear-response value (the measure), the nonlinear estimate "
                "with its standard error over independent batches, and their relative gap.",
    examples=("empowerment validate pendulum --state 0,0 --power 1 --horizon 0.5 --dt 0.001 --integrator euler "
              "--obs-noise 1 --process-noise 0 --json",
              "empowerment validate pendulum --state 3.14159,0 --power 100 --samples 8192 --seed 1",
              "empowerment validate cart-pole --state 0,0,0,0 --measure kicked-cef --dt 0.01"),
    options=(
        options.system("a built-in name, path/to/file.py:object or gym:ENV (a JAX model; not mujoco:)"),
        options.STATE,
        *options.measure(_VALUE_DT, frame_skip=False),
        Option("samples", "N, input sequences drawn in all (default 4096)", values.positive_int, DEFAULT_SAMPLES),
        Option("batches", "independent batches the N samples are split into, for the standard error (default 8)",
               values.positive_int, DEFAULT_BATCHES),
        Option("noise-paths", "K, process-noise paths averaged in p(y|a) (with --process-noise; default 16)",
               values.positive_int, DEFAULT_NOISE_PATHS),
        options.SEED,
        options.JSON_SETTINGS),
    run=commands.validate, format=formatting.validate)

CONTROL = Command(
    help="swing up a system with the empowerment-maximizing controller",
    description="Run one episode of the empowerment-maximizing controller from the task's start (hanging at rest) "
                "and report when the system reaches upright. The rule is the paper's greedy one (eq. EmpOptAction; "
                "--rule parabola), the receding-horizon planner (--rule plan, an extension: the measure summed "
                "along a 2 s plan, no reward) or, the double pendulum's default, the whole-trajectory rule (--rule "
                "trajectory, an extension: the measure summed along a 45 s window by IPOPT, re-solved from the "
                "measured state, no reward; minutes per episode, needs empowerment[plan]).",
    examples=("empowerment control pendulum --json",
              "empowerment control pendulum --measure kicked-cef --duration 30 --seed 3",
              "empowerment control gym:Pendulum-v1 --json            (Gymnasium steps the pendulum)",
              "empowerment control mujoco:pendulum --out runs/mj     (MuJoCo's physics; or mujoco:path/to/model.xml)",
              "empowerment control double-pendulum --duration 60 --json   (swing-up and hold; 7.5-10.6 min on 2 cores)",
              "empowerment control double-pendulum --rule plan --x0 0.005,0,0,0 --duration 20   (the planner)",
              "empowerment control double-pendulum --rule parabola   (the paper's greedy rule: Fig. 4's traversal)",
              "empowerment control cart-pole --measure empowerment --rule plan --plan-horizon 2 --plan-segments 20",
              "empowerment control --config examples/settings.toml --seed 1   (flags override the file)"),
    options=(
        options.system("a built-in name, path/to/file.py:object, gym:Pendulum-v1, gym:Acrobot-v1 or mujoco:MODEL"),
        Option("duration", "episode length in seconds (default 30)", values.number, 30.0),
        options.SEED,
        Option("x0", "initial state (default: the task's start, hanging at rest)", values.floats),
        *options.CONTROLLER,
        options.SIM_NOISE,
        options.CATCH,
        *options.outputs("write episode.nc, episode.json, episode.png/.pdf and episode.gif into DIR",
                         "overwrite existing files in --out", required=False),
        options.JSON_SETTINGS),
    run=commands.control, format=formatting.control)

STABILITY = Command(
    help="can the controller hold an equilibrium? its linearized closed loop",
    description="Linearize the closed loop of the controller (the same flags as control) at an equilibrium "
                "(default: upright) and report the spectral radius rho per decision step (rho < 1: it holds small "
                "offsets; rho > 1: it cannot hold them), the eigenvalues, the feedback gain da/dx and the open "
                "loop's rho.",
    examples=("empowerment stability pendulum",
              "empowerment stability double-pendulum --rule parabola --json",
              "empowerment stability double-pendulum --sweep horizon=0.5,1,2 --sweep lookahead=0.1,0.4",
              "empowerment stability cart-pole --measure empowerment --rule plan"),
    options=(
        options.system("a built-in name, path/to/file.py:object or gym:ENV (a JAX model)"),
        Option("at", "the equilibrium, comma-separated (default: the task's goal, upright)", values.floats),
        *options.CONTROLLER,
        Option("sweep", "sweep a controller setting, NAME=V1,V2,... (repeat for a grid), e.g. --sweep "
                        "horizon=0.5,1,2 --sweep power=1,40", values.sweep, metavar="NAME=VALUES", kind="append"),
        options.JSON_SETTINGS),
    run=commands.stability, format=formatting.stability)

LANDSCAPE = Command(
    help="a measure over a grid of states, 2-D or more (zarr, netCDF + figure)",
    description="Compute a measure over a 2-D grid of states, or a 2-D slice through a larger state with the other "
                "components at --base (default 0), as in the paper's Fig. 4. Writes DIR/landscape.zarr (blocks "
                "written as they finish), DIR/landscape.nc (labelled netCDF, where it fits in memory), "
                "DIR/landscape.png and DIR/landscape.pdf (with three or more axes: each pair of axes' maximum over "
                "the others). An interrupted run, rerun with the same command and any --processes, resumes from "
                "the store.",
    examples=("empowerment landscape pendulum --grid 201x201 --out runs/pend",
              "empowerment landscape pendulum --measure kicked-cef --dt 0.1 --power 40 --process-noise 1 "
              "--trajectory 20 --out runs/cef",
              "empowerment landscape double-pendulum --slice 0,1 --grid 101x101 --dt 0.1 --out runs/dp01",
              "empowerment landscape double-pendulum --slice 0,1,2,3 --grid 41x41x41x41 --dt 0.1 --power 40 "
              "--processes 2 --out runs/dp4",
              "empowerment landscape pendulum --range=-1,1,-4,4 --grid 51x51 --out runs/zoom --force",
              "empowerment landscape mujoco:pendulum --frame-skip 10 --grid 21x21 --out runs/mj"),
    options=(
        options.system(options.ANY_SYSTEM),
        *options.measure("Δt [s] (default 0.001 for continuous systems)"),
        Option("grid", "points per axis, one size per --slice axis (e.g. 41x41x41x41) or one size for all "
                       "(default 201x201; 41 per axis for three or more)", values.grid),
        Option("slice", "the state indices spanned, two or more (default 0,1; 0,1,2,3 for the whole state of a "
                        "4-D system)", values.axes, (0, 1)),
        Option("range", "lo,hi per axis in state units (default ±π rad, ±8 rad/s, ±2 m, ±4 m/s); write "
                        "--range=-1,1,-4,4", values.floats),
        Option("base", "the other state components (default 0)", values.floats),
        Option("trajectory", "overlay an episode of the system's default controller from its task's start "
                             "(default: none)", values.nonnegative, 0.0, metavar="SECONDS"),
        options.SEED.replace(help="seed of the overlaid episode, in [0, 2^32-1] (default 0)"),
        Option("chunk", "about how many states per block: whole rows of the first axis, one compiled call per "
                        "process and one write to the store", values.positive_int, BLOCK_STATES),
        Option("processes", "run as N local processes on JAX's distributed runtime, the cores shared out (default "
                            "1; under SLURM or with EMPOWERMENT_COORDINATOR set, the processes come from there)",
               values.positive_int, 1, metavar="N"),
        Option("no-progress", "no progress bar on stderr", kind="flag", default=False),
        *options.OUTPUT_FOLDER,
        options.JSON),
    run=commands.landscape, format=formatting.landscape)

REPRODUCE = Command(
    help="regenerate the paper's figures and a report",
    description="Regenerate Figs. 2-5 of the paper and the validation of the linear response against the nonlinear "
                "channel (validation.png) into DIR, with DIR/report.md setting each figure beside the paper's claim "
                "and the numbers measured.",
    examples=("empowerment reproduce --quick --out runs/quick", "empowerment reproduce --out runs/full"),
    options=(Option("quick", "coarse grids and short episodes (2-4 min on 2 cores; about 1 min once the compilation "
                    "cache holds its programs)", kind="flag", default=False),
             options.SEED, *options.OUTPUT_FOLDER, options.JSON),
    run=commands.reproduce, format=formatting.reproduce)

SYSTEMS = Command(
    help="list the built-in systems and their parameters",
    description="List the built-in systems, their state, action and parameters.",
    examples=("empowerment systems", "empowerment systems --json"),
    options=(options.JSON,),
    run=commands.systems, format=formatting.systems)

#: The commands in the order `empowerment --help` lists them.
COMMANDS: dict[str, Command] = {"value": VALUE, "validate": VALIDATE, "control": CONTROL, "stability": STABILITY,
                                "landscape": LANDSCAPE, "reproduce": REPRODUCE, "systems": SYSTEMS}
#: Each command's options (what `COMMANDS[name].options` holds), as lists.
OPTIONS: dict[str, list[Option]] = {name: list(c.options) for name, c in COMMANDS.items()}
