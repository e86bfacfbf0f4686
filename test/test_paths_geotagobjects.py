"""geotagger:geotagobjects when a child algorithm fails (issue 11; its cancel is in
test_cancel.py): the child's own sentence comes back as a QgsProcessingException, and the
one GeoPackage holds only what the steps before it finished, complete, never a table of
the failing step. No SfM is needed to reach these failures: they are cheap."""
import sqlite3

import numpy as np
import processing
import pytest
from qgis.core import (
    QgsFeature,
    QgsField,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingContext,
    QgsProcessingException,
    QgsVectorLayer,
)
from street_asset_geotagger.compat import FieldType

from helpers import FRAME, Messages, point_layer, scene_rows
from street_asset_geotagger.core.panorama import bearing_to_column

WIDTH, HEADING = 2048, 30.0



@pytest.fixture(autouse=True)
def plugin(qgis_plugin):
    return qgis_plugin


def cameras():
    rows = {cam: (lon, lat, cam, f"/nowhere/{cam}.jpg", HEADING, WIDTH) for lon, lat, _, _, cam in scene_rows()}
    return point_layer("EPSG:4326", [("pano_id", str), ("image", str), ("heading", float), ("width", int)],
                       list(rows.values()), "cameras")


def panoramas(folder):
    """The four cameras as real (noise) 2:1 panoramas with their metadata, imported."""
    from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

    rng = np.random.default_rng(0)
    for lon, lat, _, _, cam in scene_rows()[::2]:
        write_image_with_metadata(folder / f"{cam}.jpg", (rng.random((256, 512, 3)) * 255).astype(np.uint8),
                                  lon, lat, heading=HEADING)
    layer = processing.run("geotagger:importpanoramas", {"FOLDER": str(folder), "CAMERAS": "memory:"},
                           context=QgsProcessingContext())["CAMERAS"]
    assert layer.featureCount() == 4
    return layer


def detections(column_field="column"):
    table = QgsVectorLayer("None", "detections", "memory")
    table.dataProvider().addAttributes([QgsField("pano_id", FieldType.String), QgsField(column_field, FieldType.Double),
                                        QgsField("depth", FieldType.Double)])
    table.updateFields()
    feats = []
    for _, _, bearing, depth, cam in scene_rows():
        f = QgsFeature(table.fields())
        f.setAttributes([cam, float(bearing_to_column(bearing, WIDTH, HEADING)), depth])
        feats.append(f)
    table.dataProvider().addFeatures(feats)
    return table


def roads(highway):
    layer = QgsVectorLayer("LineString?crs=EPSG:4326&field=highway:string", "roads", "memory")
    lon, lat = FRAME.to_lonlat(np.array([-10.0, 30.0]), np.array([2.0, 2.0]))
    f = QgsFeature(layer.fields())
    f.setGeometry(QgsGeometry.fromPolylineXY([QgsPointXY(float(a), float(b)) for a, b in zip(lon, lat)]))
    f.setAttributes([highway])
    layer.dataProvider().addFeature(f)
    return layer


def geotag(feedback=None, **params):
    return processing.run("geotagger:geotagobjects", params, context=QgsProcessingContext(), feedback=feedback)


def tables(gpkg):
    """{table: feature count} of the GeoPackage's feature tables."""
    with sqlite3.connect(gpkg) as db:
        names = [r[0] for r in db.execute("SELECT table_name FROM gpkg_contents")]
        return {n: db.execute(f'SELECT COUNT(*) FROM "{n}"').fetchone()[0] for n in names}


def no_traceback(log, message):
    assert "Traceback" not in message and not [t for t in log.text if "Traceback" in t]


def test_the_chain_succeeds_on_this_input(tmp_path):
    """The control: with good inputs the same chain writes every table (so the failures below
    come from the one bad input each changes)."""
    gpkg = tmp_path / "all.gpkg"
    res = geotag(CAMERAS=cameras(), DETECTIONS=detections(), ROADS=roads("residential"), CORRECTION=0,
                 GEOPACKAGE=str(gpkg))
    assert res["ASSET_COUNT"] == 2
    assert {"nodes", "sites", "assets", "prior", "refined_assets", "ellipses"} <= set(tables(gpkg))


def test_triangulate_failing_is_its_sentence_and_writes_nothing(tmp_path):
    gpkg = tmp_path / "all.gpkg"
    log = Messages()
    with pytest.raises(QgsProcessingException) as info:
        geotag(log, CAMERAS=cameras(), DETECTIONS=detections("col"), ROADS=roads("residential"), CORRECTION=0,
               GEOPACKAGE=str(gpkg))
    message = str(info.value)
    assert "The input layer has no pixel column field 'column' (its fields: pano_id, col, depth)." in message
    no_traceback(log, message)
    assert not gpkg.exists()  # the first step failed before any layer was made


def test_mapprior_failing_keeps_the_finished_steps_complete(tmp_path):
    """Roads that the OSM filter leaves out make mapprior fail after triangulate finished:
    its nodes, sites and assets are in the GeoPackage, complete; there is no prior, no
    refined assets, no ellipses table."""
    good, bad = tmp_path / "good.gpkg", tmp_path / "bad.gpkg"
    geotag(CAMERAS=cameras(), DETECTIONS=detections(), CORRECTION=0, GEOPACKAGE=str(good))
    log = Messages()
    with pytest.raises(QgsProcessingException) as info:
        geotag(log, CAMERAS=cameras(), DETECTIONS=detections(), ROADS=roads("footway"), CORRECTION=0,
               GEOPACKAGE=str(bad))
    message = str(info.value)
    assert "The map prior is empty: the filters (and extent) matched no road or building." in message
    no_traceback(log, message)
    written = tables(bad)
    assert not {"prior", "refined_assets", "ellipses"} & set(written)
    finished = {n: c for n, c in tables(good).items() if n in ("nodes", "sites", "assets")}
    assert finished["assets"] == 2
    assert {n: written[n] for n in finished} == finished  # as many features as a run without roads


def test_correctcameras_failing_is_its_sentence_and_writes_nothing(tmp_path):
    """A workspace that cannot be made (a file is in its place) stops the first child, the
    camera correction, before any SfM: its sentence, no GeoPackage."""
    gpkg = tmp_path / "all.gpkg"
    blocker = tmp_path / "ws"
    blocker.write_text("a file, not a folder")
    layer = panoramas(tmp_path)
    log = Messages()
    with pytest.raises(QgsProcessingException) as info:
        geotag(log, CAMERAS=layer, DETECTIONS=detections(), CORRECTION=2, MAX_FEATURES=500,
               WORKSPACE=str(blocker), GEOPACKAGE=str(gpkg))
    message = str(info.value)
    assert "A file could not be read or written" in message and str(blocker) in message
    no_traceback(log, message)
    assert not gpkg.exists()
