#!/usr/bin/env python
r"""Benchmark (issue 22, "fewer, smaller programs"): per command, how many programs it compiles,
how long JAX spends tracing, lowering and compiling them, and how large they are.

Each command runs in a fresh process (`empowerment.cli.main`, as the console script) with an
empty compilation cache of its own (`EMPOWERMENT_CACHE_DIR` a new temporary folder), so every
program is traced, lowered and compiled from scratch. Listeners on JAX's duration events sum
`/jax/core/compile/jaxpr_trace_duration` (Python tracing to a jaxpr), `..._to_mlir_module_
duration` (lowering to StableHLO) and `backend_compile_duration` (XLA); a wrapper around JAX's
`compiler.compile_or_get_cached` records each program's StableHLO text size (characters, debug
locations off) and its name. "progs" are the programs XLA was asked for; "big" those over
`BIG_CHARS` characters (the rest are one-operation programs of eager calls).

With `--baseline REV`, each command also runs on a copy of the working tree's `src/` in which
the files issue 22 changed (`OWNED`) are replaced by their text at git revision REV, so that
before and after are measured in one run under the same load (the other files, edits included,
are the working tree's in both). The load average is printed before and after each run: on a
machine shared with other jobs the times are inflated by whatever else ran, the sizes are not.

Usage::

    python bench/bench_programs.py                          # the default commands, this tree
    python bench/bench_programs.py --baseline HEAD~3        # ... and the tree before
    python bench/bench_programs.py --only stability         # the commands whose line contains it
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: The commands measured (the issue's list): one program dominates each.
COMMANDS = (
    "stability double-pendulum --rule plan",
    "control double-pendulum --rule plan --duration 5",
    "reproduce --quick --out {out}",
)
#: The files issue 22's changes touched: a baseline run takes these from the given revision.
OWNED = ("src/empowerment/stability.py", "src/empowerment/planner.py", "src/empowerment/_symeig.py",
         "src/empowerment/experiments/reproduce.py", "src/empowerment/experiments/fig2.py",
         "src/empowerment/experiments/fig3.py", "src/empowerment/experiments/fig4.py",
         "src/empowerment/experiments/fig5.py", "src/empowerment/experiments/validation.py")
#: Programs of more StableHLO characters than this count as "big".
BIG_CHARS = 20_000

#: The child: listeners and the size wrapper, then the command line; a JSON line at the end.
CHILD = r"""
import json, sys, time
import jax.monitoring as m
from jax._src import compiler
sums, progs = {"trace": 0.0, "lower": 0.0, "compile": 0.0}, []
KEYS = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower", "backend_compile_duration": "compile"}
def duration(event, seconds, **kw):
    key = KEYS.get(event.rsplit("/", 1)[-1])
    if key:
        sums[key] += seconds
        if key == "compile" and progs:
            progs[-1]["compile_s"] = seconds
m.register_event_duration_secs_listener(duration)
inner = compiler.compile_or_get_cached
def sized(backend, computation, *args, **kwargs):
    text = computation.operation.get_asm(enable_debug_info=False)
    name = str(computation.operation.attributes["sym_name"]).strip('"')
    progs.append({"name": name, "chars": len(text)})
    return inner(backend, computation, *args, **kwargs)
compiler.compile_or_get_cached = sized
from empowerment.cli import main
start = time.perf_counter()
try:
    code = main(sys.argv[1:])
finally:
    sums["wall"] = time.perf_counter() - start
    print("BENCH_PROGRAMS " + json.dumps({"sums": sums, "programs": progs}), file=sys.stderr)
sys.exit(code)
"""


def baseline_tree(rev: str, into: pathlib.Path) -> pathlib.Path:
    """A copy of this tree's `src/` with the `OWNED` files as they were at `rev` (a file that
    did not exist there is removed). Returns the folder to put on PYTHONPATH."""
    shutil.copytree(ROOT / "src", into / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for path in OWNED:
        shown = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, text=True)
        target = into / path
        if shown.returncode == 0:
            target.write_text(shown.stdout)
        elif target.exists():
            target.unlink()
    return into / "src"


def run_one(command: str, src: pathlib.Path | None, timeout: float) -> dict:
    """One command in a fresh process with an empty cache; the child's sums and programs."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "EMPOWERMENT_CACHE_DIR": cache}
        env.pop("EMPOWERMENT_NO_CACHE", None)
        if src is not None:
            env["PYTHONPATH"] = f"{src}{os.pathsep}{env.get('PYTHONPATH', '')}"
        line = command.format(out=pathlib.Path(out) / "run").split()
        load = os.getloadavg()[0]
        start = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, "-c", CHILD, *line], env=env, capture_output=True, text=True,
                                  timeout=timeout, cwd=out)
        except subprocess.TimeoutExpired:
            return {"error": f"over {timeout:g} s", "load": (load, os.getloadavg()[0])}
        found = [l for l in done.stderr.splitlines() if l.startswith("BENCH_PROGRAMS ")]
        result = json.loads(found[-1].split(" ", 1)[1]) if found else {"error": done.stderr[-2000:]}
        result.update(rc=done.returncode, process_s=time.perf_counter() - start, load=(load, os.getloadavg()[0]),
                      stdout=done.stdout[-400:])
        return result


def describe(label: str, r: dict) -> str:
    """One table row of a run."""
    if "sums" not in r:
        return f"  {label:9s} failed: {r.get('error', '')[-300:]}"
    s, progs = r["sums"], r["programs"]
    big = [p for p in progs if p["chars"] > BIG_CHARS]
    sizes = ", ".join(f"{p['name']} {p['chars'] / 1e6:.2f} MB ({p.get('compile_s', 0):.1f} s)" for p in big)
    return (f"  {label:9s} progs {len(progs):4d} (big {len(big)})  trace {s['trace']:7.1f} s  lower {s['lower']:6.1f} s  "
            f"compile {s['compile']:7.1f} s  wall {s['wall']:7.1f} s  HLO {sum(p['chars'] for p in progs) / 1e6:6.2f} MB"
            f"  load {r['load'][0]:.1f}->{r['load'][1]:.1f}  rc {r['rc']}\n            {sizes}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", metavar="REV", help="also run with the issue's files at git revision REV")
    parser.add_argument("--only", metavar="TEXT", help="only the commands whose line contains TEXT")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per run (default 1800)")
    parser.add_argument("--json", metavar="FILE", help="write every run's numbers to FILE")
    args = parser.parse_args(argv)
    commands = [c for c in COMMANDS if args.only is None or args.only in c]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = baseline_tree(args.baseline, pathlib.Path(tmp)) if args.baseline else None
        for command in commands:
            print(f"empowerment {command}", flush=True)
            runs = ([("before", base)] if base is not None else []) + [("after", None)]
            for label, src in runs:
                results[f"{label}: {command}"] = r = run_one(command, src, args.timeout)
                print(describe(label, r), flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
