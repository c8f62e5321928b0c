"""A sweep's heat map: one results column over two of its input columns, one panel per value
of the other inputs (e.g. the push-recovery map per controller). `outcome` is drawn as the
fraction of the cell's runs that walked (1: every repeat walked), each cell labelled."""

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.errors import ConfigError

Row = dict[str, Any]


def _sorted_values(values: set[Any]) -> list[Any]:
    try:
        return sorted(values)
    except TypeError:  # mixed types: their text order
        return sorted(values, key=str)


def _cell_value(rows: list[Row], value: str) -> tuple[float, str]:
    """(colour value, label) of the runs in one cell."""
    if value == "outcome":
        walked = sum(row["outcome"] == "walked" for row in rows)
        if len(rows) == 1:
            row = rows[0]
            label = str(row["outcome"])
            if row.get("outcome_time_s") is not None:
                label += f"\n{row['outcome_time_s']:.1f} s"
            return float(walked), label
        return walked / len(rows), f"{walked}/{len(rows)}"
    numbers = [row[value] for row in rows if isinstance(row.get(value), int | float)]
    finite = [float(v) for v in numbers if math.isfinite(v)]
    if not finite:
        return math.nan, "-"
    mean = float(np.mean(finite))
    return mean, f"{mean:.3g}"


def plot_heat_map(
    rows: Sequence[Row], inputs: Sequence[str], x: str, y: str, value: str, path: Path, title: str
) -> Path:
    """`inputs`: the sweep's input columns; those other than x and y make the panels."""
    for name in (x, y, value):
        if not rows or name not in rows[0]:
            columns = ", ".join(rows[0]) if rows else "none: no finished cell"
            raise ConfigError(f"no column {name!r} in the results (columns: {columns})")
    facets = [k for k in inputs if k not in (x, y)]
    panels: dict[tuple[Any, ...], dict[tuple[Any, Any], list[Row]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for row in rows:
        panels[tuple(row.get(k) for k in facets)][(row[x], row[y])].append(row)
    xs = _sorted_values({row[x] for row in rows})
    ys = _sorted_values({row[y] for row in rows})
    keys = _sorted_values(set(panels))
    fig, axes = plt.subplots(
        1,
        len(keys),
        figsize=(1.2 + 0.9 * len(xs) * len(keys), 1.6 + 0.6 * len(ys)),
        dpi=100,
        squeeze=False,
    )
    cmap = "RdYlGn" if value == "outcome" else "viridis"
    for ax, key in zip(axes[0], keys, strict=True):
        grid = np.full((len(ys), len(xs)), np.nan)
        for (xv, yv), cell_rows in panels[key].items():
            number, label = _cell_value(cell_rows, value)
            i, j = ys.index(yv), xs.index(xv)
            grid[i, j] = number
            ax.text(j, i, label, ha="center", va="center", fontsize=7)
        image = ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            cmap=cmap,
            vmin=0.0 if value == "outcome" else None,
            vmax=1.0 if value == "outcome" else None,
        )
        ax.set_xticks(range(len(xs)), [str(v) for v in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(", ".join(f"{k}={v}" for k, v in zip(facets, key, strict=True)))
    fig.colorbar(image, ax=axes[0].tolist(), label="walked" if value == "outcome" else value)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
