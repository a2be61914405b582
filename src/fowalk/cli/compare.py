"""``fowalk compare``: model gait cycles against the human data."""

from __future__ import annotations

from fowalk.cli.common import DURATION, UnsupportedModel, emit
from fowalk.human.compare import (
    CURVES,
    TIMING_KEYS,
    compare_gait,
    comparison_table,
    format_table,
    simulate_case,
    timing_table,
)
from fowalk.model.params import PRESETS, ParameterError
from fowalk.sim.api import ENGINES
from fowalk.util import progress
from fowalk.viz.figures import figure_human

# the columns of the three text tables
_TABLE_ERRORS = [f"{k}_{m}" for k in CURVES for m in ("rms", "r")]
_TABLE_LANDMARKS = [
    "grf_y_peak1_bw", "grf_y_peak1_pct", "grf_y_valley_bw", "grf_y_valley_pct",
    "grf_y_peak2_bw", "grf_y_peak2_pct", "grf_x_min_bw", "grf_x_min_pct", "grf_x_max_bw",
    "grf_x_max_pct",
]  # fmt: skip
_TABLE_MORE = [
    "com_excursion_cm", "com_excursion_from_grf_cm", "ankle_moment_peak_Nm_per_kg",
    "ankle_moment_peak_pct", "leg_angle_td_deg", "leg_angle_min_deg",
]  # fmt: skip


#: The presets compare takes: the walker's with feet or point feet (bslip has no clock to
#: phase its gait cycle against the human data's).
COMPARABLE = tuple(n for n in PRESETS if n != "bslip")


def _check_presets(names: list[str]) -> None:
    """Refuse a preset that is not a walker gait with a named error (exit code 2)."""
    from fowalk.model import registry
    from fowalk.model.interface import ModelError

    why = "it compares walker gait cycles with human walking data"
    for name in names:
        if name in COMPARABLE:
            continue
        try:
            model = registry.model_of(registry.preset(name)).name
        except (ParameterError, ModelError):
            model = None
        if model is None or name in PRESETS:  # unknown, or bslip (no clock to phase by)
            raise ParameterError(f"--presets {name!r} is not valid; choose from: "
                                 f"{', '.join(COMPARABLE)}")  # fmt: skip
        raise UnsupportedModel(
            f"fowalk compare is for the walker model only ({why}); preset {name!r} (model "
            f"{model!r}) is not comparable; valid presets: {', '.join(COMPARABLE)}"
        )


def cmd_compare(args) -> int:
    """``fowalk compare``: simulate presets, compare with human data, print the tables."""

    _check_presets(args.presets)
    comps, runs = [], []
    for name in progress(args.presets, desc="compare", unit="preset",
                         enabled=False if args.json else None):  # fmt: skip
        run = simulate_case(name, start=args.start, duration=args.duration, engine=args.engine)
        runs.append(run)
        comps.append(compare_gait(run.result, label=name))
    rows = comparison_table(comps)
    trows = timing_table(comps)
    fig = None
    if args.fig:
        fig = str(figure_human(comps, args.fig))
    out = {
        "runs": [
            {"case": r.name, "start": r.start, "status": r.result.status.value,
             "message": r.result.message, "tried": list(r.tried)}
            for r in runs
        ],
        "table": rows,
        "timing": trows,
        "figure": fig,
    }  # fmt: skip
    if emit(out, args):
        return 0
    print("fowalk compare: model cases against human walking (Bovi et al. 2011, ~1.2 m/s)")
    for r in out["runs"]:
        print(f"  {r['case']:10s} start {r['start']:9s} {r['status']:5s} {r['message']}")
    print("\ncurve errors (RMS in BW, BW, cm, deg, N m/kg; r = Pearson correlation)")
    print(format_table(rows, ["status", "speed_mps", *_TABLE_ERRORS]))
    print("\nGRF landmarks (BW, % GC)")
    print(format_table(rows, _TABLE_LANDMARKS))
    print("\nCoM (cm), ankle moment (N m/kg, % GC), leg angle (deg)")
    print(format_table(rows, _TABLE_MORE))
    print("\ngait timing (% GC; mid-stance = heel-off - opposite toe-off, a duration)")
    print(format_table(trows, list(TIMING_KEYS), fmt=".1f"))
    if fig:
        print(f"\nfigure: {fig}")
    return 0


def add_parsers(sub) -> None:
    """Register ``fowalk compare`` on an argparse sub-parser collection."""

    sp = sub.add_parser("compare", help="model cases against human gait data (paper Fig. 9)")
    sp.add_argument(
        "--presets",
        nargs="+",
        default=["case1", "case2", "case3", "point-foot"],
        metavar="PRESET",
        help=f"walker presets to compare (from {', '.join(COMPARABLE)})",
    )
    sp.add_argument(
        "--start",
        choices=["midstride", "standing", "auto"],
        default="midstride",
        help="mid-stride start (default), the presets' start-up from standing, or standing "
        "with a mid-stride fallback",
    )
    DURATION.add(sp)
    sp.add_argument("--engine", choices=list(ENGINES), default="fast")
    sp.add_argument("--fig", default=None, metavar="PNG", help="write the Fig. 9-style figure")
    sp.add_argument("--out", metavar="TABLE.json", help="write the tables as JSON")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_compare)
