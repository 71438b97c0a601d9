"""Fig. 11 (success heatmaps) and Fig. 12 (achieved vs command velocity) from grid cells."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success(grids: Mapping[str, Sequence[dict]], path: str) -> str:
    """One success-rate heatmap (command velocity x terrain height) per labelled grid."""
    plt = _plt()
    n = len(grids)
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.4 * cols, 3.6 * rows), squeeze=False, constrained_layout=True
    )
    im = None
    for ax, (label, cells) in zip(axes.flat, grids.items(), strict=False):
        vs = sorted({c["cmd_vel"] for c in cells})
        hs = sorted({c["height"] for c in cells})
        z = np.full((len(hs), len(vs)), np.nan)
        for c in cells:
            z[hs.index(c["height"]), vs.index(c["cmd_vel"])] = c["success_rate"]
        im = ax.imshow(z, origin="lower", vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        for i in range(len(hs)):
            for j in range(len(vs)):
                if np.isfinite(z[i, j]):
                    ax.text(j, i, f"{z[i, j]:.0%}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(vs)), [f"{v:g}" for v in vs])
        ax.set_yticks(range(len(hs)), [f"{100 * h:g}" for h in hs])
        ax.set_xlabel("command velocity (m/s)")
        ax.set_ylabel("terrain height (cm)")
        ax.set_title(label, fontsize=9)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="success rate")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_tracking(grids: Mapping[str, Sequence[dict]], path: str, height: float) -> str:
    """Achieved (mean +- std) against command velocity at one terrain height."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    vmax = 0.0
    for label, cells in grids.items():
        sel = sorted(
            (c for c in cells if abs(c["height"] - height) < 1e-9), key=lambda c: c["cmd_vel"]
        )
        if not sel:
            continue
        v = np.array([c["cmd_vel"] for c in sel])
        # a cell where every episode diverged has no velocity (None): a gap in the line
        m = np.array([np.nan if c["mean_velocity"] is None else c["mean_velocity"] for c in sel])
        s = np.array([np.nan if c["std_velocity"] is None else c["std_velocity"] for c in sel])
        ax.plot(v, m, marker="o", label=label)
        ax.fill_between(v, m - s, m + s, alpha=0.2)
        vmax = max(vmax, float(v.max()))
    ax.plot([0, vmax], [0, vmax], ls="--", color="gray", lw=0.8, label="perfect tracking")
    ax.set_xlabel("command velocity (m/s)")
    ax.set_ylabel("achieved velocity (m/s)")
    ax.set_title(f"uneven ground, {100 * height:g} cm")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
