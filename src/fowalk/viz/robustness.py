"""Figures of the robustness run: how long the walkers survive on rough ground.

Each curve is the Kaplan-Meier estimate of the fraction of walkers still walking after
``n`` footholds (:class:`fowalk.robustness.mfpt.SurvivalEstimate`), with its confidence
band; colour is the ground roughness ``sigma``, line style the feedback mode (solid: foot
placement on, or a model without one; dashed: frozen).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fowalk.viz.common import panels, save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["draw_survival", "plot_survival"]

_STYLE = {"on": "-", "frozen": "--", "n/a": "-"}


def _estimates(obj: Any) -> Mapping[tuple[str, float], Any]:
    """The (fp, sigma) -> estimate mapping of a RobustnessResult or of the mapping itself."""
    return obj.mfpt if hasattr(obj, "mfpt") else obj


def _curve(est: Any) -> tuple[np.ndarray, ...]:
    """Step curve of one estimate from 0 steps to its cap: t, S, lo, hi (each (n,))."""
    t = np.asarray(est.survival_t, dtype=float).reshape(-1)
    s = np.asarray(est.survival, dtype=float).reshape(-1)
    lo = np.asarray(est.survival_lo, dtype=float).reshape(-1)
    hi = np.asarray(est.survival_hi, dtype=float).reshape(-1)
    cap = float(est.max_steps)
    # every walker stands at step 0; the last value holds to the cap (the censored walkers)
    last = (s[-1], lo[-1], hi[-1]) if s.size else (1.0, 1.0, 1.0)
    t = np.concatenate([[0.0], t, [max(cap, t[-1] if t.size else 0.0)]])
    s = np.concatenate([[1.0], s, [last[0]]])
    lo = np.concatenate([[1.0], lo, [last[1]]])
    hi = np.concatenate([[1.0], hi, [last[2]]])
    return t, s, lo, hi


def _label(fp: str, sigma: float, est: Any) -> str:
    status = str(getattr(est.status, "value", est.status)).lower()
    m = float(est.mfpt)
    what = f"MFPT > {m:.3g}" if status == "no_falls" else f"MFPT {m:.3g}"
    return f"σ {1000 * sigma:g} mm, fp {fp}: {what}"


def draw_survival(
    ax: Axes | None,
    estimates: Any,
    *,
    title: str | None = None,
    band: bool = True,
    legend: bool = True,
) -> Axes:
    """Draw Kaplan-Meier survival curves, one per (feedback mode, sigma), with CI bands.

    Parameters
    ----------
    ax : Axes or None
        Where to draw; ``None``: a new figure.
    estimates : mapping or RobustnessResult
        ``{(fp, sigma): SurvivalEstimate}`` (the ``mfpt`` of a
        :class:`~fowalk.robustness.run.RobustnessResult`, or the result itself). Each
        estimate's ``survival_t`` (steps), ``survival``, ``survival_lo`` and
        ``survival_hi`` (fractions, each of shape (n,)) are drawn as step curves from step 0
        to ``max_steps``; an estimate without walks (no gait, a failure) draws nothing.
    title : str, optional
    band : bool
        Shade the confidence band of each curve.
    legend : bool
        A legend with the MFPT of each curve (``>``: no walker fell, a lower bound).

    Returns
    -------
    Axes
    """
    import matplotlib as mpl

    _, ax = panels(ax, 1, 1, figsize=(6.0, 4.0), dpi=110)
    est = _estimates(estimates)
    sigmas = sorted({float(s) for _, s in est})
    cmap = mpl.colormaps["viridis"]
    colour = {s: cmap(0.85 * i / max(len(sigmas) - 1, 1)) for i, s in enumerate(sigmas)}
    for (fp, sigma), e in sorted(est.items(), key=lambda kv: (float(kv[0][1]), kv[0][0])):
        if not np.size(e.survival):  # no walks (no gait, a failure): no curve to draw
            continue
        t, s, lo, hi = _curve(e)
        c = colour[float(sigma)]
        ax.step(t, s, where="post", color=c, ls=_STYLE.get(fp, ":"), lw=1.5,
                label=_label(fp, float(sigma), e))  # fmt: skip
        if band:
            ok = np.isfinite(lo) & np.isfinite(hi)
            ax.fill_between(t, np.where(ok, lo, s), np.where(ok, hi, s), step="post", color=c,
                            alpha=0.15, lw=0)  # fmt: skip
    ax.set_ylim(0.0, 1.05)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("footholds (steps)")
    ax.set_ylabel("fraction still walking")
    if title:
        ax.set_title(title, fontsize=9)
    if not ax.get_lines():
        ax.text(0.5, 0.5, "no walks (no gait, or the run failed)", ha="center", va="center",
                transform=ax.transAxes, fontsize=8, color="0.4")  # fmt: skip
    elif legend:
        ax.legend(fontsize=6.5, loc="best", framealpha=0.6)
    return ax


def plot_survival(
    results: Any,
    out: str | Path | None = None,
    *,
    ncols: int = 4,
    axs: Any = None,
) -> Figure:
    """One :func:`draw_survival` panel per preset.

    Parameters
    ----------
    results : mapping, RobustnessResult or sequence of RobustnessResult
        ``{label: estimates}`` (each as :func:`draw_survival` takes), one result (one
        panel), or several (one panel each, titled by preset).
    out : path, optional
        Also save the figure as a PNG there.
    ncols : int
        Panels per row.
    axs : array of Axes, optional
        Where to draw (as many as panels); default a new figure.

    Returns
    -------
    Figure
    """
    if hasattr(results, "mfpt"):
        by_label = {results.preset: results.mfpt}
    elif isinstance(results, Sequence):
        by_label = {r.preset: r.mfpt for r in results}
    else:
        by_label = dict(results)
    n = max(len(by_label), 1)
    cols = min(ncols, n)
    rows = -(-n // cols)
    fig, grid = panels(axs, rows, cols, figsize=(4.2 * cols, 3.3 * rows), dpi=100,
                       squeeze=False, sharey=True)  # fmt: skip
    flat = list(np.asarray(grid, dtype=object).reshape(-1))
    for ax, (label, est) in zip(flat, by_label.items(), strict=False):
        draw_survival(ax, est, title=label)
    for ax in flat[len(by_label) :]:
        ax.set_axis_off()
    if out is not None:
        save_figure(fig, out)
    return fig
