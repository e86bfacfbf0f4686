"""Building real layers for the algorithm tests."""
import numpy as np
from qgis.core import (
    QgsProcessingFeedback,
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsField,
    QgsGeometry,
    QgsPointXY,
    QgsProject,
    QgsVectorLayer,
)

from street_asset_geotagger.compat import FieldType
from street_asset_geotagger.core.geodesy import LocalFrame

WGS84 = QgsCoordinateReferenceSystem("EPSG:4326")
KINDS = {float: FieldType.Double, int: FieldType.LongLong, str: FieldType.String}


def point_layer(crs, fields, rows, name="points"):
    """A memory point layer in `crs` from rows of (lon, lat, attrs...) given in WGS84.

    `fields` is a list of (name, python type); a row's value may be None (NULL).
    """
    crs = QgsCoordinateReferenceSystem(crs)
    layer = QgsVectorLayer(f"Point?crs={crs.authid()}", name, "memory")
    provider = layer.dataProvider()
    provider.addAttributes([QgsField(n, KINDS[t]) for n, t in fields])
    layer.updateFields()
    transform = QgsCoordinateTransform(WGS84, crs, QgsProject.instance())
    features = []
    for lon, lat, *values in rows:
        f = QgsFeature(layer.fields())
        if lon is not None:
            f.setGeometry(QgsGeometry.fromPointXY(transform.transform(QgsPointXY(float(lon), float(lat)))))
        f.setAttributes([v.item() if hasattr(v, "item") else v for v in values])
        features.append(f)
    ok, _ = provider.addFeatures(features)
    assert ok and layer.featureCount() == len(features), "test layer not built"
    return layer


def layer_points_wgs84(layer):
    """(lon, lat) arrays and attribute dicts of a layer's features, in fid order."""
    transform = QgsCoordinateTransform(layer.crs(), WGS84, QgsProject.instance())
    feats = sorted(layer.getFeatures(), key=lambda f: f.id())
    pts = [transform.transform(f.geometry().asPoint()) for f in feats]
    attrs = [dict(zip(layer.fields().names(), f.attributes())) for f in feats]
    return np.array([p.x() for p in pts]), np.array([p.y() for p in pts]), attrs


# A small street scene in a local frame at Dublin: two objects seen from four cameras.
FRAME = LocalFrame(lon0=-6.26, lat0=53.35)
CAMERAS_XY = [(0.0, 0.0), (6.0, 0.0), (12.0, 0.0), (18.0, 0.0)]
OBJECTS_XY = [(4.0, 8.0), (14.0, -7.0)]


def scene_rows(frame=FRAME, depth=True, camera_ids=True):
    """Detections of OBJECTS_XY from CAMERAS_XY: (lon, lat, bearing, depth, camera_id)."""
    rows = []
    for c, (cx, cy) in enumerate(CAMERAS_XY):
        lon, lat = frame.to_lonlat(cx, cy)
        for ox, oy in OBJECTS_XY:
            olon, olat = frame.to_lonlat(ox, oy)
            from street_asset_geotagger.core.geodesy import WGS84_GEOD

            az, _, dist = WGS84_GEOD.inv(float(lon), float(lat), float(olon), float(olat))
            row = [float(lon), float(lat), az % 360.0, dist if depth else None]
            if camera_ids:
                row.append(f"cam{c}")
            rows.append(tuple(row))
    return rows


SCENE_FIELDS = [("bearing", float), ("depth", float), ("camera_id", str)]


def objects_lonlat(frame=FRAME):
    return frame.to_lonlat(np.array([o[0] for o in OBJECTS_XY]), np.array([o[1] for o in OBJECTS_XY]))


class Messages(QgsProcessingFeedback):
    """A feedback that keeps every message an algorithm writes (info, errors, debug), in order."""

    def __init__(self):
        super().__init__()
        self.text = []

    def pushInfo(self, info):  # noqa: N802
        self.text.append(info)

    def reportError(self, error, fatalError=False):  # noqa: N802
        self.text.append(error)

    def pushDebugInfo(self, info):  # noqa: N802
        self.text.append(info)
