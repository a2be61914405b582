"""``fowalk switch-off``: freeze foot placement mid-walk (paper Fig. 11)."""

from __future__ import annotations

from fowalk.cli.common import (
    RTOL,
    Option,
    UsageError,
    add_param_args,
    emit,
    fmt,
    require_walker,
    select_model,
)
from fowalk.sim.api import ENGINES
from fowalk.sweeps.switchoff import AFTER_S, BEFORE_S, DELTA_M, DELTA_RANGE, run_switch_off
from fowalk.viz.switchoff import plot_switch_off

# the numeric options of the command; their ranges are the experiment's own
BEFORE = Option("--before", BEFORE_S, "seconds with feedback")
AFTER = Option("--after", AFTER_S, "seconds after the switch")
DELTA = Option("--delta", DELTA_RANGE, "offset of the two nearby frozen placements")


def _print_report(rep: dict) -> None:
    print(f"fowalk switch-off: preset {rep['preset']} ({rep['model']}), {rep['start']} start, "
          f"{rep['engine']} engine")  # fmt: skip
    o = rep.get("orbit")
    if o is not None:
        sp = o.get("speed_mps")
        print(f"  orbit              {'found' if o['found'] else 'none'}: "
              + (f"{sp:.4f} m/s, frozen value {o.get('frozen_dx_m', float('nan')):.4f} m"
                 if o["found"] else o["message"]))  # fmt: skip
    b = rep.get("before", {})
    print(f"  before the switch  {b.get('status')}: {b.get('message')}")
    if rep["status"] == "fell_before_switch":
        print(f"  fell {rep['fell_at_s']:.2f} s after the start, before the switch")
        return
    if rep["status"] == "no_orbit":
        print("  no orbit: nothing to start from (use --start standing)")
        return
    print(f"  switch at          t = {rep['t_switch_s']:.3f} s; frozen base "
          f"{rep['frozen_base_m']:.4f} m ({rep['frozen_base_source']})")  # fmt: skip
    for br in rep["branches"]:
        if br["status"] == "ok":
            s = br["steady"]
            if s["settled"]:
                what = f"steady {fmt(s['speed_mps'], '.4f')} m/s (period {s['period']})"
            else:
                what = (f"not settled: {fmt(s['speed_mps'], '.4f')} m/s "
                        f"+- {fmt(s['spread_mps'], '.3f')}")  # fmt: skip
        else:
            what = f"{br['status']} {br['fell_after_switch_s']:.2f} s after the switch"
        print(f"  {br['branch']:30s} {what}")
    if rep.get("figure"):
        print(f"  figure             {rep['figure']}")


def cmd_switch_off(args) -> int:
    """``fowalk switch-off``."""

    sel = select_model(args)
    require_walker(sel, "switch-off", "it freezes the walker's foot-placement feedback")
    p = sel.params
    if p.model == "bslip":
        raise UsageError("preset 'bslip' has no foot-placement feedback to switch off; valid: "
                         "case1, case2, case3, point-foot")  # fmt: skip
    rep, series = run_switch_off(
        p, start=args.start, before_s=args.before, after_s=args.after, delta_m=args.delta,
        engine=args.engine, rtol=args.rtol, label=args.preset, progress=not args.json,
    )  # fmt: skip
    fig = args.fig or f"switch_off_{args.preset}.png"
    if series and not args.no_fig:
        rep["figure"] = str(plot_switch_off(rep, series, fig))
    if not emit(rep, args):
        _print_report(rep)
    return 0


def add_parsers(sub) -> None:
    """Register ``fowalk switch-off`` on the CLI's subparsers."""
    sp = sub.add_parser("switch-off", help="freeze foot placement mid-walk (paper Fig. 11)")
    add_param_args(sp)
    sp.add_argument("--start", choices=["auto", "orbit", "standing"], default="auto",
                    help="start on the gait (auto: if one is found) or from standing")  # fmt: skip
    BEFORE.add(sp, default=30.0)
    AFTER.add(sp, default=60.0)
    DELTA.add(sp, default=DELTA_M)
    sp.add_argument("--engine", choices=list(ENGINES), default="fast")
    RTOL.add(sp, default=1e-9)
    sp.add_argument("--fig", default=None, metavar="PNG",
                    help="figure (default switch_off_<preset>.png)")  # fmt: skip
    sp.add_argument("--no-fig", action="store_true")
    sp.add_argument("--out", default=None, metavar="REPORT.json")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_switch_off)
