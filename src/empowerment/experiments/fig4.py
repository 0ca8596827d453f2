"""Fig. 4: the double pendulum's landscape in 2-D slices through its 4-D state (the other
components at 0), the paper's greedy rule traversing it from hanging, and the library's
receding-horizon planner holding upright, and (full run only) the library's default, the
whole-trajectory rule, swinging up from hanging and holding.

Paper's claim: the measure is maximal at the upright state in every slice, and climbing it
drives the double pendulum upright. The paper's greedy rule does not balance the double
pendulum (its closed loop at upright is unstable: `empowerment stability double-pendulum
--rule parabola`); the planner (rule "plan", an extension) holds it from 0.005 rad; the
whole-trajectory rule (rule "trajectory", the system's default, an extension: the measure
summed over a 45 s window by IPOPT, tracked by re-solves, no reward) swings it up from hanging
and holds it. Every episode is drawn as it is (docs/results.md, "Double pendulum")."""

from __future__ import annotations

import numpy as np

from .. import control, plotting, systems
from ._shared import controller_landscape, episode, fmt_time, save

SLICES = ((0, 1), (2, 3), (0, 2))

#: The greedy setting that came closest to upright of those tried (docs/results.md, "Double pendulum"):
#: it pumps the links up but does not hold them. The slices show the paper's measure.
TRAVERSAL = control.Controller.from_settings(measure="controlled-lyapunov", horizon=1.0, observation=(0, 1),
                                             lookahead=0.1, process_noise=0.1)


#: Where the planner's hold starts: 0.005 rad off upright at rest.
HOLD_START = (0.005, 0.0, 0.0, 0.0)

#: The planner of the hold (20 segments of 0.1 s over 2 s) and the measure of the slices: the
#: library's default measure (empowerment, t_e = 0.5 s).
HOLD = control.Controller.from_settings(rule="plan")

#: The whole-trajectory swing-up's length [s] (full run only: it costs minutes of IPOPT).
SWING_UP_S = 60.0


def compute(quick: bool = False, seed: int = 0) -> dict:
    dp = systems.double_pendulum()
    grid = (21, 21) if quick else (101, 101)
    slices = [controller_landscape(dp, HOLD, axes=ax, grid=grid) for ax in SLICES]
    duration = 30.0 if quick else 60.0
    ep, summary, wall = episode(dp, TRAVERSAL, duration, seed)
    hold_s = 5.0 if quick else 20.0
    hold, hold_summary = control.run(dp, HOLD, x0=HOLD_START, duration=hold_s, seed=seed)
    swing = None if quick else episode(dp, control.default_controller(dp), SWING_UP_S, seed)
    return {"system": dp, "controller": HOLD, "slices": slices, "episode": ep, "summary": summary,
            "duration": duration, "traversal": TRAVERSAL, "hold": hold, "hold_summary": hold_summary,
            "hold_s": hold_s, "swing_up": swing, "swing_controller": control.default_controller(dp)}


def plot(data):
    fig, axes = plotting.subplots(2, 3, figsize=(12, 7), height_ratios=[1.6, 1])
    ep = data["episode"]
    for k, ds in enumerate(data["slices"]):
        traj = [("greedy traversal from hanging", ep.states)] if k == 0 else ()
        plotting.landscape_axes(axes[0, k], ds, trajectories=traj,
                                title=f"slice ({', '.join(plotting.symbol(d) for d in ds[next(iter(ds.data_vars))].dims)}),"
                                      " others 0")
    task = data["system"].task
    err = np.asarray(task.distance(ep.states))
    hold = data["hold"]
    axes[1, 0].semilogy(ep.times, err, lw=1, label="greedy rule (paper) from hanging")
    axes[1, 0].semilogy(np.asarray(hold.times), np.asarray(task.distance(hold.states)), lw=1.2, color="tab:green",
                        label=f"planner from {HOLD_START[0]:g} rad")
    swing = data["swing_up"]
    if swing is not None:
        axes[1, 0].semilogy(swing[0].times, np.asarray(task.distance(swing[0].states)), lw=1.2, color="tab:purple",
                            label="whole-trajectory rule from hanging")
        axes[1, 2].step(swing[0].times[:-1], swing[0].actions[:, 0], where="post", lw=0.8, color="tab:purple",
                        label="whole-trajectory rule")
    axes[1, 0].axhline(task.goal_tolerance, color="k", ls="--", lw=0.8, label="goal tolerance")
    axes[1, 0].set_ylabel("distance from upright [rad]")
    axes[1, 0].legend(fontsize=7)
    for i, n in enumerate(("theta1_dot", "theta2_dot")):
        axes[1, 1].plot(ep.times, ep.states[:, 2 + i], lw=1, label=plotting.axis_label(n, "rad/s"))
    axes[1, 1].set_ylabel("angular velocity [rad/s]")
    axes[1, 1].legend(fontsize=7)
    axes[1, 2].step(ep.times[:-1], ep.actions[:, 0], where="post", lw=0.8, color="tab:red", label="greedy rule")
    axes[1, 2].step(np.asarray(hold.times)[:-1], np.asarray(hold.actions)[:, 0], where="post", lw=1.2,
                    color="tab:green", label="planner")
    axes[1, 2].set_ylabel("action (torque at the middle joint) [N m]")
    axes[1, 2].legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    c, tr = data["controller"].measure, data["traversal"]
    d = data["controller"].rule
    fig.suptitle(f"Fig. 4: double pendulum, {plotting.MEASURE_LABELS[c.measure]} ($t_e$ = {c.horizon:g} s, "
                 f"$\\Delta t$ = {c.dt:g} s, P = {c.power:g})\nPaper's greedy rule, "
                 f"{plotting.MEASURE_LABELS[tr.measure.measure]} ($t_e$ = {tr.measure.horizon:g} s, observing the "
                 f"angles, lookahead {tr.rule.lookahead:g} s): pumps up, does not balance (upright: "
                 f"{fmt_time(data['summary']['reached_at_s'])}, closest {float(err.min()):.2f} rad)\n"
                 f"Receding-horizon planner (an extension: {d.horizon:g} s, {d.segments} segments, the "
                 f"measure summed, no reward) from {HOLD_START[0]:g} rad: held {data['hold_summary']['held_s']:g} s "
                 f"of {data['hold_s']:g} s\n{_swing_line(data)}", fontsize=10)
    return fig


def _swing_line(data) -> str:
    if data["swing_up"] is None:
        return "Whole-trajectory rule (the default, an extension): not run with --quick (minutes of IPOPT)"
    s, r = data["swing_up"][1], data["swing_controller"].rule
    return (f"Whole-trajectory rule (the default, an extension: the measure summed over {r.window:g} s by IPOPT, "
            f"re-solved every {r.track_every:g} s, no reward) from hanging: upright {fmt_time(s['reached_at_s'])}, "
            f"held {s['held_s']:g} s")


def run(out, quick: bool = False, seed: int = 0) -> dict:
    data = compute(quick, seed)
    files = save(plot, data, out, "fig4")
    lines = []
    for ds in data["slices"]:
        f = ds[next(iter(ds.data_vars))]
        i = np.unravel_index(int(np.argmax(f.values)), f.shape)
        at = ", ".join(f"{d}={float(ds[d][j]):.2f}" for d, j in zip(f.dims, i))
        lines.append(f"| ({', '.join(f.dims)}) | {float(f.values[i]):.3f} nats at ({at}) | {float(f.values.min()):.3f} nats |")
    s = data["summary"]
    err = np.asarray(data["system"].task.distance(data["episode"].states))
    report = ("## Fig. 4: double pendulum slices and traversal\n\n"
              "Paper: the measure peaks at upright in every slice, and the greedy controller brings the double "
              "pendulum upright.\n\n"
              f"Measured ({data['slices'][0].attrs['grid']} grid per slice, others at 0):\n\n"
              "| slice | maximum | minimum |\n|---|---|---|\n" + "\n".join(lines) +
              f"\n\nTraversal ({data['duration']:g} s from hanging, seed {seed}): upright {fmt_time(s['reached_at_s'])}, "
              f"closest approach to upright {float(err.min()):.3f} rad, with the greedy setting that came closest of "
              "those tried (controlled Lyapunov, t_e = 1 s, observing the angles, lookahead 0.1 s, Q = 0.1; with the "
              "empowerment settings of the slices the three candidates score symmetrically at rest and it stays "
              "hanging). **Not reproduced:** the paper's greedy rule does not balance the double pendulum "
              "in any setting tried; the episode is drawn as it is (its closed loop at upright is unstable: "
              "`empowerment stability double-pendulum --rule parabola`).\n\n"
              f"Planner (an extension, not the paper's rule: 20 segments "
              f"of 0.1 s, the measure summed, no reward) from {HOLD_START[0]:g} rad at rest: held "
              f"{data['hold_summary']['held_s']:g} s of {data['hold_s']:g} s, final distance from upright "
              f"{float(np.asarray(data['system'].task.distance(data['hold'].states))[-1]):.2e} rad.\n\n"
              f"{_swing_line(data)}.\n\n"
              "![Fig. 4](fig4.png)\n")
    swing = None if data["swing_up"] is None else data["swing_up"][1]
    return {"files": files, "report": report, "numbers": {"summary": s, "min_upright_error_rad": float(err.min()),
                                                          "planner_hold": data["hold_summary"], "swing_up": swing}}
