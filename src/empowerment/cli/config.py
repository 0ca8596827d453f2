"""TOML settings (`--config FILE.toml`): a file's settings become the parser's defaults, so
flags given on the command line win.

Keys are flag names without the dashes (`obs-noise` or `obs_noise`): top-level keys for every
command that takes them, a table named after a command (e.g. `[control]`) for that one. Each
value goes through the same function as its flag (`values.py`).
"""

from __future__ import annotations

import argparse
import errno
import os
import stat
import tomllib
from pathlib import Path

from .. import loading
from .options import VERBOSITY, Option
from .parser import Parser
from .reporting import UsageError
from .table import COMMANDS, OPTIONS
from .values import LISTS


def _text(value) -> str:
    """A TOML value as the text its command-line flag takes: lists comma-separated, a matrix
    (list of lists) with rows separated by ';'."""
    if isinstance(value, list):
        if value and all(isinstance(v, list) for v in value):
            return ";".join(",".join(str(x) for x in row) for row in value)
        return ",".join(str(v) for v in value)
    return str(value)


#: The largest settings file read [bytes]: a settings file is a few lines; more is no settings file
#: (a /dev/zero would be read until memory ran out).
MAX_CONFIG_BYTES = 2**20


def _bytes(path: Path) -> bytes:
    """The bytes of the regular file `path`, at most `MAX_CONFIG_BYTES`. Opened without blocking
    and checked on the open file, so a FIFO (which would wait for a writer), a device or a
    socket is refused, and a folder says so as before."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        if not stat.S_ISREG(mode):
            raise UsageError(f"--config {path} is not a regular file (a FIFO, device or socket); give a TOML file")
        data = fh.read(MAX_CONFIG_BYTES + 1)
    if len(data) > MAX_CONFIG_BYTES:
        raise UsageError(f"--config {path} is larger than {MAX_CONFIG_BYTES // 2**20} MiB; a settings file is a "
                         "few lines of TOML")
    return data


def _read(path: Path) -> dict:
    try:
        return tomllib.loads(_bytes(path).decode("utf-8"))
    except FileNotFoundError:
        raise UsageError(f"--config file not found: {path}") from None
    except OSError as exc:
        raise UsageError(f"--config {path} cannot be read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"--config {path} is not valid TOML (UTF-8): {exc}") from None
    except (ValueError, RecursionError) as exc:  # an integer of > 4300 digits, arrays nested thousands deep
        raise UsageError(f"--config {path} cannot be read as settings: {type(exc).__name__}: "
                         f"{str(exc).splitlines()[0][:200]}") from None


def _one_spelling(path: Path, table: dict, where: str) -> None:
    """Refuse a setting given under two spellings in one table (`obs-noise` and `obs_noise`):
    one would silently win."""
    seen: dict[str, str] = {}
    for key in table:
        dest = key.replace("-", "_")
        if dest in seen:
            raise UsageError(f"--config {path}: {seen[dest]!r} and {key!r} in {where} are the same setting; give it "
                             "once")
        seen[dest] = key


def _load(path: Path, command: str) -> tuple[dict, dict]:
    """Settings for `command` from a TOML file: `(shared, own)`, the top-level keys (shared by
    every command) and those of the command's table, which win."""
    data = _read(path)
    tables = {"the top level": data, **{f"[{k}]": v for k, v in data.items() if isinstance(v, dict)}}
    for where, table in tables.items():
        if "config" in table:
            raise UsageError(f"--config {path}: 'config' in {where}: a settings file cannot name another; give "
                             "one --config")
        _one_spelling(path, table, where)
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
    if isinstance(value, list) and option.type not in LISTS:
        raise UsageError(f"--config {path}: {key} takes one value, not a list")
    if option.dest == "system" and isinstance(value, str):
        # A path/to/file.py:object is taken from the config file's folder, not the working directory.
        value = str(loading.parse(value).relative_to(Path(path).parent))
    try:
        converted = option.type(_text(value)) if option.type is not None else _text(value)
    except (argparse.ArgumentTypeError, ValueError) as exc:
        raise UsageError(f"--config {path}: {key}: {exc}") from None
    if option.choices is not None and converted not in option.choices:
        raise UsageError(f"--config {path}: {key} must be one of {', '.join(map(str, option.choices))}, "
                         f"got {converted!r}")
    return converted


def config_defaults(path: Path, command: str) -> dict[str, dict]:
    """The settings of a TOML file as parser defaults for `command`: top-level keys apply to
    every command that takes them (a typo no command takes is refused), the command's own
    table (e.g. `[control]`) wins and may hold only the command's options."""
    shared, own = _load(path, command)
    options = {o.dest: o for o in [*OPTIONS[command], *VERBOSITY]}
    anywhere = {o.dest for opts in OPTIONS.values() for o in opts} | {"quiet", "verbose"}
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


def file_defaults(argv: list[str]) -> dict[str, dict]:
    """If `--config FILE` is among `argv`, its settings as parser defaults for the command."""
    pre = Parser(prog="empowerment", add_help=False)  # its errors are one UsageError line too
    pre.add_argument("--config", type=Path, default=None)
    known, _ = pre.parse_known_args(argv)
    if known.config is None:
        return {}
    command = next((t for t in argv if not t.startswith("-")), None)  # the first word is the command
    if command not in COMMANDS:
        raise UsageError(f"--config needs a command ({', '.join(COMMANDS)})")
    return config_defaults(known.config, command)
