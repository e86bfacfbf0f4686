"""An HTML report of a geotagging run that reads without QGIS: a map of raw and corrected
cameras with their correction vectors, assets against ground truth over the prior heat map,
histograms of the corrections, and the metrics table. Plots are PNGs embedded in the page."""
import base64
import html
import io
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


@dataclass
class ReportData:
    """Everything in local metric coordinates (metres, x east, y north)."""

    title: str = "Street Asset Geotagger report"
    raw_xy: Optional[np.ndarray] = None  # raw camera positions (n, 2)
    corrected_xy: Optional[np.ndarray] = None  # corrected ones, same order as raw_xy when both
    shift_m: Optional[np.ndarray] = None
    heading_delta_deg: Optional[np.ndarray] = None
    assets_xy: Optional[np.ndarray] = None
    truth_xy: Optional[np.ndarray] = None
    heat: Optional[tuple] = None  # (x centres 2-D, y centres 2-D, W 2-D)
    metrics: dict = field(default_factory=dict)


def _png(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def map_figure(data: ReportData):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    if data.heat is not None:
        hx, hy, w = data.heat
        mesh = ax.pcolormesh(hx, hy, w, cmap="viridis", vmin=0, vmax=1, shading="auto", alpha=0.85)
        fig.colorbar(mesh, ax=ax, shrink=0.7, label="map prior W(x)")
    if data.raw_xy is not None and data.corrected_xy is not None and len(data.raw_xy) == len(data.corrected_xy):
        d = data.corrected_xy - data.raw_xy
        ax.quiver(data.raw_xy[:, 0], data.raw_xy[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy",
                  scale=1, color="#dd6b20", width=0.003, label="correction")
    if data.raw_xy is not None:
        ax.scatter(*data.raw_xy.T, marker="^", s=28, c="#e53e3e", label="raw cameras")
    if data.corrected_xy is not None:
        ax.scatter(*data.corrected_xy.T, marker="o", s=22, c="#2b6cb0", label="corrected cameras")
    if data.truth_xy is not None:
        ax.scatter(*data.truth_xy.T, marker="o", s=70, facecolors="none", edgecolors="black",
                   label="ground truth")
    if data.assets_xy is not None:
        ax.scatter(*data.assets_xy.T, marker="*", s=80, c="#38a169", edgecolors="#1c4532", label="assets")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Cameras, corrections and assets")
    return fig


def histogram_figure(values, label, color):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    ax.hist(values, bins=min(30, max(5, len(values) // 3 or 5)), color=color, edgecolor="white")
    ax.set_xlabel(label)
    ax.set_ylabel("cameras")
    ax.set_title(f"{label}: mean {values.mean():.2f}, max {values.max():.2f}" if len(values) else label)
    return fig


def render_html(data: ReportData):
    """The report as one self-contained HTML string."""
    import matplotlib.pyplot as plt

    parts = [f"<h1>{html.escape(data.title)}</h1>"]
    if data.metrics:
        rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{_fmt(v)}</td></tr>" for k, v in data.metrics.items())
        parts.append(f"<h2>Metrics</h2><table>{rows}</table>")
    figures = [("Map", map_figure(data))]
    if data.shift_m is not None and len(data.shift_m):
        figures.append(("Position corrections", histogram_figure(data.shift_m, "shift (m)", "#dd6b20")))
    if data.heading_delta_deg is not None and np.isfinite(np.asarray(data.heading_delta_deg, float)).any():
        figures.append(("Heading corrections", histogram_figure(
            data.heading_delta_deg, "heading change (degrees)", "#2b6cb0")))
    for title, fig in figures:
        parts.append(f'<h2>{html.escape(title)}</h2><img alt="{html.escape(title)}" '
                     f'src="data:image/png;base64,{_png(fig)}">')
        plt.close(fig)
    style = ("body{font-family:sans-serif;max-width:960px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse}th,td{border:1px solid #ccc;padding:4px 10px;text-align:left}"
             "img{max-width:100%}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(data.title)}</title>"
            f"<style>{style}</style></head><body>{''.join(parts)}</body></html>")


def _fmt(value):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}"
    return html.escape(str(value))
