"""The interactive HTML report of a geotagging run: one self-contained file that works offline.

A slippy map (Leaflet, vendored in resources/leaflet and inlined; no tiles: the OpenStreetMap
roads and buildings of the inputs are drawn as vectors) of the raw and corrected cameras with
their correction arrows, the assets with their 95 % ellipses — a click shows the asset's
evidence crops and draws its rays — and the ground truth with the matches. Below: Table 1 when
the run has one, the share of assets within 1 / 2 / 5 m, the error CDF, precision and recall
against the matching threshold, the correction histograms and a sortable table of the assets.

Nothing from the inputs runs: the data travels as JSON in a non-executed script element (with
<, > and & escaped), the page's script writes it with textContent only, every value in the
page's own HTML is escaped, and a Content-Security-Policy allows only the page's own scripts
and styles (by hash) and data: images — no remote resource of any kind. Plots use matplotlib's
Figure API with the Agg canvas (never pyplot, which would switch QGIS's backend).
"""
import base64
import hashlib
import html
import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .. import resources
from .geodesy import LocalFrame
from .metrics import evaluate
from .uncertainty import CHI2_95_2D, ellipse_ring

LEAFLET = Path(resources.LEAFLET)
PAGE = Path(resources.REPORT_PAGE)
#: Distances (m) at which the share of assets near the truth is reported, as the literature does.
WITHIN_M = (1.0, 2.0, 5.0)
#: Matching thresholds (m) of the precision / recall curve.
CURVE_M = np.arange(1.0, 10.01, 0.5)


@dataclass
class Assets:
    """Per-asset arrays (WGS84 degrees); optional columns may be None."""

    lon: np.ndarray
    lat: np.ndarray
    asset_id: np.ndarray
    asset_class: Optional[list] = None
    n_views: Optional[np.ndarray] = None
    confidence: Optional[np.ndarray] = None
    sd_major_m: Optional[np.ndarray] = None
    sd_minor_m: Optional[np.ndarray] = None
    orientation_deg: Optional[np.ndarray] = None  # compass bearing of the major axis
    shift_m: Optional[np.ndarray] = None  # moved by the map prior
    extra: dict = field(default_factory=dict)  # other per-asset columns (n_rays, residual, …)
    crops: Optional[list] = None  # per asset: [(jpeg bytes, caption)]

    def __len__(self):
        return len(self.lon)


@dataclass
class ReportData:
    title: str = "Street Asset Geotagger report"
    assets: Optional[Assets] = None
    raw_cameras: Optional[tuple] = None  # (lon, lat, pano_ids)
    corrected_cameras: Optional[tuple] = None  # (lon, lat, pano_ids), same order as raw when paired
    paired: bool = False  # raw_cameras[k] and corrected_cameras[k] are the same camera
    shift_m: Optional[np.ndarray] = None  # the camera corrections
    heading_delta_deg: Optional[np.ndarray] = None
    truth: Optional[tuple] = None  # (lon, lat)
    rays: Optional[dict] = None  # asset_id → [((lon0, lat0), (lon1, lat1)), …]
    roads: list = field(default_factory=list)  # [[(lon, lat), …], …]
    buildings: list = field(default_factory=list)  # polygons: [ring, …] each ring [(lon, lat), …]
    heat: Optional[tuple] = None  # (PNG bytes, (south, west, north, east))
    threshold: float = 6.0
    table1: Optional[list] = None  # rows as demo/run_demo.py writes them
    notes: list = field(default_factory=list)


# -- figures (matplotlib Figure API, Agg canvas) --

def _figure(size=(5.0, 3.2)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _png(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return buf.getvalue()


def histogram_png(values, label, color, ylabel="cameras"):
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    fig, ax = _figure()
    ax.hist(values, bins=min(30, max(5, len(values) // 3 or 5)), color=color, edgecolor="white")
    ax.set_xlabel(label)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{label}: mean {values.mean():.2f}, max {values.max():.2f}" if len(values) else label)
    return _png(fig)


def cdf_png(errors, threshold):
    e = np.sort(np.asarray(errors, float))
    fig, ax = _figure()
    ax.step(np.concatenate([[0.0], e]), np.arange(len(e) + 1) / max(len(e), 1), where="post", color="#2f855a")
    for d in WITHIN_M:
        ax.axvline(d, color="#a0aec0", lw=0.8, ls="--")
    ax.set_xlim(0, max(threshold, float(e.max()) if len(e) else 1.0))
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("error of a matched asset (m)")
    ax.set_ylabel("share of matched assets")
    ax.set_title("Error CDF")
    return _png(fig)


def curve_png(thresholds, precision, recall):
    fig, ax = _figure()
    ax.plot(thresholds, precision, "o-", color="#2b6cb0", ms=3, label="precision")
    ax.plot(thresholds, recall, "s-", color="#dd6b20", ms=3, label="recall")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("matching threshold (m)")
    ax.set_title("Precision and recall against the threshold")
    ax.legend(loc="lower right", fontsize=8)
    return _png(fig)


def heat_png(values):
    """A map-prior W grid (rows north to south) as an RGBA PNG (viridis, NaN transparent)."""
    from matplotlib import colormaps
    from PIL import Image

    w = np.asarray(values, float)
    rgba = colormaps["viridis"](np.clip(np.nan_to_num(w, nan=0.0), 0, 1), bytes=True)
    rgba[..., 3] = np.where(np.isfinite(w), 150, 0)
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, "PNG")
    return buf.getvalue()


# -- numbers --

def _num(v, digits=3):
    if v is None:
        return None
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return round(v, digits) if np.isfinite(v) else None


def _col(array, k, digits=3):
    return None if array is None else _num(array[k], digits)


def evaluation_summary(assets: Assets, truth, threshold):
    """Matching at `threshold`, the share within WITHIN_M and the P/R curve over CURVE_M."""
    ev = evaluate(assets.lon, assets.lat, truth[0], truth[1], threshold)
    within = []
    for d in WITHIN_M:
        e = evaluate(assets.lon, assets.lat, truth[0], truth[1], d)
        within.append({"within_m": d, "assets": e.tp / e.n_detected if e.n_detected else None,
                       "truth": e.tp / e.n_actual if e.n_actual else None, "tp": e.tp})
    curve = [evaluate(assets.lon, assets.lat, truth[0], truth[1], float(t)) for t in CURVE_M]
    return ev, within, ([c.precision for c in curve], [c.recall for c in curve])


def _ellipse(frame, lon, lat, major, minor, orientation):
    """The 95 % ellipse of an asset as [(lat, lon), …] (orientation: compass bearing)."""
    x, y = frame.to_local([lon], [lat])
    grid = orientation - np.degrees(frame.north_angle([lon], [lat]))[0]
    ring = ellipse_ring(float(x[0]), float(y[0]), major, minor, grid, np.sqrt(CHI2_95_2D), n=36)
    rlon, rlat = frame.to_lonlat(ring[:, 0], ring[:, 1])
    return [[round(float(b), 8), round(float(a), 8)] for a, b in zip(rlon, rlat)]


def _arrow(frame, lon0, lat0, lon1, lat1):
    """An arrow head (a triangle, [(lat, lon)]) at the end of a correction, 0.6 m long at most."""
    x, y = frame.to_local([lon0, lon1], [lat0, lat1])
    dx, dy = x[1] - x[0], y[1] - y[0]
    length = float(np.hypot(dx, dy))
    if length < 1e-3:
        return None
    ux, uy = dx / length, dy / length
    size = min(0.6, 0.4 * length)
    bx, by = x[1] - size * ux, y[1] - size * uy
    px, py = -uy * size * 0.45, ux * size * 0.45
    hx, hy = frame.to_lonlat([x[1], bx + px, bx - px], [y[1], by + py, by - py])
    return [[round(float(b), 8), round(float(a), 8)] for a, b in zip(hx, hy)]


def _ll(lon, lat):
    return [round(float(lat), 8), round(float(lon), 8)]


def _data_uri(kind, data):
    return f"data:{kind};base64,{base64.b64encode(data).decode('ascii')}"


def map_data(data: ReportData, ev=None):
    """Everything the page's script draws, as plain JSON-able values (lat, lon order)."""
    a = data.assets
    lons = [a.lon] + [t[0] for t in (data.raw_cameras, data.corrected_cameras, data.truth) if t is not None]
    lats = [a.lat] + [t[1] for t in (data.raw_cameras, data.corrected_cameras, data.truth) if t is not None]
    lon_all, lat_all = np.concatenate(lons), np.concatenate(lats)
    ok = np.isfinite(lon_all) & np.isfinite(lat_all)
    frame = LocalFrame.around(lon_all[ok], lat_all[ok]) if ok.any() else LocalFrame(0.0, 0.0)
    matched = {}
    if ev is not None:
        for p, t, e in zip(ev.pred_index.tolist(), ev.truth_index.tolist(), ev.error_m.tolist()):
            matched[p] = (t, e)
    assets = []
    for k in range(len(a)):
        asset_id = int(a.asset_id[k])
        item = {"id": asset_id, "ll": _ll(a.lon[k], a.lat[k]),
                "class": None if a.asset_class is None or a.asset_class[k] is None else str(a.asset_class[k]),
                "n_views": _col(a.n_views, k, 0), "confidence": _col(a.confidence, k),
                "sd_major_m": _col(a.sd_major_m, k), "sd_minor_m": _col(a.sd_minor_m, k),
                "shift_m": _col(a.shift_m, k), "error_m": _num(matched[k][1]) if k in matched else None,
                "extra": {name: _col(values, k) for name, values in a.extra.items()},
                "crops": [{"src": _data_uri("image/jpeg", jpeg), "caption": str(caption)}
                          for jpeg, caption in (a.crops[k] if a.crops is not None else [])],
                "rays": [[_ll(*p0), _ll(*p1)] for p0, p1 in (data.rays or {}).get(asset_id, [])]}
        if a.sd_major_m is not None and a.sd_minor_m is not None and a.orientation_deg is not None and all(
                np.isfinite(v[k]) for v in (a.sd_major_m, a.sd_minor_m, a.orientation_deg)):
            item["ellipse"] = _ellipse(frame, a.lon[k], a.lat[k], a.sd_major_m[k], a.sd_minor_m[k],
                                       a.orientation_deg[k])
        assets.append(item)
    out = {"assets": assets, "roads": [[_ll(*p) for p in line] for line in data.roads],
           "buildings": [[[_ll(*p) for p in ring] for ring in poly] for poly in data.buildings]}
    for key, cams in (("raw_cameras", data.raw_cameras), ("corrected_cameras", data.corrected_cameras)):
        if cams is not None:
            out[key] = [{"ll": _ll(lo, la), "id": None if pid is None else str(pid)}
                        for lo, la, pid in zip(cams[0].tolist(), cams[1].tolist(), cams[2])]
    if data.paired and data.raw_cameras is not None and data.corrected_cameras is not None:
        out["corrections"] = []
        for lo0, la0, lo1, la1 in zip(data.raw_cameras[0].tolist(), data.raw_cameras[1].tolist(),
                                      data.corrected_cameras[0].tolist(), data.corrected_cameras[1].tolist()):
            out["corrections"].append({"line": [_ll(lo0, la0), _ll(lo1, la1)],
                                       "head": _arrow(frame, lo0, la0, lo1, la1)})
    if data.truth is not None:
        out["truth"] = [_ll(lo, la) for lo, la in zip(data.truth[0].tolist(), data.truth[1].tolist())]
        if ev is not None:
            out["matches"] = [[_ll(a.lon[p], a.lat[p]), _ll(data.truth[0][t], data.truth[1][t])]
                              for p, t in zip(ev.pred_index.tolist(), ev.truth_index.tolist())]
    if data.heat is not None:
        png, (south, west, north, east) = data.heat
        out["heat"] = {"src": _data_uri("image/png", png), "bounds": [[south, west], [north, east]]}
    return out


# -- the page --

def _e(value):
    return html.escape("–" if value is None else str(value), quote=True)


def _fmt(value, digits=2):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, (float, np.floating)):
        return f"{value:.{digits}f}"
    return html.escape(str(value), quote=True)


def _share(v):
    return "–" if v is None else f"{100 * v:.0f} %"


def _json_for_script(value):
    """JSON that cannot end its <script> element or open a comment: <, >, & as \\u escapes."""
    text = json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026") \
        .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def _sha256(text):
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"


def leaflet_css():
    """Leaflet's CSS without its image references (markers and the layer toggle are not used,
    and the page loads nothing but data: images)."""
    css = (LEAFLET / "leaflet.css").read_text(encoding="utf-8")
    return re.sub(r"url\((?!#)[^)]*\)", "none", css)


def table1_html(rows):
    head = ("<tr><th>Correction</th><th>OSM prior</th><th>#actual</th><th>#detected</th><th>TP</th>"
            "<th>precision</th><th>recall</th><th>F-measure</th><th>error (m)</th></tr>")
    body = "".join(
        f"<tr><td>{_e(r.get('correction'))}</td><td>{'yes' if r.get('osm') else 'no'}</td>"
        f"<td>{_fmt(r.get('n_actual'))}</td><td>{_fmt(r.get('n_detected'))}</td><td>{_fmt(r.get('tp'))}</td>"
        f"<td>{_fmt(_num(r.get('precision')))}</td><td>{_fmt(_num(r.get('recall')))}</td>"
        f"<td>{_fmt(_num(r.get('f_measure')))}</td><td>{_fmt(_num(r.get('mean_error_m')))}</td></tr>"
        for r in rows)
    return f"<table class='grid'>{head}{body}</table>"


def assets_table_html(items):
    """The per-asset table; each cell carries its sort key in data-sort."""
    extra = sorted({k for item in items for k in item["extra"]})
    cols = [("id", "asset"), ("class", "class"), ("n_views", "cameras"), ("confidence", "confidence"),
            ("sd_major_m", "sd major (m)"), ("shift_m", "prior shift (m)"), ("error_m", "error (m)")] + \
        [(k, k) for k in extra] + [("n_crops", "crops")]
    head = "".join(f"<th data-key='{_e(key)}' tabindex='0'>{_e(label)}</th>" for key, label in cols)
    rows = []
    for item in items:
        cells = []
        for key, _ in cols:
            v = len(item["crops"]) if key == "n_crops" else item["extra"].get(key, item.get(key))
            sort = "" if v is None else (str(v) if isinstance(v, str) else f"{float(v):.6f}")
            text = _fmt(v, 0 if key in ("id", "n_views", "n_crops") else 2)
            cells.append(f"<td data-sort='{html.escape(sort, quote=True)}'>{text}</td>")
        rows.append(f"<tr data-asset='{int(item['id'])}'>{''.join(cells)}</tr>")
    return f"<table class='grid sortable' id='assets-table'><thead><tr>{head}</tr></thead>" \
           f"<tbody>{''.join(rows)}</tbody></table>"


def render_html(data: ReportData):
    """The report as one self-contained HTML string."""
    a = data.assets
    ev = within = curve = None
    if data.truth is not None and len(data.truth[0]):
        ev, within, curve = evaluation_summary(a, data.truth, data.threshold)
    payload = map_data(data, ev)
    parts = [f"<h1>{_e(data.title)}</h1>",
             "<div id='layout'><div id='map' role='application' aria-label='map'></div>"
             "<aside id='asset-panel'><p class='hint'>Click an asset on the map (or a row of the table) to see "
             "its image evidence and its rays.</p></aside></div>"]
    parts.extend(f"<p class='note'>{_e(n)}</p>" for n in data.notes)
    if data.table1:
        parts.append("<h2>Table 1: camera correction × OpenStreetMap prior</h2>" + table1_html(data.table1))
    figures = []
    if ev is not None:
        m = ev.metrics()
        parts.append(
            f"<h2>Against the ground truth (one-to-one matches within {data.threshold:g} m)</h2>"
            "<table class='grid'><tr>" + "".join(f"<th>{_e(k)}</th>" for k in m) + "</tr><tr>"
            + "".join(f"<td>{_fmt(v, 3)}</td>" for v in m.values()) + "</tr></table>"
            "<h3>Share within a distance</h3><table class='grid' id='within'><tr><th>within</th>"
            "<th>assets (of detected)</th><th>ground truth found</th></tr>"
            + "".join(f"<tr><td>{w['within_m']:g} m</td><td>{_share(w['assets'])}</td>"
                      f"<td>{_share(w['truth'])}</td></tr>" for w in within) + "</table>")
        if len(ev.error_m):
            figures.append(("Error CDF", cdf_png(ev.error_m, data.threshold)))
        figures.append(("Precision and recall against the matching threshold (1–10 m)",
                        curve_png(CURVE_M, *curve)))
    else:
        parts.append(f"<p>{len(a)} assets; no ground truth was given.</p>")
    if data.shift_m is not None and np.isfinite(np.asarray(data.shift_m, float)).any():
        figures.append(("Position corrections", histogram_png(data.shift_m, "shift (m)", "#dd6b20")))
    if data.heading_delta_deg is not None and np.isfinite(np.asarray(data.heading_delta_deg, float)).any():
        figures.append(("Heading corrections", histogram_png(data.heading_delta_deg, "heading change (degrees)",
                                                             "#2b6cb0")))
    if figures:
        parts.append("<div class='figures'>" + "".join(
            f"<figure><img alt='{_e(t)}' src='{_data_uri('image/png', png)}'><figcaption>{_e(t)}</figcaption>"
            "</figure>" for t, png in figures) + "</div>")
    parts.append("<h2>Assets</h2><p class='hint'>Click a column header to sort.</p>"
                 + assets_table_html(payload["assets"]))
    parts.append("<p class='credit'>Map: Leaflet (BSD-2-Clause); roads and buildings © OpenStreetMap "
                 "contributors (ODbL) where the inputs are OpenStreetMap data.</p>")

    leaflet_js = (LEAFLET / "leaflet.js").read_text(encoding="utf-8")
    page_js = (PAGE / "report.js").read_text(encoding="utf-8")
    css = leaflet_css() + "\n" + (PAGE / "report.css").read_text(encoding="utf-8")
    csp = ("default-src 'none'; "
           f"script-src {_sha256(leaflet_js)} {_sha256(page_js)}; style-src {_sha256(css)}; "
           "img-src data:; base-uri 'none'; form-action 'none'")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<meta http-equiv='Content-Security-Policy' content=\"{csp}\">"
            "<meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>{_e(data.title)}</title><style>{css}</style></head><body>{''.join(parts)}"
            f"<script type='application/json' id='report-data'>{_json_for_script(payload)}</script>"
            f"<script>{leaflet_js}</script><script>{page_js}</script></body></html>")
