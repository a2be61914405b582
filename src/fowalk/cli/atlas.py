"""``fowalk atlas``: the claim atlas (branches, maps, search, switch-off checks) in one run.

Every option is checked before anything is computed: an unknown preset, reading or map, a
map size out of range, a bad backend or a scheduler without dask is a named error with
exit code 2. A stage that fails while running (no gait, a branch that falls, a worker
that dies) is an outcome in the summary, not an error.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from fowalk.cli.common import Option, UsageError, emit, fmt
from fowalk.model.params import ParameterError, Range

__all__ = ["add_parsers", "cmd_atlas", "settings_from_args"]

N_CELLS = Option("--n", Range(2, 512, integer=True), "cells per map axis")
MAX_POINTS = Option("--max-points", Range(1, 10000, integer=True),
                    "largest number of points of each branch")  # fmt: skip
SWITCH_CHECKS = Option(
    "--switch-checks", Range(0, 100000, integer=True),
    "most switch-off checks (admissible frozen-stable points first)",
)  # fmt: skip


def _names(text: str | None, option: str) -> tuple[str, ...] | None:
    """``a,b,c`` -> ("a", "b", "c"); ``none`` -> (); not given -> None."""
    if text is None:
        return None
    items = tuple(t.strip() for t in str(text).split(",") if t.strip())
    if items == ("none",):
        return ()
    if not items:
        raise ParameterError(f"{option} = {text!r} is not valid; expected NAME[,NAME...] or none")
    return items


def settings_from_args(args: argparse.Namespace):
    """The :class:`~fowalk.atlas.run.AtlasSettings` of the command line (``--quick`` or
    full, with ``--preset``, ``--n``, ``--max-points``, ``--open``, ``--switch-checks``)."""
    from fowalk.atlas.run import AtlasSettings

    s = AtlasSettings.quick() if args.quick else AtlasSettings.full()
    changes: dict[str, Any] = {}
    if args.preset:
        changes["presets"] = changes["map_presets"] = (args.preset,)
    if args.n is not None:
        changes["map_n"] = (args.n, args.n)
    if args.max_points is not None:
        changes["branch_max_points"] = args.max_points
    opens = _names(args.open, "--open")
    if opens is not None:
        changes["branch_parameters"] = opens
    sens = _names(args.sensitivities, "--sensitivities")
    if sens is not None:
        changes["sensitivity_fields"] = sens
    if args.switch_checks is not None:
        changes["max_switch_checks"] = args.switch_checks
    return dataclasses.replace(s, **changes)


def _check_fields(args: argparse.Namespace, preset_name: str) -> None:
    """``--open`` must name open parameters, ``--sensitivities`` fields of the preset."""
    import dataclasses as dc

    from fowalk.atlas.run import _open_parameters
    from fowalk.model.registry import preset

    opens = [o.field for o in _open_parameters(preset_name)]
    valid = ", ".join(opens) or "none"
    for f in _names(args.open, "--open") or ():
        if f not in opens:
            raise ParameterError(f"--open: {f!r} is not an open parameter of preset "
                                 f"{preset_name!r}; valid: {valid}")  # fmt: skip
    fields = {f.name for f in dc.fields(preset(preset_name))}
    for f in _names(args.sensitivities, "--sensitivities") or ():
        if f not in fields:
            raise ParameterError(f"--sensitivities: {f!r} is not a parameter of preset "
                                 f"{preset_name!r}; valid: {valid}")  # fmt: skip


def cmd_atlas(args: argparse.Namespace) -> int:
    """``fowalk atlas``: run the atlas; print its verdict (or one JSON object)."""
    from fowalk.atlas.run import check_request, run_atlas

    if args.scheduler and args.backend != "dask":
        raise UsageError(f"--scheduler needs --backend dask (got --backend {args.backend})")
    settings = settings_from_args(args)
    readings = _names(args.readings, "--readings")
    maps = _names(args.maps, "--maps")
    check_request(settings, readings=readings, maps=maps)  # exit 2 before any computation
    for p in settings.presets:
        _check_fields(args, p)
    summary = run_atlas(settings, readings=readings, maps=maps, search=args.search,
                        out=args.out, backend=args.backend, scheduler=args.scheduler,
                        progress=not args.json)  # fmt: skip
    if not args.no_figures:
        from fowalk.report import atlas_figures

        summary["figures"] = atlas_figures(summary, args.out)
    summary["out"] = str(args.out)
    if emit(_json(summary), argparse.Namespace(json=args.json)):
        return 0
    _print(summary, args.out)
    return 0


#: The keys of ``--json`` (the whole summary is in ``OUT/summary.json``).
JSON_KEYS = (
    "claim_holds", "claim_message", "points", "gaits", "admissible_points",
    "frozen_stable_points", "admissible_frozen_stable_points", "switch_off_checked_points",
    "switch_off_passed_points", "unchecked_admissible_frozen_stable_points",
    "min_frozen_max_modulus", "argmin", "failed_criteria", "region", "distribution", "stages",
    "settings",
    "figures", "out", "elapsed_s",
)  # fmt: skip


def _json(summary: dict) -> dict:
    from fowalk.atlas.run import STAGES

    stages = {}
    for k in STAGES:
        v = summary.get(k, {})
        per = v if k not in ("switch_off",) else {"all": v}
        stages[k] = {p: {"status": o.get("status"), "message": o.get("message")}
                     for p, o in per.items() if isinstance(o, dict)}  # fmt: skip
    out = {k: summary.get(k) for k in JSON_KEYS if k not in ("stages",)}
    out["stages"] = stages
    return out


def _print(s: dict, out: str) -> None:
    verdict = {True: "holds", False: "does not hold", None: "undecided"}[s["claim_holds"]]
    print(f"fowalk atlas: presets {', '.join(s['settings']['presets'])}, "
          f"{s['settings']['name']} settings, {s['elapsed_s']:.0f} s")  # fmt: skip
    print(f"  claim              {verdict}: {s['claim_message']}")
    print(f"  points             {s['points']} ({s['gaits']} gaits x frozen readings)")
    print(f"  admissible         {s['admissible_points']}")
    print(f"  frozen-stable      {s['frozen_stable_points']} "
          f"({s['admissible_frozen_stable_points']} admissible)")  # fmt: skip
    print(f"  switch-off         {s['switch_off_passed_points']} of "
          f"{s['switch_off_checked_points']} checked pass")  # fmt: skip
    print(
        f"  best admissible    frozen max|λ| {fmt(s['min_frozen_max_modulus'], '.4f')}"
        + (f" at --set {' --set '.join(s['argmin'])}" if s["argmin"] else "")
    )
    if s.get("failed_criteria"):
        failing = ", ".join(f"{c} ({n} gaits)" for c, n in s["failed_criteria"].items())
        print(f"  failed criteria    {failing}")
    for name, by_preset in ((k, s[k]) for k in ("branches", "maps", "search", "switch_off",
                                                  "sensitivities")):  # fmt: skip
        items = by_preset.items() if name != "switch_off" else [("", by_preset)]
        for p, o in items:
            if isinstance(o, dict) and o.get("status") != "ok":
                print(f"  {name:18s} {p} {o.get('status')}: {o.get('message')}")
    print(f"  saved              {out}/summary.json")


def add_parsers(sub) -> None:
    """Register ``fowalk atlas`` on the CLI's subparsers."""
    from fowalk.sweeps.grid import BACKENDS

    sp = sub.add_parser("atlas", help="the claim atlas: where (if anywhere) over the paper's "
                        "open readings the ankle-only claim holds")  # fmt: skip
    sp.add_argument("--quick", action="store_true",
                    help="a coarse atlas (the blends' branches, one small map, short "
                    "switch-off horizons)")  # fmt: skip
    sp.add_argument("--preset", default=None, metavar="NAME",
                    help="the one preset whose gait the atlas starts from (default: "
                    "branches and sensitivities from case1-3, maps and search from "
                    "case2)")  # fmt: skip
    sp.add_argument("--readings", default=None, metavar="NAME[,NAME...]|none",
                    help="readings whose blends get a branch and whose options the search "
                    "combines (default: all; fowalk params lists the reading fields)")  # fmt: skip
    sp.add_argument(
        "--open",
        default=None,
        metavar="FIELD[,FIELD...]|none",
        help="open parameters that get a branch (default: all; --quick: none)",
    )
    sp.add_argument("--maps", default=None, metavar="NAME[,NAME...]|none",
                    help="two-parameter maps (default: pushoff,foot,ankle_blend,timing; "
                    "--quick: pushoff)")  # fmt: skip
    N_CELLS.add(sp)
    MAX_POINTS.add(sp)
    sp.add_argument(
        "--sensitivities",
        default=None,
        metavar="FIELD[,FIELD...]|none",
        help="fields of the sensitivities (default: every open parameter)",
    )
    SWITCH_CHECKS.add(sp)
    sp.add_argument("--search", action="store_true",
                    help="also the global search over the open parameters")  # fmt: skip
    sp.add_argument("--out", default="atlas", metavar="DIR", help="output folder")
    sp.add_argument("--backend", choices=list(BACKENDS), default="loky")
    sp.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler")
    sp.add_argument("--no-figures", action="store_true", help="write no PNG figures")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_atlas)
