"""Validation figure (not the paper's): the linear response against the true nonlinear channel.

The pendulum's empowerment (t_e = 0.5 s, Δt = 1 ms Euler steps, observation-noise variance 1,
no process noise) at upright and hanging as the power P grows from 0.1 to 100 (N·m)² s: the
linear-response capacity (the library's measure) beside the nested Monte Carlo estimate of
I(A; Y) when the nonlinear pendulum is driven by the linear channel's optimal Gaussian input
(`nonlinear.nonlinear_channel`), with 95 % intervals; and the relative gap over (θ, θ̇) at
two powers (`nonlinear.relative_gap_function` through `landscape`).

The paper's premise is weak control: the linear response describes small actions. This
figure says in numbers how small."""

from __future__ import annotations

import numpy as np
from scipy import stats

from .. import landscape, nonlinear, plotting, systems
from ..landscape import state_grid
from ..measure_spec import MeasureSpec

SPEC = MeasureSpec("empowerment", horizon=0.5, dt=1e-3, integrator="euler", obs_noise=1.0, process_noise=0.0)
STATES = {"upright": (0.0, 0.0), "hanging": (np.pi, 0.0)}
GAP_POWERS = (10.0, 100.0)
#: |relative gap| below this counts as "the linear response holds" in the report.
HOLDS_WITHIN = 0.05


def compute(quick: bool = False, seed: int = 0, *, n_powers: int | None = None, samples: int | None = None,
            grid: int | None = None, gap_samples: int = 512) -> dict:
    """The P sweep (`n_powers` powers from 0.1 to 100, `samples` each) and the gap landscapes
    (`grid`² states, `gap_samples` each); the defaults depend on `quick`."""
    pend = systems.pendulum()
    powers = np.logspace(-1, 2, n_powers or (7 if quick else 13))
    samples = samples or (1024 if quick else 8192)
    sweep = {name: [nonlinear.nonlinear_channel(pend, x, SPEC.replace(power=float(P)), samples=samples, seed=seed)
                    for P in powers] for name, x in STATES.items()}
    n = grid or (15 if quick else 41)
    theta, theta_dot = np.linspace(-np.pi, np.pi, n), np.linspace(-8.0, 8.0, n)
    states = state_grid({0: theta, 1: theta_dot}, [0.0, 0.0])
    gaps = {}
    for P in GAP_POWERS:
        fn = nonlinear.relative_gap_function(pend, SPEC.replace(power=P), samples=gap_samples, batches=4, seed=seed)
        gaps[P] = landscape(fn, states, chunk_size=256)
    return {"system": pend, "powers": powers, "sweep": sweep, "theta": theta, "theta_dot": theta_dot, "gaps": gaps,
            "samples": samples}


def _interval(check) -> float:
    return float(stats.t.ppf(0.975, check.batches - 1) * check.stderr)


def plot(data):
    fig = plotting.figure(figsize=(13, 4.2))
    axes = fig.subplots(1, 3, width_ratios=[1.2, 1, 1])
    ax = axes[0]
    P = data["powers"]
    for (name, checks), color in zip(data["sweep"].items(), ("tab:blue", "tab:orange")):
        ax.plot(P, [c.linear for c in checks], color=color, lw=1.5, label=f"{name}: linear response")
        ax.errorbar(P, [c.nonlinear for c in checks], yerr=[_interval(c) for c in checks], fmt="o", ms=3.5,
                    color=color, mfc="white", capsize=2, label=f"{name}: nonlinear channel (95 %)")
    ax.set_xscale("log")
    ax.set_xlabel(r"power $P$ [(N m)$^2$ s]")
    ax.set_ylabel("empowerment [nats]")
    ax.set_title(f"pendulum, $t_e$ = 0.5 s, $\\Delta t$ = 1 ms (Euler), {data['samples']} samples")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    extent = [data["theta"][0], data["theta"][-1], data["theta_dot"][0], data["theta_dot"][-1]]
    limit = max(0.05, max(float(np.max(np.abs(g))) for g in data["gaps"].values()))
    for ax, (power, gap) in zip(axes[1:], data["gaps"].items()):
        im = ax.imshow(100 * gap.T, origin="lower", extent=extent, aspect="auto", cmap="RdBu_r",
                       vmin=-100 * limit, vmax=100 * limit)
        ax.set_xlabel(plotting.axis_label("theta", "rad"))
        ax.set_ylabel(plotting.axis_label("theta_dot", "rad/s"))
        ax.set_title(f"relative gap (nonlinear − linear)/linear at $P$ = {power:g}")
        fig.colorbar(im, ax=ax, label="gap [%]")
    fig.suptitle("Is the linear response right? The true nonlinear channel driven by the linear channel's "
                 "optimal input (empowerment.nonlinear)")
    return fig


def _power(p) -> str:
    return "none of the sweep" if p is None else f"{p:.3g} (N m)² s"


def regime(data) -> dict:
    """Where the linear response holds, in numbers: per state the largest P of the sweep up to
    which every |gap| is below HOLDS_WITHIN to within its 95 % interval, and per landscape
    power the share of states with |gap| < HOLDS_WITHIN."""
    out = {}
    for name, checks in data["sweep"].items():
        ok = [abs(c.relative_gap) - _interval(c) / c.linear < HOLDS_WITHIN for c in checks]
        first_bad = next((i for i, good in enumerate(ok) if not good), len(ok))
        out[f"{name}_holds_up_to_power"] = float(data["powers"][first_bad - 1]) if first_bad else None
    for power, gap in data["gaps"].items():
        out[f"share_within_at_power_{power:g}"] = float(np.mean(np.abs(gap) < HOLDS_WITHIN))
        out[f"largest_abs_gap_at_power_{power:g}"] = float(np.max(np.abs(gap)))
    return out


def run(out, quick: bool = False, seed: int = 0) -> dict:
    from ._shared import save

    data = compute(quick, seed)
    files = save(plot, data, out, "validation")
    return {"files": files, **report(data)}


def report(data) -> dict:
    """The report section and the numbers of computed `data`."""
    r = regime(data)
    rows = "\n".join(f"| {name} | {P:g} | {c.linear:.4f} | {c.nonlinear:.4f} ± {c.stderr:.4f} | {100 * c.relative_gap:+.1f}% |"
                     for name, checks in data["sweep"].items() for P, c in zip(data["powers"], checks))
    numbers = {"regime": r, "sweep": {name: [c.to_dict() for c in checks] for name, checks in data["sweep"].items()},
               "powers": data["powers"].tolist()}
    text = ("## Validation: the linear response against the nonlinear channel (not in the paper)\n\n"
            "The paper's measures rest on the linear response. Driving the nonlinear pendulum with the linear "
            "channel's optimal Gaussian input and estimating I(A; Y) by nested Monte Carlo (`empowerment validate`):\n\n"
            "| state | P [(N m)² s] | linear [nats] | nonlinear [nats] | gap |\n|---|---|---|---|---|\n" + rows +
            f"\n\nThe gap is within {100 * HOLDS_WITHIN:g}% (to its 95 % interval) up to "
            f"P = {_power(r['upright_holds_up_to_power'])} at upright and P = {_power(r['hanging_holds_up_to_power'])} "
            "at hanging; over the (θ, θ̇) grid "
            + ", ".join(f"{100 * r[f'share_within_at_power_{p:g}']:.0f}% of states are within it at P = {p:g} "
                        f"(largest |gap| {100 * r[f'largest_abs_gap_at_power_{p:g}']:.1f}%)" for p in GAP_POWERS)
            + ".\n\n![validation](validation.png)\n")
    return {"report": text, "numbers": numbers}
