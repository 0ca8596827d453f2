"""`main(argv)`: parse, run the command, print its result; every failure is one line on stderr.

Exit codes: 0 success; 1 a runtime failure outside the user's input (a file that cannot be
written, standard output that cannot take the result, memory, an interruption, a bug of
ours); 2 bad input or a refused target (the user's model code ending the program with
`sys.exit` included); 141 (128 + SIGPIPE), quietly, when the reader of standard output has
gone (`... | head -c 10`), as any Unix filter.

Run as the program (`main()`: the console script, `python -m empowerment`), it also owns the
process: stdout and stderr write any text (`reporting.tolerant_streams`); SIGINT, SIGTERM and
SIGHUP end the run at once with one line and exit 1 (`reporting.exit_on_signals`; a launcher
of --processes N takes them over and stops its processes first, `distributed.launch`); an `XLA_FLAGS` that XLA
would refuse is one line, exit 2 (`devices.check_xla_flags`). `main(argv)` called from Python
leaves the process's signals and streams alone.

Every run compiles through JAX's persistent compilation cache in the user's cache folder
(`compile_cache.enable`, before the command compiles anything), so a second run of a command
loads its programs instead of compiling them; `--no-cache` or `EMPOWERMENT_NO_CACHE=1` turn it
off, and a cache that cannot be used is one note, never a failure. A preparation (tracing,
compiling) that runs for more than 1 s is said on stderr as it happens
(`progress.preparing_notes`; `EMPOWERMENT_NO_PREPARING_NOTES=1` keeps it off, for logs whose
lines are counted), and progress bars count computation only.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import sys
import time
from pathlib import Path

from . import reporting
from .config import file_defaults
from .parser import build_parser
from .reporting import EXIT_RUNTIME, EXIT_USAGE, Reporter, UsageError, one_line
from .table import COMMANDS


def _line(command: str | None, text: str) -> str:
    """`text` as the command's one line: `empowerment COMMAND: text`."""
    return f"empowerment{'' if command is None else ' ' + command}: {text}"


def _error(command: str | None, text: str) -> None:
    try:
        print(_line(command, text), file=sys.stderr)
    except (OSError, AttributeError, ValueError):  # stderr closed: the exit code says it
        pass


def _command_of(argv: list[str]) -> str | None:
    """The command an unparsed command line names (for a line written before parsing)."""
    return next((word for word in argv if word in COMMANDS), None)


def _parse(argv: list[str]):
    """The parsed flags, or a `UsageError`."""
    args = build_parser(file_defaults(argv)).parse_args(argv)
    if getattr(args, "system", "") is None:
        raise UsageError("the following arguments are required: SYSTEM (on the command line or in --config)")
    if args.quiet and args.verbose:
        raise UsageError("--quiet and --verbose exclude each other")
    return args


def _launch(args, argv: list[str], release_signals) -> int:
    """Run N copies of this command line (--processes N), which join one another; the signals
    are handed to `distributed.launch` (`release_signals`), which stops its processes first."""
    from .. import distributed

    cores = os.cpu_count() or 1
    if args.processes > cores:
        _error(args.command, f"error: --processes {args.processes} is more than this machine's {cores} cores; on a "
                             "cluster start one process per task (srun, or EMPOWERMENT_* variables)")
        return EXIT_USAGE
    try:
        release_signals()
        return distributed.launch(argv, args.processes)
    except distributed.LaunchError as exc:  # a process died without a word (SIGKILL, a crash)
        _error(args.command, f"error: {one_line(exc)}; the other processes are stopped; rerun the same command "
                             "to resume")
        return EXIT_RUNTIME
    except distributed.Interrupted as exc:  # the processes are stopped; the store keeps their finished blocks
        _error(args.command, reporting.stopped_line(exc.signum))
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        _error(args.command, reporting.stopped_line(signal.SIGINT))
        return EXIT_RUNTIME
    except distributed.OutputRefused as exc:  # standard output refused the processes' result
        return _output_failed(args.command, exc)
    except OSError as exc:  # the machine refused a process (no memory, too many processes)
        _error(args.command, f"error: cannot start the processes: {exc.strerror or exc}")
        return EXIT_RUNTIME


def _run(args, report: Reporter):
    """`(exit code, result)`: the command's result, or the exit code of its one-line failure."""
    import jax

    from .._checks import EmpowermentError
    from ..outputs import OutputWriteError

    command = args.command
    try:
        return 0, COMMANDS[command].run(args, report)
    except OutputWriteError as exc:  # the file system refused a write (full, read-only, no permission)
        _error(command, f"error: {one_line(exc)}; rerun the same command to complete the outputs")
        return EXIT_RUNTIME, None
    except (UsageError, EmpowermentError) as exc:
        if jax.process_index() == 0:  # in a distributed run every process has the same input: one reports
            _error(command, f"error: {one_line(exc)}")
        return EXIT_USAGE, None
    except OSError as exc:  # the file system refused a read or a write: not the user's input
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        _error(command, f"error: cannot access{where}: {exc.strerror or exc}")
        return EXIT_RUNTIME, None
    except MemoryError:
        _error(command, "error: out of memory; use a coarser grid, fewer samples or a shorter horizon")
        return EXIT_RUNTIME, None
    except Exception as exc:  # a failure of ours: one line, the traceback on request
        if os.environ.get("EMPOWERMENT_DEBUG"):
            raise
        _error(command, f"internal error: {type(exc).__name__}: {one_line(exc)} (rerun with EMPOWERMENT_DEBUG=1 "
                        "for the traceback, and please report it)")
        return EXIT_RUNTIME, None
    except SystemExit as exc:  # our commands never call sys.exit: the user's model code did
        _error(command, f"error: {_user_code_at(exc.__traceback__) or 'the model code'} called "
                        f"sys.exit({exc.code!r}); a model file must define the system, not end the program")
        return EXIT_USAGE, None
    except KeyboardInterrupt:
        _error(command, reporting.stopped_line(signal.SIGINT))
        sys.stderr.flush()
        # Leave at once: the interpreter's teardown under an interrupted XLA compile segfaulted
        # (exit -11 after this line). Every file is written atomically, so nothing half-written stays.
        os._exit(EXIT_RUNTIME)
    except BaseException as exc:  # noqa: BLE001 - GeneratorExit and the like: the user's code, or ours
        where = _user_code_at(exc.__traceback__)
        if where is None:
            _error(command, f"internal error: {type(exc).__name__}: {one_line(exc)} (please report it)")
            return EXIT_RUNTIME, None
        _error(command, f"error: {where} raised {type(exc).__name__}{': ' + one_line(exc) if str(exc) else ''}")
        return EXIT_USAGE, None


def _user_code_at(tb) -> str | None:
    """`FILE line N`: the innermost frame of traceback `tb` in code that is neither this package
    nor Python's or an installed package's (the user's model file), or None."""
    from ..loading import is_user_code

    found = None
    while tb is not None:
        path = tb.tb_frame.f_code.co_filename
        if Path(path).is_absolute() and is_user_code(path):
            found = f"{path} line {tb.tb_lineno}"
        tb = tb.tb_next
    return found


def _output_failed(command: str | None, exc: OSError) -> int:
    """The exit code of a result that standard output refused: a reader gone (EPIPE) ends the
    run quietly (`EXIT_PIPE`); anything else (`/dev/full`) is one line, exit 1. Standard output
    is pointed at /dev/null so that the interpreter's last flush has nothing to complain of."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, AttributeError, ValueError):  # not a file descriptor (a caller's own stream)
        pass
    if exc.errno == errno.EPIPE:
        return reporting.EXIT_PIPE
    _error(command, f"error: cannot write the result to standard output: {exc.strerror or exc}")
    return EXIT_RUNTIME


def _emit(command: str, text: str) -> int:
    """Print the result `text` on stdout; 0, or the exit code of its one-line failure (stdout
    closed, full, or a reader gone)."""
    if sys.stdout is None:  # started with stdout closed (`>&-`)
        _error(command, "error: cannot write the result: standard output is closed")
        return EXIT_RUNTIME
    try:
        print(text)
        sys.stdout.flush()
    except OSError as exc:
        return _output_failed(command, exc)
    return 0


def _report(args, report: Reporter, result: dict, wall: float) -> int:
    """Print the result (process 0 of a distributed run), with --verbose's notes first; returns
    0, or the exit code of a result that could not be written."""
    import jax

    if args.config is not None:
        result["config_file"] = str(args.config)
    if report.level >= 1:
        report.note(f"{args.command}: devices {', '.join(str(d) for d in jax.devices())}; wall {wall:.2f} s", level=1)
        if "settings" in result:
            report.note(f"{args.command}: settings {json.dumps(result['settings'], default=str)}", level=1)
    if jax.process_index() != 0:  # the other processes of a distributed run: process 0 reports
        return 0
    return _emit(args.command, json.dumps(result, indent=2) if args.json else COMMANDS[args.command].format(result))


def _use_compile_cache(args, report: Reporter) -> bool:
    """Turn on the persistent compilation cache unless --no-cache; the flag leaves the parsed
    options (how a run compiles is not part of what it computes, nor of its outputs' key).
    Returns whether the cache is on."""
    from ..compile_cache import enable

    if vars(args).pop("no_cache", False):
        return False
    folder = enable(note=report.note)
    if folder is not None:
        report.note(f"{args.command}: compilation cache {folder}", level=1)
    return folder is not None


def _join() -> tuple[bool, int | None]:
    """Join the distributed run this process is one of (launched, SLURM): `(in_group, None)`,
    or `(False, exit code)` of the one-line failure."""
    from .. import distributed
    from .._checks import EmpowermentError

    try:
        in_group = distributed.initialize()
    except EmpowermentError as exc:  # the EMPOWERMENT_* variables are malformed
        _error(None, f"error: {one_line(exc)}")
        return False, EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - the runtime refused: one line, whatever it raised
        _error(None, f"error: cannot join the distributed run: {one_line(exc)}")
        return False, EXIT_RUNTIME
    if not in_group:
        from ..devices import use_cpu_cores

        use_cpu_cores()
    return in_group, None


def _own_the_process(argv: list[str]):
    """Set up the process `empowerment` runs as (see the module docstring): `(None, release)`
    with the function that hands the signals back (to a launcher), or `(exit code, None)` of an
    `XLA_FLAGS` that XLA would refuse."""
    from .._checks import EmpowermentError
    from ..devices import check_xla_flags

    reporting.tolerant_streams()
    try:
        check_xla_flags()  # first: it forks, and before any backend starts (XLA ends a process on a bad flag)
    except EmpowermentError as exc:
        _error(_command_of(argv), f"error: {one_line(exc)}")
        return EXIT_USAGE, None
    return None, reporting.exit_on_signals(lambda signum: _line(_command_of(argv), reporting.stopped_line(signum)))


def main(argv: list[str] | None = None) -> int:
    """Run the `empowerment` command line `argv` (default: `sys.argv[1:]`, and then this
    process is the program: see the module docstring); returns the exit code."""
    from .._checks import EmpowermentError
    from ..devices import check_platforms

    program = argv is None
    argv = sys.argv[1:] if program else list(argv)
    failed, release_signals = _own_the_process(argv) if program else (None, lambda: None)
    if failed is not None:
        return failed
    in_group, failed = _join()
    if failed is not None:
        return failed
    import jax

    jax.config.update("jax_enable_x64", True)
    try:
        args = _parse(argv)
    except UsageError as exc:
        _error(None, f"error: {one_line(exc)}")
        return EXIT_USAGE
    try:
        check_platforms()
    except EmpowermentError as exc:
        _error(args.command, f"error: {one_line(exc)}")
        return EXIT_USAGE
    report = Reporter.of(args.quiet, args.verbose)
    start = time.perf_counter()
    if getattr(args, "processes", 1) > 1 and not in_group:
        return _launch(args, argv, release_signals)
    cached = _use_compile_cache(args, report)
    from ..progress import preparing_notes

    # What JAX prepares is said within seconds, on stderr (not with --quiet or
    # EMPOWERMENT_NO_PREPARING_NOTES=1; process 0 only).
    off = os.environ.get("EMPOWERMENT_NO_PREPARING_NOTES", "") not in ("", "0")
    notes = report.progress and jax.process_index() == 0 and not off
    with preparing_notes(f"empowerment {args.command}", enabled=notes, cached=cached):
        code, result = _run(args, report)
    if code == 0:
        code = _report(args, report, result, time.perf_counter() - start)
    return code
