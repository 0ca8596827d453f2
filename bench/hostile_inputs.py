"""Hostile but fair input, tried on every command and the TOML config: how much is handled cleanly.

The cases are the table in `tests/hostile_cases.py` (the suite runs each one as a test, see
`tests/test_cli_and_errors.py::test_hostile_input_is_one_line_exit_2`): command lines, some with
a TOML file's text, that must be refused with exit code 2 and exactly one line on stderr naming
what is wrong, no traceback, and nothing written. The script runs them through
`empowerment.cli.main` in this process (seconds, not minutes) and prints a table per kind, the
slowest refusals, and the cases that were not handled cleanly (none, on the current code).

    python bench/hostile_inputs.py [--show]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import hostile_cases  # noqa: E402 - tests/hostile_cases.py: the one table of cases


def main_():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--show", action="store_true", help="print every case and its message")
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


if __name__ == "__main__":
    main_()
