"""Learning curves of a training run from its ``metrics.csv`` (``hiercontrol plot-training``)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

#: (title, y label, [(column, legend label)]) per panel; columns from runner.METRICS
PANELS: tuple[tuple[str, str, list[tuple[str, str | None]]], ...] = (
    ("episode return", "return", [("episode_return", None)]),
    ("episode length", "s", [("episode_length_s", None)]),
    (
        "forward velocity",
        "m/s",
        [
            ("episode_forward_velocity", "tracked (episode mean)"),
            ("mean_forward_velocity", "tracked (step mean)"),
            ("curriculum_v_cmd", "curriculum command"),
        ],
    ),
    ("curriculum height", "m", [("curriculum_h", None)]),
    ("throughput", "env steps/s", [("steps_per_s", None)]),
)


def metrics_path(source: str | Path) -> Path:
    """``source`` is a run folder (its ``metrics.csv``) or a CSV file."""
    path = Path(source)
    if path.is_dir():
        path = path / "metrics.csv"
    if not path.is_file():
        raise ValueError(f"{str(path)!r}: no such metrics file (give a run dir or metrics.csv)")
    return path


def read_metrics(path: str | Path) -> dict[str, list[float]]:
    """Columns of ``metrics.csv`` as floats (NaN where a cell is empty or not a number)."""

    def num(x: str | None) -> float:
        try:
            return float(x) if x not in (None, "") else math.nan
        except ValueError:
            return math.nan

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{str(path)!r} has no rows")
    if "iteration" not in rows[0]:
        raise ValueError(f"{str(path)!r} is not a metrics.csv (no 'iteration' column)")
    return {k: [num(r.get(k)) for r in rows] for k in rows[0]}


#: x axes of the plot: label and how to compute it from the columns
X_AXES = ("iteration", "sim_days", "wall_hours")


def x_values(cols: dict[str, list[float]], x: str) -> list[float]:
    """The x axis: iterations, simulated days, or wall hours summed over resumed segments
    (``wall_seconds`` restarts at each resume; the gaps between segments are not counted)."""
    if x == "iteration":
        return cols["iteration"]
    if x == "sim_days":
        return [v / 86400 for v in cols["sim_seconds"]]
    if x == "wall_hours":
        out, offset, last = [], 0.0, 0.0
        for w in cols["wall_seconds"]:
            if w < last:  # a new segment (resume)
                offset += last
            out.append((offset + w) / 3600)
            last = w
        return out
    raise ValueError(f"x must be one of {', '.join(X_AXES)}, got {x!r}")


def plot_training(
    source: str | Path, out: str | Path, x: str = "iteration", compare: str | Path | None = None
) -> dict:
    """Draw the learning curves (one panel each: episode return, episode length, tracked forward
    velocity against the curriculum command, curriculum height, steps/s) over ``x``
    (iteration, sim_days or wall_hours); ``compare``, another run's metrics, is drawn dashed.
    Returns ``{"metrics", "plot", "iterations", "last_iteration"}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = metrics_path(source)
    cols = read_metrics(path)
    it = cols["iteration"]
    xs = x_values(cols, x)
    other = read_metrics(metrics_path(compare)) if compare is not None else None
    other_name = metrics_path(compare).parent.name if compare is not None else ""
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(7, 2.1 * len(PANELS)), sharex=True)
    for ax, (title, unit, series) in zip(axes, PANELS, strict=True):
        drawn = 0
        for col, label in series:
            if col in cols and not all(math.isnan(v) for v in cols[col]):
                line = ax.plot(xs, cols[col], lw=1.2, label=label or path.parent.name)[0]
                drawn += 1
                if other is not None and col in other:
                    tag = f"{label or ''} ({other_name})".strip()
                    ax.plot(x_values(other, x), other[col], lw=1.0, ls="--",
                            color=line.get_color(), label=tag)  # fmt: skip
                    drawn += 1
        if not drawn:
            ax.text(0.5, 0.5, "not in this metrics.csv", ha="center", va="center",
                    transform=ax.transAxes)  # fmt: skip
        if drawn > 1:
            ax.legend(fontsize=8, loc="best")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel({"iteration": "iteration", "sim_days": "simulated days",
                         "wall_hours": "wall hours"}[x])  # fmt: skip
    fig.suptitle(str(path), fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return {
        "metrics": str(path),
        "plot": str(out),
        "iterations": len(it),
        "last_iteration": int(it[-1]) if not math.isnan(it[-1]) else None,
    }


__all__ = ["PANELS", "X_AXES", "metrics_path", "plot_training", "read_metrics", "x_values"]
