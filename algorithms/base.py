"""What every geotagger algorithm shares: naming, icon, help, the bridge from core's
progress callbacks to Processing feedback, child algorithms, and the one place where a domain
error becomes a QgsProcessingException and a cancel the partial result.

The convention: core and the layer helpers raise — ValueError (or a subclass) for what a user
can fix, core.progress.Cancelled on cancel — and never return a sentinel; a processAlgorithm
reads parameters, calls core and writes sinks, with no try/except of its own."""
import functools
import html
import os

from qgis.core import (QgsCoordinateReferenceSystem, QgsCsException, QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingLayerPostProcessorInterface, QgsProcessingParameterDefinition,
                       QgsProcessingParameterField)
from qgis.PyQt.QtCore import QCoreApplication
from qgis.PyQt.QtGui import QIcon

from ..core.progress import Cancelled
from ..dependencies import MissingDependency
from ..resources import ICON, STYLES
from .layers import PointTable, resolve_field


class GeotaggerAlgorithm(QgsProcessingAlgorithm):
    """Subclasses set NAME, DISPLAY_NAME, GROUP and HELP (plain text: QGIS shows it as HTML,
    one paragraph a line, so it is escaped here and `<pano_id>` stays visible)."""

    NAME = ""
    DISPLAY_NAME = ""
    GROUP = "Geotagging"
    HELP = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "processAlgorithm" in cls.__dict__:
            cls.processAlgorithm = _user_errors_as_messages(cls.__dict__["processAlgorithm"])

    def name(self):
        return self.NAME

    def displayName(self):  # noqa: N802
        return self.tr(self.DISPLAY_NAME)

    def group(self):
        return self.tr(self.GROUP)

    def groupId(self):  # noqa: N802
        return self.GROUP.lower().replace(" ", "")

    def shortHelpString(self):  # noqa: N802
        return html.escape(self.tr(self.HELP), quote=False)

    def icon(self):
        return QIcon(ICON)

    def createInstance(self):  # noqa: N802
        return type(self)()

    def tr(self, text):
        return QCoreApplication.translate(type(self).__name__, text)

    def describe_parameters(self, helps, advanced=()):
        """Give parameters their own help (setHelp: the toolbox's tooltip and the model builder's
        text), and the Advanced flag to the tuning that most runs leave alone."""
        for name, text in helps.items():
            self.parameterDefinition(name).setHelp(self.tr(text))
        for name in advanced:
            parameter = self.parameterDefinition(name)
            parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)

    #: Field parameter name → the field name used when the parameter is left empty.
    DEFAULT_FIELDS = {}

    def add_field_parameters(self, parent, fields):
        """Optional field parameters of layer parameter `parent`, each (name, label, kind), with
        DEFAULT_FIELDS[name] as default: the field field_index reads when one is left empty."""
        for name, label, kind in fields:
            self.addParameter(QgsProcessingParameterField(
                name, self.tr(label), self.DEFAULT_FIELDS[name], parent, kind, optional=True))

    def field_index(self, parameters, context, source, name, label, required):
        """The index of the field chosen by field parameter `name` (see layers.resolve_field)."""
        value = self.parameterAsString(parameters, name, context)
        return resolve_field(source, value, label, required, self.DEFAULT_FIELDS[name])

    def source_or_raise(self, parameters, name, context):
        source = self.parameterAsSource(parameters, name, context)
        if source is None:
            raise QgsProcessingException(self.invalidSourceError(parameters, name))
        return source

    def sink_or_raise(self, parameters, name, context, fields, wkb_type, crs=None, optional=False):
        """(sink, destination id) of sink parameter `name`; (None, None) for an optional sink
        left out. The destination counts as written: a cancel returns it (the partial result)."""
        sink, dest_id = self.parameterAsSink(parameters, name, context, fields, wkb_type,
                                             crs if crs is not None else QgsCoordinateReferenceSystem())
        if sink is None:
            if optional and not parameters.get(name):
                return None, None
            raise QgsProcessingException(self.invalidSinkError(parameters, name))
        self.written(name, dest_id)
        return sink, dest_id

    def written(self, name, value):
        """Record an output already written, for the partial result of a cancel."""
        self.__dict__.setdefault("_partial", {})[name] = value

    def read_points(self, parameters, names, context, feedback):
        """PointTables of the point-layer parameters `names` (a cancel raises Cancelled)."""
        tables = []
        for name in names:
            table = PointTable(self.source_or_raise(parameters, name, context), context, feedback)
            if table.skipped_geometry:
                feedback.reportError(
                    f"{name}: skipped {table.skipped_geometry} feature(s) without a single point.")
            tables.append(table)
        return tables


def _user_errors_as_messages(process):
    """processAlgorithm with what a user can cause said in a sentence, never a traceback: a bad
    value (ValueError; a trace it carries goes to the debug log), an unreadable or unwritable
    file (OSError), a point its CRS cannot transform (QgsCsException), a package to install
    (MissingDependency); a cancel (Cancelled, from core, the layer helpers or a child) returns
    the outputs written so far."""
    @functools.wraps(process)
    def guarded(self, parameters, context, feedback):
        self._partial = {}
        try:
            return process(self, parameters, context, feedback)
        except Cancelled:
            partial = dict(self._partial)
            feedback.reportError(f"Cancelled: kept the outputs written so far ({', '.join(partial)})." if partial
                                 else "Cancelled: no output was written.", fatalError=False)
            return partial
        except MissingDependency as exc:
            raise QgsProcessingException(str(exc)) from exc
        except QgsCsException as exc:
            raise QgsProcessingException(
                f"A coordinate could not be transformed ({' '.join(str(exc).split())}): check that each input layer's CRS is the "
                "one its coordinates are in.") from exc
        except OSError as exc:
            where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
            raise QgsProcessingException(f"A file could not be read or written{where}: {exc.strerror or exc}") from exc
        except ValueError as exc:
            if getattr(exc, "trace", None):
                feedback.pushDebugInfo(exc.trace)
            raise QgsProcessingException(str(exc)) from exc

    return guarded


#: The order of the plugin's layers in a group, top to bottom: results over the cameras they
#: came from, evidence, then the inputs and the map prior below.
LAYER_ORDER = ("assets", "refined_assets", "ellipses", "matches", "ground_truth", "cameras", "corrections",
               "sites", "nodes", "detections", "views", "cameras_raw", "prior", "osm_roads", "osm_buildings")
#: The layer-tree property that holds a layer's place in LAYER_ORDER.
RANK_PROPERTY = "geotagger/rank"


class StyleOnLoad(QgsProcessingLayerPostProcessorInterface):
    """Gives an output layer its style (resources/styles/<style>.qml) when QGIS loads it and,
    with a group, puts it in that group at its place in LAYER_ORDER."""

    #: Post-processors must outlive the algorithm run that created them.
    _alive = []

    def __init__(self, style, group=None, role=None):
        super().__init__()
        self.path = os.path.join(STYLES, f"{style}.qml")
        self.group = group
        role = role or style
        self.rank = LAYER_ORDER.index(role) if role in LAYER_ORDER else len(LAYER_ORDER)

    def postProcessLayer(self, layer, context, feedback):  # noqa: N802
        if layer is None or not layer.isValid():
            return
        layer.loadNamedStyle(self.path)
        layer.triggerRepaint()
        project = context.project()
        if self.group and project is not None:
            place_in_group(project.layerTreeRoot(), layer, self.group, self.rank)


def place_in_group(root, layer, group_name, rank):
    """Move `layer`'s node into the top-level group `group_name` (made on top if new), above
    every layer of a higher rank."""
    node = root.findLayer(layer.id())
    if node is None:
        return
    group = root.findGroup(group_name) or root.insertGroup(0, group_name)
    index = 0
    for child in group.children():
        if int(child.customProperty(RANK_PROPERTY, len(LAYER_ORDER))) > rank:
            break
        index += 1
    clone = node.clone()
    clone.setCustomProperty(RANK_PROPERTY, rank)
    group.insertChildNode(index, clone)
    node.parent().removeChildNode(node)


def style_on_load(context, destination, style, group=None, role=None):
    """Style output `destination` with resources/styles/<style>.qml if it is loaded in QGIS
    (and place it in `group` by its role in LAYER_ORDER, default the style's name)."""
    if destination and context.willLoadLayerOnCompletion(destination):
        processor = StyleOnLoad(style, group, role)
        StyleOnLoad._alive.append(processor)
        context.layerToLoadOnCompletionDetails(destination).setPostProcessor(processor)


def progress_bridge(feedback, lo=0.0, hi=100.0):
    """A core progress callback (fraction → False to cancel) driving a Processing feedback."""
    def report(fraction):
        if feedback.isCanceled():
            return False
        feedback.setProgress(lo + (hi - lo) * min(max(fraction, 0.0), 1.0))
        return True

    return report


class ChildRunner:
    """Runs child algorithms, one step of a multi-step feedback each; a cancel before or during
    a child raises Cancelled (the child itself returns what it wrote so far)."""

    def __init__(self, context, feedback, steps):
        from qgis.core import QgsProcessingMultiStepFeedback

        self.context = context
        self.feedback = feedback
        self.multi = QgsProcessingMultiStepFeedback(steps, feedback)
        self.step = 0

    def run(self, algorithm, params):
        """The child's results."""
        import processing

        self.multi.setCurrentStep(self.step)
        self.step += 1
        if self.feedback.isCanceled():
            raise Cancelled()
        result = processing.run(algorithm, params, context=self.context, feedback=self.multi,
                                is_child_algorithm=True)
        if self.feedback.isCanceled():
            raise Cancelled()
        return result


def default_of(algorithm_class, name):
    """The default value of parameter `name` as `algorithm_class` defines it: a parent's
    parameters that a child takes are declared with the child's own defaults."""
    algorithm = algorithm_class().create()  # held: the definition belongs to it
    return algorithm.parameterDefinition(name).defaultValue()


class ClassesAndNoise:
    """The parameters triangulate and refineassets share: the map-prior node kinds per class
    and the noise model of the assets' uncertainty (mixed into a GeotaggerAlgorithm)."""

    CLASS_PRIOR = "CLASS_PRIOR"
    METHOD = "METHOD"
    BEARING_SD = "BEARING_SD"
    CAMERA_SD = "CAMERA_SD"
    DEPTH_SD = "DEPTH_SD"
    ELLIPSES = "ELLIPSES"
    TILE_SIZE = "TILE_SIZE"
    SCHEDULER = "SCHEDULER"
    #: The help of these parameters (describe_parameters).
    PARAMETER_HELP = {
        TILE_SIZE: "Large surveys: square cells of this many metres, each a job of its own on Dask, each asset kept "
                   "by the cell it stands in: one job's result, at a fraction of the memory per worker. 0: one job.",
        SCHEDULER: "Where the cells run: empty for a Dask cluster of this machine's cores, or the address of a "
                   "running scheduler (tcp://host:8786) whose workers run the plugin's dask_worker.",
        CLASS_PRIOR: "Per class, the map-prior node kinds that act on it (road, building; several separated by "
                     "spaces; e.g. pole: building); other classes get all.",
        BEARING_SD: "Bearing noise of the detections (degrees): the rays' gates and the assets' uncertainty.",
        CAMERA_SD: "Camera position noise (m, per axis): the rays' gates and the assets' uncertainty.",
        DEPTH_SD: "Depth noise as a fraction of the depth: the rays' gates and the assets' uncertainty.",
        ELLIPSES: "The 95 % error ellipse of each asset (polygons).",
    }

    def add_class_prior_and_noise_parameters(self):
        from qgis.core import QgsProcessingParameterMatrix, QgsProcessingParameterNumber

        self.addParameter(QgsProcessingParameterMatrix(
            self.CLASS_PRIOR, self.tr("Map-prior node kinds per class"), numberRows=0, hasFixedNumberRows=False,
            headers=["class", "node kinds (road building)"], optional=True))
        for name, text, default in ((self.BEARING_SD, "Bearing noise of the detections (degrees)", 1.0),
                                    (self.CAMERA_SD, "Camera position noise (m)", 1.0),
                                    (self.DEPTH_SD, "Depth noise (fraction of the depth)", 0.2)):
            self.addParameter(QgsProcessingParameterNumber(
                name, self.tr(text), QgsProcessingParameterNumber.Double, default, minValue=0.0))

    def add_cell_parameters(self):
        """TILE_SIZE and SCHEDULER: the job split into square cells of space on Dask."""
        from qgis.core import QgsProcessingParameterNumber, QgsProcessingParameterString

        self.addParameter(QgsProcessingParameterNumber(
            self.TILE_SIZE, self.tr("Cell size of a tiled run (m) [0: one job]"), QgsProcessingParameterNumber.Double,
            0.0, minValue=0.0))
        self.addParameter(QgsProcessingParameterString(
            self.SCHEDULER, self.tr("Dask scheduler of the cells [empty: this machine's cores]"), "", optional=True))

    def cell_run(self, parameters, context, feedback):
        """The keyword arguments of a core *_in_cells function, or None for one job (TILE_SIZE 0)."""
        from ..dependencies import python_executable, require

        size = self.parameterAsDouble(parameters, self.TILE_SIZE, context)
        if size <= 0:
            return None
        require("distributed")
        return dict(cell_size=size, python=python_executable(), log=feedback.pushInfo,
                    scheduler=(self.parameterAsString(parameters, self.SCHEDULER, context) or "").strip())

    def add_method_parameter(self):
        """METHOD: 0 multiview (the default), 1 paper (core.triangulation.METHODS)."""
        from qgis.core import QgsProcessingParameterEnum

        self.addParameter(QgsProcessingParameterEnum(
            self.METHOD, self.tr("Method"), [self.tr("Multi-view tracks, least squares (multiview)"),
                                             self.tr("The paper's MRF and weighted means (paper)")],
            defaultValue=0))

    def method(self, parameters, context):
        from ..core.triangulation import METHODS

        return METHODS[self.parameterAsEnum(parameters, self.METHOD, context)]

    def add_ellipses_sink(self):
        from qgis.core import QgsProcessing, QgsProcessingParameterFeatureSink

        self.addParameter(QgsProcessingParameterFeatureSink(
            self.ELLIPSES, self.tr("Error ellipses (95 %)"), QgsProcessing.TypeVectorPolygon, optional=True,
            createByDefault=False))

    def noise_options(self, parameters, context):
        """The core.uncertainty.UncertaintyOptions the parameters give (checked)."""
        from ..core.uncertainty import UncertaintyOptions

        noise = UncertaintyOptions(
            bearing_sd_deg=self.parameterAsDouble(parameters, self.BEARING_SD, context),
            camera_sd_m=self.parameterAsDouble(parameters, self.CAMERA_SD, context),
            depth_sd_fraction=self.parameterAsDouble(parameters, self.DEPTH_SD, context))
        noise.validate()
        return noise


class CameraFields:
    """The field parameters of a cameras layer (pano_id, image, heading) that splitpanoramas
    and correctcameras read (mixed into a GeotaggerAlgorithm with an INPUT parameter)."""

    PANO_ID_FIELD = "PANO_ID_FIELD"
    IMAGE_FIELD = "IMAGE_FIELD"
    HEADING_FIELD = "HEADING_FIELD"
    DEFAULT_FIELDS = {PANO_ID_FIELD: "pano_id", IMAGE_FIELD: "image", HEADING_FIELD: "heading"}
    #: The help of these parameters (describe_parameters).
    PARAMETER_HELP = {
        PANO_ID_FIELD: "Each camera's id (unique): the views and the detections name their panorama by it.",
        IMAGE_FIELD: "Each camera's image file (absolute, or relative to the layer's folder).",
        HEADING_FIELD: "Compass heading of the panorama's centre column (of a photo's optical axis), degrees "
                       "clockwise from true north.",
    }

    def add_camera_field_parameters(self):
        self.add_field_parameters(self.INPUT, (
            (self.PANO_ID_FIELD, "Camera (panorama) id field [empty: pano_id]", QgsProcessingParameterField.Any),
            (self.IMAGE_FIELD, "Image path field [empty: image]", QgsProcessingParameterField.String),
            (self.HEADING_FIELD, "Heading field (degrees clockwise from north) [empty: heading]",
             QgsProcessingParameterField.Numeric)))
