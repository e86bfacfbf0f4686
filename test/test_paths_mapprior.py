"""geotagger:mapprior on the paths its other tests do not take (issue 11): a heat map too
large to write, an empty extent, a projected TARGET_CRS (nodes and heat map in it, checked
against W computed in the test from the nodes), and a cancel in its children and in the heat
map that leaves no heat map behind."""
import re

import numpy as np
import processing
import pytest
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsFeature,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingContext,
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsVectorLayer,
)

from helpers import FRAME, layer_points_wgs84
from street_asset_geotagger.algorithms.mapprior import MAX_HEATMAP_CELLS
from street_asset_geotagger.core.geodesy import ellipsoidal_distance

#: A 137 m residential street along local x and a 60 m primary road across it.
ROADS = [([(0.0, 0.0), (137.0, 0.0)], "residential"), ([(60.0, -30.0), (60.0, 30.0)], "primary")]


@pytest.fixture(autouse=True)
def plugin(qgis_plugin):
    return qgis_plugin


def roads_layer(crs="EPSG:4326"):
    from qgis.core import QgsCoordinateTransform, QgsProject

    crs = QgsCoordinateReferenceSystem(crs)
    layer = QgsVectorLayer(f"LineString?crs={crs.authid()}&field=highway:string", "roads", "memory")
    to_crs = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"), crs, QgsProject.instance())
    feats = []
    for coords, highway in ROADS:
        lon, lat = FRAME.to_lonlat(np.array([c[0] for c in coords]), np.array([c[1] for c in coords]))
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPolylineXY([to_crs.transform(QgsPointXY(float(a), float(b)))
                                                  for a, b in zip(lon, lat)]))
        f.setAttributes([highway])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def extent_string(xmin, ymin, xmax, ymax):
    lon, lat = FRAME.to_lonlat(np.array([xmin, xmax]), np.array([ymin, ymax]))
    return f"{lon[0]},{lon[1]},{lat[0]},{lat[1]} [EPSG:4326]"


def mapprior(feedback=None, **params):
    base = {"PRIOR": "memory:"}
    base.update(params)
    return processing.run("geotagger:mapprior", base, context=QgsProcessingContext(), feedback=feedback)


def test_too_large_heat_map_is_refused_and_not_written(tmp_path):
    heat = tmp_path / "heat.tif"
    side_m, cell = 2000.0, 0.1
    with pytest.raises(QgsProcessingException, match="too large: choose a larger cell size") as info:
        mapprior(ROADS=roads_layer(), HEATMAP=str(heat), CELL_SIZE=cell,
                 EXTENT=extent_string(-side_m / 2, -side_m / 2, side_m / 2, side_m / 2))
    size = re.search(r"of ([\d,]+) × ([\d,]+) cells", str(info.value))
    width, height = (int(v.replace(",", "")) for v in size.groups())
    # a 2 km square in UTM (turned by ~2° of grid convergence) at 0.1 m: 20 000 cells a side, + ≤ 4 %
    assert 20000 <= width <= 20800 and 20000 <= height <= 20800
    assert width * height > MAX_HEATMAP_CELLS and f"{MAX_HEATMAP_CELLS:,}" in str(info.value)
    assert not heat.exists() and not list(tmp_path.glob("heat*"))


def test_empty_extent_is_refused():
    lon, lat = FRAME.to_lonlat(10.0, 0.0)
    point = f"{lon},{lon},{lat},{lat} [EPSG:4326]"  # zero area
    with pytest.raises(QgsProcessingException, match="The extent is empty"):
        mapprior(ROADS=roads_layer(), EXTENT=point)


def test_extent_away_from_every_road_is_an_empty_prior():
    with pytest.raises(QgsProcessingException, match="matched no road or building"):
        mapprior(ROADS=roads_layer(), EXTENT=extent_string(500, 500, 600, 600))


@pytest.mark.parametrize("input_crs", ["EPSG:4326", "EPSG:2157"])
def test_projected_target_crs_nodes_and_heat_map(tmp_path, input_crs):
    """TARGET_CRS EPSG:2157 (metres): the nodes are those of the EPSG:4326 run, written in
    ITM, and the heat map is in ITM with CELL_SIZE pixels, each cell the W the help states,
    computed here from the nodes."""
    from osgeo import gdal

    ref = mapprior(ROADS=roads_layer(), TARGET_CRS="EPSG:4326")
    heat = tmp_path / "heat.tif"
    cutoff, cell = 4.0, 0.5
    res = mapprior(ROADS=roads_layer(input_crs), TARGET_CRS="EPSG:2157", HEATMAP=str(heat), CELL_SIZE=cell,
                   KERNEL_CUTOFF=cutoff)
    prior = res["PRIOR"]
    assert prior.crs().authid() == "EPSG:2157"
    assert res["ROAD_NODES"] == ref["ROAD_NODES"] == prior.featureCount()
    lon1, lat1, _ = layer_points_wgs84(ref["PRIOR"])
    lon2, lat2, attrs = layer_points_wgs84(prior)
    # the same nodes: each within 1 mm (a CRS round trip is ~1e-9 m; a node spacing is 5 m)
    d = np.array([ellipsoidal_distance(lon1, lat1, a, b).min() for a, b in zip(lon2, lat2)])
    assert d.max() < 1e-3

    ds = gdal.Open(str(heat))
    from osgeo import osr

    srs = osr.SpatialReference(wkt=ds.GetProjection())
    srs.AutoIdentifyEPSG()
    assert srs.GetAuthorityCode(None) == "2157"  # in the metric target CRS, not a UTM zone
    x0, dx, _, y1, _, dy = ds.GetGeoTransform()
    assert dx == pytest.approx(cell) and dy == pytest.approx(-cell)
    w = ds.ReadAsArray()
    # W(x) = 1 − min(1, Σ exp(−|x − μ|²/2σ²)) over the nodes μ within cutoff·σ, in ITM metres
    nodes = np.array([(f.geometry().asPoint().x(), f.geometry().asPoint().y()) for f in prior.getFeatures()])
    sigma = np.array([a["sigma_m"] for a in attrs])
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(0, w.shape[0], 300), rng.integers(0, w.shape[1], 300)
    rows[:100] = rng.integers(w.shape[0] // 2 - 20, w.shape[0] // 2 + 20, 100)  # near the street, where W varies
    cx, cy = x0 + (cols + 0.5) * cell, y1 - (rows + 0.5) * cell
    d2 = (cx[:, None] - nodes[None, :, 0]) ** 2 + (cy[:, None] - nodes[None, :, 1]) ** 2
    kernel = np.where(d2 <= (cutoff * sigma) ** 2, np.exp(-d2 / (2 * sigma ** 2)), 0.0)
    expected = 1.0 - np.minimum(1.0, kernel.sum(axis=1))
    # float32 storage: 1e-6; every sample counts, and some lie on the kernels' slopes
    assert np.abs(w[rows, cols] - expected).max() < 1e-5
    assert ((expected > 0.05) & (expected < 0.95)).sum() >= 10


class CancelAbove(QgsProcessingFeedback):
    """Cancels itself once the overall progress passes `percent`."""

    def __init__(self, percent):
        super().__init__()
        self.progressChanged.connect(lambda p: self.cancel() if p > percent else None)


def test_cancel_in_the_children_writes_nothing(tmp_path):
    prior = tmp_path / "prior.gpkg"
    heat = tmp_path / "heat.tif"
    feedback = CancelAbove(1.0)
    res = mapprior(feedback, ROADS=roads_layer(), PRIOR=str(prior), HEATMAP=str(heat))
    assert feedback.isCanceled()
    assert "ROAD_NODES" not in res and "HEATMAP" not in res
    assert not prior.exists() and not heat.exists()


@pytest.mark.parametrize("percent", [100.0 * 5 / 6 - 0.1, 90.0])
def test_cancel_in_the_heat_map_leaves_no_heat_map(tmp_path, percent):
    """The heat map is the last of 6 steps (filter, reproject, densify, vertices, write
    nodes, heat map): past 5/6 of the bar the cancel lands in it, at its start or at the
    kernels' last progress report (96.7 %), just before the GeoTIFF is written (a cancel there
    used to be ignored: the heat map was written and the run reported success)."""
    heat = tmp_path / "heat.tif"
    feedback = CancelAbove(percent)
    res = mapprior(feedback, ROADS=roads_layer(), HEATMAP=str(heat), CELL_SIZE=0.1)
    assert feedback.isCanceled()
    assert "HEATMAP" not in res
    assert not heat.exists() and not list(tmp_path.glob("heat*"))  # nor its .part.tif or .qml
