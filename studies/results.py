"""The sweep's table (``sweep.parquet``, ``sweep.csv``) and figure (``sweep.png``).

One row per grid point: ``hash``, ``task``, every swept key (its own column, named by the key),
``status`` ("ok" or "failed"), ``error`` (one line), ``wall_s`` (the task's own seconds on its worker,
0 for a point that never reached one), ``reused`` (found finished in ``tasks/``), then the task's
figures (``studies.tasks``: for run the final state label, final ε, snaps with κ20a at onset; for
statics the stable states and the special points; for check the verdict and the onsets).
In the CSV, list-valued cells are JSON arrays.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from studies.grid import Study, toml_literal

FIGURE_OF_INTEREST = {"run": "final_energy", "statics": "first_instability_value",
                      "check": "static_instability_kappa20a"}


def columns(rows: list[dict[str, Any]]) -> list[str]:
    """Every key of every row, in order of first appearance."""
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    return list(seen)


def swept_column(values: list[Any]) -> list[Any]:
    """One type per swept column: floats when every value is a number, else TOML text."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values]
    if all(isinstance(v, bool) for v in values) or all(isinstance(v, str) for v in values):
        return list(values)
    return [toml_literal(v) for v in values]


def write_tables(rows: list[dict[str, Any]], keys: list[str], out: Path) -> dict[str, str]:
    """Write ``sweep.parquet`` and ``sweep.csv`` into ``out`` (each via a temporary name)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = columns(rows)
    data = {n: [r.get(n) for r in rows] for n in names}
    for key in keys:
        data[key] = swept_column(data[key])
    parquet, table_csv = out / "sweep.parquet", out / "sweep.csv"
    tmp = parquet.with_name(parquet.name + ".tmp")
    pq.write_table(pa.table({n: pa.array(v) for n, v in data.items()}), tmp)
    os.replace(tmp, parquet)
    tmp = table_csv.with_name(table_csv.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(len(rows)):
            w.writerow([_cell(data[n][i]) for n in names])
    os.replace(tmp, table_csv)
    return {"sweep.parquet": str(parquet), "sweep.csv": str(table_csv)}


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return v


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def draw(rows: list[dict[str, Any]], study: Study, path: Path) -> Path:
    """A state map (colour = final state label, × = failed) over the first two swept keys, one panel
    per combination of the other keys (at most 12); with one swept key, the figure of interest
    against it (κ20a at the first snap when any task snapped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = study.keys
    labels = sorted({str(r.get("final_state")) for r in rows if r["status"] == "ok"})
    colours = {lab: plt.get_cmap("tab10")(i % 10) for i, lab in enumerate(labels)}
    if len(keys) == 1:
        figure = FIGURE_OF_INTEREST[study.task]
        if any(r.get("first_snap_kappa20a") is not None for r in rows):
            figure = "first_snap_kappa20a"
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        _curve(ax, rows, keys[0], figure, colours)
        axes = [ax]
    else:
        rest = keys[2:]
        groups: dict[tuple, list[dict[str, Any]]] = {}
        for r in rows:
            groups.setdefault(tuple(toml_literal(r[k]) for k in rest), []).append(r)
        n = min(len(groups), 12)
        ncol = min(n, 3)
        fig, axs = plt.subplots(math.ceil(n / ncol), ncol, figsize=(4.6 * ncol, 3.9 * math.ceil(n / ncol)),
                                squeeze=False)
        axes = list(axs.flat)
        for ax, (combo, group) in zip(axes, list(groups.items())[:n]):
            _state_map(ax, group, keys[0], keys[1], colours)
            if rest:
                ax.set_title(", ".join(f"{k} = {v}" for k, v in zip(rest, combo)), fontsize=8)
        for ax in axes[n:]:
            ax.set_visible(False)
    handles = [plt.Line2D([], [], marker="s", ls="", color=c, label=lab) for lab, c in colours.items()]
    if any(r["status"] != "ok" for r in rows):
        handles.append(plt.Line2D([], [], marker="x", ls="", color="k", label="failed"))
    fig.suptitle(f"{study.scene}: {study.task} sweep, {len(rows)} tasks", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 0.8 if len(axes) == 1 else 0.88, 1.0))
    fig.legend(handles=handles, loc="center right", fontsize=8, title="final state", title_fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _axis_values(ax, rows, key, which: str) -> list[float]:
    vals = [r[key] for r in rows]
    if _numeric(vals):
        return [float(v) for v in vals]
    ticks = sorted({toml_literal(v) for v in vals})
    getattr(ax, f"set_{which}ticks")(range(len(ticks)), ticks, fontsize=7)
    return [float(ticks.index(toml_literal(v))) for v in vals]


def _state_map(ax, rows, kx: str, ky: str, colours) -> None:
    xs, ys = _axis_values(ax, rows, kx, "x"), _axis_values(ax, rows, ky, "y")
    for x, y, r in zip(xs, ys, rows):
        if r["status"] == "ok":
            ax.scatter(x, y, s=180, marker="s", color=colours[str(r.get("final_state"))])
        else:
            ax.scatter(x, y, s=80, marker="x", color="k")
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)


def _curve(ax, rows, key: str, figure: str, colours) -> None:
    xs = _axis_values(ax, rows, key, "x")
    order = sorted(range(len(rows)), key=lambda i: xs[i])
    ok = [i for i in order if rows[i]["status"] == "ok" and rows[i].get(figure) is not None]
    ax.plot([xs[i] for i in ok], [rows[i][figure] for i in ok], color="0.6", lw=1, zorder=1)
    for i in ok:
        ax.scatter(xs[i], rows[i][figure], color=colours[str(rows[i].get("final_state"))], zorder=2)
    for i in order:
        if rows[i]["status"] != "ok":
            ax.axvline(xs[i], color="k", ls=":", lw=0.8)
    ax.set_xlabel(key)
    ax.set_ylabel(figure)
