"""Fig. 3: the measure at the landscape's maximum converges as Δt → 0 (refining fourfold).

Paper's claim: with the action energy budgeted as ∫|a|²dt, the linear-response measure has a
continuous-time limit, so values at fixed t_e settle as Δt shrinks."""

from __future__ import annotations

import numpy as np

from .. import plotting, systems
from ..measure_spec import MeasureSpec
from ._shared import save
from .landscape_files import compute_landscape

HORIZON = 0.512  # a whole number of steps for every Δt below
DTS = (0.016, 0.004, 0.001, 0.00025)
#: Euler is the paper's discretization (error O(Δt): changes shrink ≈ 4× per fourfold refinement);
#: RK4, the library's default, converges faster (≈ 16×: the O(Δt²) Riemann sum of the Gramian).
INTEGRATORS = ("euler", "rk4")


def compute(quick: bool = False, seed: int = 0, measures=None) -> dict:
    pend = systems.pendulum()
    measures = measures or (("empowerment",) if quick else ("empowerment", "kicked-cef", "controlled-lyapunov"))
    grid = (21, 21) if quick else (61, 61)
    rows = []
    for m in measures:
        ds = compute_landscape(pend, MeasureSpec(measure=m, horizon=HORIZON, dt=DTS[0]), grid=grid)
        f = ds[next(iter(ds.data_vars))]
        i = np.unravel_index(int(np.argmax(f.values)), f.shape)
        x = np.array([float(ds["theta"][i[0]]), float(ds["theta_dot"][i[1]])])
        for integrator in INTEGRATORS:
            values = [float(MeasureSpec(measure=m, horizon=HORIZON, dt=dt, integrator=integrator).bind(pend)(x))
                      for dt in DTS]
            rows.append({"measure": m, "integrator": integrator, "state": x, "values": values})
    return {"rows": rows, "grid": grid}


def _label(r) -> str:
    return f"{plotting.MEASURE_LABELS[r['measure']]}, {r['integrator'].upper() if r['integrator'] == 'rk4' else 'Euler'}"


def plot(data):
    fig, (a0, a1) = plotting.subplots(1, 2, figsize=(10, 3.9))
    for r in data["rows"]:
        style = "o-" if r["integrator"] == "euler" else "s--"
        a0.semilogx(DTS, r["values"], style, label=_label(r))
        d = np.abs(np.diff(r["values"]))
        a1.loglog(DTS[1:], np.where(d > 0, d, np.nan), style, label=_label(r))
    a0.set_ylabel("measure at the landscape maximum [nats]")
    a1.set_ylabel(r"$|C(\Delta t) - C(4\Delta t)|$ [nats]")
    for ax, ticks in ((a0, DTS), (a1, DTS[1:])):
        ax.set_xlabel(r"$\Delta t$ [s]")
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.invert_xaxis()
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Fig. 3: convergence as $\\Delta t \\to 0$, refining fourfold (pendulum, $t_e$ = {HORIZON} s, P = 1, "
                 "unit observation noise)")
    return fig


def run(out, quick: bool = False, seed: int = 0) -> dict:
    data = compute(quick, seed)
    files = save(plot, data, out, "fig3")
    lines = []
    for r in data["rows"]:
        d = np.abs(np.diff(r["values"]))
        ratios = d[:-1] / d[1:]
        lines.append(f"| {_label(r)} | ({r['state'][0]:.2f}, {r['state'][1]:.2f}) | "
                     + " | ".join(f"{v:.6f}" for v in r["values"]) + " | "
                     + ", ".join(f"{q:.1f}" for q in ratios) + " |")
    report = ("## Fig. 3: convergence as Δt → 0\n\n"
              "Paper: the measure has a continuous-time limit; refining Δt changes it less and less.\n\n"
              f"Measured at the maximum of a {data['grid'][0]}×{data['grid'][1]} landscape (Δt = {DTS[0]} s), "
              f"t_e = {HORIZON} s, P = 1, unit observation noise [nats]:\n\n"
              "| measure | state (θ, θ̇) | " + " | ".join(f"Δt={dt:g}" for dt in DTS) +
              " | successive change ratios |\n|---|---|" + "---|" * (len(DTS) + 1) + "\n" + "\n".join(lines) +
              "\n\nA ratio near 4 means first-order convergence in Δt under fourfold refinement (Euler, the paper's "
              "discretization), near 16 second order (RK4). The controlled Lyapunov measure (one action step, "
              "the final state observed) has no positive limit: the energy P spent in one step of length Δt moves the "
              "state by O(√(PΔt)), so its value itself falls ≈ 4× per refinement, C ∝ Δt, for either integrator.\n\n"
              "![Fig. 3](fig3.png)\n")
    return {"files": files, "report": report,
            "numbers": {f"{r['measure']}/{r['integrator']}": {"state": r["state"].tolist(), "dt": list(DTS),
                                                              "values": r["values"]} for r in data["rows"]}}
