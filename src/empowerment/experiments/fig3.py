"""Fig. 3: the measure at the landscape's maximum converges as Δt → 0 (refining fourfold).

Paper's claim: with the action energy budgeted as ∫|a|²dt, the linear-response measure has a
continuous-time limit, so values at fixed t_e settle as Δt shrinks."""

from __future__ import annotations

import numpy as np

from .. import outputs, plotting, systems
from .landscapes import compute_landscape, measure_function
from ._shared import save

HORIZON = 0.512  # a whole number of steps for every Δt below
DTS = (0.016, 0.004, 0.001, 0.00025)


def compute(quick: bool = False, seed: int = 0, measures=None) -> dict:
    pend = systems.pendulum()
    measures = measures or (("empowerment",) if quick else ("empowerment", "kicked-cef", "controlled-lyapunov"))
    grid = (21, 21) if quick else (61, 61)
    rows = []
    for m in measures:
        ds = compute_landscape(pend, measure=m, grid=grid, horizon=HORIZON, dt=DTS[0])
        f = ds[next(iter(ds.data_vars))]
        i = np.unravel_index(int(np.argmax(f.values)), f.shape)
        x = np.array([float(ds["theta"][i[0]]), float(ds["theta_dot"][i[1]])])
        values = [float(measure_function(pend, measure=m, horizon=HORIZON, dt=dt)[0](x)) for dt in DTS]
        rows.append({"measure": m, "state": x, "values": values})
    return {"rows": rows, "grid": grid}


def plot(data):
    fig, (a0, a1) = plotting.subplots(1, 2, figsize=(9, 3.6))
    for r in data["rows"]:
        label = plotting.MEASURE_LABELS[r["measure"]] + f" at θ={r['state'][0]:.2f}, θ̇={r['state'][1]:.2f}"
        a0.semilogx(DTS, r["values"], "o-", label=label)
        d = np.abs(np.diff(r["values"]))
        a1.loglog(DTS[1:], np.where(d > 0, d, np.nan), "s-", label=plotting.MEASURE_LABELS[r["measure"]])
    a0.set_xlabel(r"$\Delta t$ [s]")
    a0.set_ylabel("measure at the landscape maximum [nats]")
    a0.invert_xaxis()
    a0.legend(fontsize=7)
    a1.set_xlabel(r"$\Delta t$ [s]")
    a1.set_ylabel(r"$|C(\Delta t) - C(4\Delta t)|$ [nats]")
    a1.invert_xaxis()
    a1.legend(fontsize=7)
    for ax in (a0, a1):
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"Fig. 3: convergence as $\\Delta t \\to 0$ (pendulum, $t_e$ = {HORIZON} s, P = 1, "
                 "unit observation noise, RK4)")
    return fig


def run(out, quick: bool = False, seed: int = 0) -> dict:
    data = compute(quick, seed)
    files = save(plot(data), out, "fig3", outputs)
    lines = []
    for r in data["rows"]:
        d = np.abs(np.diff(r["values"]))
        ratios = d[:-1] / d[1:]
        lines.append(f"| {plotting.MEASURE_LABELS[r['measure']]} | ({r['state'][0]:.2f}, {r['state'][1]:.2f}) | "
                     + " | ".join(f"{v:.6f}" for v in r["values"]) + " | "
                     + ", ".join(f"{q:.1f}" for q in ratios) + " |")
    report = ("## Fig. 3: convergence as Δt → 0\n\n"
              "Paper: the measure has a continuous-time limit; refining Δt changes it less and less.\n\n"
              f"Measured at the maximum of a {data['grid'][0]}×{data['grid'][1]} landscape (Δt = {DTS[0]} s), "
              f"t_e = {HORIZON} s, P = 1, unit observation noise [nats]:\n\n"
              "| measure | state (θ, θ̇) | " + " | ".join(f"Δt={dt:g}" for dt in DTS) +
              " | successive change ratios |\n|---|---|" + "---|" * (len(DTS) + 1) + "\n" + "\n".join(lines) +
              "\n\nA ratio near 4 means first-order convergence in Δt under fourfold refinement.\n\n"
              "![Fig. 3](fig3.png)\n")
    return {"files": files, "report": report,
            "numbers": {r["measure"]: {"state": r["state"].tolist(), "dt": list(DTS), "values": r["values"]}
                        for r in data["rows"]}}
