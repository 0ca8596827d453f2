"""`main(argv)`: parse, run the command, print its result; every failure is one line on stderr.

Exit codes: 0 success; 1 a runtime failure outside the user's input (a file that cannot be
written, memory, an interruption, a bug of ours); 2 bad input or a refused target.
"""

from __future__ import annotations

import json
import os
import sys
import time

from .config import file_defaults
from .parser import build_parser
from .reporting import EXIT_RUNTIME, EXIT_USAGE, Reporter, UsageError, one_line
from .table import COMMANDS


def _error(command: str | None, text: str) -> None:
    print(f"empowerment{'' if command is None else ' ' + command}: {text}", file=sys.stderr)


def _parse(argv: list[str]):
    """The parsed flags, or a `UsageError`."""
    args = build_parser(file_defaults(argv)).parse_args(argv)
    if getattr(args, "system", "") is None:
        raise UsageError("the following arguments are required: SYSTEM (on the command line or in --config)")
    if args.quiet and args.verbose:
        raise UsageError("--quiet and --verbose exclude each other")
    return args


def _launch(args, argv: list[str]) -> int:
    """Run N copies of this command line (--processes N), which join one another."""
    from .. import distributed

    cores = os.cpu_count() or 1
    if args.processes > cores:
        _error(args.command, f"error: --processes {args.processes} is more than this machine's {cores} cores; on a "
                             "cluster start one process per task (srun, or EMPOWERMENT_* variables)")
        return EXIT_USAGE
    try:
        return distributed.launch(argv, args.processes)
    except KeyboardInterrupt:  # the processes are stopped; the store keeps their finished blocks
        _error(args.command, "interrupted; rerun the same command to resume")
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
    except KeyboardInterrupt:
        _error(command, "interrupted; rerun the same command to start again (a landscape resumes from its "
                        "finished chunks)")
        sys.stderr.flush()
        # Leave at once: the interpreter's teardown under an interrupted XLA compile segfaulted
        # (exit -11 after this line). Every file is written atomically, so nothing half-written stays.
        os._exit(EXIT_RUNTIME)


def _report(args, report: Reporter, result: dict, wall: float) -> None:
    """Print the result (process 0 of a distributed run), with --verbose's notes first."""
    import jax

    if args.config is not None:
        result["config_file"] = str(args.config)
    if report.level >= 1:
        report.note(f"{args.command}: devices {', '.join(str(d) for d in jax.devices())}; wall {wall:.2f} s", level=1)
        if "settings" in result:
            report.note(f"{args.command}: settings {json.dumps(result['settings'], default=str)}", level=1)
    if jax.process_index() != 0:  # the other processes of a distributed run: process 0 reports
        return
    print(json.dumps(result, indent=2) if args.json else COMMANDS[args.command].format(result))


def main(argv: list[str] | None = None) -> int:
    """Run the `empowerment` command line `argv` (default: `sys.argv[1:]`); returns the exit code."""
    from .. import distributed
    from ..devices import use_cpu_cores

    try:
        in_group = distributed.initialize()  # one of several processes (launched, SLURM): joins them
    except Exception as exc:
        _error(None, f"error: cannot join the distributed run: {one_line(exc)}")
        return EXIT_RUNTIME
    if not in_group:
        use_cpu_cores()
    import jax

    jax.config.update("jax_enable_x64", True)
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = _parse(argv)
    except UsageError as exc:
        _error(None, f"error: {one_line(exc)}")
        return EXIT_USAGE
    report = Reporter.of(args.quiet, args.verbose)
    start = time.perf_counter()
    if getattr(args, "processes", 1) > 1 and not in_group:
        return _launch(args, argv)
    code, result = _run(args, report)
    if code == 0:
        _report(args, report, result, time.perf_counter() - start)
    return code
