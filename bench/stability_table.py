#!/usr/bin/env python
r"""The stability table of docs/results.md: can each controller hold upright? (`empowerment.stability`)

For each system: its default controller, the paper's greedy rule and the planner (the double
pendulum's rows over the library's default measure, `DP_BASE`: its own default rule, the
whole-trajectory rule, has no linearization), then the greedy rule across settings (sweeps). Each row is `closed_loop_stability` at the task's goal:
the closed loop's spectral radius ρ per decision step (< 1: it holds small offsets; modes at
exactly 1, such as the cart's velocity that nothing depends on, are counted apart), the open
loop's, and the e-folding time of offsets (1/|ln ρ| decision steps, in seconds; "grows" where
ρ > 1). With `--out DIR` it also writes DIR/stability.png: ρ of every row, the line ρ = 1.

    python bench/stability_table.py [--systems pendulum,cart-pole,double-pendulum] [--no-sweeps] [--out DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import empowerment as emp  # noqa: E402
from empowerment import control, stability  # noqa: E402

#: (label, controller settings over the system's defaults).
ROWS = {
    "pendulum": [("default (paper's rule, parabola)", {}), ("planner", {"rule": "plan"})],
    "cart-pole": [("default (controlled Lyapunov, parabola)", {}),
                  ("empowerment, parabola", {"measure": "empowerment"}),
                  ("empowerment, planner", {"measure": "empowerment", "rule": "plan"})],
    "double-pendulum": [("planner, empowerment t_e 0.5 s", {"rule": "plan"}),
                        ("paper's rule (parabola)", {"rule": "parabola"}),
                        ("planner, the default's measure (controlled Lyapunov, t_e 1 s, angles, Q 0.1)",
                         {"rule": "plan", "own": True})],
}
#: The double pendulum's rows are over the library's default measure (empowerment, t_e 0.5 s,
#: the full state observed, Q 1, lookahead 0.4 s), not its task's (controlled Lyapunov for the
#: whole-trajectory rule, which has no linearization), unless a row says "own".
DP_BASE = {"measure": "empowerment", "horizon": 0.5, "process_noise": 1.0, "observation": None, "lookahead": 0.4}
#: The greedy rule of the double pendulum across settings: (label, settings).
SWEEPS = [
    *[(f"parabola, t_e {te:g} s, lookahead {la:g} s", {"rule": "parabola", "horizon": te, "lookahead": la})
      for te in (0.5, 1.0, 2.0) for la in (0.1, 0.4)],
    *[(f"parabola, P {p:g}", {"rule": "parabola", "power": p}) for p in (1.0, 400.0)],
    ("parabola, Q 0", {"rule": "parabola", "process_noise": 0.0}),
    ("parabola, observing the angles", {"rule": "parabola", "observation": (0, 1)}),
    ("parabola, kicked CEF", {"rule": "parabola", "measure": "kicked-cef"}),
    ("parabola, controlled Lyapunov", {"rule": "parabola", "measure": "controlled-lyapunov"}),
    ("planner, sum over 1 s", {"rule": "plan", "plan_horizon": 1.0, "plan_segments": 10}),
]


def row(system, label, settings):
    settings = dict(settings)
    if system.name == "double-pendulum" and not settings.pop("own", False):
        settings = {**DP_BASE, **settings}
    ctl = control.default_controller(system, **settings)
    t = time.perf_counter()
    r = stability.closed_loop_stability(system, ctl)
    wall = time.perf_counter() - t
    e_fold = 1.0 / abs(r.growth_per_s) if r.growth_per_s != 0 else float("inf")
    trend = "decays" if r.coupled_spectral_radius < 1 else "grows"
    marginal = f" ({r.marginal} at 1, others {r.coupled_spectral_radius:.5f})" if r.marginal else ""
    print(f"| {system.name} | {label} | {ctl.decision_dt:g} s | {r.spectral_radius:.5f}{marginal} | "
          f"{r.open_loop_spectral_radius:.5f} | {'yes' if r.holds else '**no**'} | {trend} ×e in {e_fold:.2g} s | "
          f"{wall:.0f} s |", flush=True)
    return f"{system.name}: {label} (per {ctl.decision_dt:g} s)", r.coupled_spectral_radius


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--systems", default="pendulum,cart-pole,double-pendulum")
    p.add_argument("--no-sweeps", action="store_true")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    print("| system | controller | decision step | ρ closed loop | ρ open loop | holds | offsets | wall |")
    print("|---|---|---|---|---|---|---|---|")
    results = []
    for name in args.systems.split(","):
        system = emp.systems.get(name)
        for label, settings in ROWS[name]:
            results.append(row(system, label, settings))
        if name == "double-pendulum" and not args.no_sweeps:
            for label, settings in SWEEPS:
                results.append(row(system, label, settings))
    if args.out is not None:
        from empowerment import outputs, plotting

        with plotting.style():
            fig, ax = plotting.subplots(1, 1, figsize=(8, 0.3 * len(results) + 1.2))
            labels, rhos = zip(*results)
            ax.barh(range(len(rhos)), np.asarray(rhos) - 1.0, left=1.0,
                    color=["tab:green" if r < 1 else "tab:red" for r in rhos])
            ax.axvline(1.0, color="k", lw=0.8)
            ax.set_yticks(range(len(rhos)), labels, fontsize=7)
            ax.invert_yaxis()
            ax.set_xlabel("closed-loop spectral radius ρ per decision step (< 1: holds upright)")
        outputs.save_figure(fig, args.out / "stability.png", dpi=150)


if __name__ == "__main__":
    main()
