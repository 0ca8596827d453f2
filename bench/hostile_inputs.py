"""Hostile but fair input, tried on every command and the TOML config: how much is handled cleanly.

Each case is a command line (and, for config cases, a TOML file's text) that must be refused:
exit code 2 and exactly one line on stderr, no traceback, and nothing written. The script runs
them through `empowerment.cli.main` in this process (so it takes seconds, not minutes) and prints
a table per kind and the cases that were not handled cleanly (none, on the current code).

    python bench/hostile_inputs.py [--show]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

from empowerment.cli import main

USER_FILE = '''
import jax.numpy as jnp
import empowerment as emp

def needs_args(k):
    return None

def raises():
    raise RuntimeError("boom")

not_a_system = 42
wrong_gain = emp.ControlSystem(drift=lambda x, p: -x, gain=lambda x, p: jnp.ones((1, 3)), params={},
                               state_dim=2, action_dim=1)
wrong_drift = emp.ControlSystem(drift=lambda x, p: jnp.zeros(3), gain=lambda x, p: jnp.ones((2, 1)), params={},
                                state_dim=2, action_dim=1)
broken_drift = emp.ControlSystem(drift=lambda x, p: x @ jnp.ones((5, 5)), gain=lambda x, p: jnp.ones((2, 1)),
                                 params={}, state_dim=2, action_dim=1)
'''


def cases(tmp: Path) -> dict[str, list[list[str]]]:
    user = tmp / "user.py"
    user.write_text(USER_FILE)
    (tmp / "syntax.py").write_text("def broken(:\n")
    (tmp / "a_file").write_text("x")
    bad_xml = tmp / "bad.xml"
    bad_xml.write_text("<mujoco>\n<worldbody>\n<bogus/>\n</worldbody>\n</mujoco>\n")
    v = ["value", "pendulum", "--state", "0,0"]
    numbers = ["1e308", "-1e308", "1e-300", "nan", "inf", "-inf", "-1", "0", "", " ", "x", "1,2", "0x10", "1e", "--"]
    out = {
        "value: measure flags": [v + [f"--{flag}", n] for flag in ("horizon", "dt", "power") for n in numbers
                                 if not (flag == "power" and n in ("0", "1e-300", "1e308"))]  # valid budgets
        + [v + ["--obs-noise", n] for n in ("0", "-1", "nan", "1,1;1,1", "1,0;0", "1;2;3", "a")]
        + [v + ["--process-noise", n] for n in ("-1", "nan", "1,0;0,-1", "x")]
        + [v + ["--measure", "entropy"], v + ["--units", "shannons"], v + ["--integrator", "leapfrog"],
           v + ["--horizon", "0.5", "--dt", "0.003"], v + ["--frame-skip", "0"]],
        "value: states and systems": [["value", "pendulum", "--state", s] for s in
                                      ("0,,0", "0,0,", ",", "0", "0,0,0", "a,b", "nan,0", "inf,0", "1e309,0", "")]
        + [["value", name, "--state", "0,0"] for name in ("nosuch", "missing.py:obj", f"{user}:nothing",
                                                          f"{user}:not_a_system", f"{user}:needs_args",
                                                          f"{user}:raises", f"{user}:wrong_gain", f"{user}:wrong_drift",
                                                          f"{user}:broken_drift", f"{tmp}/syntax.py:f",
                                                          "gym:CartPole-v1", "gym:", "mujoco:nosuch",
                                                          f"mujoco:{bad_xml}", f"mujoco:{tmp}/a_file")]
        + [["value"], ["value", "pendulum"], ["value", "--state", "0,0"], ["nosuchcommand"], []],
        "control": [["control", "pendulum", *a] for a in (
            ["--seed", "99999999999999999999"], ["--seed", "-5"], ["--seed", "1.5"], ["--duration", "1e308"],
            ["--duration", "-1"], ["--duration", "0"], ["--x0", "0"], ["--x0", "0,,0"], ["--rule", "magic"],
            ["--plan-segments", "0"], ["--plan-horizon", "-1"], ["--lookahead", "-0.1"], ["--catch", "pid"],
            ["--out", ""], ["--out", str(tmp / "a_file")], ["--observation", "-1"], ["--observation", "0,x"],
            ["--horizon", "1e-300"], ["--dt", "1e308"], ["--power", "-40"], ["--sim-noise", "-1"],
            ["--measure", "chaos"], ["--plan-objective", "max"])]
        + [["control", "gym:Pendulum-v1", "--seed", "-5"], ["control", "henon"], ["control", "lorenz"],
           ["control", "gym:Pendulum-v1", "--catch", "lqr"]],
        "landscape": [["landscape", "pendulum", "--out", str(tmp / "l"), *a] for a in (
            ["--grid", "0x0"], ["--grid", "1x1"], ["--grid", "axb"], ["--grid", "1000000x1000000"],
            ["--grid", "3x3x3"], ["--grid", "-5x5"], ["--slice", "0,0"], ["--slice", "0,5"], ["--slice", "0"],
            ["--range=1,-1,0,1"], ["--range=-inf,1,-1,1"], ["--range=0,1"], ["--range=0,,1,2"], ["--chunk", "0"],
            ["--chunk", "-3"], ["--chunk", "1e9"], ["--trajectory", "-1"], ["--trajectory", "nan"],
            ["--base", "0,0,0"], ["--seed", "-1"], ["--dt", "0.003"], ["--horizon", "1e308"])]
        + [["landscape", "lorenz", "--trajectory", "5", "--grid", "3x3", "--dt", "0.01", "--out", str(tmp / "l2")],
           ["landscape", "pendulum", "--out", ""], ["landscape", "pendulum", "--out", str(tmp / "a_file")],
           ["landscape", "pendulum"]],
        "stability": [["stability", "pendulum", *a] for a in (
            ["--at", "0"], ["--at", "0,,0"], ["--rule", "grid"], ["--sweep", "horizon"], ["--sweep", "horizon="],
            ["--sweep", "nosuch=1,2"], ["--sweep", "horizon=a,b"], ["--sweep", "horizon=-1"], ["--plan-segments", "-2"])]
        + [["stability", "henon"], ["stability", "mujoco:pendulum"]],
        "validate": [["validate", "pendulum", "--state", "0,0", "--dt", "0.01", *a] for a in (
            ["--samples", "0"], ["--samples", "3"], ["--batches", "1"], ["--batches", "0"], ["--noise-paths", "0"],
            ["--seed", "4294967296"], ["--seed", "-1"], ["--power", "0"], ["--state", "0"])]
        + [["validate", "mujoco:pendulum", "--state", "0,0"]],
        "reproduce": [["reproduce", "--out", ""], ["reproduce", "--out", str(tmp / "a_file")], ["reproduce"],
                      ["reproduce", "--out", str(tmp / "r"), "--seed", "-1"]],
    }
    return out


CONFIGS = [
    ("value", "bogus = 1"), ("value", "[value]\nstate = 'a'"), ("value", "[value]\nmeasure = 'entropy'"),
    ("value", "[value]\njson = 1"), ("value", "state = [0, 0"), ("value", "system = 'pendulum'\nstate = [0, ,0]"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\nhorizon = 100000000000000000000"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\nhorizon = " + "1" * 5000),
    ("value", "system = 'pendulum'\nstate = " + "[" * 3000 + "]" * 3000),
    ("value", "system = 'pendulum'\nstate = [0, 0]\n[horizon]\na = 1"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\nhorizon = true"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\nhorizon = 1979-05-27"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\nhorizon = nan"),
    ("value", "system = 'pendulum'\nstate = [0, 0]\ndt = -inf"),
    ("value", "system = ['pendulum']\nstate = [0, 0]"), ("value", "system = 'nosuch.py:obj'\nstate = [0, 0]"),
    ("value", "[control]\nstate = [0, 0]"), ("landscape", "[landscape]\nsystem = 'pendulum'\nout = [1, 2]"),
    ("landscape", "[landscape]\nsystem = 'pendulum'\nout = {a = 1}"), ("landscape", "[landscape]\nsystem = 'pendulum'\nout = ''"),
    ("landscape", "[landscape]\nsystem = 'pendulum'\nout = 'x'\ngrid = [0, 0]"),
    ("control", "[control]\nsystem = 'pendulum'\nseed = -5"), ("control", "[control]\nsystem = 'pendulum'\nseed = 1e3"),
    ("control", "[control]\nsystem = 'pendulum'\nforce = 'yes'"), ("control", "[control]\nsweep = 'x'"),
    ("stability", "[stability]\nsystem = 'pendulum'\nsweep = 'horizon=1,2'"),
    ("stability", "[stability]\nsystem = 'pendulum'\nsweep = [1, 2]"),
    ("value", "\xff\xfe not utf-8"),
]


def run_case(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except BaseException as exc:  # noqa: BLE001 - anything escaping main is a failure to report
            return -1, f"escaped main: {type(exc).__name__}: {exc}"
    return rc, err.getvalue()


def clean(rc: int, err: str) -> bool:
    lines = [line for line in err.splitlines() if line.strip()]
    notes = [line for line in lines if line.startswith("empowerment: running the code of")]
    return rc == 2 and len(lines) - len(notes) == 1 and "Traceback" not in err


def main_():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--show", action="store_true", help="print every case and its message")
    args = p.parse_args()
    rows, bad = [], []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        groups = cases(tmp)
        config_cases = []
        for k, (command, text) in enumerate(CONFIGS):
            path = tmp / f"c{k}.toml"
            path.write_bytes(text.encode("latin-1") if "\xff" in text else text.encode())
            config_cases.append([command, "--config", str(path)])
        config_cases += [["value", "--config", str(tmp / "none.toml")], ["value", "--config", str(tmp)],
                         ["value", "--config"]]
        groups["TOML config"] = config_cases
        for kind, argvs in groups.items():
            ok = 0
            for argv in argvs:
                rc, err = run_case(argv)
                good = clean(rc, err)
                ok += good
                if not good:
                    bad.append((argv, rc, err))
                if args.show:
                    print(f"{'ok ' if good else 'BAD'} rc={rc} {' '.join(argv)[:100]}\n      {err.strip()[:200]}")
            rows.append((kind, len(argvs), ok))
        leftovers = sorted(str(q.relative_to(tmp)) for q in tmp.rglob("*") if q.name not in
                           ("user.py", "syntax.py", "a_file", "bad.xml") and not q.name.endswith(".toml"))
    print("| inputs | tried | handled cleanly (exit 2, one line, no traceback) |")
    print("|---|---|---|")
    for kind, n, ok in rows:
        print(f"| {kind} | {n} | {ok} |")
    total, total_ok = sum(r[1] for r in rows), sum(r[2] for r in rows)
    print(f"| **all** | **{total}** | **{total_ok}** |")
    print(f"\nfiles or folders left behind by refused commands: {leftovers or 'none'}")
    for argv, rc, err in bad:
        print(f"\nNOT CLEAN (rc {rc}): {' '.join(argv)}\n{err.strip()[:600]}")


if __name__ == "__main__":
    main_()
