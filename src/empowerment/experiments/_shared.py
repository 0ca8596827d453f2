"""Pieces the figure modules share: the controller's own measure as a landscape, episodes."""

from __future__ import annotations

import time

import numpy as np

from .. import control, plotting
from .landscapes import compute_landscape


def controller_landscape(system, ctl, *, axes=(0, 1), grid=(51, 51), base_state=None, ranges=None):
    """The landscape of exactly the measure the controller `ctl` climbs."""
    model = system if ctl.observation is None else system.replace(observation=ctl.observation)
    return compute_landscape(model, measure=ctl.measure, axes=axes, grid=grid, base_state=base_state, ranges=ranges,
                             horizon=ctl.horizon, dt=ctl.dt, integrator=ctl.integrator, power=ctl.power,
                             obs_noise=ctl.obs_noise, process_noise=ctl.process_noise)


def episode(system, ctl, duration, seed=0):
    """(episode, summary, wall seconds) of the controller from the hanging state."""
    start = time.perf_counter()
    ep = control.run_episode(system, np.array(control.HANGING[system.name]), ctl, duration=duration, seed=seed)
    ep = type(ep)(*[np.asarray(v) for v in ep])
    wall = time.perf_counter() - start
    return ep, control.summarize(system, ep, ctl), wall


def save(fig, out, stem, outputs):
    files = [outputs.save_figure(fig, out / f"{stem}.png", dpi=150), outputs.save_figure(fig, out / f"{stem}.pdf")]
    plotting.close(fig)
    return files


def fmt_time(t):
    return "never" if t is None else f"{t:.2f} s"
