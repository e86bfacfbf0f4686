"""Layers ↔ numpy arrays. Geometry goes to WGS84 longitude/latitude for core/ (which builds
its own metric frame) and comes back into the layer's CRS."""
import math

import numpy as np
from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeature,
    QgsFeatureRequest,
    QgsFeatureSink,
    QgsFields,
    QgsGeometry,
    QgsPointXY,
    QgsProcessingException,
    QgsWkbTypes,
)

from ..compat import make_field
from ..core.progress import Cancelled

WGS84 = QgsCoordinateReferenceSystem("EPSG:4326")
#: Features handled between two cancel checks.
CHECK_EVERY = 1000


def make_fields(spec):
    """QgsFields from (name, compat.FieldType) pairs: the schema of an output, in one place."""
    fields = QgsFields()
    for name, kind in spec:
        fields.append(make_field(name, kind))
    return fields


def is_null(value):
    """None or a QVariant NULL."""
    return value is None or (hasattr(value, "isNull") and value.isNull())


def is_blank(value):
    """NULL (is_null) or text of spaces only: no id, no path."""
    return is_null(value) or str(value).strip() == ""


def to_float(value):
    """A field value as float; NULL, empty and non-numeric values → NaN."""
    if value is None:
        return math.nan
    try:
        if hasattr(value, "isNull") and value.isNull():
            return math.nan
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def resolve_field(source, name, label, required, default_name):
    """The index of a field in source, or -1 when an optional field is not there.

    Field parameters are declared optional so that a missing value means the default name
    (Processing does not fill in a field parameter's default by itself). A field named
    explicitly must exist; an optional one left at its default name may be absent.
    """
    name = name or default_name
    index = source.fields().lookupField(name)
    if index < 0 and (required or name != default_name):
        available = ", ".join(source.fields().names()) or "none"
        raise QgsProcessingException(
            f"The input layer has no {label} field '{name}' (its fields: {available})."
        )
    return index


class PointTable:
    """Point features of a source as arrays: fid, lon, lat (WGS84), x, y (source CRS), and
    the requested attributes. Features without a usable point are counted, not kept. A cancel
    while reading raises Cancelled."""

    def __init__(self, source, context, feedback, field_indices=(), progress_span=(0.0, 100.0),
                 geometry=True):
        if geometry and QgsWkbTypes.geometryType(source.wkbType()) != QgsWkbTypes.PointGeometry:
            raise QgsProcessingException(
                f"'{source.sourceName()}' is not a point layer "
                f"({QgsWkbTypes.displayString(source.wkbType())}).")
        crs = source.sourceCrs()
        if geometry and not crs.isValid():
            raise QgsProcessingException("The input layer has no valid CRS: set one first.")
        self.crs = crs
        transform = QgsCoordinateTransform(crs, WGS84, context.transformContext()) if geometry else None
        indices = [i for i in field_indices if i >= 0]
        request = QgsFeatureRequest().setSubsetOfAttributes(indices)
        if not geometry:
            request.setFlags(QgsFeatureRequest.NoGeometry)
        total = source.featureCount()  # -1 when unknown (e.g. OSM files)
        lo, hi = progress_span
        fid, xs, ys, attrs = [], [], [], {i: [] for i in indices}
        self.skipped_geometry = 0
        for n, feature in enumerate(source.getFeatures(request)):
            if n % CHECK_EVERY == 0:
                if feedback.isCanceled():
                    raise Cancelled()
                if total > 0:
                    feedback.setProgress(lo + (hi - lo) * n / total)
            point = single_point(feature.geometry()) if geometry else QgsPointXY(math.nan, math.nan)
            if point is None:
                self.skipped_geometry += 1
                continue
            fid.append(feature.id())
            xs.append(point.x())
            ys.append(point.y())
            for i in indices:
                attrs[i].append(feature.attribute(i))
        self.fid = np.asarray(fid, np.int64)
        self.x = np.asarray(xs, float)
        self.y = np.asarray(ys, float)
        self.attributes = attrs
        if len(xs) and geometry:
            self.lon, self.lat = transform_arrays(transform, self.x, self.y, feedback)
        else:
            self.lon = self.lat = np.full(len(xs), np.nan)

    def __len__(self):
        return len(self.fid)

    def numbers(self, index):
        """A field as float array (NaN for NULL); all NaN when the field is not used."""
        if index < 0:
            return np.full(len(self), np.nan)
        return np.fromiter((to_float(v) for v in self.attributes[index]), float, count=len(self))

    def values(self, index):
        return self.attributes[index]

    def texts(self, index, null=None):
        """A field as an object array of text, `null` for NULL; all `null` when the field is not used."""
        if index < 0:
            return np.full(len(self), null, dtype=object)
        return np.array([null if is_null(v) else str(v) for v in self.attributes[index]], dtype=object)

    def drives(self, index):
        """A drive (capture sequence) field as text, NULL read as 'NULL' (one more drive); None
        when the field is not used (index < 0): all cameras one drive."""
        return None if index < 0 else self.texts(index, "NULL")


def read_prior(source, context, feedback):
    """(lon, lat, sigma_m, kind) of the nodes of a map-prior layer (from geotagger:mapprior);
    kind is None for every node when the layer has no kind field."""
    index = source.fields().lookupField("sigma_m")
    if index < 0:
        raise QgsProcessingException(
            "The prior layer has no sigma_m field: make it with 'Build a map prior' (geotagger:mapprior).")
    i_kind = source.fields().lookupField("kind")
    table = PointTable(source, context, feedback, (index, i_kind))
    sigma = table.numbers(index)
    ok = np.isfinite(sigma) & (sigma > 0)
    if not ok.any():
        raise QgsProcessingException("The prior layer has no node with a positive sigma_m.")
    if not ok.all():
        feedback.reportError(f"Skipped {int((~ok).sum())} prior node(s) without a positive sigma_m.")
    kind = table.texts(i_kind)
    return table.lon[ok], table.lat[ok], sigma[ok], kind[ok]


def write_ellipses(sink, fields, frame, x, y, uncertainty, asset_ids, asset_class, orientation_deg, transform,
                   feedback, probability=0.95):
    """The error ellipses of assets at local (x, y) as polygons (those with a finite size)."""
    from ..core.uncertainty import ellipse_ring

    radius = math.sqrt(-2.0 * math.log(1.0 - probability))  # χ²(2) quantile, square-rooted
    classes = [asset_class] * len(x) if asset_class is None or isinstance(asset_class, str) else list(asset_class)

    def features():
        for k in range(len(x)):
            major, minor = uncertainty.sd_major_m[k], uncertainty.sd_minor_m[k]
            if not (np.isfinite(major) and np.isfinite(minor)):
                continue
            ring = ellipse_ring(x[k], y[k], major, minor, uncertainty.orientation_deg[k], radius)
            lon, lat = frame.to_lonlat(ring[:, 0], ring[:, 1])
            f = QgsFeature(fields)
            f.setGeometry(QgsGeometry.fromPolygonXY(
                [[transform.transform(QgsPointXY(a, b)) for a, b in zip(lon.tolist(), lat.tolist())]]))
            f.setAttributes([int(asset_ids[k]), classes[k], float(major), float(minor), float(orientation_deg[k]),
                             probability])
            yield f

    add_in_batches(sink, features(), len(x), feedback)


def single_point(geometry):
    """The point of a point or single-part multipoint geometry, else None."""
    if geometry is None or geometry.isNull() or geometry.isEmpty():
        return None
    if QgsWkbTypes.geometryType(geometry.wkbType()) != QgsWkbTypes.PointGeometry:
        return None
    if geometry.isMultipart():
        parts = geometry.asMultiPoint()
        return parts[0] if len(parts) == 1 else None
    return geometry.asPoint()


def transform_arrays(transform, x, y, feedback=None):
    """Transform coordinate arrays with a QgsCoordinateTransform (PROJ, QGIS's datum choices);
    with a feedback, a cancel raises Cancelled between batches."""
    out_x = np.empty(len(x))
    out_y = np.empty(len(y))
    for i, (a, b) in enumerate(zip(x.tolist(), y.tolist())):
        if feedback is not None and i % CHECK_EVERY == 0 and feedback.isCanceled():
            raise Cancelled()
        p = transform.transform(QgsPointXY(a, b))
        out_x[i] = p.x()
        out_y[i] = p.y()
    return out_x, out_y


def gpkg_table(path, table):
    """A Processing destination that writes `table` into the GeoPackage at `path`."""
    return f"ogr:dbname='{path}' table=\"{table}\" (geom)"


def from_wgs84(crs, context):
    return QgsCoordinateTransform(WGS84, crs, context.transformContext())


def write_points(sink, fields, lon, lat, rows, transform, feedback, progress_span=(0.0, 100.0)):
    """Write point features given in WGS84, transformed into the sink's CRS as they are
    written (so cancel is checked throughout)."""
    def features():
        for px, py, row in zip(lon.tolist(), lat.tolist(), rows):
            f = QgsFeature(fields)
            f.setGeometry(QgsGeometry.fromPointXY(transform.transform(QgsPointXY(px, py))))
            f.setAttributes(list(row))
            yield f

    add_in_batches(sink, features(), len(lon), feedback, progress_span)


def add_in_batches(sink, features, total, feedback, progress_span=None):
    """Add features to a sink CHECK_EVERY at a time, checking cancel (Cancelled: the batches
    added so far stay) and reporting progress over progress_span between batches."""
    batch = []
    for i, f in enumerate(features):
        batch.append(f)
        if len(batch) == CHECK_EVERY:
            if feedback.isCanceled():
                raise Cancelled()
            sink.addFeatures(batch, QgsFeatureSink.FastInsert)
            batch = []
            if progress_span is not None:
                lo, hi = progress_span
                feedback.setProgress(lo + (hi - lo) * i / max(total, 1))
    sink.addFeatures(batch, QgsFeatureSink.FastInsert)


def null_if_nan(value):
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value
