"""The stability report: every answer the toolkit gives about the paper's claims, in one run.

``fowalk report [--out report/] [--quick] [--json]`` runs, with the presets as they are:

1. periodic orbits of every preset and their Floquet multipliers with and without
   foot-placement feedback (saltation product; the bslip orbit on its apex section);
2. the switch-off experiment (paper Fig. 11) for Case 2 and the point-foot model;
3. basins of attraction with frozen foot placement for Case 2 and the point-foot model;
4. the human comparison of Cases 1-3 and the point-foot model (paper Figs. 9-10);
5. the claim atlas (:func:`fowalk.atlas.run.run_atlas`): over the readings the paper
   leaves open, is there an admissible 1.2 m/s gait of the ankle model that is stable with
   foot placement frozen and passes the switch-off check? (a coarser atlas in ``quick``);
6. robustness (:func:`fowalk.robustness.run.run_robustness`): the gait sensitivity norm
   and the mean first-passage time on rough ground of every preset, foot placement on and
   frozen (:func:`report_robustness_settings`);

and writes PNG figures, ``summary.json`` and ``summary.md`` into the output folder. The
numbers come from the same functions the tests check; nothing here computes physics of its
own. A preset without a gait is reported as such (an outcome, not an error).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fowalk.util import atomic_write_bytes, dumps, get_logger, progress

_LOG = get_logger(__name__)

__all__ = [
    "SETTINGS",
    "atlas_figures",
    "format_atlas_section",
    "format_robustness_section",
    "report_atlas_settings",
    "report_robustness_settings",
    "run_report",
]

CLAIM_PRESETS = ("case1", "case2", "case3", "point-foot")
SWITCH_PRESETS = ("case2", "point-foot")
BASIN_PRESETS = ("case2", "point-foot")


@dataclass(frozen=True)
class Settings:
    """Run lengths of the report (``quick`` shortens every horizon)."""

    basin_grid: int
    basin_strides: int
    switch_before_s: float
    switch_after_s: float
    compare_start: str
    compare_duration_s: float


SETTINGS = {
    "full": Settings(64, 20, 30.0, 60.0, "standing", 60.0),
    "quick": Settings(8, 6, 8.0, 12.0, "midstride", 12.0),
}


def _say(msg: str, enabled: bool) -> None:
    # ``log=False`` (``--json``) demotes the stage messages to debug: ``--verbose`` shows them
    _LOG.log(logging.INFO if enabled else logging.DEBUG, "report: %s", msg)


def _orbits(engine: str, log: bool) -> tuple[list[dict], dict, dict]:
    """Orbit and multipliers of every claim preset, feedback on and off."""
    from fowalk.model.params import preset
    from fowalk.stability import multipliers
    from fowalk.stability.orbits import find_orbit

    rows, spectra, orbits = [], {}, {}
    for name in CLAIM_PRESETS:
        _say(f"orbit of {name}", log)
        try:
            orbit = find_orbit(preset(name), engine=engine)
            msg = orbit.message
        except RuntimeError as exc:  # no walking gait to start from
            orbit, msg = None, str(exc)
        ok = orbit is not None and orbit.converged
        orbits[name] = orbit if ok else None
        for fp in ("on", "off"):
            row: dict[str, Any] = {"preset": name, "fp": fp, "orbit": ok, "message": msg}
            if ok:
                f = multipliers(orbit, method="saltation", feedback=(fp == "on"))
                row["method"] = "saltation product"
                if not f.ok:  # e.g. a grazing (non-transversal) event
                    why = f"{f.status.value}: {f.message}"
                    f = multipliers(orbit, method="fd", feedback=(fp == "on"), engine=engine)
                    row["method"] = f"finite differences (saltation: {why})"
                v = f.verdict
                row.update(
                    mean_speed=orbit.speed_mps,
                    max_modulus=None if v is None else v.max_modulus,
                    stable=None if v is None else v.stable,
                    stability=None if v is None else v.to_dict(),
                    multipliers=[[float(m.real), float(m.imag)] for m in f.multipliers],
                    section=list(orbit.section.names),
                    fixed_point=[float(v) for v in orbit.z],
                )
                if fp == "off":
                    row["frozen_dx_m"] = f.info.get("frozen_dx_m")
                spectra[(name, fp)] = f.multipliers
            else:
                row.update(mean_speed=None, max_modulus=None, stable=None)
            rows.append(row)
    # the bipedal SLIP, on its apex section (energy is a free coordinate: one multiplier 1)
    _say("orbit of bslip", log)
    try:
        ob = find_orbit(preset("bslip"), engine=engine)
        fb = multipliers(ob, method="saltation") if ob.converged else None
    except (RuntimeError, ValueError) as exc:
        ob, fb = None, None
        bmsg = str(exc)
    else:
        # the orbit's outcome, or the method's when the orbit converged but the method failed
        bmsg = ob.message if fb is None or fb.ok else f"{fb.status.value}: {fb.message}"
    brow: dict[str, Any] = {"preset": "bslip", "fp": "n/a (fixed attack angle)", "message": bmsg}
    if fb is not None and fb.ok:
        mods = sorted(abs(m) for m in fb.multipliers)
        v = fb.verdict
        brow.update(
            orbit=True,
            mean_speed=ob.speed_mps,
            max_modulus=v.max_modulus,
            max_nonstructural_modulus=v.max_nonstructural_modulus,
            stable=v.stable,
            stability=v.to_dict(),
            multipliers=[[float(m.real), float(m.imag)] for m in fb.multipliers],
            moduli=mods,
        )
        spectra[("bslip", "on")] = fb.multipliers
    else:
        brow.update(orbit=ob is not None and ob.converged, mean_speed=None, max_modulus=None,
                    stable=None)  # fmt: skip
    return rows, spectra, {"orbits": orbits, "bslip": brow}


def _switch_off(s: Settings, out: Path, orbits: dict, engine: str, log: bool) -> dict:
    from fowalk.model.params import preset
    from fowalk.sweeps.switchoff import run_switch_off
    from fowalk.viz.switchoff import plot_switch_off

    res = {}
    for name in SWITCH_PRESETS:
        _say(f"switch-off experiment, {name}", log)
        rep, series = run_switch_off(
            preset(name),
            before_s=s.switch_before_s,
            after_s=s.switch_after_s,
            orbit=orbits.get(name),
            label=name,
            engine=engine,
        )
        fig = out / f"switch_off_{name}.png"
        plot_switch_off(rep, series, fig)
        rep["figure"] = fig.name
        res[name] = rep
    return res


def _basins(s: Settings, out: Path, orbits: dict, engine: str, log: bool) -> dict:
    from fowalk.model.params import preset
    from fowalk.sweeps.basins import BasinSpec, run_sweep
    from fowalk.viz.basins import plot_basin

    res = {}
    for name in BASIN_PRESETS:
        orbit = orbits.get(name)
        if orbit is None:
            res[name] = {"computed": False, "message": "no periodic gait: no basin to map"}
            continue
        _say(f"basin of {name}, foot placement frozen ({s.basin_grid}^2 cells)", log)
        spec = BasinSpec(
            axes=("vx", "y"), grid=(s.basin_grid, s.basin_grid), strides=s.basin_strides,
            fp=False, engine=engine,
        )  # fmt: skip
        path = out / f"basin_{name}_fpoff.nc"
        # one process, the engine's own threads: one numba compile instead of one per
        # worker process
        try:
            r = run_sweep(
                spec, preset(name), orbit=orbit, out=path, overwrite=True, backend="serial",
                threads=os.cpu_count() or 1,
            )  # fmt: skip
        except RuntimeError as exc:  # the orbit reaches no touchdown: no basin, an outcome
            res[name] = {"computed": False, "message": str(exc)}
            continue
        fig = out / f"basin_{name}_fpoff.png"
        plot_basin(r.dataset, fig)
        res[name] = {"computed": True, **r.summary, "file": path.name, "figure": fig.name}
    return res


def _human(s: Settings, out: Path, engine: str, log: bool) -> dict:
    from fowalk.human.compare import compare_gait, comparison_table, simulate_case, timing_table
    from fowalk.viz.figures import figure_human, figure_point_foot

    comps = []
    for name in CLAIM_PRESETS:
        _say(f"human comparison, {name}", log)
        run = simulate_case(
            name, start=s.compare_start, duration=s.compare_duration_s, engine=engine
        )
        comps.append(compare_gait(run.result, label=name))
    figure_human([c for c in comps if c.label != "point-foot"], out / "human_comparison.png")
    figure_point_foot(comps, out / "point_foot_vs_ankle.png")
    return {
        "metrics": comparison_table(comps),
        "timing": timing_table(comps),
        "figures": ["human_comparison.png", "point_foot_vs_ankle.png"],
    }


def _switch_outcome(rep: dict | None) -> str:
    if rep is None:
        return "—"
    if rep.get("status") != "switched":
        return f"fell before the switch ({rep.get('fell_at_s', float('nan')):.1f} s)"
    parts = []
    for b in rep["branches"]:
        if b["fp_feedback"]:
            continue
        tag = b["branch"].split("(")[-1].rstrip(")") if "(" in b["branch"] else b["branch"]
        st = b["steady"]
        if st is not None and st.get("settled"):
            per = f", period {st['period']}" if st.get("period", 1) != 1 else ""
            parts.append(f"{tag}: steady {st['speed_mps']:.3f} m/s{per}")
        elif b["status"] == "ok":
            mean = st.get("speed_mps") if st else None
            parts.append(f"{tag}: no steady gait yet (last strides {_fmt(mean, '.2f')} m/s)")
        else:
            parts.append(f"{tag}: fell after {b.get('fell_after_switch_s', float('nan')):.1f} s")
    return "; ".join(parts)


def _claim_table(rows: list[dict], basins: dict, switch: dict) -> list[dict]:
    table = []
    for r in rows:
        b = basins.get(r["preset"]) if r["fp"] == "off" else None
        sw = switch.get(r["preset"]) if r["fp"] == "off" else None
        table.append(
            {
                "preset": r["preset"],
                "feedback": r["fp"],
                "mean_speed": r.get("mean_speed"),
                "max_modulus": r.get("max_modulus"),
                "stable": r.get("stable"),
                "basin_fraction": (b or {}).get("fraction_converged"),
                "switch_off": _switch_outcome(sw) if r["fp"] == "off" else "—",
            }
        )
    return table


def _fmt(v: Any, spec: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    return format(v, spec)


def format_claim_table(table: list[dict]) -> str:
    """The claim table as Markdown (GitHub pipe table)."""
    from tabulate import tabulate

    head = ["preset", "feedback", "mean speed (m/s)", "max abs(λ)", "stable", "basin fraction",
            "switch-off"]  # fmt: skip
    body = [
        [r["preset"], r["feedback"], _fmt(r["mean_speed"], ".4f"), _fmt(r["max_modulus"], ".4f"),
         _fmt(r["stable"], ""), _fmt(r["basin_fraction"], ".3f"), r["switch_off"]]
        for r in table
    ]  # fmt: skip
    return tabulate(body, headers=head, tablefmt="github", disable_numparse=True)


def run_report(
    out_dir: str | Path = "report",
    *,
    quick: bool = False,
    engine: str = "fast",
    log: bool = True,
    progress_bar: bool | None = None,
) -> dict:
    """Run the whole report into ``out_dir``; returns the summary (also ``summary.json``).

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    quick : bool
        Short horizons and a small basin grid (the CI and test setting).
    engine : {"fast", "reference"}
        Engine for orbits and basins.
    log : bool
        Stage messages on the ``fowalk`` logger at INFO (else at DEBUG).
    progress_bar : bool, optional
        A bar over the four stages on stderr (default: only on a terminal,
        :func:`fowalk.util.progress_enabled`).
    """
    from fowalk._version import __version__
    from fowalk.viz.plots import plot_spectra

    tic = time.perf_counter()
    s = SETTINGS["quick" if quick else "full"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stage: dict[str, float] = {}
    from tqdm.contrib.logging import logging_redirect_tqdm

    # log lines printed above the bar, not through it
    with progress(total=6, desc="report", unit="stage", enabled=progress_bar) as bar, \
            logging_redirect_tqdm(loggers=[get_logger()]):  # fmt: skip
        t = time.perf_counter()
        rows, spectra, extra = _orbits(engine, log)
        plot_spectra(spectra, out / "floquet_spectra.png")
        stage["orbits_s"], t = time.perf_counter() - t, time.perf_counter()
        bar.update()
        switch = _switch_off(s, out, extra["orbits"], engine, log)
        stage["switch_off_s"], t = time.perf_counter() - t, time.perf_counter()
        bar.update()
        basins = _basins(s, out, extra["orbits"], engine, log)
        stage["basins_s"], t = time.perf_counter() - t, time.perf_counter()
        bar.update()
        human = _human(s, out, engine, log)
        stage["human_s"], t = time.perf_counter() - t, time.perf_counter()
        bar.update()
        atlas = _atlas(quick, out, engine, log)
        stage["atlas_s"], t = time.perf_counter() - t, time.perf_counter()
        bar.update()
        robustness = _robustness(quick, out, log)
        stage["robustness_s"] = time.perf_counter() - t
        bar.update()
    table = _claim_table(rows, basins, switch)
    summary = {
        "version": __version__,
        "mode": "quick" if quick else "full",
        "settings": s.__dict__,
        "engine": engine,
        "claim_table": table,
        "orbits": rows,
        "bslip": extra["bslip"],
        "switch_off": switch,
        "basins": basins,
        "human": human,
        "atlas": atlas,
        "robustness": robustness,
        "figures": sorted(p.name for p in out.glob("*.png")),
        "elapsed_s": time.perf_counter() - tic,
        "stage_seconds": stage,
    }
    atomic_write_bytes(out / "summary.json", dumps(summary, indent=1).encode())
    atomic_write_bytes(out / "summary.md", _markdown(summary).encode())
    return summary


def _markdown(summary: dict) -> str:
    b = summary["bslip"]
    lines = [
        "# fowalk stability report",
        "",
        f"fowalk {summary['version']}, {summary['mode']} mode, {summary['engine']} engine, "
        f"{summary['elapsed_s']:.0f} s.",
        "",
        "## The claim table",
        "",
        "Multipliers of the stride map on the stroboscopic section; *off* freezes foot "
        "placement at the orbit's own touchdown value (same orbit, another map). Basin "
        "fraction: share of a (vx, y) grid around the orbit that returns to it with "
        "placement frozen. Switch-off: placement frozen at the orbit's value and 1 cm either "
        "side (paper Fig. 11).",
        "",
        format_claim_table(summary["claim_table"]),
        "",
        f"bslip (Geyer et al. 2006, apex section): speed {_fmt(b.get('mean_speed'), '.4f')} "
        f"m/s, moduli {', '.join(f'{m:.4f}' for m in b.get('moduli', []))} (one multiplier is "
        f"1: energy is free on this section), stable on the others: {_fmt(b.get('stable'), '')}.",
        "",
        format_atlas_section(summary["atlas"], summary["mode"]),
        "",
        format_robustness_section(summary["robustness"], summary["mode"]),
        "",
        "## Figures",
        "",
        *[f"- `{f}`" for f in summary["figures"]],
        "",
        "## Gait timing (% of the gait cycle)",
        "",
    ]
    timing = summary["human"]["timing"]
    if timing:
        from tabulate import tabulate

        keys = list(timing[0].keys())
        body = [[_cell(r.get(k)) for k in keys] for r in timing]
        lines.append(tabulate(body, headers=keys, tablefmt="github", disable_numparse=True))
    return "\n".join(lines) + "\n"


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.1f}"
    return "—" if v is None else str(v)


# --- the claim atlas ----------------------------------------------------------------------
def report_atlas_settings(quick: bool):
    """The atlas the report runs (:class:`fowalk.atlas.run.AtlasSettings`).

    Chosen so that the whole report stays within 10 min on 2 cores (``quick``: 2 min); the
    choice and the measured times are in docs/atlas.md. ``fowalk atlas`` without
    ``--quick`` runs the complete atlas.
    """
    import dataclasses

    from fowalk.atlas.run import AtlasSettings

    if quick:
        return dataclasses.replace(AtlasSettings.quick(), name="report-quick")
    return dataclasses.replace(
        AtlasSettings.full(), name="report", map_n=(8, 8),
        maps=("pushoff", "foot"), max_switch_checks=16,
    )  # fmt: skip


def _atlas(quick: bool, out: Path, engine: str, log: bool) -> dict:
    import dataclasses

    from fowalk.atlas.run import run_atlas

    settings = dataclasses.replace(report_atlas_settings(quick), engine=engine)
    _say(f"claim atlas ({settings.name} settings)", log)
    try:
        summary = run_atlas(settings, out=out / "atlas", backend="loky", progress=log)
    except Exception as exc:  # the atlas's failure is the section's outcome
        _LOG.debug("atlas failed", exc_info=True)
        return {"status": "failed", "message": f"{type(exc).__name__}: {exc}",
                "settings": settings.to_dict()}  # fmt: skip
    summary["figures"] = atlas_figures(summary, out)
    summary.pop("records", None)  # every point is in atlas/summary.json
    return summary


def atlas_figures(summary: dict, out_dir: str | Path) -> list[str]:
    """Draw the atlas's figures into ``out_dir``: each map (frozen max|λ|, one panel per
    frozen-placement reading) and the branches (frozen max|λ| along each). Returns the
    file names. The data files are read from ``out_dir`` / the atlas folder the summary
    names; a figure that cannot be drawn is left out (logged)."""
    from fowalk.viz.atlas import plot_atlas_branches, plot_atlas_map_panels

    out = Path(out_dir)
    atlas_dir = Path(summary.get("out") or out)
    names: list[str] = []
    for preset_name, stage in (summary.get("maps") or {}).items():
        for name, m in ((stage or {}).get("maps") or {}).items():
            if m.get("status") != "ok" or not m.get("file"):
                continue
            try:
                png = out / f"atlas_map_{preset_name}_{name}.png"
                names.append(plot_atlas_map_panels(atlas_dir / m["file"], png).name)
            except Exception:  # a figure is not worth the report
                _LOG.warning("atlas: could not draw the map %s", name, exc_info=True)
    for preset_name, stage in (summary.get("branches") or {}).items():
        files = [(b.get("label", b["file"]), b["file"])
                 for b in (stage or {}).get("branches", []) if b.get("file")]  # fmt: skip
        if not files:
            continue
        try:
            png = out / f"atlas_branches_{preset_name}.png"
            names.append(plot_atlas_branches([(label, atlas_dir / f) for label, f in files],
                                             png).name)  # fmt: skip
        except Exception:
            _LOG.warning("atlas: could not draw the branches of %s", preset_name, exc_info=True)
    return names


def _verdict_text(holds: bool | None) -> str:
    return {True: "**holds**", False: "**does not hold**", None: "**undecided**"}[holds]


def format_atlas_section(a: dict, mode: str) -> str:
    """The report's section "Where does the ankle-only claim hold?" as Markdown."""
    from tabulate import tabulate

    lines = ["## Where does the ankle-only claim hold?", ""]
    if a.get("status") == "failed":
        return "\n".join([*lines, f"The atlas failed: {a['message']}", ""])
    st = a["settings"]
    maps = (f"{', '.join(st['maps'])} at {st['map_n'][0]} x {st['map_n'][1]}" if st["maps"]
            else "none")  # fmt: skip
    lines += [
        "Over the readings the paper leaves open (docs/model.md) and the open parameters "
        "within their a-priori bounds: is there an admissible 1.2 m/s gait of the ankle "
        "model that is stable with foot placement frozen (max|λ| < 1) and passes the "
        "switch-off check (paper Fig. 11)? Admissibility bands and tolerances are fixed "
        "before any atlas is computed (docs/atlas.md).",
        "",
        f"Atlas computed ({mode} mode, settings `{st['name']}`): presets "
        f"{', '.join(st['presets'])}; branches up to {st['branch_max_points']} points; maps "
        f"{maps}; search "
        f"{'on' if st['search'] else 'off'}; switch-off {st['switch_before_s']:g} s with "
        f"feedback, {st['switch_after_s']:g} s frozen; {a['elapsed_s']:.0f} s."
        + (" This is the coarse quick-mode atlas: fewer points, short horizons; the full "
           "report's verdict is the one to quote." if mode == "quick" else ""),
        "",
        f"Verdict: the claim {_verdict_text(a['claim_holds'])} over this atlas: "
        f"{a['claim_message']}.",
        "",
        tabulate([[a["points"], a["gaits"], a["admissible_points"], a["frozen_stable_points"],
                   a["admissible_frozen_stable_points"], a["switch_off_checked_points"],
                   a["switch_off_passed_points"]]],
                 headers=["points", "gaits", "admissible", "frozen-stable",
                          "admissible and frozen-stable", "switch-off checked",
                          "switch-off passed"], tablefmt="github"),
        "",
        "A point is a gait with one frozen-placement reading (the readings share the orbit).",
        "",
    ]  # fmt: skip
    lines += _best_lines(a)
    lines += _region_lines(a)
    lines += _branch_lines(a)
    lines += _map_lines(a)
    lines += _sensitivity_lines(a)
    lines += _depends_lines(a)
    return "\n".join(lines)


def _best_lines(a: dict) -> list[str]:
    failing = a.get("failed_criteria") or {}
    why = ""
    if failing:
        why = (" Admissibility criteria failed (number of gaits of " f"{a['gaits']}): "
               + ", ".join(f"{c} {n}" for c, n in failing.items()) + ".")  # fmt: skip
    if a["min_frozen_max_modulus"] is None:
        lo = (a["distribution"].get("all_readings", {}).get("all") or {}).get("q00")
        return ["Best gait found: no admissible gait in the atlas; the smallest frozen "
                f"max|λ| over all points is {_fmt(lo, '.4f')}.{why}", ""]  # fmt: skip
    p = a["argmin_point"]
    return [
        f"Best admissible gait found: frozen max|λ| {a['min_frozen_max_modulus']:.4f} "
        f"({p['source']}, reading {p['reading']}), feedback max|λ| "
        f"{_fmt(p['max_modulus'], '.4f')}:",
        "",
        "    fowalk orbit --preset " + p["preset"] + "".join(f" --set {x}" for x in a["argmin"]),
        "",
        *([why.strip(), ""] if why else []),
    ]


def _region_lines(a: dict) -> list[str]:
    from tabulate import tabulate

    if not a["region"]:
        return ["Region: no admissible frozen-stable point.", ""]
    body = [[g["source"], g["reading"], g["points"], _fmt(g["min_frozen_max_modulus"], ".4f"),
             "; ".join(f"{k} {lo:.4g}..{hi:.4g}" for k, (lo, hi) in g["ranges"].items())]
            for g in a["region"]]  # fmt: skip
    head = ["found by", "frozen reading", "points", "min frozen max abs(λ)", "ranges"]
    return ["Region (admissible and frozen-stable):", "",
            tabulate(body, headers=head, tablefmt="github", disable_numparse=True), ""]  # fmt: skip


def _branch_lines(a: dict) -> list[str]:
    from tabulate import tabulate

    body = []
    for preset_name, stage in (a.get("branches") or {}).items():
        if stage.get("status") != "ok":
            body.append(
                [
                    preset_name,
                    "—",
                    "—",
                    "—",
                    "—",
                    "—",
                    "—",
                    f"{stage['status']}: {stage['message']}",
                ]
            )
            continue
        for b in stage.get("branches", []):
            end = b.get("branch_end") or {}
            body.append([preset_name, b.get("label", b.get("field")), str(b.get("n_points", "—")),
                         _fmt(b.get("frozen_stable_fraction"), ".2f"),
                         _fmt(b.get("admissible_fraction"), ".2f"),
                         _fmt(b.get("both_fraction"), ".2f"),
                         _fmt(b.get("reached"), ".4g"),
                         f"{end.get('status', b.get('status'))}: "
                         f"{_short(end.get('message') or b.get('message', ''))}"])  # fmt: skip
    if not body:
        return []
    head = ["preset", "branch in", "points", "frozen-stable", "admissible", "both", "reached",
            "end (full message in atlas/summary.json)"]  # fmt: skip
    return ["Branches from the preset's gait (fractions of the points):", "",
            tabulate(body, headers=head, tablefmt="github", disable_numparse=True), ""]  # fmt: skip


def _short(text: str, n: int = 110) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _map_lines(a: dict) -> list[str]:
    from tabulate import tabulate

    body = []
    for preset_name, stage in (a.get("maps") or {}).items():
        for name, m in (stage.get("maps") or {}).items():
            if m.get("status") != "ok":
                body.append([preset_name, name, "—", "—", "—", f"{m['status']}: {m['message']}"])
                continue
            s = m["summary"]
            body.append([preset_name, name, f"{m['gait_cells']} of {m['cells']}",
                         str(s["admissible_points"]), str(s["frozen_stable_points"]),
                         str(s["admissible_frozen_stable_points"])])  # fmt: skip
    if not body:
        return []
    figs = [f for f in a.get("figures", []) if f.startswith("atlas_")]
    head = ["preset", "map", "cells with a gait", "admissible points", "frozen-stable points",
            "both / outcome"]  # fmt: skip
    return ["Maps (points = cells x frozen readings):", "",
            tabulate(body, headers=head, tablefmt="github", disable_numparse=True), "",
            *(["Figures: " + ", ".join(f"`{f}`" for f in figs), ""] if figs else [])]  # fmt: skip


def _sensitivity_lines(a: dict) -> list[str]:
    from tabulate import tabulate

    body = []
    for preset_name, stage in (a.get("sensitivities") or {}).items():
        for where, res in ((stage or {}).get("at") or {}).items():
            if res.get("status") != "ok":
                body.append(
                    [preset_name, where, "—", "—", "—", "—", f"{res['status']}: {res['message']}"]
                )
                continue
            for x in res["sensitivities"]:
                body.append([preset_name, where, x.get("field"), _fmt(x.get("eig"), ".4g"),
                             _fmt(x.get("fd"), ".4g"), _fmt(x.get("scaled"), ".4g"),
                             str(x.get("rank", "—")), x.get("status", "")])  # fmt: skip
    if not body:
        return []
    head = ["preset", "at", "field", "d abs(λ)/dp", "central difference", "scaled", "rank",
            "status"]  # fmt: skip
    return ["Sensitivities of the frozen map's dominant multiplier (eigenvalue perturbation, "
            "checked by a central difference of abs(λ) itself; scaled by the open "
            "parameter's range width):", "",
            tabulate(body, headers=head, tablefmt="github", disable_numparse=True), ""]  # fmt: skip


def _failures(obj: Any, path: str) -> list[str]:
    """Every nested stage outcome with status ``failed``: ``path: message``."""
    if not isinstance(obj, dict):
        return []
    if obj.get("status") == "failed":
        return [f"{path}: {obj.get('message')}"]
    return [f for k, v in obj.items() for f in _failures(v, f"{path} / {k}" if path else k)]


def _top_sensitivities(a: dict, k: int = 3) -> str:
    """The ``k`` fields of largest scaled sensitivity at the first preset's gait."""
    for stage in (a.get("sensitivities") or {}).values():
        res = ((stage or {}).get("at") or {}).get("preset") or {}
        rows = [x for x in res.get("sensitivities", []) if x.get("scaled") is not None]
        rows.sort(key=lambda x: -abs(x["scaled"]))
        return ", ".join(f"{x['field']} ({x['scaled']:+.3g})" for x in rows[:k])
    return ""


def _depends_lines(a: dict) -> list[str]:
    failed = [f for k in ("branches", "maps", "search", "switch_off", "sensitivities")
              for f in _failures(a.get(k), k)]  # fmt: skip
    from fowalk.atlas.admissible import BANDS, PUSHOFF_ANGLE_TOL_DEG

    (h0, h1), (t0, t1) = BANDS["heel_off_pct"], BANDS["toe_off_pct"]
    lines = [f"What the answer depends on: the admissibility criteria (heel-off {h0:g}-{h1:g} "
             f"%, toe-off {t0:g}-{t1:g} % of the stride, push-off angle reached within "
             f"{PUSHOFF_ANGLE_TOL_DEG:g}°, no pulling contact, clearance, double support, no "
             "flight; fixed before any atlas was computed), the readings and bounds explored "
             "(the atlas covers only them), the resolution of the maps and branches, and the "
             "switch-off horizons above."]  # fmt: skip
    top = _top_sensitivities(a)
    if top:
        lines.append(f"The frozen max|λ| at the preset's gait is most sensitive to {top} "
                     "(scaled by the range width).")  # fmt: skip
    if a.get("unchecked_admissible_frozen_stable_points"):
        lines.append(f"{a['unchecked_admissible_frozen_stable_points']} admissible "
                     "frozen-stable points were not switch-off checked.")  # fmt: skip
    if failed:
        lines += ["", "Stages that failed (the verdict does not cover them):", "",
                  *[f"- {f}" for f in failed]]  # fmt: skip
    return [*lines, ""]


# --- robustness ---------------------------------------------------------------------------
def report_robustness_settings(quick: bool):
    """The robustness run of the report (:class:`fowalk.robustness.run.RobustnessSettings`):
    every preset, fewer walkers and a shorter step cap than ``fowalk robustness``.

    Chosen so that the whole report stays within 10 min on 2 cores (``quick``: 2 min);
    the choice and the measured times are in docs/robustness.md.
    """
    import dataclasses

    from fowalk.robustness.run import PRESETS, RobustnessSettings

    if quick:
        return dataclasses.replace(RobustnessSettings.quick(), name="report-quick",
                                   presets=PRESETS, sigmas=(0.01,), walkers=8,
                                   max_steps=20)  # fmt: skip
    return dataclasses.replace(RobustnessSettings.full(), name="report", walkers=64,
                               max_steps=200)  # fmt: skip


def _robustness(quick: bool, out: Path, log: bool) -> dict:
    """Every preset's :func:`~fowalk.robustness.run.run_robustness` and the survival figure.

    The compiled batch engine only (the report's ``engine`` does not apply), in one
    process with the engine's threads: no worker start-up, and the engine already loaded.
    """
    from fowalk.robustness.run import run_robustness
    from fowalk.viz.robustness import plot_survival

    tic = time.perf_counter()
    settings = report_robustness_settings(quick)
    folder = out / "robustness"
    folder.mkdir(parents=True, exist_ok=True)
    results, presets = [], {}
    for name in settings.presets:
        _say(f"robustness of {name} ({settings.name} settings)", log)
        path = folder / f"{name}.nc"
        path.unlink(missing_ok=True)  # a report recomputes (its settings may have changed)
        try:
            r = run_robustness(name, **settings.run_kwargs(), backend="serial", out=path)
        except Exception as exc:  # one preset's failure is its row's outcome
            _LOG.debug("robustness of %s failed", name, exc_info=True)
            presets[name] = {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}
            continue
        results.append(r)
        presets[name] = r.to_dict()
    figures = []
    if results:
        try:
            plot_survival(results, out / "robustness_survival.png")
            figures.append("robustness_survival.png")
        except Exception:  # a figure is not worth the report
            _LOG.warning("robustness: could not draw the survival figure", exc_info=True)
    return {"settings": settings.to_dict(), "presets": presets, "figures": figures,
            "elapsed_s": time.perf_counter() - tic}  # fmt: skip


def _robustness_table(r: dict) -> list[list[str]]:
    """Rows (preset, fp, GSN, MFPT per sigma) of the report's robustness section."""
    from fowalk.robustness.run import gsn_text, mfpt_text, sigma_key

    keys = [sigma_key(x) for x in r["settings"]["sigmas"]]
    body = []
    for name, d in r["presets"].items():
        if d.get("status") == "failed":
            body.append([name, "—", f"failed: {_short(d['message'], 60)}", *("—" for _ in keys)])
            continue
        for m in d["fp"]:
            cells = d["mfpt"].get(m, {})
            body.append([name, m, gsn_text(d["gsn"][m]),
                         *(mfpt_text(cells[k]) if k in cells else "—" for k in keys)])  # fmt: skip
    return body


def format_robustness_section(r: dict, mode: str) -> str:
    """The report's section "How large a disturbance does each gait survive?" as Markdown."""
    from tabulate import tabulate

    st = r["settings"]
    head = ["preset", "fp", "GSN",
            *(f"MFPT, σ {1000 * x:g} mm (steps)" for x in st["sigmas"])]  # fmt: skip
    lines = [
        "## How large a disturbance does each gait survive?",
        "",
        "Two measures (docs/robustness.md). The **gait sensitivity norm** (GSN; Hobbelen & "
        "Wisse 2007) is the H2 norm of the linearised stride map from unit-variance "
        "disturbances at every step (the height change of each foothold, m, and a "
        "horizontal push, m/s) to the gait indicators (step time, step length, speed): the "
        "RMS response of the gait to small noise, smaller is more robust. With foot "
        "placement frozen it exists only where the frozen map is stable. The **mean "
        "first-passage time** (MFPT) is the expected number of steps before a fall on "
        "ground whose foothold heights are independent Gaussians of standard deviation σ, "
        f"from {st['walkers']} walkers of up to {st['max_steps']} steps each per cell "
        "(constant-hazard estimate, 95 % Poisson interval in brackets; `> N`: no walker "
        "fell, N is the 95 % lower bound). fp: foot placement on, frozen at the "
        "gait's own values, or n/a (no placement law: the passive walkers, the bipedal "
        "SLIP's fixed attack angle).",
        "",
        f"Computed ({mode} mode, settings `{st['name']}`, seed {st['seed']}) in "
        f"{r['elapsed_s']:.0f} s."
        + (" Quick mode: a handful of short walks, a check that every part runs, not a "
           "measurement." if mode == "quick" else ""),
        "",
        tabulate(_robustness_table(r), headers=head, tablefmt="github", disable_numparse=True),
        "",
    ]  # fmt: skip
    notes = []
    for name, d in r["presets"].items():
        for part, why in (d.get("failures") or {}).items():
            notes.append(f"- {name}, {part}: {why}")
        for m, g in (d.get("gsn") or {}).items():
            if g.get("norm") is None and g.get("message"):
                notes.append(f"- {name}, GSN fp {m}: {_short(str(g['message']), 300)}")
    if notes:
        lines += ["Outcomes other than a number:", "", *notes, ""]
    if r.get("figures"):
        lines += ["Survival (Kaplan-Meier, with its confidence band): "
                  + ", ".join(f"`{f}`" for f in r["figures"]), ""]  # fmt: skip
    return "\n".join(lines)
