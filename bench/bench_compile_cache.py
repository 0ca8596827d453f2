#!/usr/bin/env python
r"""Benchmark: each command's first run (an empty compilation cache) and its second (warm).

For each command of issue 22's list, two runs, each in a fresh process (`python -c` calling
`empowerment.cli.main()` as the console script does, program mode included), with
`EMPOWERMENT_CACHE_DIR` set to a temporary folder of that command's own (empty before the first
run, kept for the second; a command that writes files gets a fresh `--out` folder each run).
`stability double-pendulum` analyses the receding-horizon planner: the double pendulum's own
rule, the whole-trajectory rule, has no closed-form linearization, and the command says so.

    empowerment value pendulum --state 0,0
    empowerment control pendulum
    empowerment control double-pendulum --duration 20
    empowerment stability double-pendulum          (skipped with --quick: minutes)
    empowerment reproduce --quick --out DIR        (skipped with --quick: minutes)

Columns, per run: wall s = the whole process as the parent measures it (interpreter start and
imports included); import s = until `empowerment.cli` is imported; trace, lower and
compile-or-load s = the sums of JAX's own duration events (`/jax/core/compile/...`: tracing to
a jaxpr, lowering to StableHLO, and XLA's compile or, on a hit, the cache's key and load);
progs = the programs XLA was asked for (compiled or loaded); hits / stored = JAX's cache events
(entries loaded, entries written); load s = the time JAX spent reading entries (part of
compile-or-load, which also holds each program's cache key). "rest s" = wall − import −
trace − lower − compile-or-load: the command's own work (its computation, the host loop, files).
The second run's ratio "2nd ÷ rest" is its wall over that work: 1.25 is the issue's bound (the
second run within 25 % of its compute). Per run also: when the command first wrote to stderr
(its notes: "compiling ...", a bar) and the longest stretch in which stderr stayed silent (the
issue asks for words within 5 s). The load average is printed before and after each run:
on a machine shared with other jobs the times of one run are inflated by whatever else ran.

Usage::

    python bench/bench_compile_cache.py            # all five commands (about 30 min here)
    python bench/bench_compile_cache.py --quick    # the three short ones

Writes bench/results/compile_cache.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COMMANDS = (
    ("value pendulum --state 0,0", False),
    ("control pendulum", False),
    ("control double-pendulum --duration 20", False),
    ("stability double-pendulum", True),
    ("reproduce --quick --out {out}", True),
)

#: One run of the command line, instrumented; writes its figures to the file named first.
_RUN = r"""
import json, sys, time
start = time.perf_counter()
import jax
durations, counts = {}, {}
def on_duration(name, secs, **_):
    durations[name] = durations.get(name, 0.0) + secs
    counts[name] = counts.get(name, 0) + 1
jax.monitoring.register_event_duration_secs_listener(on_duration)
jax.monitoring.register_event_listener(lambda name, **_: counts.__setitem__(name, counts.get(name, 0) + 1))
from empowerment.cli import main
imported = time.perf_counter() - start
figures_file, sys.argv = sys.argv[1], ["empowerment", *sys.argv[2:]]
try:
    code = main()
finally:
    c = "/jax/core/compile/"
    figures = {"import_s": imported, "trace_s": durations.get(c + "jaxpr_trace_duration", 0.0),
               "lower_s": durations.get(c + "jaxpr_to_mlir_module_duration", 0.0),
               "compile_s": durations.get(c + "backend_compile_duration", 0.0),
               "compiles": counts.get(c + "backend_compile_duration", 0),
               "load_s": durations.get("/jax/compilation_cache/cache_retrieval_time_sec", 0.0),
               "hits": counts.get("/jax/compilation_cache/cache_hits", 0),
               "stored": counts.get("/jax/compilation_cache/cache_misses", 0),
               "main_s": time.perf_counter() - start - imported}
    with open(figures_file, "w") as f:
        json.dump(figures, f)
sys.exit(code)
"""


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else []


def run_once(argv: list[str], cache_root: Path, timeout_s: float) -> dict:
    """One process of the command line `argv` with the cache in `cache_root`: its figures."""
    env = {k: v for k, v in os.environ.items() if k not in ("EMPOWERMENT_NO_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    env["EMPOWERMENT_CACHE_DIR"] = str(cache_root)
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        figures_file = f.name
    load_before = _load()
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _RUN, figures_file, *argv], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen = _watch_stderr(proc, start, timeout_s)
    wall = time.perf_counter() - start
    stderr = seen["text"]
    figures = json.loads(Path(figures_file).read_text() or "{}")
    os.unlink(figures_file)
    if proc.returncode != 0:
        raise RuntimeError(f"exit {proc.returncode}: {stderr.strip().splitlines()[-1] if stderr.strip() else ''}")
    rest = wall - figures["import_s"] - figures["trace_s"] - figures["lower_s"] - figures["compile_s"]
    notes = [line for line in stderr.splitlines() if "compilation cache" in line]
    return {"wall_s": wall, **figures, "rest_s": rest, "load_before": load_before, "load_after": _load(),
            "cache_notes": notes, "first_output_s": seen["first"], "longest_silence_s": seen["silence"],
            "said": [line for line in stderr.splitlines() if line.strip()][:6]}


def _watch_stderr(proc: subprocess.Popen, start: float, timeout_s: float) -> dict:
    """Read the process's stderr as it comes: when it first said something, the longest
    stretch with nothing new on it (a tqdm bar's redraw counts), and the text."""
    chunks, first, last, silence = [], None, start, 0.0
    deadline = start + timeout_s
    while True:
        piece = proc.stderr.read1(65536)
        now = time.perf_counter()
        if not piece:
            break
        if first is None:
            first = now - start
        silence, last = max(silence, now - last), now
        chunks.append(piece)
        if now > deadline:
            proc.kill()
            raise RuntimeError(f"timed out after {timeout_s:.0f} s")
    proc.wait()
    silence = max(silence, time.perf_counter() - last)
    text = b"".join(chunks).decode(errors="replace").replace("\r", "\n")
    return {"first": first, "silence": silence, "text": text}


def bench(command: str, timeout_s: float) -> dict:
    """The first (empty cache) and second (warm) run of `command`."""
    with tempfile.TemporaryDirectory(prefix="bench-compile-cache-") as tmp:
        cache_root = Path(tmp) / "cache"
        runs = []
        for i in range(2):
            argv = command.format(out=Path(tmp) / f"out{i}").split()
            try:
                runs.append(run_once(argv, cache_root, timeout_s))
            except RuntimeError as exc:  # reported in the table; the other commands still run
                print(f"  failed: {exc}", flush=True)
                return {"command": f"empowerment {command.format(out='DIR')}", "error": str(exc)}
            print(f"  {'first' if i == 0 else 'second'}: {runs[-1]['wall_s']:.1f} s "
                  f"(load {runs[-1]['load_before']} -> {runs[-1]['load_after']})", flush=True)
        entries = sum(1 for _ in cache_root.rglob("*-cache"))
        size = sum(p.stat().st_size for p in cache_root.rglob("*-cache"))
    first, second = runs
    return {"command": f"empowerment {command.format(out='DIR')}", "first": first, "second": second,
            "entries": entries, "cache_mb": size / 1e6,
            "second_over_rest": second["wall_s"] / max(second["rest_s"], 1e-9),
            "second_over_first": second["wall_s"] / first["wall_s"]}


def table(rows: list[dict]) -> str:
    head = (f"{'command':<46} {'run':<6} {'wall s':>7} {'import':>7} {'trace':>6} {'lower':>6} {'comp/ld':>7} "
            f"{'rest s':>7} {'progs':>5} {'hits':>5} {'stored':>6} {'load s':>6}")
    lines = [head, "-" * len(head)]
    for row in rows:
        if "error" in row:
            lines.append(f"{row['command']:<46} failed: {row['error']}")
            continue
        for name in ("first", "second"):
            r = row[name]
            lines.append(f"{row['command'] if name == 'first' else '':<46} {name:<6} {r['wall_s']:7.1f} "
                         f"{r['import_s']:7.1f} {r['trace_s']:6.1f} {r['lower_s']:6.1f} {r['compile_s']:7.1f} "
                         f"{r['rest_s']:7.1f} {r['compiles']:5d} {r['hits']:5d} {r['stored']:6d} {r['load_s']:6.2f}")
        lines.append(f"{'':<46} 2nd ÷ 1st {row['second_over_first']:.2f}; 2nd ÷ rest {row['second_over_rest']:.2f} "
                     f"(bound 1.25); {row['entries']} entries, {row['cache_mb']:.1f} MB")
        for name in ("first", "second"):
            r = row[name]
            said = f"{r['first_output_s']:.1f} s" if r["first_output_s"] is not None else "never"
            lines.append(f"{'':<46} {name}: first words on stderr at {said}, longest silence "
                         f"{r['longest_silence_s']:.1f} s")
    return "\n".join(lines)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="skip `stability double-pendulum` and `reproduce --quick`")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds one run may take (default 1800)")
    p.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "compile_cache.json")
    args = p.parse_args(argv)
    import jax

    print(f"machine: {os.cpu_count()} cores, load average {_load()}; jax {jax.__version__}; python "
          f"{platform.python_version()}", flush=True)
    rows = []
    for command, long in COMMANDS:
        if long and args.quick:
            continue
        print(f"empowerment {command.format(out='DIR')}", flush=True)
        rows.append(bench(command, args.timeout))
    print()
    print(table(rows))
    print(f"\nload average at end: {_load()}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result = {"machine": {"cores": os.cpu_count(), "platform": platform.platform(), "jax": jax.__version__,
                          "load_at_end": _load()}, "quick": args.quick, "rows": rows}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
