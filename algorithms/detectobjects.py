"""geotagger:detectobjects: a user-supplied ONNX detection model (YOLOv8-style) run over the
views (or panoramas) → the same detections layer as importdetections."""
import os

from qgis.core import QgsProcessingException, QgsProcessingParameterFile, QgsProcessingParameterNumber

from ..core.detections import Box
from ..core.images import read_image
from ..core.progress import Cancelled
from ..dependencies import require
from .importdetections import ImportDetectionsAlgorithm

HELP = """Runs an object detection model of your own (ONNX, YOLOv8-style output) over the images of a views layer (Split panoramas into views) or of a cameras layer of panoramas, and writes the detections layer that Geotag objects from detections (triangulate) takes — the same fields as Import detections from a detector's output.

Needs onnxruntime in QGIS's Python (pip install onnxruntime, or the plugin's dependency folder); no model is shipped or downloaded.

Model: input (1, 3, S, S), RGB scaled to [0, 1], the image letterboxed into S×S (grey 114 padding; S from the model, or INPUT_SIZE when the model's size is dynamic); output (1, 4 + C, N) (or (1, N, 4 + C)): box centre x, y, width, height in input pixels and C class scores per candidate, as Ultralytics exports YOLOv8 and later. Candidates below MIN_SCORE are dropped, then per-class non-maximum suppression at IOU. The class index is the detector label: map it to asset classes with CLASS_MAP (e.g. '9=traffic_light;11=traffic_sign' for the COCO classes).

Then as Import detections: depth from the depth maps or the box height (CLASS_HEIGHTS), boxes cut by an image edge flagged, boxes of one object in two overlapping views merged (MERGE_ANGLE).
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
