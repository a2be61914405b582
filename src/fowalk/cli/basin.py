"""``fowalk basin``: run or resume a basin sweep."""

from __future__ import annotations

import math
import time

from fowalk.cli.common import (
    Option,
    UsageError,
    add_param_args,
    check_fp,
    count_pair,
    params_from_args,
)
from fowalk.model.params import ParameterError, Range
from fowalk.sim.api import ENGINES
from fowalk.sweeps import basins
from fowalk.sweeps.basins import BACKENDS, DEFAULT_SPAN, BasinSpec, run_sweep
from fowalk.util import dumps
from fowalk.viz.basins import plot_basin


def _parse_values(text: str, name: str, conv) -> tuple:
    """One or two comma-separated values (one per axis)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (1, 2) or not all(parts):
        raise ParameterError(
            f"{name} = {text!r} is not valid; expected one or two comma-separated values"
        )
    try:
        return tuple(conv(p) for p in parts)
    except ValueError:
        raise ParameterError(f"{name} = {text!r} is not valid: {parts!r} are not numbers") from None


def _parse_limits(text: str) -> tuple[tuple[float, float], ...]:
    out = []
    for p in _parse_values(text, "limits", str):
        try:
            lo, hi = (float(v) for v in p.split(":"))
        except ValueError:
            raise ParameterError(
                f"limits = {text!r} is not valid; expected LO:HI or LO:HI,LO:HI"
            ) from None
        out.append((lo, hi))
    return tuple(out)


def spec_from_args(args, names: tuple[str, ...] = ("vx", "y")) -> BasinSpec:
    """A :class:`BasinSpec` from the ``fowalk basin`` arguments (validated later);
    ``names``: the section's coordinates (the default axes are BasinSpec's, ``vx, y``, if
    the section has them, else its first two)."""
    if args.axes is not None:
        axes = _parse_values(args.axes, "axes", str)
    else:
        default = BasinSpec().axes
        axes = default if set(default) <= set(names) else tuple(names[:2])
    grid = tuple(args.grid)
    if len(axes) == 1 and len(set(grid)) == 1:
        grid = grid[:1]  # --grid N: N cells on the one axis
    span = None if args.span is None else _parse_values(args.span, "span", float)
    limits = None if args.limits is None else _parse_limits(args.limits)
    for name, v, text in (("span", span, args.span), ("limits", limits, args.limits)):
        if v is not None and len(v) != len(axes):
            raise ParameterError(f"{name} = {text!r} is not valid; expected one value per "
                                 f"axis ({len(axes)}: {','.join(axes)})")  # fmt: skip
    return BasinSpec(
        axes=axes,
        grid=grid,
        strides=args.strides,
        fp=args.fp == "on",
        span=span,
        limits=limits,
        engine=args.engine,
        tol=args.tol,
        rtol=args.rtol,
        max_step=args.max_step,
        section=args.section,
    )


# the numeric options of the command; their ranges are the sweep's own (fowalk.sweeps.basins)
GRID = Option("--grid", basins.GRID_CELLS, "cells per axis, N or NxM",
              convert=lambda t: count_pair(t, "x"), metavar="N[xM]")  # fmt: skip
STRIDES = Option("--strides", basins.STRIDES, "strides per cell")
TOL = Option("--tol", basins.TOL, "convergence tolerance")
#: refused here, before the orbit is found, as ``BasinSpec.validate`` would refuse it later
RTOL_BASIN = Option("--rtol", basins.RTOL, "integrator tolerance")
MAX_STEP = Option("--max-step", basins.MAX_STEP, "largest integrator step")
JOBS = Option("--jobs", Range(1, math.inf, integer=True, also=(-1,)),
              "local workers, all cores by default or with -1")  # fmt: skip
BLOCK_SIZE = Option("--block-size", Range(1, math.inf, integer=True), "cells per block")


def cmd_basin(args) -> int:
    """``fowalk basin``: run or resume a sweep; print its summary (or one JSON object)."""
    from fowalk.sweeps.storage import BasinFileError

    t0 = time.perf_counter()
    p = params_from_args(args)
    from fowalk.maps.section import make_section

    try:
        # the model's section (default: its first valid for these parameters)
        names = make_section(p, args.section).names
    except ParameterError:
        raise
    except ValueError as exc:
        raise UsageError(f"preset {args.preset!r} has no section to sweep: {exc}") from None
    check_fp(args, p)
    spec = spec_from_args(args, names)
    spec.validate(names)
    if args.scheduler and args.backend != "dask":
        raise UsageError(f"--scheduler needs --backend dask (got --backend {args.backend})")
    out = args.out or f"basin_{args.preset}_fp{args.fp}.nc"
    try:
        res = run_sweep(
            spec, p, out=out, backend=args.backend, scheduler=args.scheduler, n_jobs=args.jobs,
            block_size=args.block_size, overwrite=args.overwrite,
            progress=False if args.json else None, label=args.preset,
        )  # fmt: skip
    except BasinFileError as exc:
        hint = " (command line: --out another file, or --overwrite to start over)"
        raise UsageError(f"{exc}{hint}") from None
    except RuntimeError as exc:  # no gait to sweep around: an outcome, reported
        s = {"preset": args.preset, "fp": args.fp, "orbit": False, "message": str(exc),
             "cells": spec.n_cells, "computed_cells": 0, "fraction_converged": None,
             "radius": None, "elapsed_s": time.perf_counter() - t0, "out": None}  # fmt: skip
        if args.json:
            print(dumps(s))
        else:
            print(f"fowalk basin: preset {args.preset}: no periodic gait to sweep around: {exc}")
        return 0
    s = dict(res.summary, orbit=True)
    if args.fig:
        s["figure"] = str(plot_basin(res.dataset, args.fig))
    if args.json:
        print(dumps(s))
        return 0
    fr = s["fractions"]
    print(
        f"fowalk basin: preset {args.preset}, fp {s['fp']}, {' x '.join(s['axes'])}, "
        f"grid {' x '.join(map(str, s['grid']))}, {s['strides']} strides, {s['engine']} engine"
    )
    print(f"  orbit speed        {s['orbit_speed_mps']:.4f} m/s")
    print(f"  cells              {s['done_cells']}/{s['cells']} done, {s['computed_cells']} "
          f"computed in this run ({s['elapsed_s']:.1f} s, backend {s['backend']})")  # fmt: skip
    print("  fractions          " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in fr.items()))
    rad = s["radius"]
    bound = " (lower bound: every cell converged)" if s["radius_is_lower_bound"] else ""
    print(f"  radius             {'n/a' if rad is None else f'{rad:.4f}'} orbit ranges{bound}")
    if s["other_gait_speeds_mps"]:
        o = s["other_gait_speeds_mps"]
        print(f"  other gaits        speed {o['min']:.3f} .. {o['max']:.3f} m/s "
              f"(median {o['median']:.3f})")  # fmt: skip
    print(f"  saved              {s['out']}")
    if s.get("figure"):
        print(f"  figure             {s['figure']}")
    return 0


def add_parsers(sub) -> None:
    """Register ``fowalk basin`` on the CLI's subparsers."""
    sp = sub.add_parser("basin", help="basin of attraction on a 1-D or 2-D slice of a section")
    add_param_args(sp)
    sp.add_argument("--fp", choices=["on", "off"], default="on", help="foot-placement feedback")
    sp.add_argument("--axes", default=None,
                    help="one or two section coordinates (default vx,y if the section has "
                    "them, else its first two)")  # fmt: skip
    sp.add_argument(
        "--section",
        default=None,
        metavar="NAME",
        help="the model's section to sweep on (default: its first valid one)",
    )
    GRID.add(sp, default="128")
    STRIDES.add(sp, default=20)
    sp.add_argument(
        "--span",
        default=None,
        metavar="H1[,H2]",
        help=f"half-widths around the fixed point (axis units; default {DEFAULT_SPAN} x the "
        "orbit's range)",
    )
    sp.add_argument("--limits", default=None, metavar="LO:HI[,LO:HI]",
                    help="absolute axis values")  # fmt: skip
    sp.add_argument("--backend", choices=list(BACKENDS), default="loky")
    sp.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler")
    JOBS.add(sp)
    BLOCK_SIZE.add(sp)
    sp.add_argument("--engine", choices=list(ENGINES), default="fast")
    TOL.add(sp, default=1e-3)
    RTOL_BASIN.add(sp, default=1e-9)
    MAX_STEP.add(sp, default=0.02)
    sp.add_argument(
        "--out",
        default=None,
        metavar="BASIN.nc",
        help="basin file (default basin_<preset>_fp<on|off>.nc); resumed if present",
    )
    sp.add_argument("--overwrite", action="store_true", help="start over if --out exists")
    sp.add_argument("--fig", default=None, metavar="PNG", help="also draw the basin")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_basin)
