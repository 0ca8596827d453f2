"""The `Option` record and the option groups the commands share, each declared once.

A command's options are a sequence of these (`table.py`); argparse (`parser.py`) and the TOML
settings file (`config.py`) are both built from them.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from ..controller import PLAN_OBJECTIVES, RULES
from ..measure_spec import MeasureSpec
from ..measures import MEASURES
from ..rules import TRAJECTORY_WARM_STARTS
from . import values

#: The library's defaults of a measure's settings, which the measure flags take.
_SPEC = MeasureSpec()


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

    def replace(self, **changes: Any) -> Option:
        return dataclasses.replace(self, **changes)


def system(help: str) -> Option:
    """The positional SYSTEM (`empowerment.loading`), with what this command accepts."""
    return Option("system", help, kind="positional", metavar="SYSTEM")


#: SYSTEM of the commands that compute a measure of any system.
ANY_SYSTEM = ("a built-in name (see `empowerment systems`), path/to/file.py:object (runs that file's "
              "Python code), mujoco:MODEL or mjx:MODEL, gym:ENV (the env as configured: its matching model, a "
              "MuJoCo env's own model, else its own step) or mjx:gym:ENV (a MuJoCo env's model through MJX)")

STATE = Option("state", "the state, comma-separated (e.g. 0.0,0.0)", values.floats, required=True)
SEED = Option("seed", "random seed, an integer in [0, 2^32-1] (default 0)", values.seed, 0)
#: --json of the commands whose result holds every setting, and of the others.
JSON_SETTINGS = Option("json", "print JSON with every setting used", kind="flag", default=False)
JSON = JSON_SETTINGS.replace(help="print JSON")
FRAME_SKIP = Option("frame-skip", "MuJoCo steps per step of a mujoco:MODEL or mjx:MODEL system (default: the model's own "
                                  "timestep)", values.positive_int)


def measure(dt_help: str, frame_skip: bool = True) -> tuple[Option, ...]:
    """The flags of one measure (`MeasureSpec`), `dt_help` the help of --dt; --frame-skip for
    commands that take mujoco:MODEL systems."""
    return (
        Option("measure", "which measure (default: empowerment)", choices=MEASURES, default=_SPEC.measure),
        Option("horizon", "t_e, the horizon in seconds (default 0.5 s, or 5 steps of a map or MuJoCo model "
                          "whose step does not divide 0.5 s)", values.number),
        Option("dt", dt_help, values.number),
        Option("integrator", "discretization (default rk4)", choices=("rk4", "euler"), default=_SPEC.integrator),
        Option("power", "action energy budget P = ∫|a|² dt (default 1)", values.number, _SPEC.power),
        Option("obs-noise", "observation-noise variance, or a covariance '1,0;0,1' (default 1)", values.noise,
               _SPEC.obs_noise),
        Option("process-noise", "process-noise (Wiener) intensity, or a covariance (default 0)", values.noise,
               _SPEC.process_noise),
        Option("units", "information units (default nats)", choices=("nats", "bits"), default=_SPEC.units),
        *((FRAME_SKIP,) if frame_skip else ()),
    )


#: The controller flags shared by `control` and `stability`, the measure's and the rule's: each
#: is a flat setting of `control.default_controller` under its own name.
CONTROLLER = (
    Option("measure", "the measure the controller climbs (default: the system's)", choices=MEASURES),
    Option("horizon", "t_e of the measure [s]", values.number),
    Option("dt", "Δt of the measure's discretization [s]", values.number),
    Option("power", "action energy budget P of the measure", values.number),
    Option("obs-noise", "observation-noise variance of the measure", values.number),
    Option("process-noise", "process-noise intensity Q of the measure", values.number),
    Option("observation", "state indices the measure observes, e.g. 0,1 (default: the whole state)", values.indices),
    Option("lookahead", "Δt', how long a candidate is held before scoring [s] (greedy rules)", values.number),
    Option("rule", "decision rule: the paper's greedy rules (grid, parabola, gradient), the receding-horizon "
                   "planner (plan) or the whole-trajectory rule (trajectory; both extensions)", choices=RULES),
    Option("plan-horizon", "the planner's horizon K·τ [s] (rule plan; default 2)", values.number),
    Option("plan-segments", "K, the planner's action segments (rule plan; default 20; τ is the decision "
                            "step)", values.positive_int),
    Option("plan-objective", "sum: the measure summed over the segment ends (default); end: the last only",
           choices=PLAN_OBJECTIVES),
    Option("plan-window", "W, the window of the whole-trajectory plan [s] (rule trajectory; default 45)",
           values.number),
    Option("trajectory-warm", "the first plan's warm start (rule trajectory): greedy (the paper's rule rolled "
                              "out, default) or pumping (random ±b square waves from --seed)",
           choices=TRAJECTORY_WARM_STARTS),
    Option("trajectory-warm-measure", "the measure the greedy warm start climbs (rule trajectory; default: the "
                                      "controller's; the plan maximizes the controller's)", choices=MEASURES),
    Option("trajectory-iterations", "IPOPT iterations of the first plan (rule trajectory; default 300)",
           values.nonnegative_int),
    Option("track-every", "seconds between the re-solves from the measured state (rule trajectory; default "
                          "0.5; 0: follow the plan open loop)", values.number),
    Option("track-iterations", "IPOPT iterations per re-solve (rule trajectory; default 5)", values.positive_int),
)
#: The true plant's flags of `control`: its noise (a flat controller setting) and the catch.
SIM_NOISE = Option("sim-noise", "process-noise intensity of the true plant", values.number)
CATCH = Option("catch", "optional extension, not the paper's rule: a clipped LQR takes over inside its "
                        "estimated region of attraction around upright (systems whose task has a "
                        "calibrated level; see empowerment.catch)", choices=("lqr",))


def outputs(out_help: str, force_help: str, required: bool) -> tuple[Option, ...]:
    """--out DIR, --wait and --force of the commands that write files."""
    return (
        Option("out", out_help, values.folder, required=required, metavar="DIR"),
        Option("wait", "if another run holds the output folder, wait for it instead of stopping", kind="flag",
               default=False),
        Option("force", force_help, kind="flag", default=False),
    )


#: --out of the commands whose results are files.
OUTPUT_FOLDER = outputs("output folder", "overwrite existing files in DIR", required=True)

#: --quiet and --verbose, which every command takes (as flags, or keys of a config file); argparse
#: adds them as a mutually exclusive pair (`parser.py`).
VERBOSITY = (Option("quiet", "print the result only: no progress, no notes", kind="flag", default=False),
             Option("verbose", "also print every setting used, the devices and the wall time on stderr",
                    kind="flag", default=False))

#: --no-cache, which every command takes: compile without JAX's persistent compilation cache
#: (`empowerment.compile_cache`), neither reading nor writing it. How a run is compiled is not
#: part of what it computes: `main` takes the flag off the parsed options.
NO_CACHE = Option("no-cache", "compile without the compilation cache (neither read nor written; also "
                              "EMPOWERMENT_NO_CACHE=1)", kind="flag", default=False)
