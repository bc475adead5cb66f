"""Fig. 4: the three planar projections of the samples coloured by mu with the shell overlaid.

Needs matplotlib (extra ``plot``). No pyplot state is touched: the figure is a plain
``matplotlib.figure.Figure`` rendered with the Agg canvas, so this works headless.

Each panel shows the samples in a slab around the outer centre (the out-of-plane coordinate within
``slab`` of it), coloured blue (high mu) to red (low mu) as in the paper, with the cross-sections
of both ellipsoids in the plane through the outer centre (solid) and the silhouettes of the
ellipsoids projected on the plane (dashed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from anchor.errors import AnchorValueError, require
from anchor.geometry import FloatArray, as_points
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

__all__ = ["PROJECTIONS", "ellipse_points", "plot_shell", "projection", "section"]

PROJECTIONS: tuple[tuple[str, int, int, int], ...] = (
    ("xy", 0, 1, 2),
    ("xz", 0, 2, 1),
    ("yz", 1, 2, 0),
)
"""(name, horizontal axis, vertical axis, normal axis) of each panel."""


def section(
    ellipsoid: Ellipsoid, axes: tuple[int, int], normal: int, offset: float
) -> tuple[FloatArray, FloatArray] | None:
    """The ellipse cut from ``ellipsoid`` by the plane ``x[normal] = offset``.

    Args:
        ellipsoid: The ellipsoid [m].
        axes: The two in-plane coordinate indices.
        normal: The coordinate index normal to the plane.
        offset: Plane position along ``normal`` [m].

    Returns:
        ``(center (2,), matrix (2, 2))`` of the ellipse ``(a - c)^T M (a - c) <= 1``, or ``None`` when
        the plane misses the ellipsoid.
    """
    e, c = ellipsoid.matrix, ellipsoid.center
    idx = list(axes)
    e_aa = e[np.ix_(idx, idx)]
    e_ak = e[idx, normal]
    shift = np.linalg.solve(e_aa, e_ak)
    schur = float(e[normal, normal] - e_ak @ shift)
    delta = offset - float(c[normal])
    level = 1.0 - schur * delta**2
    if level <= 0.0:
        return None
    return np.asarray(c[idx] - shift * delta, dtype=np.float64), e_aa / level


def projection(ellipsoid: Ellipsoid, axes: tuple[int, int]) -> tuple[FloatArray, FloatArray]:
    """The silhouette of ``ellipsoid`` projected on the plane of ``axes``: ``(center, matrix)``."""
    idx = list(axes)
    cov = np.linalg.inv(ellipsoid.matrix)[np.ix_(idx, idx)]
    return np.asarray(ellipsoid.center[idx], dtype=np.float64), np.linalg.inv(cov)


def ellipse_points(center: FloatArray, matrix: FloatArray, n: int = 181) -> FloatArray:
    """``(n, 2)`` points on the ellipse ``(a - center)^T matrix (a - center) = 1`` (closed)."""
    eig, vec = np.linalg.eigh(matrix)
    t = np.linspace(0.0, 2.0 * math.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)], axis=1) / np.sqrt(eig)
    return np.asarray(center + circle @ vec.T, dtype=np.float64)


def plot_shell(
    positions: ArrayLike,
    mu: ArrayLike,
    shell: DualEllipsoidShell,
    *,
    path: str | Path | None = None,
    ax: Sequence[Any] | None = None,
    slab: float | None = None,
    title: str | None = None,
    max_points: int = 60000,
    seed: int = 0,
) -> Any:
    """Draw Fig. 4: xy, xz and yz projections coloured by mu with the shell overlaid.

    Args:
        positions: ``(N, 3)`` sampled end-effector positions in the shell's frame [m].
        mu: ``(N,)`` manipulability scores in [0, 1] (Eq. 3).
        shell: The fitted shell.
        path: Write the figure there (PNG, PDF, ... by suffix) when given.
        ax: Three matplotlib Axes to draw on instead of a new figure.
        slab: Half-width [m] of the slab of samples shown around the outer centre; ``None`` uses
            a quarter of the outer ellipsoid's smallest semi-axis; ``math.inf`` shows every sample.
        title: Figure title (defaults to the robot name and mu_th).
        max_points: Draw at most this many samples per panel (seeded subsample).
        seed: Seed of that subsample.

    Returns:
        The ``matplotlib.figure.Figure``.

    Raises:
        AnchorValueError: Mismatched shapes, NaN, mu outside [0, 1], ``ax`` not three Axes, or a
            ``path`` that cannot be written.
        AnchorDependencyError: matplotlib is missing (``pip install 'anchor-robotics[plot]'``).
    """
    pts = as_points(positions, "positions")
    mu_arr = np.asarray(mu, dtype=np.float64)
    if mu_arr.shape != (pts.shape[0],):
        raise AnchorValueError(f"mu must have shape ({pts.shape[0]},), got {mu_arr.shape}")
    if mu_arr.size and not (
        np.all(np.isfinite(mu_arr)) and 0.0 <= mu_arr.min() <= mu_arr.max() <= 1.0
    ):
        raise AnchorValueError("mu must be finite and in [0, 1]")
    if ax is not None and len(ax) != 3:
        raise AnchorValueError(f"ax must be three Axes (xy, xz, yz), got {len(ax)}")
    half = 0.25 * float(shell.outer.semi_axes.min()) if slab is None else float(slab)
    if not half > 0.0:
        raise AnchorValueError(f"slab must be > 0 [m], got {slab}")
    require("matplotlib", "plot")
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(15.0, 5.0), layout="constrained")
        axes = list(fig.subplots(1, 3))
    else:
        axes = list(ax)
        fig = axes[0].figure
    rng = np.random.default_rng(seed)
    c_out = shell.outer.center
    marker_size = float(np.clip(3000.0 / max(1.0, math.sqrt(max(pts.shape[0], 1))), 4.0, 30.0))
    scatter = None
    for axis, (name, i, j, k) in zip(axes, PROJECTIONS, strict=True):
        sel = np.flatnonzero(np.abs(pts[:, k] - c_out[k]) <= half)
        if sel.shape[0] > max_points:
            sel = np.sort(rng.choice(sel, max_points, replace=False))
        order = sel[np.argsort(mu_arr[sel], kind="stable")]  # high mu (the region S) on top
        scatter = axis.scatter(
            pts[order, i],
            pts[order, j],
            c=mu_arr[order],
            cmap="RdYlBu",
            vmin=0.0,
            vmax=1.0,
            s=marker_size,
            linewidths=0,
        )
        for label, ell, colour in (("outer", shell.outer, "k"), ("inner", shell.inner, "m")):
            if ell is None:
                continue
            cut = section(ell, (i, j), k, float(c_out[k]))
            if cut is not None:
                xy = ellipse_points(*cut)
                axis.plot(xy[:, 0], xy[:, 1], color=colour, lw=2.0, label=f"{label} section")
            xy = ellipse_points(*projection(ell, (i, j)))
            axis.plot(
                xy[:, 0], xy[:, 1], color=colour, lw=1.0, ls="--", label=f"{label} silhouette"
            )
        # frame the samples and the outer silhouette; a large inner ellipsoid is clipped
        outline = ellipse_points(*projection(shell.outer, (i, j)))
        frame = np.vstack([pts[:, [i, j]], outline]) if pts.shape[0] else outline
        lo, hi = frame.min(axis=0), frame.max(axis=0)
        pad = 0.05 * float(np.max(hi - lo))
        axis.set_xlim(lo[0] - pad, hi[0] + pad)
        axis.set_ylim(lo[1] - pad, hi[1] + pad)
        axis.set_xlabel(f"{name[0]} [m]")
        axis.set_ylabel(f"{name[1]} [m]")
        axis.set_title(f"{name} (|{'xyz'[k]} - c_out| <= {half:.2f} m)")
        axis.set_aspect("equal", adjustable="box")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize="small")
    if scatter is not None:
        fig.colorbar(scatter, ax=axes, label="mu(p) (Eq. 3)", shrink=0.8)
    if title is None:
        title = f"{shell.robot or 'shell'}: mu_th = {shell.mu_threshold:g}"
    fig.suptitle(title)
    if path is not None:
        try:
            fig.savefig(Path(path), dpi=110)
        except (OSError, ValueError) as exc:
            raise AnchorValueError(
                f"cannot write the shell plot to {path}: {exc}; use a writable path ending in "
                ".png, .pdf or .svg"
            ) from exc
    return fig
