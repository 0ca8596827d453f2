"""The `empowerment` command line: argument parsing over the public functions, no logic of its own.

    empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 --dt 0.001 --json
    empowerment systems
    empowerment landscape pendulum --grid 201x201 --out runs/pend
    empowerment control pendulum --out runs/swing
    empowerment reproduce --quick --out runs/quick

Where each part lives:

| module | owns |
|---|---|
| `table.py` | every command in one entry: options, runner, formatter, help, examples (`COMMANDS`, `OPTIONS`) |
| `options.py` | the `Option` record and the groups the commands share (measure, controller, output flags) |
| `values.py` | each kind of flag value: text → a checked value (argparse and TOML alike) |
| `parser.py` | argparse built from the table (`build_parser`) |
| `config.py` | TOML settings, `--config FILE.toml` (`config_defaults`) |
| `commands.py` | one function per command: load, call the library, return the result dict |
| `formatting.py` | each command's one-line (or table) human output |
| `reporting.py` | exit codes, `UsageError`, the `Reporter` of notes and progress |
| `main.py` | `main(argv)`: parse, run, print; one line on stderr for every failure |

The SYSTEM grammar, the plant `control` runs, the default horizon and the default grids are the
library's (`empowerment.loading`, `measure_spec.default_horizon`,
`experiments.landscape_files.default_grid`).
"""

from __future__ import annotations

from .config import config_defaults
from .main import main
from .options import Option
from .parser import build_parser
from .reporting import EXIT_RUNTIME, EXIT_USAGE, Reporter, UsageError, note
from .table import COMMANDS, OPTIONS, Command

__all__ = ["COMMANDS", "EXIT_RUNTIME", "EXIT_USAGE", "OPTIONS", "Command", "Option", "Reporter", "UsageError",
           "build_parser", "config_defaults", "load_system", "main", "note"]


def load_system(spec: str, frame_skip: int | None = None):
    """The system of a SYSTEM text (`empowerment.loading.load`), saying which file's code runs."""
    from .. import loading

    return loading.load(spec, frame_skip=frame_skip, note=note)
