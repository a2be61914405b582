"""Figure of an atlas map: the frozen map's stability over two parameters."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fowalk.viz.common import panels, save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["draw_atlas_map", "plot_atlas_branches", "plot_atlas_map", "plot_atlas_map_panels"]

_OK = 0  # fowalk.atlas.maps.STATUSES.index("ok")


def _outline(ax, x, y, mask: np.ndarray, color: str, style: str) -> bool:
    """Contour of the region ``mask`` (shape (ny, nx)) at half height; False if there is no
    edge to draw (the region is empty or the whole map)."""
    if mask.shape[0] < 2 or mask.shape[1] < 2 or mask.all() or not mask.any():
        return False
    ax.contour(x, y, mask.astype(float), levels=[0.5], colors=color, linestyles=style,
               linewidths=1.6)  # fmt: skip
    return True


def draw_atlas_map(ds_or_path: Any, *, ax: Axes | None = None, reading: str = "com") -> Axes:
    """Draw an atlas map: frozen max|λ|, the admissible and the feedback-stable regions.

    The image is the frozen map's largest multiplier modulus under ``reading`` on a
    diverging scale centred at 1 (blue: stable with foot placement frozen, red: unstable);
    cells without a gait (or not computed) are grey. The solid black line bounds the
    admissible cells, the dashed white one the cells stable with foot placement on.

    Parameters
    ----------
    ds_or_path : xarray.Dataset or path
        A map dataset (:func:`fowalk.atlas.maps.run_map`) or map file.
    ax : Axes, optional
        Where to draw (the colour bar takes room from it); default a new figure.
    reading : str
        The frozen-placement reading (a value of the ``frozen_reading`` coordinate).

    Returns
    -------
    Axes

    Raises
    ------
    ValueError
        ``reading`` is not one of the map's frozen readings.
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.lines import Line2D

    from fowalk.atlas.maps import read_map

    ds = read_map(ds_or_path) if isinstance(ds_or_path, str | Path) else ds_or_path
    readings = [str(r) for r in ds["frozen_reading"].values]
    if reading not in readings:
        raise ValueError(f"reading = {reading!r} is not in this map; valid: {', '.join(readings)}")
    fx, fy = ds.attrs["x_field"], ds.attrs["y_field"]
    x, y = np.asarray(ds[fx].values), np.asarray(ds[fy].values)
    ok = (np.asarray(ds["status"].values) == _OK) & (np.asarray(ds["done"].values) == 1)
    lam = np.asarray(ds["frozen_max_modulus"].values[..., readings.index(reading)], dtype=float)
    lam = np.where(ok & np.isfinite(lam), lam, np.nan)
    fig, ax = panels(ax, 1, 1, figsize=(6.4, 4.8), dpi=120)
    import matplotlib as mpl

    cmap = mpl.colormaps["RdBu_r"].with_extremes(bad="#bbbbbb")
    finite = lam[np.isfinite(lam)]
    lo = min(float(finite.min()), 0.99) if finite.size else 0.5
    hi = max(float(finite.max()), 1.01) if finite.size else 1.5
    im = ax.pcolormesh(x, y, np.ma.masked_invalid(lam), cmap=cmap, shading="nearest",
                       norm=TwoSlopeNorm(vcenter=1.0, vmin=lo, vmax=hi))  # fmt: skip
    fig.colorbar(im, ax=ax, label=f"frozen max|λ| ({reading})")
    handles = []
    adm = ok & (np.asarray(ds["admissible"].values) == 1)
    if _outline(ax, x, y, adm, "black", "solid") or adm.all():
        handles.append(Line2D([], [], color="black", label="admissible"))
    fb = ok & (np.asarray(ds["max_modulus"].values) < 1.0)
    if _outline(ax, x, y, fb, "white", "dashed") or fb.all():
        handles.append(Line2D([], [], color="white", ls="--", label="stable, feedback on"))
    if handles:
        leg = ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.6)
        leg.get_frame().set_facecolor("#888888")
    units = {k: ds[k].attrs.get("units", "") for k in (fx, fy)}
    ax.set_xlabel(f"{fx} ({units[fx]})" if units[fx] else fx)
    ax.set_ylabel(f"{fy} ({units[fy]})" if units[fy] else fy)
    n_ok, n_adm = int(ok.sum()), int(adm.sum())
    n_both = int((adm & (lam < 1.0)).sum())
    ax.set_title(f"{ds.attrs.get('preset', '')}: {n_ok} of {ok.size} cells with a gait, "
                 f"{n_adm} admissible, {n_both} admissible and frozen-stable",
                 fontsize=9)  # fmt: skip
    return ax


def plot_atlas_map(ds_or_path: Any, out: str | Path, *, reading: str = "com") -> Path:
    """:func:`draw_atlas_map` saved as a PNG (120 dpi) to ``out``; returns the path."""
    return save_figure(draw_atlas_map(ds_or_path, reading=reading), out)


def plot_atlas_map_panels(ds_or_path: Any, out: str | Path) -> Path:
    """One :func:`draw_atlas_map` panel per frozen-placement reading of a map, saved as a
    PNG to ``out``; returns the path."""
    from fowalk.atlas.maps import read_map

    ds = ds_or_path if hasattr(ds_or_path, "attrs") else read_map(ds_or_path)
    readings = [str(r) for r in ds["frozen_reading"].values]
    fig, axs = panels(None, 1, len(readings), figsize=(5.0 * len(readings), 4.0), dpi=110,
                      squeeze=False)  # fmt: skip
    for ax, r in zip(axs[0], readings, strict=True):
        draw_atlas_map(ds, ax=ax, reading=r)
        ax.set_title(f"frozen placement: {r}", fontsize=9)
    fig.suptitle(f"{ds.attrs.get('preset', '')}: {ds.attrs['x_field']} x {ds.attrs['y_field']}",
                 fontsize=10)  # fmt: skip
    return save_figure(fig, out)


def plot_atlas_branches(files: Sequence[tuple[str, str | Path]], out: str | Path) -> Path:
    """The frozen max|λ| along each atlas branch (``(label, branch file)`` pairs), one
    panel each with the unit line, saved as a PNG to ``out``; returns the path."""
    from fowalk.viz.branches import draw_branch

    ncols = min(4, len(files))
    nrows = -(-len(files) // ncols)
    fig, axs = panels(None, nrows, ncols, figsize=(3.2 * ncols, 2.6 * nrows), dpi=110,
                      squeeze=False)  # fmt: skip
    flat = list(axs.reshape(-1))
    for ax, (label, f) in zip(flat, files, strict=False):
        draw_branch(f, "max_modulus", ax=ax, maps=("frozen",), labels=False)
        ax.axhline(1.0, color="0.5", lw=0.6)
        ax.set_title(label, fontsize=8)
    for ax in flat[len(files) :]:
        ax.set_axis_off()
    return save_figure(fig, out)
