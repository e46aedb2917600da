"""Matplotlib figures (off-screen)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def gather_triangulation(comm, points, triangles, *values):
    """One triangulation on rank 0 from each rank's part (a plot must not
    draw rank 0's cells alone): vertices (N, d) and triangles (M, 3) into
    them, renumbered, and per-vertex or per-triangle ``values`` in the same
    order; None on the other ranks.  Vertices shared by two ranks appear
    once per rank, which changes no drawing."""
    import numpy as np

    parts = comm.gather((points, triangles, values), root=0)
    if comm.rank:
        return None
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] + o for p, o in zip(parts, offsets)]),
            *(np.concatenate([p[2][i] for p in parts]) for i in range(len(values))))


def _curves(ax, series, title, xlabel, ylabel, marks, logy, errors=None):
    """Draw ``series`` [(label, x, y, style)] on ``ax``; ``errors`` (one
    array or None per series) as error bars; ``marks`` [(x, label)] as
    vertical lines, their labels one below the other so that none overlap."""
    if logy:
        ax.set_yscale("log")
    for i, (label, x, y, style) in enumerate(series):
        err = None if errors is None else errors[i]
        if err is not None:
            ax.errorbar(x, y, yerr=err, fmt=style, label=label, capsize=2)
        else:
            ax.plot(x, y, style, label=label)
    for i, (x, label) in enumerate(sorted(marks)):
        ax.axvline(x, color="0.6", ls=":", lw=1)
        ax.annotate(label, (x, 1.0), xycoords=("data", "axes fraction"), textcoords="offset points",
                    xytext=(3, -12 - 11 * i), fontsize=8, color="0.3",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8, loc="lower right" if marks else "best")


def stress_strain(path, series, title="", xlabel="strain", ylabel="stress", marks=(), logy=False, errors=None):
    """Plot ``series`` [(label, strain, stress, style)] into ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(5, 3.8), dpi=120)
    _curves(ax, series, title, xlabel, ylabel, marks, logy, errors)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def side_by_side(path, panels, xlabel="strain", ylabel="stress"):
    """Panels [(title, series)] next to each other (the paper's curves
    beside ours), each on its own axes."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.8), dpi=120, squeeze=False)
    for ax, (title, series) in zip(axes[0], panels):
        _curves(ax, series, title, xlabel, ylabel, (), False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def log_profiles(path, series, xlabel, ylabel, title="", ylim=None):
    """Log–log profiles [(label, X, y, style)]."""
    fig, ax = plt.subplots(figsize=(5, 3.8), dpi=120)
    for label, x, y, style in series:
        ax.loglog(x, y, style, label=label)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if ylim:
        ax.set_ylim(*ylim)
    ax.grid(alpha=0.3, which="both")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def contours(path, panels, extent, levels=None, label="", cmap="jet", ylim=None, ylabel="z / R"):
    """Filled contours of nodal fields on triangulations, one panel each:
    panels = [(title, points (N, 2), triangles (M, 3), values (N,))];
    x from 0 to ``extent``, y over ``ylim`` (default the same)."""
    import matplotlib.tri as mtri
    import numpy as np

    levels = np.linspace(0, 1, 21) if levels is None else levels
    ylim = (0, extent) if ylim is None else ylim
    height = 3.2 * max(0.35, (ylim[1] - ylim[0]) / extent)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), height + 0.8), dpi=120, squeeze=False)
    for i, (ax, (title, pts, tris, values)) in enumerate(zip(axes[0], panels)):
        t = mtri.Triangulation(pts[:, 0], pts[:, 1], tris)
        cs = ax.tricontourf(t, np.clip(values, levels[0], levels[-1]), levels=levels, cmap=cmap)
        ax.set(xlim=(0, extent), ylim=ylim, aspect="equal", xlabel="r / R")
        ax.set_title(title, fontsize=9)
        if i == 0:
            ax.set_ylabel(ylabel)
    fig.colorbar(cs, ax=axes[0].tolist(), shrink=0.8, label=label)
    fig.savefig(path)
    plt.close(fig)
    return path


def _display():
    """pyvista renders off-screen through an X display with Debian's VTK
    (an X OpenGL window on both stacks; pyvista's ``start_xvfb`` is gone in
    0.49): where there is none, start Xvfb (package xvfb) on a display it
    chooses itself (``-displayfd``: no guessed number, no sleep) and stop it
    at exit."""
    import atexit
    import os
    import shutil
    import subprocess

    if os.environ.get("DISPLAY"):
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise RuntimeError("pyvista needs an X display; install the xvfb package")
    read, write = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()  # written once the server accepts connections
    if not number:
        raise RuntimeError(f"Xvfb exited ({proc.wait()}) before it opened a display")
    atexit.register(proc.terminate)
    os.environ["DISPLAY"] = f":{number}"


def pyvista_triangles(path, points, triangles, values, title, clim=(0.0, 1.0), extent=20.0):
    """Render nodal ``values`` on a triangulation of the (r, z) plane,
    clipped to [0, extent]², with pyvista off-screen."""
    import numpy as np
    import pyvista

    _display()
    pts = np.column_stack([points, np.zeros(len(points))])
    faces = np.column_stack([np.full(len(triangles), 3), triangles]).ravel()
    grid = pyvista.PolyData(pts, faces)
    grid.point_data[title] = values
    grid = grid.clip_box((0, extent, 0, extent, -1, 1), invert=False)
    plotter = pyvista.Plotter(off_screen=True, window_size=(900, 800))
    plotter.add_mesh(grid, scalars=title, cmap="jet", clim=clim, show_edges=False)
    plotter.view_xy()
    plotter.reset_camera()
    plotter.screenshot(str(path))
    plotter.close()
    return path


def network(path, segments, red=None, histogram=None, arrow_deg=None, title="", window=None):
    """A fibre network as line segments (cells, 2, 2), the ``red`` ones (a
    mask) highlighted, with an inset length-weighted orientation histogram
    ``(centres, density)`` and an arrow along ``arrow_deg`` (Fig. 1a–b)."""
    import numpy as np
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(5.2, 5.2), dpi=120)
    red = np.zeros(len(segments), dtype=bool) if red is None else np.asarray(red)
    ax.add_collection(LineCollection(segments[~red], colors="0.15", linewidths=0.6))
    ax.add_collection(LineCollection(segments[red], colors="red", linewidths=1.0))
    ax.autoscale()
    if window is not None:
        ax.add_patch(plt.Rectangle((0, 0), *window, fill=False, ls=":", color="0.5"))
    ax.set(aspect="equal", title=title, xlabel="x (µm)", ylabel="y (µm)")
    if arrow_deg is not None:
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        c, L = np.array([(x0 + x1) / 2, (y0 + y1) / 2]), 0.3 * (x1 - x0)
        d = L * np.array([np.cos(np.radians(arrow_deg)), np.sin(np.radians(arrow_deg))])
        ax.annotate("", xy=c + d / 2, xytext=c - d / 2, arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 2})
    if histogram is not None:
        inset = ax.inset_axes([0.68, 0.70, 0.3, 0.28])
        centres, density = histogram
        inset.bar(centres, density, width=centres[1] - centres[0], color="tab:orange", edgecolor="k", lw=0.3)
        inset.set_xticks([0, 45, 90, 135, 180])
        inset.tick_params(labelsize=6)
        inset.set_xlabel("angle (°)", fontsize=6)
        inset.patch.set_alpha(0.85)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
