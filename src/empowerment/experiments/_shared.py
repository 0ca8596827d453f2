"""Pieces the figure modules share: the controller's own measure as a landscape, episodes."""

from __future__ import annotations

import numpy as np

from .. import control, outputs, plotting
from .landscape_files import compute_landscape


def controller_landscape(system, ctl, *, axes=(0, 1), grid=(51, 51), base_state=None, ranges=None):
    """The landscape of exactly the measure the controller `ctl` climbs."""
    return compute_landscape(system, ctl.measure, axes=axes, grid=grid, base_state=base_state, ranges=ranges)


def episode(system, ctl, duration, seed=0):
    """(episode, summary, wall seconds) of the controller from the task's start (hanging)."""
    ep, summary = control.run(system, ctl, duration=duration, seed=seed)
    return type(ep)(*[np.asarray(v) for v in ep]), summary, summary["wall_s"]


def save(plot, data, out, stem):
    """Draw `plot(data)` in the library's style and write it as `stem`.png and `stem`.pdf."""
    with plotting.style():
        fig = plot(data)
    files = [outputs.save_figure(fig, out / f"{stem}.png", dpi=150), outputs.save_figure(fig, out / f"{stem}.pdf")]
    plotting.close(fig)
    return files


def fmt_time(t):
    return "never" if t is None else f"{t:.2f} s"
