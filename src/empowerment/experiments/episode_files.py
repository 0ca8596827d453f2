"""One controller episode written out: its data (netCDF), a figure of state, action and score
over time (PNG, PDF), and a GIF of the system moving."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import outputs

EPISODE_FILES = ("episode.nc", "episode.json", "episode.png", "episode.pdf", "episode.gif")


def episode_dataset(system, episode, summary: dict, settings: dict):
    """The episode as an `xarray.Dataset` with dims `time` and `step`, units in attrs."""
    import empowerment as emp

    xr = outputs.require("xarray")
    t = np.asarray(episode.times)
    s = np.asarray(episode.states)
    a = np.asarray(episode.actions)
    data = {n: ("time", s[:, i], {"units": u or "1"}) for i, (n, u) in enumerate(zip(system.state_names, system.state_units))}
    for j in range(a.shape[1]):
        data[f"action_{j}" if a.shape[1] > 1 else "action"] = ("step", a[:, j], {"units": system.action_units or "1",
                                                                               "long_name": "action held over the step"})
    data["score"] = ("step", np.asarray(episode.scores), {"units": "nats",
                                                          "long_name": "best candidate's expected measure"})
    ds = xr.Dataset(data, coords={"time": ("time", t, {"units": "s"}), "step": ("step", t[:-1], {"units": "s",
                                  "long_name": "start of the decision step"})})
    ds.attrs.update({"system": system.name, "library": "empowerment", "library_version": emp.__version__,
                     "settings_json": json.dumps(settings), "summary_json": json.dumps(summary, default=str)})
    return ds


def write_episode(system, episode, summary: dict, settings: dict, out_dir, *, force: bool = False,
                  gif: bool = True, max_frames: int = 150, animate_as=None) -> list[Path]:
    """Write `episode.nc`, `episode.json` (summary and settings), `episode.png/.pdf` and
    `episode.gif` into `out_dir` atomically, refusing existing files unless `force`.

    `animate_as`: `(system, episode in its coordinates)` to draw the GIF with instead (default:
    `system` itself, drawn by its task's `links` when it has them)."""
    from .. import plotting

    out = outputs.check_targets(out_dir, EPISODE_FILES, force)
    files = [outputs.write_netcdf(out / "episode.nc", episode_dataset(system, episode, summary, settings)),
             outputs.write_json(out / "episode.json", {"summary": summary, "settings": settings})]
    measure = settings.get("controller", {}).get("measure", {}).get("measure", "")
    fig = plotting.episode_figure(episode, system, reached_at=summary.get("reached_at_s"),
                                  title=f"{system.name}: greedy {measure} controller")
    files += [outputs.save_figure(fig, out / "episode.png", dpi=150), outputs.save_figure(fig, out / "episode.pdf")]
    plotting.close(fig)
    drawn_system, drawn = (system, episode) if animate_as is None else animate_as
    if gif and plotting.can_animate(drawn_system):
        files.append(outputs.atomic_write(out / "episode.gif",
                                          lambda tmp: plotting.animate(drawn, drawn_system, tmp, max_frames=max_frames)))
    return files
