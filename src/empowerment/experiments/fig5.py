"""Fig. 5: the cart-pole traversal under the greedy controller (`control.default_controller
(systems.cart_pole())`: controlled Lyapunov, t_e = 1 s, observing (θ, θ̇)), over the measure's
(θ, θ̇) slice at x = ẋ = 0.

Paper's claim: the greedy controller swings the pole up and balances it."""

from __future__ import annotations


from .. import control, plotting, systems
from ._shared import controller_landscape, episode, fmt_time, save


def compute(quick: bool = False, seed: int = 0) -> dict:
    cp = systems.cart_pole()
    ctl = control.default_controller(cp)
    ds = controller_landscape(cp, ctl, axes=(1, 3), grid=(31, 31) if quick else (101, 101))
    duration = 20.0 if quick else 30.0
    ep, summary, wall = episode(cp, ctl, duration, seed)
    return {"system": cp, "controller": ctl, "landscape": ds, "episode": ep, "summary": summary, "duration": duration}


def plot(data):
    fig = plotting.figure(figsize=(11, 5.5))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.1, 1])
    ax = fig.add_subplot(gs[:, 0])
    ep, s = data["episode"], data["summary"]
    plotting.landscape_axes(ax, data["landscape"], trajectories=[("traversal from hanging", ep.states)],
                            title=r"slice ($\theta$, $\dot\theta$) at $x$ = $\dot x$ = 0")
    axes = [fig.add_subplot(gs[i, 1]) for i in range(3)]
    tt, th = plotting.wrapped_path(ep.times, ep.states[:, 1], False, True)
    axes[0].plot(tt, th, lw=1)
    axes[0].set_ylabel(r"$\theta$ [rad]")
    axes[1].plot(ep.times, ep.states[:, 0], lw=1, color="tab:green")
    axes[1].set_ylabel("$x$ [m]")
    axes[2].step(ep.times[:-1], ep.actions[:, 0], where="post", lw=0.8, color="tab:red")
    axes[2].set_ylabel("force [N]")
    axes[2].set_xlabel("time [s]")
    for a in axes:
        a.grid(alpha=0.3)
        if s["reached_at_s"] is not None:
            a.axvline(s["reached_at_s"], color="k", ls="--", lw=0.8)
    c = data["controller"].measure
    fig.suptitle(f"Fig. 5: cart-pole, greedy {plotting.MEASURE_LABELS[c.measure]} ($t_e$ = {c.horizon:g} s, "
                 f"observing $\\theta$, $\\dot\\theta$): upright {fmt_time(s['reached_at_s'])}")
    return fig


def run(out, quick: bool = False, seed: int = 0) -> dict:
    data = compute(quick, seed)
    files = save(plot, data, out, "fig5")
    s = data["summary"]
    report = ("## Fig. 5: cart-pole traversal\n\n"
              "Paper: the greedy controller swings the pole up and balances it.\n\n"
              f"Measured ({data['duration']:g} s from hanging, seed {seed}, deterministic plant): upright "
              f"{fmt_time(s['reached_at_s'])}, held {s['held_s']:.2f} s, cart excursion {s['cart_excursion_m']:.2f} m, "
              f"mean |a| over the last 5 s {s['mean_abs_action_last_5s']:.3g} N.\n\n![Fig. 5](fig5.png)\n")
    return {"files": files, "report": report, "numbers": s}
