"""Figures: landscapes with trajectories, episode traces, animations (Fig. 3 draws its own).

The only module that imports matplotlib (the `plots` extra); it draws, it computes nothing.
Importing it changes no global state: figures are made by `subplots`/`figure` here, which
draw with the library's style (`STYLE`) on the non-interactive Agg canvas, whatever
matplotlib's backend is.
"""

from __future__ import annotations

import functools

import numpy as np

from .outputs import require
from .systems import wrap_angle

#: The figures' style, applied to each figure made here (not to matplotlib's global settings).
STYLE = {"figure.constrained_layout.use": True, "font.size": 9, "axes.titlesize": 9}

_SYMBOLS = {"theta": r"\theta", "theta1": r"\theta_1", "theta2": r"\theta_2", "x": "x", "y": "y", "z": "z"}
MEASURE_LABELS = {"empowerment": "empowerment", "kicked-cef": "kicked CEF",
                  "controlled-lyapunov": "controlled Lyapunov"}


def symbol(name: str) -> str:
    """Mathtext for a state name: theta_dot → $\\dot\\theta$, theta1 → $\\theta_1$."""
    dot = name.endswith("_dot")
    stem = name[:-4] if dot else name
    if stem not in _SYMBOLS:  # a user's name, shown as written (underscores escaped)
        text = stem.replace("_", r"\_")
        return f"$\\dot{{{text}}}$" if dot else f"${text}$"
    base = _SYMBOLS[stem]
    if not dot:
        return f"${base}$"
    head, _, sub = base.partition("_")
    return f"$\\dot{{{head}}}_{sub}$" if sub else f"$\\dot{{{head}}}$"


def axis_label(name: str, unit: str) -> str:
    return f"{symbol(name)} [{unit}]" if unit and unit != "1" else symbol(name)


def measure_label(measure: str, units: str) -> str:
    return f"{MEASURE_LABELS.get(measure, measure)} [{units}]"


def _matplotlib():
    require("matplotlib")
    import matplotlib.figure

    return matplotlib


def style():
    """A context in which matplotlib draws with the library's `STYLE` (text sizes are fixed
    when text is made, so a figure's drawing code runs inside it)."""
    return _matplotlib().rc_context(STYLE)


def _styled(draw):
    @functools.wraps(draw)
    def wrapper(*args, **kw):
        with style():
            return draw(*args, **kw)
    return wrapper


def figure(**kw):
    """A new figure with the library's style, not attached to any pyplot window (so it needs
    no display and is freed when dropped; `close` is kept for symmetry)."""
    with style():
        return _matplotlib().figure.Figure(**kw)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, height_ratios=None, width_ratios=None, **kw):
    """`(figure, axes)` as `matplotlib.pyplot.subplots`, with the library's style."""
    with style():
        fig = _matplotlib().figure.Figure(figsize=figsize)
        axes = fig.subplots(nrows, ncols, height_ratios=height_ratios, width_ratios=width_ratios, **kw)
    return fig, axes


def close(fig):
    """Release a figure's memory (figures made here are not registered with pyplot)."""
    fig.clear()


def wrapped_path(x, y, wrap_x: bool, wrap_y: bool):
    """Coordinates with angles wrapped to (−π, π] and NaN breaks where the wrap jumps."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if wrap_x:
        x = np.asarray(wrap_angle(x))
    if wrap_y:
        y = np.asarray(wrap_angle(y))
    jump = np.zeros(len(x), bool)
    jump[1:] = (wrap_x & (np.abs(np.diff(x)) > np.pi)) | (wrap_y & (np.abs(np.diff(y)) > np.pi))
    idx = np.flatnonzero(jump)
    return np.insert(x, idx, np.nan), np.insert(y, idx, np.nan)


@_styled
def landscape_axes(ax, ds, *, trajectories=(), colorbar: bool = True, title: str | None = None,
                   cmap: str = "viridis", vmin=None, vmax=None):
    """Draw a landscape Dataset (from `experiments.landscape_files.compute_landscape`) on `ax`.

    `trajectories`: (label, states (n, d_x)) pairs, drawn in the slice's two coordinates
    (angles wrapped), starting with a white circle and ending with a star."""
    name = next(iter(ds.data_vars))
    field = ds[name]
    dx, dy = field.dims
    X, Y = ds[dx].values, ds[dy].values
    mesh = ax.pcolormesh(X, Y, field.values.T, shading="auto", cmap=cmap, vmin=vmin, vmax=vmax, rasterized=True)
    ax.set_xlabel(axis_label(dx, ds[dx].attrs.get("units", "")))
    ax.set_ylabel(axis_label(dy, ds[dy].attrs.get("units", "")))
    ix, iy = int(ds[dx].attrs["state_index"]), int(ds[dy].attrs["state_index"])
    colours = ["white", "tab:red", "tab:orange", "magenta"]
    for k, (label, states) in enumerate(trajectories):
        s = np.asarray(states)
        ux, uy = ds[dx].attrs.get("units"), ds[dy].attrs.get("units")
        px, py = wrapped_path(s[:, ix], s[:, iy], ux == "rad", uy == "rad")
        c = colours[k % len(colours)]
        ax.plot(px, py, color="black", lw=2.2, alpha=0.6)
        ax.plot(px, py, color=c, lw=1.0, label=label)
        ax.plot(px[0], py[0], "o", mfc=c, mec="black", ms=6)
        ax.plot(px[-1], py[-1], "*", mfc=c, mec="black", ms=10)
    ax.set_xlim(X.min(), X.max())
    ax.set_ylim(Y.min(), Y.max())
    if trajectories:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    if title is not None:
        ax.set_title(title)
    if colorbar:
        cb = ax.figure.colorbar(mesh, ax=ax)
        cb.set_label(measure_label(ds.attrs.get("measure", name),
                                   field.attrs.get("information_unit", field.attrs.get("units", ""))))
    return mesh


@_styled
def landscape_figure(ds, *, trajectories=(), title: str | None = None, ax=None):
    """A landscape Dataset with its trajectories, titled with the measure's settings.

    **Arguments:** `ds` the Dataset (from `compute_landscape`); `trajectories` (label, states)
    pairs; `title` (default: measure, system, t_e, Δt, P); `ax` the axes to draw on (default:
    a new figure's).

    **Returns:** the figure (`ax.figure` when `ax` is given)."""
    fig, ax = subplots(figsize=(5.2, 4.0)) if ax is None else (ax.figure, ax)
    if title is None:
        title = (f"{MEASURE_LABELS.get(ds.attrs['measure'], ds.attrs['measure'])} of {ds.attrs['system']}, "
                 f"$t_e$ = {float(ds.attrs['horizon_s']):g} s, $\\Delta t$ = {float(ds.attrs['dt_s']):g} s, "
                 f"P = {float(ds.attrs['power']):g}")
    landscape_axes(ax, ds, trajectories=trajectories, title=title)
    return fig


@_styled
def landscape_pairs_figure(ds, pair_maxima=None, *, title: str | None = None):
    """A landscape of three or more dimensions as a lower-triangular matrix of 2-D panels: for
    each pair of axes (i, j), the maximum of the measure over all the other axes (so a panel
    shows, at each (x_i, x_j), the best value reachable by the remaining coordinates), on one
    colour scale.

    **Arguments:** `ds` the N-D Dataset (from `compute_landscape`); `pair_maxima`
    `{(i, j): array (n_i, n_j)}` computed elsewhere (e.g. `LandscapeStore.summary()`, in one
    pass over a store too large for memory), or None to compute them from `ds`; `title`
    (default: measure, system, t_e, Δt, P).

    **Returns:** the figure."""
    name = next(iter(ds.data_vars))
    dims = list(ds[name].dims)
    n = len(dims)
    if pair_maxima is None:
        values = np.asarray(ds[name].values)
        pair_maxima = {(i, j): values.max(axis=tuple(a for a in range(n) if a not in (i, j)))
                       for i in range(n) for j in range(i + 1, n)}
    lo = min(float(np.min(v)) for v in pair_maxima.values())
    hi = max(float(np.max(v)) for v in pair_maxima.values())
    fig, axes = subplots(n - 1, n - 1, figsize=(2.3 * (n - 1) + 1.2, 2.2 * (n - 1) + 0.6), squeeze=False)
    mesh = None
    for row in range(n - 1):
        for col in range(n - 1):
            ax = axes[row][col]
            i, j = col, row + 1
            if i >= j:
                ax.set_axis_off()
                continue
            X, Y = ds[dims[i]].values, ds[dims[j]].values
            mesh = ax.pcolormesh(X, Y, np.asarray(pair_maxima[(i, j)]).T, shading="auto", vmin=lo, vmax=hi,
                                 rasterized=True)
            if row == n - 2:
                ax.set_xlabel(axis_label(dims[i], ds[dims[i]].attrs.get("units", "")), fontsize=8)
            else:
                ax.tick_params(labelbottom=False)
            if col == 0:
                ax.set_ylabel(axis_label(dims[j], ds[dims[j]].attrs.get("units", "")), fontsize=8)
            else:
                ax.tick_params(labelleft=False)
            ax.tick_params(labelsize=7)
    if title is None:
        title = (f"{MEASURE_LABELS.get(ds.attrs['measure'], ds.attrs['measure'])} of {ds.attrs['system']} on "
                 f"{'×'.join(str(ds.sizes[d]) for d in dims)} states, $t_e$ = {float(ds.attrs['horizon_s']):g} s, "
                 f"$\\Delta t$ = {float(ds.attrs['dt_s']):g} s, P = {float(ds.attrs['power']):g}\n"
                 "each panel: maximum over the other coordinates")
    fig.suptitle(title, fontsize=9)
    cb = fig.colorbar(mesh, ax=[a for r in axes for a in r], shrink=0.8)
    cb.set_label(measure_label(ds.attrs.get("measure", name),
                               ds[name].attrs.get("information_unit", ds[name].attrs.get("units", ""))))
    return fig


@_styled
def trace_axes(axes, episode, system, *, label: str | None = None, color=None, score_units: str = "nats"):
    """State (angles wrapped), action and score over time on three axes."""
    t = np.asarray(episode.times)
    s = np.asarray(episode.states)
    a = np.asarray(episode.actions)
    for i, (n, u) in enumerate(zip(system.state_names, system.state_units)):
        tt, v = wrapped_path(t, s[:, i], False, u == "rad")
        axes[0].plot(tt, v, lw=1, color=color if system.state_dim == 1 else None,
                     label=f"{axis_label(n, u)}" + (f" ({label})" if label and i == 0 else ""))
    axes[0].set_ylabel("state [SI]")
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(4, system.state_dim))
    for j in range(a.shape[1]):
        axes[1].step(t[:-1], a[:, j], where="post", lw=0.8, color=color, label=label)
    axes[1].set_ylabel(f"action [{system.action_units or '1'}]")
    axes[2].plot(t[1:], np.asarray(episode.scores), lw=1, color=color, label=label)
    axes[2].set_ylabel(f"score (expected measure) [{score_units}]", fontsize=8)
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)


@_styled
def episode_figure(episode, system, *, title: str | None = None, reached_at=None, axes=None):
    """State, action and the controller's score over time.

    **Arguments:** `episode` an `Episode`; `system` its system (names, units); `title`;
    `reached_at` the time [s] upright was reached (a dashed line), or None; `axes` three axes
    to draw on (default: a new figure's).

    **Returns:** the figure."""
    if axes is None:
        fig, axes = subplots(3, 1, figsize=(6.5, 5.5), sharex=True)
    else:
        if len(axes) != 3:
            raise ValueError(f"axes must be three axes (state, action, score), got {len(axes)}")
        fig = axes[0].figure
    trace_axes(axes, episode, system)
    if reached_at is not None:
        for ax in axes:
            ax.axvline(reached_at, color="k", ls="--", lw=0.8)
        axes[0].annotate(f"upright from {reached_at:.2f} s", (reached_at, 0), xytext=(4, 4),
                         textcoords="offset points", fontsize=7)
    if title:
        axes[0].set_title(title)
    return fig


def can_animate(system) -> bool:
    """Whether `system` can be drawn: its task gives the links' positions."""
    task = system.task
    return task is not None and task.links is not None


@_styled
def animate(episode, system, path, *, fps: int = 20, max_frames: int = 100, dpi: int = 72, progress=None):
    """A GIF of the system moving (PillowWriter), frames subsampled to at most `max_frames`.
    It draws on a figure of its own (an animation owns its canvas), so it takes no `ax`.
    `progress(done, total)` is called after each frame written (e.g. a `progress.Progress`)."""
    require("PIL")
    from matplotlib.animation import FuncAnimation, PillowWriter

    t = np.asarray(episode.times)
    s = np.asarray(episode.states)
    frames = np.unique(np.linspace(0, len(t) - 1, min(max_frames, len(t))).astype(int))
    links, params = system.task.links, getattr(system, "params", None)
    pts = np.array([links(s[k], params) for k in frames])
    reach = np.abs(pts[..., 1]).max() * 1.15 + 0.05
    xs = pts[..., 0]
    fig, ax = subplots(figsize=(4, 3.2))
    ax.set_aspect("equal")
    ax.set_xlim(min(xs.min(), -reach) - 0.1, max(xs.max(), reach) + 0.1)
    ax.set_ylim(-reach, reach)
    ax.set_xlabel("horizontal [m]")
    ax.set_ylabel("vertical [m]")
    if system.task.ground:
        ax.axhline(0, color="0.6", lw=1)
    line, = ax.plot([], [], "o-", color="tab:blue", lw=3, ms=6, mfc="tab:red")
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=8)

    def draw(i):
        line.set_data(pts[i, :, 0], pts[i, :, 1])
        label.set_text(f"t = {t[frames[i]]:.2f} s")
        return line, label

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=True)
    report = None if progress is None else (lambda i, n: progress(i + 1, n))
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi, progress_callback=report)
    close(fig)
