"""``fowalk report`` and ``fowalk bench``."""

from __future__ import annotations

import argparse

from fowalk.cli.common import RTOL, Option, UsageError
from fowalk.model.params import Range
from fowalk.sim.api import ENGINES
from fowalk.util import dumps

POINTS = Option(
    "--points",
    Range(1, 10000, integer=True),
    "with --continuation: the branch's largest number of points",
)
MAP_CELLS = Option("--n", Range(2, 512, integer=True), "with --atlas: cells along each axis")


def cmd_report(args: argparse.Namespace) -> int:
    from fowalk.report import format_claim_table, run_report

    summary = run_report(args.out, quick=args.quick, engine=args.engine, log=not args.json,
                         progress_bar=False if args.json else None)  # fmt: skip
    if args.json:
        print(dumps({k: summary[k] for k in ("claim_table", "bslip", "elapsed_s")}))
        return 0
    print(format_claim_table(summary["claim_table"]))
    print(f"\nreport written to {args.out}/ (summary.md, summary.json, "
          f"{len(summary['figures'])} figures) in {summary['elapsed_s']:.0f} s")  # fmt: skip
    return 0


def _print_bench(res: dict, as_json: bool) -> int:
    """A benchmark's result as one JSON object or as aligned ``key value`` lines."""
    if as_json:
        print(dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:28s} {v}")
    return 0


def _bench_continuation(args: argparse.Namespace) -> int:
    """``fowalk bench --continuation``: points per second of a case-2 branch."""
    from fowalk.bench import bench_continuation

    if args.model or args.preset not in (None, "case2"):
        raise UsageError("--continuation times the case2 branch in fp_kv; --preset and "
                         "--model are for the engine benchmark")  # fmt: skip
    res = bench_continuation(n_points=args.points)
    return _print_bench(res, args.json)


def _bench_atlas(args: argparse.Namespace) -> int:
    """``fowalk bench --atlas``: cells per second of a case-2 atlas map."""
    from fowalk.bench import bench_atlas

    if args.model or args.preset not in (None, "case2") or args.continuation:
        raise UsageError("--atlas times the case2 pushoff map; --preset, --model and "
                         "--continuation are for the other benchmarks")  # fmt: skip
    return _print_bench(bench_atlas(n=args.n), args.json)


def cmd_bench(args: argparse.Namespace) -> int:
    if getattr(args, "atlas", False):
        return _bench_atlas(args)
    if args.continuation:
        return _bench_continuation(args)
    try:
        from fowalk.bench import bench_engine
    except ImportError:
        raise UsageError(
            "the benchmark needs the fast engine (fowalk.bench), not installed"
        ) from None
    from fowalk.model.interface import ModelError
    from fowalk.model.params import ParameterError

    try:
        # default: case2, or the first preset of --model
        preset = args.preset or (None if args.model else "case2")
        res = bench_engine(preset=preset, rtol=args.rtol, model=args.model)
    except (ModelError, ParameterError) as exc:  # a model that does not load or compile,
        # an unknown preset
        raise UsageError(str(exc)) from None
    return _print_bench(res, args.json)


def add_parsers(sub) -> None:
    """Register the commands of this module on the CLI's subparsers."""
    sp = sub.add_parser("bench", help="benchmark the fast engine against the reference")
    sp.add_argument(
        "--preset",
        default=None,
        help="a preset of any built-in model, or of --model (default: case2, or "
        "the first preset of --model)",
    )
    sp.add_argument("--model", default=None, metavar="NAME|FILE.py",
                    help="a built-in or installed model, or a model module's .py file")  # fmt: skip
    RTOL.add(sp, default=1e-9)
    sp.add_argument(
        "--continuation",
        action="store_true",
        help="time the continuation instead: accepted points per second of a "
        "case2 branch in fp_kv with both multiplier sets (key points_per_s)",
    )
    POINTS.add(sp, default=40)
    sp.add_argument(
        "--atlas",
        action="store_true",
        help="time an atlas map instead: the case2 pushoff map, N x N cells, loky on 2 "
        "workers (keys cells_per_s, total_s; target 64 x 64 in 300 s)",
    )
    MAP_CELLS.add(sp, default=64)
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("report", help="the stability report: every preset, every answer")
    sp.add_argument("--out", default="report", metavar="DIR", help="output folder")
    sp.add_argument("--quick", action="store_true", help="short horizons (under 2 min)")
    sp.add_argument("--engine", choices=list(ENGINES), default="fast")
    sp.add_argument("--json", action="store_true", help="print summary.json's claim table")
    sp.set_defaults(func=cmd_report)
