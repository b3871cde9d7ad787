"""The ``dersim sweep`` subcommand: its arguments and its handler (registered by ``dersim.cli``).

Exit status: 0 when every task succeeded, 1 when any failed (every other result is kept and
tabulated), 2 for a mistake in the command itself (one line naming the key, value and what is allowed).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from dersim.errors import UserError


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``dersim`` subcommands."""
    p = sub.add_parser("sweep", help="a parameter study on Dask, resumable (docs/sweeps.md)")
    p.add_argument("scene", nargs="?", help="library name or scene file (or scene = … in --file)")
    p.add_argument("--grid", action="append", default=[], metavar="TABLE.KEY=V1,V2,…",
                   help="a swept key and its values (repeat for more keys)")
    p.add_argument("--zip", action="store_true", help="pair the i-th values instead of the Cartesian product")
    p.add_argument("--file", help="a sweep file (TOML; docs/sweeps.md); the options here override it")
    p.add_argument("--task", choices=("run", "statics", "check"), help="what each task runs (default run)")
    p.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="an override for every task")
    p.add_argument("--param", help="statics: continuation parameter")
    p.add_argument("--to", type=float, help="statics: target value of the parameter")
    p.add_argument("--rates", help="check: ramp rates, comma separated (default: each scene's check.rates)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port "
                   "(default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, help="LocalCluster workers (default: one per core)")
    p.add_argument("--allowed-failures", type=int, default=2,
                   help="LocalCluster: workers a task may kill before it is marked failed (default 2)")
    p.add_argument("--retry-failed", action="store_true", help="run again the tasks recorded as failed")
    p.add_argument("--out", required=True, help="the sweep's directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    from scenarios.errors import SceneError
    from studies.executor import ExecutorError
    from studies.grid import study_from_args
    from studies.progress import SweepProgress
    from studies.sweep import run_sweep

    try:
        rates = None if args.rates is None else tuple(float(r) for r in args.rates.split(","))
    except ValueError:
        raise UserError(f"--rates {args.rates!r}: comma-separated numbers, e.g. 1,0.5,0.25") from None
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be an integer ≥ 1")
    if args.scheduler and args.workers is not None:
        raise UserError(f"--workers {args.workers} with --scheduler {args.scheduler!r}: an existing "
                        "cluster has its own workers; give one or the other")
    try:
        study = study_from_args(args.scene, args.grid, args.file, args.task, args.zip, args.set,
                                {"param": args.param, "to": args.to, "rates": rates})
        result = run_sweep(study, args.out, scheduler=args.scheduler, workers=args.workers,
                           retry_failed=args.retry_failed, allowed_failures=args.allowed_failures,
                           progress=SweepProgress(not args.quiet))
    except SceneError as exc:
        raise UserError(str(exc)) from None
    except ExecutorError as exc:
        raise UserError(str(exc)) from None
    for row in result.rows:
        if row["status"] != "ok":
            point = ", ".join(f"{k}={row[k]!r}" for k in study.keys)
            print(f"failed: {point}: {row['error']}", file=sys.stderr)
    print(f"{study.scene}: {len(result.rows)} tasks, {result.ran} run, {result.reused} reused, "
          f"{result.failed} failed → {args.out}/sweep.parquet, sweep.csv, sweep.png")
    return 1 if result.failed else 0
