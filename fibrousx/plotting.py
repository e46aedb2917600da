"""Matplotlib figures (off-screen)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def stress_strain(path, series, title="", xlabel="strain", ylabel="stress", marks=()):
    """Plot ``series`` [(label, strain, stress, style)] into ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(5, 3.8), dpi=120)
    for label, x, y, style in series:
        ax.plot(x, y, style, label=label)
    for x, label in marks:
        ax.axvline(x, color="0.6", ls=":", lw=1)
        ax.annotate(label, (x, ax.get_ylim()[1]), textcoords="offset points", xytext=(3, -12), fontsize=8, color="0.4")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
