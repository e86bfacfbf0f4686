"""geotagger:evaluate: precision, recall, F-measure and errors against ground truth."""
from qgis.core import (
    QgsFeature,
    QgsFeatureSink,
    QgsGeometry,
    QgsPointXY,
    QgsProcessing,
    QgsProcessingOutputNumber,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterNumber,
    QgsWkbTypes,
)

from ..compat import FieldType
from ..core.metrics import evaluate
from .base import GeotaggerAlgorithm, style_on_load
from .layers import from_wgs84, make_fields, null_if_nan, transform_arrays

HELP = """Compares geotagged objects with ground truth, as in the paper's Table 1: precision, recall, F-measure and the errors of the matched objects.

Use it to score a run (or any point layer, e.g. Mapillary's map features) against surveyed positions; the two layers may each be in any CRS.

Matching is one-to-one within THRESHOLD metres and maximises the number of matches (an exact assignment, then the smallest summed distance), not nearest first.

Outputs: METRICS (one row: n_actual, n_detected, tp, precision, recall, f_measure, mean_error_m, median_error_m; also in the results) and MATCHES (a line per matched pair: pred_fid, truth_fid, error_m).
"""

METRIC_FIELDS = (
    ("n_actual", FieldType.Int), ("n_detected", FieldType.Int), ("tp", FieldType.Int),
    ("precision", FieldType.Double), ("recall", FieldType.Double), ("f_measure", FieldType.Double),
    ("mean_error_m", FieldType.Double), ("median_error_m", FieldType.Double),
)


class EvaluateAlgorithm(GeotaggerAlgorithm):
    NAME = "evaluate"
    DISPLAY_NAME = "Compare geotagged objects with ground truth"
    GROUP = "Evaluation"
    HELP = HELP

    PREDICTED = "PREDICTED"
    GROUND_TRUTH = "GROUND_TRUTH"
    THRESHOLD = "THRESHOLD"
    METRICS = "METRICS"
    MATCHES = "MATCHES"

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.PREDICTED, self.tr("Predicted objects"), [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.GROUND_TRUTH, self.tr("Ground truth objects"), [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterNumber(
            self.THRESHOLD, self.tr("Match threshold (m)"), QgsProcessingParameterNumber.Double,
            6.0, minValue=0.001))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.METRICS, self.tr("Metrics"), QgsProcessing.TypeVector))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.MATCHES, self.tr("Matches"), QgsProcessing.TypeVectorLine, optional=True))
        for name, _ in METRIC_FIELDS:
            self.addOutput(QgsProcessingOutputNumber(name.upper(), name))
        self.describe_parameters({
            self.PREDICTED: "The geotagged objects (e.g. the assets).",
            self.GROUND_TRUTH: "Where the objects really are.",
            self.THRESHOLD: "A predicted and a true object farther apart than this are never matched.",
            self.METRICS: "One row: detected, actual, true positives, precision, recall, F, mean error.",
            self.MATCHES: "A line from each matched prediction to its true object, with the error.",
        })

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        pred, truth = self.read_points(parameters, (self.PREDICTED, self.GROUND_TRUTH), context, feedback)
        threshold = self.parameterAsDouble(parameters, self.THRESHOLD, context)
        result = evaluate(pred.lon, pred.lat, truth.lon, truth.lat, threshold)
        metrics = {k: null_if_nan(v) for k, v in result.metrics().items()}

        fields = make_fields(METRIC_FIELDS)
        sink, metrics_id = self.sink_or_raise(parameters, self.METRICS, context, fields, QgsWkbTypes.NoGeometry)
        row = QgsFeature(fields)
        row.setAttributes([metrics[name] for name, _ in METRIC_FIELDS])
        sink.addFeature(row, QgsFeatureSink.FastInsert)

        outputs = {self.METRICS: metrics_id}
        match_fields = make_fields((("pred_fid", FieldType.LongLong), ("truth_fid", FieldType.LongLong),
                                    ("error_m", FieldType.Double)))
        matches, matches_id = self.parameterAsSink(
            parameters, self.MATCHES, context, match_fields, QgsWkbTypes.LineString, pred.crs)
        if matches is not None:
            back = from_wgs84(pred.crs, context)
            tx, ty = transform_arrays(back, truth.lon[result.truth_index], truth.lat[result.truth_index])
            for k, (p, t) in enumerate(zip(result.pred_index.tolist(), result.truth_index.tolist())):
                f = QgsFeature(match_fields)
                f.setGeometry(QgsGeometry.fromPolylineXY(
                    [QgsPointXY(pred.x[p], pred.y[p]), QgsPointXY(tx[k], ty[k])]))
                f.setAttributes([int(pred.fid[p]), int(truth.fid[t]), float(result.error_m[k])])
                matches.addFeature(f, QgsFeatureSink.FastInsert)
            outputs[self.MATCHES] = matches_id
            style_on_load(context, matches_id, "matches")
        feedback.pushInfo(
            "Detected {n_detected}, actual {n_actual}, TP {tp}; precision {precision}, recall {recall}, "
            "F {f_measure}; mean error {mean_error_m} m.".format(**{
                k: (f"{v:.3f}" if isinstance(v, float) else v) for k, v in metrics.items()}))
        outputs.update({name.upper(): metrics[name] for name, _ in METRIC_FIELDS})
        return outputs
