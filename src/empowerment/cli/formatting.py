"""The human output of each command: its result dict (what --json prints) as text."""

from __future__ import annotations


def _state(r: dict) -> str:
    return ", ".join(f"{k}={v:g} {r['state_units'][k]}".strip() for k, v in r["state"].items())


def value(r: dict) -> str:
    s = r["settings"]
    return (f"{r['measure']} of {r['system']} at ({_state(r)}): {r['value']:.6g} {r['units']}  "
            f"[t_e={s['horizon_s']:g} s, dt={s['dt_s']:g} s ({s['integrator']}), T_e={s['T_e']}, T_a={s['T_a']}, "
            f"ΔT={s['delta_T']}, P={s['power']:g}, obs noise={s['obs_noise']}, process noise={s['process_noise']}]")


def validate(r: dict) -> str:
    s = r["settings"]
    return (f"{r['measure']} of {r['system']} at ({_state(r)}): linear response {r['linear']:.6g} {r['units']}, "
            f"nonlinear channel {r['nonlinear']:.6g} ± {r['stderr']:.2g} {r['units']} "
            f"(relative gap {'n/a' if r['relative_gap'] is None else format(r['relative_gap'], '+.3g')}; contrastive lower estimate {r['lower']:.6g}; "
            f"{r['samples']} samples in {r['batches']} batches, {r['wall_s']:.2f} s)  "
            f"[t_e={s['horizon_s']:g} s, dt={s['dt_s']:g} s ({s['integrator']}), P={s['power']:g}, "
            f"obs noise={s['obs_noise']}, process noise={s['process_noise']}]")


def control(r: dict) -> str:
    reached = "never" if r["reached_at_s"] is None else f"at {r['reached_at_s']:.2f} s"
    return (f"{r['system']}: upright {reached}, held {r['held_s']:.2f} s, mean |a| over the last 5 s "
            f"{r['mean_abs_action_last_5s']:.3g}  [{r['settings']['measure']['measure']}, rule "
            f"{r['settings']['decision']['rule']}, {r['duration_s']:g} s episode, "
            f"seed {r['seed']}, {r['wall_s']:.2f} s wall]")


#: The columns of a stability sweep that are results, not swept settings.
_SWEEP_RESULTS = ("spectral_radius", "coupled_spectral_radius", "open_loop_spectral_radius", "holds", "growth_per_s")


def _sweep(r: dict) -> str:
    names = [k for k in r["sweep"][0] if k not in _SWEEP_RESULTS]
    lines = [f"{r['system']}: closed-loop spectral radius per decision step across settings",
             "  ".join(f"{n:>14}" for n in (*names, "rho", "open-loop rho", "holds"))]
    for row in r["sweep"]:
        lines.append("  ".join(f"{str(row[n]):>14}" for n in names)
                     + f"  {row['spectral_radius']:>14.6f}  {row['open_loop_spectral_radius']:>14.6f}"
                     + f"  {'yes' if row['holds'] else 'no':>14}")
    return "\n".join(lines)


def stability(r: dict) -> str:
    if "sweep" in r:
        return _sweep(r)
    at = ", ".join(f"{n}={v:g}" for n, v in zip(r["state_names"], r["at"]))
    verdict = ("holds it" if r["holds"] else "cannot hold it")
    grow = r["growth_per_s"]
    rate = (f"offsets decay by e every {-1 / grow:.3g} s" if grow < 0 else
            f"offsets grow by e every {1 / grow:.3g} s" if grow > 0 else "offsets neither grow nor decay")
    gain = ", ".join(f"{v:.4g}" for v in r["gain"][0])
    marginal = (f", {r['marginal']} marginal mode(s) at 1 (coordinates nothing depends on), the others "
                f"{r['coupled_spectral_radius']:.6f}" if r["marginal"] else "")
    return (f"{r['system']} at ({at}), rule {r['rule']}: closed-loop rho = {r['spectral_radius']:.6f} per "
            f"{r['decision_dt_s']:g} s decision step{marginal} ({verdict}; {rate}); open loop rho = "
            f"{r['open_loop_spectral_radius']:.6f}; gain da/dx = [{gain}]")


def landscape(r: dict) -> str:
    at = ", ".join(f"{k}={v:.3g}" for k, v in r["argmax"].items())
    return (f"{r['measure']} landscape of {r['system']} on {'x'.join(map(str, r['grid']))}: "
            f"max {r['max']:.4g} {r['units']} at ({at}), min {r['min']:.4g} {r['units']} "
            f"[{r['wall_s']:.1f} s]; wrote {', '.join(r['files'])}"
            + (f" ({r['resumed_chunks']} of {r['chunks']} chunks resumed)" if r.get("resumed_chunks") else "")
            + (f" (kept from the interrupted run: {', '.join(r['kept'])})" if r.get("kept") else ""))


def reproduce(r: dict) -> str:
    return (f"reproduced {', '.join(r['figures'])} in {r['wall_s']:.1f} s"
            f"{' (--quick)' if r['quick'] else ''}; report: {r['report']}")


def _system(name: str, s: dict) -> list[str]:
    unit = f" [{s['action_units']}]" if s["action_units"] else ""
    bound = (f"|a| <= {s['action_bound']:g}{' ' + s['action_units'] if s['action_units'] else ''}"
             if s["action_bound"] is not None else "unbounded")
    step = f"; a map, one step per {s['dt_s']:g} s" if s["kind"] == "DiscreteSystem" else ""
    params = ", ".join(f"{k} = {v:g}" + (f" {s['param_units'].get(k)}" if s["param_units"].get(k, "1") != "1"
                                          else "") for k, v in s["params"].items())
    return [f"{name}: {s['description']}", f"    state: {', '.join(s['state'])}",
            f"    action: {s['action_dim']} component{'s' if s['action_dim'] > 1 else ''}{unit}, {bound}{step}",
            f"    params: {params}"]


def systems(r: dict) -> str:
    # Entries that are not systems (e.g. config_file) are skipped.
    return "\n".join(line for name, s in r.items() if isinstance(s, dict) for line in _system(name, s))
