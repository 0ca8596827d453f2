"""One controller episode written out: its data (netCDF), a figure of state, action and score
over time (PNG, PDF), and a GIF of the system moving."""

from __future__ import annotations

from pathlib import Path

from .. import outputs
from ..controller import episode_dataset
from ..progress import Progress

EPISODE_FILES = ("episode.nc", "episode.json", "episode.png", "episode.pdf", "episode.gif")


def write_episode(system, episode, summary: dict, settings: dict, out_dir, *, force: bool = False,
                  gif: bool = True, max_frames: int = 150, animate_as=None, key: str | None = None,
                  wait: bool = False, note=None, progress: bool = True) -> list[Path]:
    """Write `episode.nc`, `episode.json` (summary and settings), `episode.png/.pdf` and
    `episode.gif` into `out_dir` atomically, refusing existing files unless `force`.
    `episode.nc` is `controller.episode_dataset`, what `Episode.to_xarray` returns.

    `animate_as`: `(system, episode in its coordinates)` to draw the GIF with instead (default:
    `system` itself, drawn by its task's `links` when it has them).

    Holds the folder's `outputs.output_lock` (`wait`, `note` as there; re-entrant, so a
    caller may hold it around the whole episode). `key` names the run (`outputs.run_key` /
    `outputs.command_key`; default: the system's name and `settings`): files that an
    interrupted write with the same key left are overwritten without `force`. An unwritable
    file raises `outputs.OutputWriteError`. `progress`: a bar while the GIF is written."""
    from .. import plotting

    if key is None:
        key = outputs.run_key({"episode": system.name, "settings": settings})
    with outputs.output_lock(out_dir, wait=wait, note=note) as out:
        run = outputs.begin_outputs(out, EPISODE_FILES, key=key, force=force)
        files = [outputs.write_netcdf(out / "episode.nc", episode_dataset(episode, system, settings=settings,
                                                                                  summary=summary)),
                 outputs.write_json(out / "episode.json", {"summary": summary, "settings": settings})]
        run.record(*files)
        measure = settings.get("controller", {}).get("measure", {}).get("measure", "")
        fig = plotting.episode_figure(episode, system, reached_at=summary.get("reached_at_s"),
                                      title=f"{system.name}: greedy {measure} controller")
        try:
            for name in ("episode.png", "episode.pdf"):
                files.append(outputs.save_figure(fig, out / name, **({"dpi": 150} if name.endswith(".png") else {})))
                run.record(files[-1])
        finally:
            plotting.close(fig)
        drawn_system, drawn = (system, episode) if animate_as is None else animate_as
        if gif and plotting.can_animate(drawn_system):
            gif_bar = Progress("episode.gif", unit="frame", enabled=progress)
            files.append(outputs.atomic_write(out / "episode.gif",
                                              lambda tmp: plotting.animate(drawn, drawn_system, tmp, max_frames=max_frames,
                                                                           progress=gif_bar)))
        run.finish()
    return files
