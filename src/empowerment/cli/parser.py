"""argparse, built from the command table: `build_parser(defaults)`."""

from __future__ import annotations

import argparse
import itertools
import re
from pathlib import Path

from .options import NO_CACHE, VERBOSITY, Option
from .reporting import UsageError
from .table import COMMANDS

#: A value that argparse takes for an option because it starts with '-': a negative number or
#: number list (-1,0 -1e308 -.5 -inf), or a negative size (-5x5).
_DASHED_VALUE = re.compile(r"-(\d|\.\d|inf|nan)", re.IGNORECASE)


def dashed_value_hint(argv: list[str], message: str) -> str:
    """`message` of "argument --FLAG: expected one argument" with how to give the value that
    followed --FLAG when it starts with '-' (`--state -1,0` → write `--state=-1,0`)."""
    m = re.match(r"argument (--[\w-]+)(?:/-\w)?: expected one argument", message)
    if m is None:
        return message
    flag = m.group(1)
    for given, value in itertools.pairwise(argv):
        if given == flag and _DASHED_VALUE.match(value):
            hint = f"; a value starting with '-' must be joined to its flag: write {flag}={value}"
            head, see, tail = message.partition(" (see ")
            return head + hint + see + tail
    return message


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one `UsageError` line (no usage block)."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")

    def parse_args(self, args=None, namespace=None):
        try:
            return super().parse_args(args, namespace)
        except UsageError as exc:
            if args is None:
                raise
            raise UsageError(dashed_value_hint(list(args), str(exc))) from None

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
        _add(c, NO_CACHE, {})  # a flag of the command line (and EMPOWERMENT_NO_CACHE), not of a settings file
    return p
