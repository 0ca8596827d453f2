"""Hostile but fair input, tried on every command and the TOML config: how much is handled cleanly.

The cases are the table in `tests/hostile_cases.py` (the suite runs each one as a test, see
`tests/test_cli_and_errors.py::test_hostile_input_is_one_line_exit_2`): command lines, some with
a TOML file's text, that must be refused with exit code 2 and exactly one line on stderr naming
what is wrong, no traceback, and nothing written. The script runs them through
`empowerment.cli.main` in this process (seconds, not minutes) and prints a table per kind, the
slowest refusals, and the cases that were not handled cleanly (none, on the current code).

With `--faults` it also runs the fault campaign: the planted faults that are not malformed input
(a tampered store, a user's imported module edited, another command's record, signals to a run
and to a launcher, a coordinator that does not answer, output streams that fail, the Python
API's non-finite inputs), which are tests in the files of `FAULT_FILES`, run here through pytest
with the slow ones included (minutes), and tabulated file by file: tried and clean (passed).

    python bench/hostile_inputs.py [--show] [--faults]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import hostile_cases  # noqa: E402 - tests/hostile_cases.py: the one table of cases

ROOT = Path(__file__).resolve().parents[1]
#: The fault campaign's test files (kind, file): each test plants one fault and asserts the exit
#: code, the one line, and for the store that the result equals a clean run bit for bit.
FAULT_FILES = (("store: tampered blocks, metadata, records, paths", "tests/test_store_integrity.py"),
               ("store: kills, full disks, stale files, concurrent runs", "tests/test_faults.py"),
               ("user code: imports, sys.exit, raising steps", "tests/test_user_code.py"),
               ("signals, launcher, coordinator, output streams", "tests/test_signals.py"),
               ("Python API: non-finite and negative inputs", "tests/test_api_refusals.py"))


def fault_campaign() -> list[tuple[str, int, int, list[str]]]:
    """Run `FAULT_FILES` through pytest (slow tests included, one worker) and return, per kind,
    `(kind, tried, clean, the names of the tests that failed)`; skipped tests are not tried."""
    with tempfile.TemporaryDirectory() as d:
        report = Path(d) / "junit.xml"
        files = [f for _, f in FAULT_FILES if (ROOT / f).is_file()]
        subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-m", "slow or not slow", "-p",
                        "no:cacheprovider", f"--junitxml={report}", *files], cwd=ROOT, check=False,
                       stdout=subprocess.DEVNULL)
        cases = ET.parse(report).getroot().iter("testcase")
        rows = {f: [0, 0, []] for _, f in FAULT_FILES}
        for case in cases:
            name = case.get("classname", "")  # "tests.test_x" or "tests.test_x.TestClass"
            file = next((f for f in rows if name == f[:-3].replace("/", ".")
                         or name.startswith(f[:-3].replace("/", ".") + ".")), None)
            if file is None or case.find("skipped") is not None:
                continue
            failed = case.find("failure") is not None or case.find("error") is not None
            rows[file][0] += 1
            rows[file][1] += not failed
            if failed:
                rows[file][2].append(case.get("name"))
    return [(kind, *rows[f]) for kind, f in FAULT_FILES]


def main_():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--show", action="store_true", help="print every case and its message")
    p.add_argument("--faults", action="store_true", help="also run the fault campaign (FAULT_FILES, minutes)")
    args = p.parse_args()
    counts = {kind: [0, 0] for kind in hostile_cases.KINDS}  # tried, handled cleanly
    bad, skipped, times = [], [], []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        hostile_cases.prepare(tmp)
        for case in hostile_cases.CASES:
            if case.needs and importlib.util.find_spec(case.needs) is None:
                skipped.append(case)
                continue
            outcome = hostile_cases.run(case, tmp)
            wrong = hostile_cases.problems(case, outcome, tmp)
            counts[case.kind][0] += 1
            counts[case.kind][1] += not wrong
            times.append((outcome.seconds, case.id))
            if wrong:
                bad.append((case, outcome, wrong))
            if args.show:
                print(f"{'BAD' if wrong else 'ok '} rc={outcome.rc} {case.id}\n      {outcome.stderr.strip()[:200]}")
    print("| inputs | tried | handled cleanly (exit 2, one line naming the problem, no traceback, nothing written) |")
    print("|---|---|---|")
    for kind, (n, ok) in counts.items():
        print(f"| {kind} | {n} | {ok} |")
    total, total_ok = sum(n for n, _ in counts.values()), sum(ok for _, ok in counts.values())
    print(f"| **all** | **{total}** | **{total_ok}** |")
    if skipped:
        print(f"\nnot tried ({len(skipped)}, a package missing): " + ", ".join(sorted({c.needs for c in skipped})))
    times.sort(reverse=True)
    print("\nslowest refusals: " + "; ".join(f"{s:.2f} s {name}" for s, name in times[:3]))
    for case, outcome, wrong in bad:
        print(f"\nNOT CLEAN (rc {outcome.rc}): {case.id}\n  {'; '.join(wrong)}\n  {outcome.stderr.strip()[:600]}")
    if args.faults:
        rows = fault_campaign()
        print("\n| planted faults | tried | clean (the test's exit code, one line, result bit for bit) |")
        print("|---|---|---|")
        for kind, n, ok, _ in rows:
            print(f"| {kind} | {n} | {ok} |")
        n, ok = sum(r[1] for r in rows), sum(r[2] for r in rows)
        print(f"| **all** | **{n}** | **{ok}** |")
        print(f"\ninputs and faults together: {total + n} tried, {total_ok + ok} clean")
        for kind, _, _, failed in rows:
            if failed:
                print(f"NOT CLEAN ({kind}): {', '.join(failed)}")


if __name__ == "__main__":
    main_()
