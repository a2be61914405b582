"""Figures: a run over time and over the gait cycle, the model schematic, Floquet spectra.

Each ``draw_*`` function draws into the Axes passed in (or a new figure) and returns them
or their figure (:mod:`fowalk.viz.common`); each ``plot_*`` function saves one as a PNG.
Matplotlib is imported inside the functions so that ``import fowalk`` stays light.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fowalk.model.backend import build
from fowalk.model.equations import FLAT, SWING, TOE, S
from fowalk.model.params import P
from fowalk.viz.common import panels, save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["draw_model", "draw_run", "draw_spectra", "plot_run", "plot_spectra"]

_py = build("python")


def draw_run(result, *, axs: Any = None, last_strides: int = 3) -> Figure:
    """State and forces over time, and the left leg's GRF over the gait cycle.

    Parameters
    ----------
    result : SimResult
    axs : 2 x 2 Axes, optional
        Velocity and height over time, GRF over the last strides' time, the left leg's GRF
        and its ankle moment over the gait cycle; default a new figure.
    last_strides : int
        Strides overlaid in the gait-cycle panels (the last ones of the run).

    Returns
    -------
    Figure
        The figure of ``axs``.
    """
    from fowalk.sim.measures import stride_measures

    p = result.params.vector()
    mg = p[P.M] * p[P.G]
    d = result.derived
    t, y = result.t, result.y
    fig, ax = panels(axs, 2, 2, figsize=(11, 7), dpi=110)
    a = ax[0, 0]
    a.plot(t, y[:, S.VX], label="forward velocity (m/s)")
    a.plot(t, d["speed_desired"], "--", lw=1, label="desired speed (m/s)")
    a.plot(t, y[:, S.Y], label="height (m)")
    a.set_xlabel("time (s)")
    a.set_title(f"{result.params.model}: {result.status.value}")
    a.legend(fontsize=8)
    a = ax[0, 1]
    tail = t >= max(t[-1] - 3.0 * result.params.stride_time_s, t[0])
    a.plot(t[tail], d["grf_y"][tail] / mg, label="vertical GRF, both legs")
    a.plot(t[tail], d["l_fy"][tail] / mg, lw=1, label="vertical GRF, left")
    a.plot(t[tail], d["grf_x"][tail] / mg, label="AP GRF, both legs")
    a.set_xlabel("time (s)")
    a.set_ylabel("force (BW)")
    a.legend(fontsize=8)
    strides = stride_measures(result)[-last_strides:]
    for s in strides:
        sel = (t >= s.t_start_s) & (t <= s.t_start_s + s.stride_time_s)
        ph = 100 * (t[sel] - s.t_start_s) / s.stride_time_s
        ax[1, 0].plot(ph, d["l_fy"][sel] / mg, color="C0", lw=1)
        ax[1, 0].plot(ph, d["l_fx"][sel] / mg, color="C1", lw=1)
        ax[1, 1].plot(ph, d["l_tau"][sel] / p[P.M], color="C2", lw=1)
    ax[1, 0].set_title("left-leg GRF over the gait cycle (vertical C0, AP C1)")
    ax[1, 0].set_xlabel("gait cycle (%)")
    ax[1, 0].set_ylabel("force (BW)")
    ax[1, 1].set_title("left ankle moment over the gait cycle")
    ax[1, 1].set_xlabel("gait cycle (%)")
    ax[1, 1].set_ylabel("moment (N m/kg)")
    return fig


def plot_run(result, out: str | Path, *, last_strides: int = 3) -> Path:
    """:func:`draw_run` saved as a PNG (110 dpi) to ``out``; returns the path."""
    return save_figure(draw_run(result, last_strides=last_strides), out)


def draw_model(
    y: np.ndarray, contacts: tuple[int, int], p: np.ndarray, t: float, *, ax: Any = None
) -> Axes:
    """Schematic of the walker in state ``y`` (legs, feet, ankles, forces), from the code.

    The geometry is computed by the model's own equations, so the picture is the model.

    Parameters
    ----------
    y : ndarray, shape (N_STATE,)
        State.
    contacts : (int, int)
        Contacts of the left and right leg.
    p : ndarray
        Parameter vector (``WalkerParams.vector()``).
    t : float
        Time (s), for the clock-driven swing leg and rest lengths.
    ax : Axes, optional
        Where to draw; default a new figure (6 x 4.5 in, 110 dpi).

    Returns
    -------
    Axes
    """
    _, a = panels(ax, 1, 1, figsize=(6, 4.5), dpi=110)
    x, h = y[S.X], y[S.Y]
    lf = p[P.LF]
    for leg, (c, col) in enumerate(zip(contacts, ("C0", "C3"), strict=True)):
        name = "left" if leg == 0 else "right"
        if c == SWING:
            ax_, ay_ = _py.swing_ankle(t, y, p, leg)
            a.plot([x, ax_], [h, ay_], color=col, lw=3, alpha=0.5)
            a.plot([ax_, ax_ + lf], [ay_, ay_], color=col, lw=4, alpha=0.5)
            a.annotate(f"{name}: swing", (ax_, ay_), textcoords="offset points", xytext=(-40, 10))
            continue
        ax_, ay_, *_rest = _py.ankle_point(t, y, p, leg, c)
        r = _py.stance_leg(t, y, p, leg, c, contacts[1 - leg])
        a.plot([x, ax_], [h, ay_], color=col, lw=3)
        if c == FLAT:
            a.plot([ax_, ax_ + lf], [0, 0], color=col, lw=5)
            label = "foot flat"
        elif c == TOE:
            a.plot([ax_, y[4 + 3 * leg]], [ay_, 0], color=col, lw=5)
            label = "push-off (toe)"
        else:
            label = "point foot"
        a.plot([ax_], [ay_], "o", color="k", ms=5)
        a.annotate(
            f"{name}: {label}\nF = {r[2]:.0f} N, tau = {r[3]:.0f} N m",
            (ax_, ay_),
            textcoords="offset points",
            xytext=(-30, -38),
            fontsize=8,
        )
    a.plot([x], [h], "o", color="k", ms=18)
    a.annotate("m", (x, h), color="w", ha="center", va="center")
    a.axhline(0.0, color="k", lw=1)
    a.set_aspect("equal")
    a.set_xlim(x - 0.8, x + 0.8)
    a.set_ylim(-0.3, h + 0.2)
    a.set_title("forced-oscillation walker with ankles and feet (drawn from a simulated state)")
    a.title.set_fontsize(9)
    return a


def draw_spectra(spectra: dict, *, axs: Any = None) -> Figure:
    """Floquet multipliers on the complex plane with the unit circle, one panel per preset.

    Parameters
    ----------
    spectra : dict
        ``(preset, "on" | "off")`` to an array of complex multipliers.
    axs : Axes, optional
        One per preset (sorted by name; at least one); default a new figure.

    Returns
    -------
    Figure
        The figure of ``axs``.
    """
    names = sorted({k[0] for k in spectra})
    n = max(len(names), 1)
    fig, axes = panels(axs, 1, n, figsize=(3.2 * n, 3.4), dpi=110, squeeze=False)
    th = np.linspace(0, 2 * np.pi, 400)
    for a, name in zip(axes[0], names, strict=False):
        a.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
        for fp, mk, col in (("on", "o", "C0"), ("off", "x", "C3")):
            w = spectra.get((name, fp))
            if w is not None:
                a.plot(np.real(w), np.imag(w), mk, color=col, label=f"feedback {fp}")
        a.set_aspect("equal")
        a.set_xlim(-1.6, 1.6)
        a.set_ylim(-1.6, 1.6)
        a.set_title(name)
        a.axhline(0, color="0.8", lw=0.5)
        a.axvline(0, color="0.8", lw=0.5)
    axes[0][0].legend(fontsize=7, loc="lower left")
    return fig


def plot_spectra(spectra: dict, out: str | Path) -> Path:
    """:func:`draw_spectra` saved as a PNG (110 dpi) to ``out``; returns the path."""
    return save_figure(draw_spectra(spectra), out)
