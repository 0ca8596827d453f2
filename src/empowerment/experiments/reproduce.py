"""`reproduce(out, quick)`: every figure of the paper into `out` (and the validation of the
linear response, `experiments.validation`), and `report.md` setting each beside the paper's
claim and the numbers measured."""

from __future__ import annotations

import time

from .. import outputs
from ..progress import Progress
from . import fig2, fig3, fig4, fig5, validation

#: The paper's Figs. 2-5, then the library's check of the linear response they all rest on.
FIGURES = {"fig2": fig2, "fig3": fig3, "fig4": fig4, "fig5": fig5, "validation": validation}


def targets():
    return [f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")] + ["report.md", "numbers.json"]


def reproduce(out_dir, *, quick: bool = False, force: bool = False, seed: int = 0, figures=None,
              progress=None, wait: bool = False, note=None) -> dict:
    """Run the figure modules (all, or those named in `figures`), write their PNG/PDF, then
    `report.md` and `numbers.json`. Refuses existing files unless `force`.

    Holds `out_dir`'s `outputs.output_lock` (another run there: `outputs.OutputLockedError`,
    or waited for with `wait=True`; `note(line)` receives its notes, default: `progress`).
    A rerun of an interrupted run with the same settings (and library version) completes its
    files without `force`. An unwritable file raises `outputs.OutputWriteError`."""
    import sys

    from .._checks import EmpowermentError
    from .._version import __version__

    names = list(FIGURES) if figures is None else list(figures)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise EmpowermentError(f"unknown figure(s) {', '.join(map(str, unknown))}; known: {', '.join(FIGURES)}")
    stream = progress or sys.stderr
    say = note or (lambda m: print(f"reproduce: {m}", file=stream, flush=True))
    with outputs.output_lock(out_dir, wait=wait, note=say) as out:
        key = outputs.run_key({"reproduce": names, "quick": bool(quick), "seed": int(seed)})
        run = outputs.begin_outputs(out, targets(), key=key, force=force)
        start = time.perf_counter()
        sections, numbers, timings, files = [], {}, {}, []
        bar = Progress("reproduce", unit="figure", stream=stream)
        for k, n in enumerate(names):
            t0 = time.perf_counter()
            bar.describe(n, k, len(names))
            r = FIGURES[n].run(out, quick=quick, seed=seed)
            timings[n] = time.perf_counter() - t0
            sections.append(r["report"] + f"\n({timings[n]:.1f} s)\n")
            numbers[n] = r["numbers"]
            files += [str(f) for f in r["files"]]
        bar(len(names), len(names))
        wall = time.perf_counter() - start
        head = (f"# Reproduced figures{' (--quick: coarse grids, short episodes)' if quick else ''}\n\n"
                f"`empowerment reproduce {'--quick ' if quick else ''}--out {out}`, empowerment {__version__}, "
                f"seed {seed}: {wall:.1f} s in all (" + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()) + ").\n\n")
        files.append(str(outputs.write_text(out / "report.md", head + "\n".join(sections))))
        files.append(str(outputs.write_json(out / "numbers.json", {"quick": quick, "seed": seed, "wall_s": wall,
                                                                    "timings_s": timings, "figures": numbers})))
        run.finish()
    return {"figures": names, "files": files, "report": str(out / "report.md"), "wall_s": wall, "quick": quick,
            "timings_s": timings}
