"""argparse, built from the command table: `build_parser(defaults)`."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import VERBOSITY, Option
from .reporting import UsageError
from .table import COMMANDS


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one `UsageError` line (no usage block)."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")

    def _get_values(self, action, arg_strings):
        # Python 3.11's argparse drops a "--" given as an option's value (`--measure=--`) and
        # returns [] without its type or choices ever seeing it; refuse it instead.
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def _add(parser: argparse.ArgumentParser, o: Option, given: dict) -> None:
    """Add option `o`; `given` (dest → value, from a settings file) replaces its default and
    makes it optional."""
    default = given.get(o.dest, o.default)
    if o.kind == "positional":
        parser.add_argument(o.dest, metavar=o.metavar, help=o.help, nargs="?" if o.dest in given else None,
                            default=default)
    elif o.kind == "flag":
        parser.add_argument(f"--{o.name}", dest=o.dest, action="store_true", default=default, help=o.help)
    elif o.kind == "append":
        parser.add_argument(f"--{o.name}", dest=o.dest, type=o.type, action="append", default=default,
                            metavar=o.metavar, help=o.help)
    else:
        parser.add_argument(f"--{o.name}", dest=o.dest, type=o.type, choices=o.choices, default=default,
                            required=o.required and o.dest not in given, metavar=o.metavar, help=o.help)


def build_parser(defaults: dict[str, dict] | None = None) -> argparse.ArgumentParser:
    """The parser of every command; `defaults` (command → {dest: value}, e.g. from a TOML
    file) replace the built-in defaults, and make a required option or SYSTEM optional."""
    from .._version import __version__

    defaults = defaults or {}
    p = Parser(prog="empowerment",
               description="Linear-response generalized empowerment for dynamical control systems.",
               epilog="Example: empowerment value pendulum --state 0,0 --measure empowerment --horizon 0.5 "
                      "--dt 0.001 --json")
    p.add_argument("--version", action="version", version=f"empowerment {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for name, command in COMMANDS.items():
        c = sub.add_parser(name, help=command.help, description=command.description,
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog="examples:\n" + "".join(f"  {e}\n" for e in command.examples))
        given = defaults.get(name, {})
        for o in command.options:
            _add(c, o, given)
        c.add_argument("--config", type=Path, default=None, metavar="FILE.toml",
                       help="read settings from a TOML file (keys are the flag names; flags given here win)")
        loud = c.add_mutually_exclusive_group()
        for o in VERBOSITY:  # --quiet/-q and --verbose/-v
            loud.add_argument(f"--{o.name}", f"-{o.name[0]}", action="store_true", default=given.get(o.dest, o.default),
                              help=o.help)
    return p
