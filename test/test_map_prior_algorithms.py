"""geotagger:mapprior and geotagger:refineassets through processing.run, on hand-made
layers, a real OSM XML file and the DublinTL OpenStreetMap clip."""
import numpy as np
import pytest
import processing
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsField,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingException,
    QgsProcessingFeedback,
    QgsProject,
    QgsRasterLayer,
    QgsVectorLayer,
)
from shapely.geometry import LineString

from conftest import SAMPLE
from helpers import FRAME, layer_points_wgs84
from street_asset_geotagger.compat import FieldType
from street_asset_geotagger.core.geodesy import LocalFrame

OSM_CLIP = SAMPLE / "osm" / "dublin_tl_osm.gpkg"
WGS84 = QgsCoordinateReferenceSystem("EPSG:4326")


def local_layer(kind, crs, features, fields=(("highway", str),), frame=FRAME):
    """A memory layer of lines or polygons given as local (x, y) vertex lists in metres."""
    crs = QgsCoordinateReferenceSystem(crs)
    layer = QgsVectorLayer(f"{kind}?crs={crs.authid()}", kind, "memory")
    kinds = {str: FieldType.String, int: FieldType.Int}
    layer.dataProvider().addAttributes([QgsField(n, kinds[t]) for n, t in fields])
    layer.updateFields()
    to_crs = QgsCoordinateTransform(WGS84, crs, QgsProject.instance())
    feats = []
    for coords, *values in features:
        lon, lat = frame.to_lonlat(np.array([c[0] for c in coords]), np.array([c[1] for c in coords]))
        pts = [to_crs.transform(QgsPointXY(a, b)) for a, b in zip(lon, lat)]
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPolylineXY(pts) if kind == "LineString"
                      else QgsGeometry.fromPolygonXY([pts]))
        f.setAttributes(list(values))
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def prior_nodes(res, frame=FRAME):
    lon, lat, attrs = layer_points_wgs84(res["PRIOR"])
    x, y = frame.to_local(lon, lat)
    return x, y, np.array([a["kind"] for a in attrs]), np.array([a["sigma_m"] for a in attrs])


def mapprior(context, **params):
    base = {"PRIOR": "memory:"}
    base.update(params)
    return processing.run("geotagger:mapprior", base, context=context)


def max_gap_along(line_xy, x, y, tol=0.01):
    """Largest distance between consecutive nodes lying on a line (measured along it)."""
    line = LineString(line_xy)
    on = [line.project(_pt(a, b)) for a, b in zip(x, y) if line.distance(_pt(a, b)) < tol]
    on = np.sort(np.array(on))
    assert len(on) >= 2 and on[0] < tol  # a node at the start (and, for a ring, the end)
    return np.diff(np.concatenate([on, [line.length]])).max()


def _pt(a, b):
    from shapely.geometry import Point

    return Point(a, b)


ROADS = [([(0, 0), (137.0, 0)], "residential"),
         ([(0, 20), (60, 80), (61, 200)], "primary"),
         ([(20, -30), (20, 30)], "footway")]


@pytest.mark.parametrize("crs", ["EPSG:4326", "EPSG:2157", "EPSG:3857"])
def test_node_spacing_is_at_most_5_m_in_any_crs_and_footways_are_left_out(context, crs):
    res = mapprior(context, ROADS=local_layer("LineString", crs, ROADS), TARGET_CRS="EPSG:4326")
    x, y, kind, sigma = prior_nodes(res)
    assert set(kind) == {"road"} and np.all(sigma == 2.0)
    assert res["ROAD_NODES"] == len(x) and res["BUILDING_NODES"] == 0
    for coords, highway in ROADS[:2]:
        gap = max_gap_along(coords, x, y)
        assert 4.0 < gap <= 5.0 + 1e-3, (highway, gap)
    # the footway (x = 20, from y −30 to 30) has no node of its own
    off_roads = (np.abs(x - 20) < 0.01) & (np.abs(y) > 1)
    assert not off_roads.any()


def test_buildings_give_wall_nodes_with_their_sigma(context):
    square = [[(0, 0), (0, 12), (12, 12), (12, 0), (0, 0)]]
    res = mapprior(context, BUILDINGS=local_layer("Polygon", "EPSG:2157", [(square[0], "yes")],
                                                  fields=(("building", str),)),
                   BUILDING_SIGMA=1.5)
    x, y, kind, sigma = prior_nodes(res)
    assert set(kind) == {"building"} and np.all(sigma == 1.5)
    # 48 m of wall at ≤ 5 m spacing: 4 corners + 2 nodes per 12 m side, the closing vertex once
    assert len(x) == 12
    assert max_gap_along(square[0], x, y) <= 5.0 + 1e-3


def test_real_osm_xml_file_with_other_tags(context, tmp_path):
    """An .osm file opened with GDAL's OSM driver: highway is a column, surface sits in
    other_tags; the default filters select the carriageway and the building."""
    nodes, ways = [], []
    frame = LocalFrame(lon0=-6.26, lat0=53.35)
    pts = {1: (0, 0), 2: (101.5, 0), 3: (0, 30), 4: (0, 60), 5: (10, 10), 6: (10, 21), 7: (21, 21), 8: (21, 10)}
    for nid, (px, py) in pts.items():
        lon, lat = frame.to_lonlat(px, py)
        nodes.append(f'<node id="{nid}" version="1" lat="{float(lat):.8f}" lon="{float(lon):.8f}"/>')
    ways.append('<way id="10" version="1"><nd ref="1"/><nd ref="2"/>'
                '<tag k="highway" v="secondary"/><tag k="surface" v="asphalt"/></way>')
    ways.append('<way id="11" version="1"><nd ref="3"/><nd ref="4"/><tag k="highway" v="steps"/></way>')
    ways.append('<way id="12" version="1"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/><nd ref="5"/>'
                '<tag k="building" v="yes"/></way>')
    osm = tmp_path / "tiny.osm"
    osm.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n'
                   + "\n".join(nodes + ways) + "\n</osm>\n")
    res = mapprior(context, ROADS=f"{osm}|layername=lines", BUILDINGS=f"{osm}|layername=multipolygons")
    x, y, kind, _ = prior_nodes(res, frame)
    assert res["ROAD_NODES"] == 22  # 101.5 m at ≤ 5 m: 21 segments; the steps are left out
    assert res["BUILDING_NODES"] == 12  # 44 m of wall: 4 corners + 2 per 11 m side
    assert np.all(np.abs(y[kind == "road"]) < 0.01)
    # a filter on a tag that only other_tags holds
    res = mapprior(context, ROADS=f"{osm}|layername=lines",
                   ROAD_FILTER="map_get(hstore_to_map(\"other_tags\"), 'surface') = 'asphalt'")
    assert res["ROAD_NODES"] == 22


def test_default_filter_reads_other_tags_when_the_column_is_missing(context):
    layer = local_layer("LineString", "EPSG:2157", [
        ([(0, 0), (52, 0)], '"highway"=>"tertiary","lanes"=>"2"'),
        ([(0, 10), (52, 10)], '"highway"=>"cycleway"')], fields=(("other_tags", str),))
    res = mapprior(context, ROADS=layer)
    x, y, _, _ = prior_nodes(res)
    assert res["ROAD_NODES"] == 12 and np.all(np.abs(y) < 0.01)  # 52 m: 11 segments


def test_bad_input(context):
    with pytest.raises(QgsProcessingException, match="Give ROADS, BUILDINGS or both"):
        mapprior(context)
    polygons = local_layer("Polygon", "EPSG:2157", [([(0, 0), (0, 5), (5, 5), (0, 0)], "primary")])
    with pytest.raises(QgsProcessingException, match="ROADS must be a line layer"):
        mapprior(context, ROADS=polygons)
    roads = local_layer("LineString", "EPSG:2157", ROADS)
    with pytest.raises(QgsProcessingException, match="matched no road or building"):
        mapprior(context, ROADS=roads, ROAD_FILTER="\"highway\" = 'motorway'")
    # an empty road filter beside buildings is a warning, not an error
    feedback = QgsProcessingFeedback()
    errors = []
    feedback.reportError = lambda msg, fatal=False: errors.append(msg)
    square = local_layer("Polygon", "EPSG:2157", [([(0, 0), (0, 11), (11, 11), (11, 0), (0, 0)], "yes")],
                         fields=(("building", str),))
    res = processing.run("geotagger:mapprior", {"ROADS": roads, "ROAD_FILTER": "\"highway\" = 'motorway'",
                                                "BUILDINGS": square, "PRIOR": "memory:"},
                         context=context, feedback=feedback)
    assert res["ROAD_NODES"] == 0 and res["BUILDING_NODES"] == 12
    assert any("no road nodes" in e for e in errors)


def test_heatmap_geotiff_with_style(context, tmp_path):
    roads = local_layer("LineString", "EPSG:4326", ROADS[:1])
    path = tmp_path / "heat.tif"
    res = mapprior(context, ROADS=roads, HEATMAP=str(path), CELL_SIZE=0.25)
    assert res["HEATMAP"] == str(path) and path.exists()
    assert (tmp_path / "heat.qml").exists()
    layer = QgsRasterLayer(str(path), "heat")
    assert layer.isValid() and layer.crs().authid() == "EPSG:32629"  # UTM for a geographic target
    assert layer.rasterUnitsPerPixelX() == pytest.approx(0.25)
    assert layer.renderer().type() == "singlebandpseudocolor"  # the .qml beside it was loaded
    from osgeo import gdal

    w = gdal.Open(str(path)).ReadAsArray()
    assert w.min() >= 0.0 and w.max() <= 1.0
    to_utm = QgsCoordinateTransform(WGS84, layer.crs(), QgsProject.instance())

    def value_at(px, py):
        lon, lat = FRAME.to_lonlat(px, py)
        p = to_utm.transform(QgsPointXY(float(lon), float(lat)))
        val, ok = layer.dataProvider().sample(p, 1)
        assert ok
        return val

    assert value_at(50.0, 0.0) < 0.05  # on the road centre line
    assert value_at(50.0, 10.0) == pytest.approx(1.0, abs=1e-3)  # 10 m beside it...
    # over an EXTENT instead of the nodes' extent (+ the kernels' reach)
    ext = mapprior(context, ROADS=roads, HEATMAP=str(tmp_path / "heat2.tif"), CELL_SIZE=0.5,
                   EXTENT=_extent_string(-10, -20, 150, 20))
    layer2 = QgsRasterLayer(ext["HEATMAP"], "heat2")
    # a 160 m × 40 m box, in UTM turned by the grid convergence (~2°): covered, not much more
    assert 320 <= layer2.width() <= 330 and 80 <= layer2.height() <= 100


def _extent_string(xmin, ymin, xmax, ymax):
    lon, lat = FRAME.to_lonlat(np.array([xmin, xmax]), np.array([ymin, ymax]))
    return f"{lon[0]},{lon[1]},{lat[0]},{lat[1]} [EPSG:4326]"


def sites_layer(rows):
    """Sites as triangulate writes them: (x, y, cluster_id, camera) in local metres."""
    layer = QgsVectorLayer("Point?crs=EPSG:4326", "sites", "memory")
    layer.dataProvider().addAttributes([QgsField("cluster_id", FieldType.LongLong),
                                        QgsField("camera", FieldType.String)])
    layer.updateFields()
    feats = []
    for x, y, cluster, camera in rows:
        lon, lat = FRAME.to_lonlat(x, y)
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(float(lon), float(lat))))
        f.setAttributes([cluster, camera])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    return layer


def refined(context, sites, prior):
    res = processing.run("geotagger:refineassets", {"SITES": sites, "PRIOR": prior, "ASSETS": "memory:"},
                         context=context)
    lon, lat, attrs = layer_points_wgs84(res["ASSETS"])
    x, y = FRAME.to_local(lon, lat)
    return res, x, y, attrs


def test_refined_assets_move_away_from_centre_lines_and_walls(context):
    roads = local_layer("LineString", "EPSG:2157", [([(-100, 0), (100, 0)], "primary")])
    wall = local_layer("Polygon", "EPSG:2157", [([(30, 5), (30, 40), (60, 40), (60, 5), (30, 5)], "yes")],
                       fields=(("building", str),))
    prior = mapprior(context, ROADS=roads, BUILDINGS=wall)["PRIOR"]
    sites = sites_layer([
        (0.0, -1.0, 1, "a"), (0.0, 3.0, 1, "b"),  # across the road centre line
        (29.5, 20.0, 2, "a"), (27.0, 20.0, 2, "c"),  # against the wall at x = 30
        (-50.0, 20.0, 3, "a"), (-50.0, 22.0, 3, "b"),  # far from everything
        (10.0, 30.0, None, "d"),  # in no asset: ignored
    ])
    res, x, y, attrs = refined(context, sites, prior)
    assert res["ASSET_COUNT"] == 3 and [a["asset_id"] for a in attrs] == [1, 2, 3]
    assert y[0] > 1.0 + 0.5  # pulled to the side away from the centre line
    assert x[1] < 28.25 - 0.05  # pulled away from the wall (W 0.81 at 0.5 m, 0.998 at 3 m)
    assert (x[2], y[2]) == pytest.approx((-50.0, 21.0), abs=1e-3)  # equal weights: the mean
    assert attrs[0]["shift_m"] == pytest.approx(np.hypot(x[0] - 0.0, y[0] - 1.0), abs=1e-3)
    assert attrs[2]["shift_m"] == pytest.approx(0.0, abs=1e-3)
    assert [a["n_views"] for a in attrs] == [2, 2, 2] and [a["n_sites"] for a in attrs] == [2, 2, 2]
    assert not any(a["zero_weight"] for a in attrs)
    assert attrs[0]["spread_m"] == pytest.approx(2.0, abs=1e-3)


def test_asset_whose_sites_all_weigh_zero_keeps_its_mean_and_is_flagged(context):
    roads = local_layer("LineString", "EPSG:2157", [([(-100, 0), (100, 0)], "primary")])
    prior = mapprior(context, ROADS=roads, NODE_SPACING=1.0)["PRIOR"]  # Σ ≫ 1 on the line
    res, x, y, attrs = refined(context, sites_layer([(10.0, 0.0, 7, "a"), (12.0, 0.0, 7, "b")]), prior)
    assert res["ZERO_WEIGHT_COUNT"] == 1 and attrs[0]["zero_weight"]
    assert (x[0], y[0]) == pytest.approx((11.0, 0.0), abs=1e-3)
    assert attrs[0]["asset_id"] == 7 and attrs[0]["weight_sum"] == 0


def test_refineassets_bad_input(context):
    prior = mapprior(context, ROADS=local_layer("LineString", "EPSG:2157", ROADS[:1]))["PRIOR"]
    no_fields = QgsVectorLayer("Point?crs=EPSG:4326", "p", "memory")
    with pytest.raises(QgsProcessingException, match="no cluster_id or camera field"):
        processing.run("geotagger:refineassets", {"SITES": no_fields, "PRIOR": prior, "ASSETS": "memory:"},
                       context=context)
    with pytest.raises(QgsProcessingException, match="no sigma_m field"):
        processing.run("geotagger:refineassets", {"SITES": sites_layer([(0, 5, 1, "a")]), "PRIOR": no_fields,
                                                  "ASSETS": "memory:"}, context=context)


@pytest.fixture(scope="module")
def dublin_prior(qgis_plugin):
    from qgis.core import QgsProcessingContext

    return processing.run("geotagger:mapprior", {
        "ROADS": f"{OSM_CLIP}|layername=lines", "BUILDINGS": f"{OSM_CLIP}|layername=multipolygons",
        "PRIOR": "memory:"}, context=QgsProcessingContext())


def test_dublin_clip_prior_spacing_on_every_carriageway(dublin_prior):
    from street_asset_geotagger.algorithms.mapprior import ROAD_HIGHWAYS

    assert dublin_prior["ROAD_NODES"] > 5000 and dublin_prior["BUILDING_NODES"] > 10000
    frame = LocalFrame(lon0=-6.2523, lat0=53.3440)
    x, y, kind, _ = prior_nodes(dublin_prior, frame)
    road = kind == "road"
    from scipy.spatial import cKDTree

    tree = cKDTree(np.column_stack([x[road], y[road]]))
    lines = QgsVectorLayer(f"{OSM_CLIP}|layername=lines", "l", "ogr")
    checked = 0
    for f in lines.getFeatures():
        if f["highway"] not in ROAD_HIGHWAYS:
            continue
        pts = f.geometry().asPolyline()
        lx, ly = frame.to_local(np.array([p.x() for p in pts]), np.array([p.y() for p in pts]))
        line = LineString(np.column_stack([lx, ly]))
        if line.length < 1.0:
            continue
        near = tree.query_ball_point((lx[0], ly[0]), line.length + 1)
        cand = [(x[road][i], y[road][i]) for i in near]
        on = np.sort([line.project(_pt(a, b)) for a, b in cand if line.distance(_pt(a, b)) < 0.01])
        gaps = np.diff(np.concatenate([[0.0], on, [line.length]]))
        assert gaps.max() <= 5.0 + 0.01, (f["osm_id"], gaps.max())
        checked += 1
    assert checked > 300


def test_dublin_scenario_prior_does_not_increase_the_error(context, dublin_prior, capsys):
    """At the paper's noise level (GPS 2 m, bearing 2°) the OSM prior does not make the mean
    error worse, in one step (triangulate PRIOR) or in two (SITES → refineassets)."""
    lights = str(SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson")
    cameras = str(SAMPLE / "dublin_tl" / "panoramas_2015.geojson")
    for seed in (0, 1):
        det = processing.run("geotagger:simulatedetections", {
            "OBJECTS": lights, "CAMERAS": cameras, "GPS_SD": 2.0, "BEARING_SD": 2.0, "SEED": seed,
            "OUTPUT": "memory:"}, context=context)["OUTPUT"]
        # METHOD paper (1): the weighted mean of sites, today's results
        plain = processing.run("geotagger:triangulate", {
            "INPUT": det, "NODES": "memory:", "SITES": "memory:", "ASSETS": "memory:", "METHOD": 1}, context=context)
        with_prior = processing.run("geotagger:triangulate", {
            "INPUT": det, "PRIOR": dublin_prior["PRIOR"], "NODES": "memory:", "ASSETS": "memory:", "METHOD": 1},
            context=context)
        two_step = processing.run("geotagger:refineassets", {
            "SITES": plain["SITES"], "PRIOR": dublin_prior["PRIOR"], "ASSETS": "memory:", "METHOD": 1},
            context=context)
        errors = []
        for assets in (plain["ASSETS"], with_prior["ASSETS"], two_step["ASSETS"]):
            ev = processing.run("geotagger:evaluate", {"PREDICTED": assets, "GROUND_TRUTH": lights,
                                                       "METRICS": "memory:"}, context=context)
            errors.append(ev["MEAN_ERROR_M"])
        assert errors[1] <= errors[0]
        assert errors[2] == pytest.approx(errors[1], abs=1e-6)
        shifts = [f["shift_m"] for f in with_prior["ASSETS"].getFeatures()]
        assert 0.0 < np.mean(shifts) < 1.0 and two_step["MEAN_SHIFT_M"] == pytest.approx(np.mean(shifts))
        with capsys.disabled():
            print(f"\nDublinTL seed {seed}: error {errors[0]:.3f} m → {errors[1]:.3f} m with the OSM prior, "
                  f"mean shift {np.mean(shifts):.3f} m")


def test_dublin_scenario_multiview_prior_in_one_step_or_two(context, dublin_prior, capsys):
    """METHOD multiview: the prior is a term of each asset's least squares; in one step
    (triangulate PRIOR) or in two (SITES → refineassets) it moves the assets by centimetres
    and does not make the mean error worse (bench_accuracy --prior: where it cannot help)."""
    lights = str(SAMPLE / "dublin_tl" / "traffic_lights_2015.geojson")
    cameras = str(SAMPLE / "dublin_tl" / "panoramas_2015.geojson")
    det = processing.run("geotagger:simulatedetections", {
        "OBJECTS": lights, "CAMERAS": cameras, "GPS_SD": 1.0, "BEARING_SD": 2.0, "DEPTH_SD": 0.2, "SEED": 0,
        "OUTPUT": "memory:"}, context=context)["OUTPUT"]
    noise = {"BEARING_SD": 2.0, "CAMERA_SD": 1.0, "DEPTH_SD": 0.2}
    plain = processing.run("geotagger:triangulate", {
        "INPUT": det, "NODES": "memory:", "SITES": "memory:", "ASSETS": "memory:", **noise}, context=context)
    with_prior = processing.run("geotagger:triangulate", {
        "INPUT": det, "PRIOR": dublin_prior["PRIOR"], "NODES": "memory:", "ASSETS": "memory:", **noise},
        context=context)
    two_step = processing.run("geotagger:refineassets", {
        "SITES": plain["SITES"], "PRIOR": dublin_prior["PRIOR"], "ASSETS": "memory:", **noise}, context=context)
    errors = [processing.run("geotagger:evaluate", {"PREDICTED": a, "GROUND_TRUTH": lights, "METRICS": "memory:"},
                             context=context)["MEAN_ERROR_M"]
              for a in (plain["ASSETS"], with_prior["ASSETS"], two_step["ASSETS"])]
    assert errors[1] <= errors[0] * 1.005 and errors[2] <= errors[0] * 1.005
    assert errors[2] == pytest.approx(errors[1], abs=0.01)
    for layer in (with_prior["ASSETS"], two_step["ASSETS"]):
        shifts = [f["prior_shift_m"] for f in layer.getFeatures()]
        assert all(s >= 0 for s in shifts) and 0.0 < np.mean(shifts) < 0.1
    assert all(f["prior_shift_m"] is None or f.attribute("prior_shift_m") == None  # noqa: E711 (NULL)
               for f in plain["ASSETS"].getFeatures())
    with capsys.disabled():
        print(f"\nDublinTL multiview: error {errors[0]:.3f} m → {errors[1]:.3f} m (one step), {errors[2]:.3f} m "
              f"(two steps) with the OSM prior")

