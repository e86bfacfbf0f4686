"""The Processing provider `geotagger`: algorithm ids `geotagger:<name>` are a public
interface and stay stable."""
from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from .algorithms.correctcameras import CorrectCamerasAlgorithm
from .algorithms.detectobjects import DetectObjectsAlgorithm
from .algorithms.evaluate import EvaluateAlgorithm
from .algorithms.evidence import EvidenceAlgorithm
from .algorithms.geotagobjects import GeotagObjectsAlgorithm
from .algorithms.importdetections import ImportDetectionsAlgorithm
from .algorithms.importmapillary import ImportMapillaryAlgorithm
from .algorithms.importpanoramas import ImportPanoramasAlgorithm
from .algorithms.mapprior import MapPriorAlgorithm
from .algorithms.refineassets import RefineAssetsAlgorithm
from .algorithms.report import ReportAlgorithm
from .algorithms.simulatedetections import SimulateDetectionsAlgorithm
from .algorithms.splitpanoramas import SplitPanoramasAlgorithm
from .algorithms.triangulate import TriangulateAlgorithm
from .resources import ICON


class GeotaggerProvider(QgsProcessingProvider):
    ALGORITHMS = (ImportPanoramasAlgorithm, SplitPanoramasAlgorithm, ImportDetectionsAlgorithm, DetectObjectsAlgorithm,
                  CorrectCamerasAlgorithm, TriangulateAlgorithm, MapPriorAlgorithm, RefineAssetsAlgorithm,
                  GeotagObjectsAlgorithm, EvaluateAlgorithm, SimulateDetectionsAlgorithm, ReportAlgorithm,
                  EvidenceAlgorithm, ImportMapillaryAlgorithm)

    def id(self):
        return "geotagger"

    def name(self):
        return "Street Asset Geotagger"

    def longName(self):  # noqa: N802
        return "Street Asset Geotagger: objects from street-view detections"

    def icon(self):
        return QIcon(ICON)

    def svgIconPath(self):  # noqa: N802
        return ICON

    def loadAlgorithms(self):  # noqa: N802
        for cls in self.ALGORITHMS:
            self.addAlgorithm(cls())
