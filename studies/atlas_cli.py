"""The ``dersim atlas`` subcommand: arguments, the run over crease counts, atlas.json and the figures.

Writes under --out: ``atlas.json`` (per n_c: ``branches`` with label, O_c values, ε, stability;
``special_points`` with type, value, ε; ``stable_states`` at the sample values, each a list of
{label, ε}; ``judged``: every sample candidate with the three judges' verdicts), ``atlas.png`` (ε
against O_c, one panel per n_c: stable black, unstable grey, folds grey dots, branch points black dots,
branches named by their label, the judged sample states as squares — filled when stable, red-rimmed
where the conjugate-point and the discrete index disagree or the discrete Newton failed) and
``states.png`` (a 3D thumbnail of every stable state at every sample value), whose thumbnails are kept
in ``states.json`` (``studies.atlas_merge`` joins runs of separate crease counts). Progress goes to stderr. Exit status 0 on success, 2 for
a mistake in the command (one line naming the option, its value and what is allowed).

The crease counts are independent tasks: with ``--workers N`` (N > 1) or ``--scheduler`` they run
through ``studies.executor`` (Dask), else serially in this process.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

# studies.atlas (and through it the engines and Warp) is imported by the functions that run the atlas,
# not here: this module is loaded to build the `dersim` parser, which must start at once.
if TYPE_CHECKING:
    from studies.atlas import AtlasConfig


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``atlas`` to the ``dersim`` subcommands."""
    p = sub.add_parser("atlas", help="bifurcation diagrams of creased annuli in O_c (docs/atlas.md)")
    p.add_argument("--creases", default="1,2,3,4,5,6", help="crease counts n_c, comma separated")
    p.add_argument("--angle", type=float, default=90.0, help="crease angle γ in degrees (default 90)")
    p.add_argument("--param", default="overcurvature", help="continuation parameter (overcurvature)")
    p.add_argument("--from", dest="lo", type=float, default=0.3, help="lower end of the O_c range")
    p.add_argument("--to", dest="hi", type=float, default=3.5, help="upper end of the O_c range")
    p.add_argument("--seeds", default="0.5,0.7,1.5,3.0", help="O_c values where states are discovered")
    p.add_argument("--samples", default="0.7,1.5,3.0", help="O_c values of the stable-state table")
    p.add_argument("--quick", action="store_true", help="fewer discovery starts (studies.discovery.QUICK)")
    p.add_argument("--max-steps", type=int, default=400, help="points per continuation run")
    p.add_argument("--switch-depth", type=int, default=1, help="levels of branch switching")
    p.add_argument("--dynamics", choices=("disputed", "always", "never"), default="disputed",
                   help="where the sample states get the dynamic judge: where the conjugate-point and the "
                        "discrete index disagree or the discrete Newton fails (default), everywhere, nowhere")
    p.add_argument("--workers", type=int, default=1, help="> 1: run the crease counts on a Dask LocalCluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_atlas)
    return p


def _floats(name: str, text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ValueError(f"--{name} {text!r}: must be numbers separated by commas") from None
    if not vals:
        raise ValueError(f"--{name} {text!r}: must list at least one number")
    return vals


def config_from_args(args: argparse.Namespace) -> AtlasConfig:
    from studies.atlas import AtlasConfig

    if args.param != "overcurvature":
        raise ValueError(f"--param {args.param!r}: the atlas continues in overcurvature only")
    try:
        creases = tuple(int(v) for v in args.creases.split(",") if v.strip())
    except ValueError:
        raise ValueError(f"--creases {args.creases!r}: must be integers ≥ 1 separated by commas") from None
    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be an integer ≥ 1")
    return AtlasConfig(creases=creases, angle_deg=args.angle, lo=args.lo, hi=args.hi,
                       seeds=_floats("seeds", args.seeds), samples=_floats("samples", args.samples),
                       quick=args.quick, max_steps=args.max_steps, switch_depth=args.switch_depth,
                       dynamics=args.dynamics)


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _task(n_c: int, cfg: AtlasConfig, progress=_progress) -> dict:
    """One crease count (a top-level function, so Dask can ship it); errors come back as values."""
    from studies.atlas import atlas_for

    try:
        return atlas_for(n_c, cfg, progress)
    except Exception as err:  # noqa: BLE001 — reported per task, the other crease counts go on
        return {"n_c": n_c, "error": f"{type(err).__name__}: {err}"}


def run(cfg: AtlasConfig, out: Path, workers: int = 1, scheduler: str | None = None,
        progress: bool = True) -> dict:
    """Compute every crease count, write atlas.json, atlas.png and states.png under ``out``;
    ``progress``: a bar over the crease counts (studies.progress) on stderr."""
    from studies.executor import Executor
    from studies.progress import StepProgress

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[int, dict] = {}

    def write() -> dict:
        return write_results(out, cfg, results, "dask" if (workers > 1 or scheduler) else "serial",
                             time.perf_counter() - t0)

    def done(n: int, result: dict) -> None:  # atlas.json after every crease count: a cut run keeps them
        results[n] = result
        write()
        bar.step(f"[atlas] n_c = {n} finished ({time.perf_counter() - t0:.0f} s)")

    bar = StepProgress(len(cfg.creases), "atlas", unit="n_c", enabled=progress)
    if workers > 1 or scheduler:
        with Executor(scheduler=scheduler, workers=workers) as ex:
            for o in ex.run(_task, {f"nc{n}": (n, cfg) for n in cfg.creases}):
                n = int(o.key[2:])
                done(n, o.value if o.error is None else {"n_c": n, "error": o.error})
    else:
        for n in cfg.creases:
            done(n, _task(n, cfg, bar))
    bar.close()
    doc = write()
    draw_atlas(out / "atlas.png", results, cfg)
    draw_states(out / "states.png", results, cfg)
    return doc


def write_results(out: Path, cfg: AtlasConfig, results: dict[int, dict], executor: str, wall_s: float) -> dict:
    """out/atlas.json (the config, the executor, the wall time, the finished crease counts and their
    results without the thumbnails) and out/states.json (per n_c the thumbnails of the stable sample
    states: label, ε, centreline x and director d2 at 240 points); returns the atlas.json document."""
    from studies.atlas import config_record

    doc = {"config": config_record(cfg), "executor": executor, "wall_s": wall_s, "finished": sorted(results),
           "creases": {str(n): {k: v for k, v in results[n].items() if k != "thumbnails"}
                       for n in cfg.creases if n in results}}
    (out / "atlas.json").write_text(json.dumps(doc, indent=1, default=_json))
    (out / "states.json").write_text(json.dumps(
        {str(n): results[n].get("thumbnails", {}) for n in cfg.creases if n in results}, default=_json))
    return doc


def _json(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON: {type(v).__name__}")


def draw_atlas(path: Path, results: dict[int, dict], cfg: AtlasConfig) -> None:
    """ε against O_c, one panel per n_c (Fig. 4 style)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(cfg.creases)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, n_c in zip(axes.flat, sorted(cfg.creases)):
        r = results[n_c]
        ax.set_title(f"$n_c = {n_c}$, γ = {cfg.angle_deg:g}°")
        ax.set_xlabel("$O_c$")
        ax.set_ylabel("ε")
        ax.set_xlim(cfg.lo, cfg.hi)
        if "error" in r:
            ax.text(0.5, 0.5, r["error"][:60], transform=ax.transAxes, ha="center", fontsize=7)
            continue
        for br in r["branches"]:
            x, e, st = np.array(br["values"]), np.array(br["energy"]), np.array(br["stable"])
            for k in range(len(x) - 1):
                ax.plot(x[k:k + 2], e[k:k + 2], color="black" if st[k] and st[k + 1] else "0.7",
                        lw=1.6 if st[k] and st[k + 1] else 1.0)
            inside = (x >= cfg.lo) & (x <= cfg.hi)
            if inside.any():
                k = int(np.flatnonzero(inside)[len(np.flatnonzero(inside)) // 2])
                ax.annotate(br["label"], (x[k], e[k]), fontsize=7, color="tab:blue",
                            xytext=(3, 3), textcoords="offset points")
        for sp in r["special_points"]:
            ax.plot(sp["value"], sp["energy"], "o", ms=4, color="black" if sp["type"] == "branch" else "0.55",
                    zorder=5)
        for j in r.get("judged", []):  # the sample states: squares, red-rimmed where the static judges disagree
            ax.plot(j["value"], j["energy"], "s", ms=5, mfc="black" if j["stable"] else "white",
                    mec="black" if j["agree"] else "tab:red", mew=1.2, zorder=6)
        for v in cfg.samples:
            ax.axvline(v, color="tab:red", lw=0.4, ls=":")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def draw_states(path: Path, results: dict[int, dict], cfg: AtlasConfig) -> None:
    """The stable states at each sample value (Fig. 3 style): rows O_c, one column per state per n_c."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = [(v, n_c, t) for v in cfg.samples for n_c in sorted(cfg.creases)
             for t in results[n_c].get("thumbnails", {}).get(str(v), [])]
    per_row = {v: [c for c in cells if c[0] == v] for v in cfg.samples}
    cols = max([len(c) for c in per_row.values()] + [1])
    fig = plt.figure(figsize=(1.9 * cols, 2.0 * len(cfg.samples)))
    for i, v in enumerate(cfg.samples):
        for j, (_, n_c, t) in enumerate(per_row[v]):
            ax = fig.add_subplot(len(cfg.samples), cols, i * cols + j + 1, projection="3d")
            draw_ribbon(ax, np.array(t["x"]), np.array(t["d2"]), 0.06 * n_c)
            ax.set_title(f"$n_c$={n_c} $O_c$={v:g}\n{t['label']} ε={t['energy']:.3g}", fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def draw_ribbon(ax: Any, x: np.ndarray, d2: np.ndarray, width: float) -> None:
    """The strip as a ribbon x ± (w/2) d2 (closed), on equal axes without ticks."""
    xe, de = np.vstack([x, x[:1]]), np.vstack([d2, d2[:1]])
    a, b = xe - 0.5 * width * de, xe + 0.5 * width * de
    X = np.stack([a[:, 0], b[:, 0]])
    Y = np.stack([a[:, 1], b[:, 1]])
    Z = np.stack([a[:, 2], b[:, 2]])
    ax.plot_surface(X, Y, Z, color="#4a78b5", shade=True, linewidth=0, antialiased=True)
    c, r = x.mean(axis=0), 0.55 * np.ptp(x, axis=0).max()
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_axis_off()


def cmd_atlas(args: argparse.Namespace) -> int:
    try:
        cfg = config_from_args(args)
    except ValueError as err:
        print(f"dersim atlas: {err}", file=sys.stderr)
        return 2
    doc = run(cfg, Path(args.out), args.workers, args.scheduler, progress=not args.quiet)
    failed = [n for n, r in doc["creases"].items() if "error" in r]
    for n in failed:
        print(f"dersim atlas: n_c = {n}: {doc['creases'][n]['error']}", file=sys.stderr)
    print(f"atlas: {Path(args.out) / 'atlas.json'} ({doc['wall_s']:.0f} s)")
    return 1 if failed else 0
