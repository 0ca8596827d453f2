"""Fig. 2: the pendulum's three landscapes (empowerment, kicked CEF, controlled Lyapunov) with
the greedy controller's trajectory from hanging drawn over each, and the control traces below.

Paper's claim: each measure is maximal at the upright state and the greedy controller swings
the pendulum up with |a| ≤ 1 N·m (≈ 13 s for empowerment, ≈ 10 s for the other two)."""

from __future__ import annotations

import numpy as np

from .. import control, plotting, systems
from ..measures import MEASURES
from ._shared import controller_landscape, episode, fmt_time, save

CLAIM = {"empowerment": 13.0, "kicked-cef": 10.0, "controlled-lyapunov": 10.0}


def compute(quick: bool = False, seed: int = 0) -> dict:
    pend = systems.pendulum()
    grid = (31, 31) if quick else (121, 121)
    duration = 20.0 if quick else 30.0
    rows = []
    for m in MEASURES:
        ctl = control.default_controller(pend, measure=m)
        ds = controller_landscape(pend, ctl, grid=grid)
        ep, summary, wall = episode(pend, ctl, duration, seed)
        rows.append({"measure": m, "landscape": ds, "episode": ep, "summary": summary, "wall_s": wall})
    return {"system": pend, "rows": rows, "duration": duration}


def plot(data):
    rows = data["rows"]
    fig, axes = plotting.subplots(3, 3, figsize=(12, 8.5), height_ratios=[2.2, 1, 1])
    for k, r in enumerate(rows):
        label = plotting.MEASURE_LABELS[r["measure"]]
        plotting.landscape_axes(axes[0, k], r["landscape"], trajectories=[("from hanging", r["episode"].states)],
                                title=f"{label}: upright {fmt_time(r['summary']['reached_at_s'])}")
        t = r["episode"].times
        tt, th = plotting.wrapped_path(t, r["episode"].states[:, 0], False, True)
        axes[1, k].plot(tt, th, lw=1)
        axes[1, k].set_ylabel(r"$\theta$ [rad]")
        axes[2, k].step(t[:-1], r["episode"].actions[:, 0], where="post", lw=0.8, color="tab:red")
        axes[2, k].set_ylabel("action [N m]")
        axes[2, k].set_xlabel("time [s]")
        for ax in axes[1:, k]:
            ax.grid(alpha=0.3)
            if r["summary"]["reached_at_s"] is not None:
                ax.axvline(r["summary"]["reached_at_s"], color="k", ls="--", lw=0.8)
    fig.suptitle("Fig. 2: pendulum landscapes and greedy swing-up from hanging, |a| ≤ 1 N m\n"
                 "library defaults: $t_e$ = 0.5 s, $\\Delta t$ = 0.1 s, P = 40 (N m)$^2$ s, Q = 1 (N m)$^2$/s, "
                 "$\\sigma^2$ = 1 (about 10× the script's P and Q)")
    return fig


def run(out, quick: bool = False, seed: int = 0) -> dict:
    data = compute(quick, seed)
    files = save(plot, data, out, "fig2")
    lines = []
    for r in data["rows"]:
        f = r["landscape"][next(iter(r["landscape"].data_vars))]
        i = np.unravel_index(int(np.argmax(f.values)), f.shape)
        at = (float(r["landscape"]["theta"][i[0]]), float(r["landscape"]["theta_dot"][i[1]]))
        s = r["summary"]
        lines.append(f"| {plotting.MEASURE_LABELS[r['measure']]} | max {float(f.values[i]):.3f} nats at θ={at[0]:.2f}, "
                     f"θ̇={at[1]:.2f} | upright {fmt_time(s['reached_at_s'])} (paper ≈ {CLAIM[r['measure']]:g} s) | "
                     f"mean \\|a\\| last 5 s {s['mean_abs_action_last_5s']:.2g} N m |")
    report = ("## Fig. 2: pendulum landscapes and swing-up\n\n"
              "Paper: every measure peaks at upright; the greedy controller swings up with |a| ≤ 1 "
              "(≈ 13 s empowerment, ≈ 10 s kicked CEF and controlled Lyapunov).\n\n"
              "Settings: the library's defaults, t_e = 0.5 s at Δt = 0.1 s, P = 40 (N·m)² s, "
              "Q = 1 (N·m)²/s, observation-noise variance 1 (the authors' script's numbers read in the "
              "library's units, about 10× the script's power and process noise; the script's own channel "
              "is P = 4 (N·m)² s, Q = 0.1 (N·m)²/s).\n\n"
              f"Measured ({'quick: ' if quick else ''}{data['rows'][0]['landscape'].attrs['grid']} grid, "
              f"{data['duration']:g} s episodes, seed {seed}):\n\n"
              "| measure | landscape | swing-up | holding effort |\n|---|---|---|---|\n" + "\n".join(lines) +
              "\n\n![Fig. 2](fig2.png)\n")
    return {"files": files, "report": report,
            "numbers": {r["measure"]: r["summary"] for r in data["rows"]}}
