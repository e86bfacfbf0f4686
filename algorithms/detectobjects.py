"""geotagger:detectobjects: a user-supplied ONNX detection model (YOLOv8-style) run over the
views (or panoramas) → the same detections layer as importdetections."""
import os

from qgis.core import QgsProcessingException, QgsProcessingParameterFile, QgsProcessingParameterNumber

from ..core.detections import Box
from ..core.images import read_image
from ..core.progress import Cancelled
from ..dependencies import require
from .importdetections import ImportDetectionsAlgorithm

HELP = """Runs an object detection model of your own (ONNX, YOLOv8-style output, as Ultralytics exports it) over the images of a views layer (Split panoramas into views) or of a cameras layer of panoramas.

Use it when you have a model but no detections yet; for a detector's output files use Import detections from a detector's output.

OUTPUT: the same detections layer as Import detections (pano_id, view, image, column, bearing, class, score, depth, depth_source, the box, edge_cut, merged), ready for Geotag objects from detections (triangulate).

Needs onnxruntime in QGIS's Python; no model is shipped or downloaded. Map the model's class indices to asset classes with CLASS_MAP (e.g. 9=traffic_light for COCO).
"""


class DetectObjectsAlgorithm(ImportDetectionsAlgorithm):
    NAME = "detectobjects"
    DISPLAY_NAME = "Detect objects with an ONNX model"
    HELP = HELP

    MODEL = "MODEL"
    IOU = "IOU"
    INPUT_SIZE = "INPUT_SIZE"

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterFile(
            self.MODEL, self.tr("ONNX detection model (YOLOv8-style output)"), fileFilter="ONNX models (*.onnx)"))
        self.addParameter(QgsProcessingParameterNumber(
            self.IOU, self.tr("Non-maximum suppression IoU"), QgsProcessingParameterNumber.Double, 0.45,
            minValue=0.0, maxValue=1.0))
        self.addParameter(QgsProcessingParameterNumber(
            self.INPUT_SIZE, self.tr("Model input size (pixels) [0: the model's]"),
            QgsProcessingParameterNumber.Integer, 0, minValue=0))
        self.add_common_parameters(min_score=0.25)
        self.describe_parameters({
            self.MODEL: "Your detection model (ONNX, YOLOv8-style output); none is shipped or downloaded.",
            self.IOU: "Boxes of one class overlapping more than this are one (non-maximum suppression).",
            self.INPUT_SIZE: "The model's input size where the model leaves it open; 0: the model's own.",
        }, (self.IOU, self.INPUT_SIZE))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        return super(ImportDetectionsAlgorithm, self).checkParameterValues(parameters, context)

    def read_boxes(self, parameters, context, feedback, paths):
        require("onnxruntime")
        require("cv2")
        from ..core.onnx_detector import OnnxDetector

        model = self.parameterAsFile(parameters, self.MODEL, context)
        detector = OnnxDetector(model, self.parameterAsInt(parameters, self.INPUT_SIZE, context) or None)
        min_score = self.parameterAsDouble(parameters, self.MIN_SCORE, context)
        iou = self.parameterAsDouble(parameters, self.IOU, context)
        feedback.pushInfo(f"Model {os.path.basename(model)}: input {detector.size}×{detector.size}.")
        boxes = []
        for n, (key, path) in enumerate(sorted(paths.items())):
            if feedback.isCanceled():
                raise Cancelled()
            image = read_image(path)
            if image is None:
                feedback.reportError(f"Skipped {path}: cannot be read.")
                continue
            try:
                found, scores, classes = detector.detect(image[:, :, ::-1], min_score, iou)
            except ValueError as exc:
                raise QgsProcessingException(f"{os.path.basename(model)}: {exc}") from exc
            boxes += [Box(key, *map(float, b), str(int(c)), float(s)) for b, s, c in zip(found, scores, classes)]
            feedback.setProgress(20.0 * (n + 1) / len(paths))
        return boxes
