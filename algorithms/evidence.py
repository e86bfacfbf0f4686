"""geotagger:evidence: the image evidence of every asset — crops of the detections behind it —
and the assets with an evidence field, a map tip and an action that show it."""
import os
import re
from dataclasses import dataclass
from typing import Optional

import numpy as np
from qgis.core import (
    QgsFeature,
    QgsField,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingOutputNumber,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFolderDestination,
    QgsProcessingParameterNumber,
)
from ..compat import FieldType

from ..core.detections import image_key
from ..core.evidence import AssetEvidence, Support, page_name, ray_residual, write_evidence
from ..core.geodesy import LocalFrame
from ..core.progress import Cancelled
from .base import GeotaggerAlgorithm, progress_bridge, style_on_load
from .layers import PointTable, add_in_batches, is_null, to_float

HELP = """Collects the image evidence of geotagged assets: for each asset, small JPEG crops of the detections that support it, so that an analyst sees at once whether it is real and in the right place.

Give the ASSETS with the SITES and DETECTIONS of the same run, and the CAMERAS for detections without a box.

Outputs: FOLDER with each asset's crops (a<asset_id>_<k>.jpg, the box marked, the rays passing closest first), a page asset_<asset_id>.html and evidence.json; OUTPUT, the assets with evidence (the crops' paths), evidence_page and n_evidence.

Loaded in QGIS, the map tip of OUTPUT shows the crops and the layer action 'Open evidence' opens the asset's page.
"""

#: The fields the evidence step adds to the assets.
EVIDENCE_FIELDS = (("evidence", FieldType.String), ("evidence_page", FieldType.String), ("n_evidence", FieldType.Int))


def layer_folder(destination):
    """The folder of a file-based output destination (a path or an ogr: URI), else None."""
    text = str(destination or "")
    match = re.search(r"dbname='([^']+)'", text)
    path = match.group(1) if match else text.split("|")[0]
    if not path or path.startswith(("memory:", "TEMPORARY_OUTPUT")) or not os.path.splitext(path)[1]:
        return None
    return os.path.dirname(os.path.abspath(path))


def stored_path(path, base):
    """path relative to base when it lies under base, else absolute (with '/' separators)."""
    path = os.path.abspath(path)
    if base:
        rel = os.path.relpath(path, base)
        if not rel.startswith(".."):
            return rel.replace(os.sep, "/")
    return path.replace(os.sep, "/")


class EvidenceAlgorithm(GeotaggerAlgorithm):
    NAME = "evidence"
    DISPLAY_NAME = "Image evidence of assets"
    GROUP = "Evaluation"
    HELP = HELP

    ASSETS = "ASSETS"
    SITES = "SITES"
    DETECTIONS = "DETECTIONS"
    CAMERAS = "CAMERAS"
    IMAGES = "IMAGES"
    MAX_CROPS = "MAX_CROPS"
    CROP_SIZE = "CROP_SIZE"
    FOLDER = "FOLDER"
    OUTPUT = "OUTPUT"

    def initAlgorithm(self, config=None):  # noqa: N802
        point = [QgsProcessing.TypeVectorPoint]
        self.addParameter(QgsProcessingParameterFeatureSource(self.ASSETS, self.tr("Assets"), point))
        self.addParameter(QgsProcessingParameterFeatureSource(self.SITES, self.tr("Sites"), point))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.DETECTIONS, self.tr("Detections"), [QgsProcessing.TypeVector]))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.CAMERAS, self.tr("Cameras (panoramas)"), point, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.IMAGES, self.tr("Images the detections name (views or cameras)"), [QgsProcessing.TypeVector],
            optional=True))
        integer = QgsProcessingParameterNumber.Integer
        self.addParameter(QgsProcessingParameterNumber(
            self.MAX_CROPS, self.tr("Crops per asset"), integer, 6, minValue=1))
        self.addParameter(QgsProcessingParameterNumber(
            self.CROP_SIZE, self.tr("Crop size (pixels, longer side)"), integer, 160, minValue=16, maxValue=2048))
        self.addParameter(QgsProcessingParameterFolderDestination(self.FOLDER, self.tr("Evidence folder")))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT, self.tr("Assets with evidence"), QgsProcessing.TypeVectorPoint))
        self.addOutput(QgsProcessingOutputNumber("CROP_COUNT", self.tr("Crops written")))
        self.describe_parameters({
            self.ASSETS: "The assets of triangulate or refineassets.",
            self.SITES: "The Sites of the same triangulate run: which detections each asset is made of.",
            self.DETECTIONS: "The detections of the same run: where each box is in its image.",
            self.CAMERAS: "The panoramas' cameras: a crop around a detection's column where it has no box.",
            self.IMAGES: "The images the detections name (views or cameras), where the detections' paths lead to no file.",
            self.MAX_CROPS: "At most this many crops per asset.",
            self.CROP_SIZE: "Each crop's longer side.",
            self.FOLDER: "Where the crops and each asset's page go.",
            self.OUTPUT: "The assets with their crops (evidence, evidence_page, n_evidence) for the map tip.",
        }, (self.CROP_SIZE,))

    @staticmethod
    def _fields(source, names):
        return {n: source.fields().lookupField(n) for n in names}

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        run = self._read_run(parameters, context, feedback)
        images = self._read_images(parameters, context, feedback, run.detections_source)
        evidence = self._asset_evidence(run, images, feedback)
        folder = self.parameterAsFileOutput(parameters, self.FOLDER, context)
        if not folder:
            raise QgsProcessingException("Give an evidence FOLDER.")
        n_crops = write_evidence(folder, evidence,
                                 size=self.parameterAsInt(parameters, self.CROP_SIZE, context),
                                 max_crops=self.parameterAsInt(parameters, self.MAX_CROPS, context),
                                 progress=progress_bridge(feedback, 20.0, 90.0))
        if feedback.isCanceled():
            raise Cancelled()
        dest = self._write_assets(parameters, context, feedback, run, evidence, folder)
        with_crops = sum(1 for a in evidence if a.crops)
        feedback.pushInfo(f"{n_crops} crop(s) for {with_crops} of {len(evidence)} asset(s) in {folder}.")
        return {self.OUTPUT: dest, self.FOLDER: folder, "CROP_COUNT": n_crops}

    def _read_run(self, parameters, context, feedback):
        """The Run of ASSETS, SITES and DETECTIONS, its fields checked before anything is read."""
        assets_source = self.source_or_raise(parameters, self.ASSETS, context)
        sites_source = self.source_or_raise(parameters, self.SITES, context)
        det_source = self.source_or_raise(parameters, self.DETECTIONS, context)
        a_f = self._fields(assets_source, ("asset_id", "class", "n_views", "confidence", "sd_major_m", "shift_m",
                                           "prior_shift_m"))
        s_f = self._fields(sites_source, ("cluster_id", "ray", "camera", "bearing"))
        d_f = self._fields(det_source, ("image", "x_min", "y_min", "x_max", "y_max", "pano_id", "column", "view",
                                        "score"))
        for name, fields, needed in ((self.ASSETS, a_f, ("asset_id",)), (self.SITES, s_f, ("cluster_id", "ray"))):
            missing = [f for f in needed if fields[f] < 0]
            if missing:
                raise QgsProcessingException(f"{name} has no {', '.join(missing)} field: use the outputs of "
                                             "geotagger:triangulate (or refineassets) of the same run.")
        if d_f["image"] < 0 and (d_f["pano_id"] < 0 or d_f["column"] < 0):
            raise QgsProcessingException("DETECTIONS needs an image field with boxes (x_min, y_min, x_max, "
                                         "y_max) or pano_id and column fields, as Import detections writes them.")
        return Run(assets_source=assets_source, detections_source=det_source, asset_fields=a_f, site_fields=s_f,
                   detection_fields=d_f,
                   assets=PointTable(assets_source, context, feedback, tuple(a_f.values()), (0.0, 5.0)),
                   sites=PointTable(sites_source, context, feedback, tuple(s_f.values()), (5.0, 10.0)),
                   detections=PointTable(det_source, context, feedback, tuple(d_f.values()), (10.0, 15.0),
                                         geometry=False))

    def _read_images(self, parameters, context, feedback, det_source):
        """The Images of CAMERAS and IMAGES: where the files the detections name are."""
        panoramas = {}
        cameras_source = self.parameterAsSource(parameters, self.CAMERAS, context)
        if cameras_source is not None:
            c_f = self._fields(cameras_source, ("pano_id", "image", "width"))
            cams = PointTable(cameras_source, context, feedback, tuple(c_f.values()), (15.0, 20.0))
            if c_f["pano_id"] >= 0 and c_f["image"] >= 0:
                widths = cams.numbers(c_f["width"])
                panoramas = {str(p): (str(i), w) for p, i, w in zip(
                    cams.values(c_f["pano_id"]), cams.values(c_f["image"]), widths.tolist()) if not is_null(i)}
        paths = {}  # image name (as the detections give it) → path
        images_source = self.parameterAsSource(parameters, self.IMAGES, context)
        if images_source is not None:
            i_image = images_source.fields().lookupField("image")
            if i_image < 0:
                raise QgsProcessingException("IMAGES has no image field: give Split panoramas' views or the cameras.")
            images = PointTable(images_source, context, feedback, (i_image,), (15.0, 20.0), geometry=False)
            paths = {image_key(v): str(v) for v in images.values(i_image) if not is_null(v)}
        paths.update({image_key(path): path for path, _ in panoramas.values() if image_key(path) not in paths})
        det_folder = os.path.dirname(det_source.sourceName()) if os.path.isfile(str(det_source.sourceName())) \
            else None
        return Images(panoramas=panoramas, paths=paths, detections_folder=det_folder)

    @staticmethod
    def _asset_evidence(run, images, feedback):
        """An AssetEvidence per asset, with the Support of each of its sites' detections (the
        ray's residual from the asset in a local frame) and the RMS of those residuals."""
        assets, sites, dets = run.assets, run.sites, run.detections
        a_f, s_f, d_f = run.asset_fields, run.site_fields, run.detection_fields
        evidence = _evidence_records(assets, a_f)
        det_row = {int(f): k for k, f in enumerate(dets.fid.tolist())}
        box = np.column_stack([dets.numbers(d_f[n]) for n in ("x_min", "y_min", "x_max", "y_max")])
        column, view, score = dets.numbers(d_f["column"]), dets.numbers(d_f["view"]), dets.numbers(d_f["score"])
        frame = LocalFrame.around(np.concatenate([assets.lon, sites.lon]), np.concatenate([assets.lat, sites.lat]))
        ax, ay = frame.to_local(assets.lon, assets.lat)
        sx, sy = frame.to_local(sites.lon, sites.lat)
        bearing = sites.numbers(s_f["bearing"])
        dx, dy = frame.bearing_to_direction(np.nan_to_num(bearing), sites.lon, sites.lat)
        cluster, ray = sites.numbers(s_f["cluster_id"]), sites.numbers(s_f["ray"])
        position = {int(a): k for k, a in enumerate(assets.numbers(a_f["asset_id"]).tolist()) if np.isfinite(a)}
        unmatched = 0
        for j in range(len(sites)):
            if not (np.isfinite(cluster[j]) and int(cluster[j]) in position and np.isfinite(ray[j])):
                continue
            k = position[int(cluster[j])]
            row = det_row.get(int(ray[j]))
            if row is None:
                unmatched += 1
                continue
            pano_id = _text(dets, d_f["pano_id"], row)
            panorama, width = images.panoramas.get(pano_id, (None, np.nan)) if pano_id is not None else (None, np.nan)
            residual = float(ray_residual(ax[k], ay[k], sx[j], sy[j], dx[j], dy[j])) if np.isfinite(bearing[j]) \
                else None
            evidence[k].supports.append(Support(
                detection=int(ray[j]), image=images.path(_text(dets, d_f["image"], row)),
                box=tuple(box[row].tolist()) if np.isfinite(box[row]).all() else None, pano_id=pano_id,
                panorama=panorama, column=_float(column[row]), pano_width=_float(width),
                view=int(view[row]) if np.isfinite(view[row]) else None, score=_float(score[row]),
                bearing=_float(bearing[j]), residual_m=residual))
        if unmatched:
            feedback.reportError(f"{unmatched} site(s) name a detection (ray) that DETECTIONS does not have: "
                                 "give the detections of the same run.")
        for a in evidence:
            r = [s.residual_m for s in a.supports if s.residual_m is not None]
            a.residual_m = float(np.sqrt(np.mean(np.square(r)))) if r else None
        return evidence

    def _write_assets(self, parameters, context, feedback, run, evidence, folder):
        """OUTPUT: the assets with every field they had and the EVIDENCE_FIELDS; its destination."""
        assets_source = run.assets_source
        fields = assets_source.fields()
        for name, kind in EVIDENCE_FIELDS:
            if fields.lookupField(name) < 0:
                fields.append(QgsField(name, kind))
        sink, dest = self.sink_or_raise(parameters, self.OUTPUT, context, fields, assets_source.wkbType(),
                                        assets_source.sourceCrs())
        base = layer_folder(self.parameterAsOutputLayer(parameters, self.OUTPUT, context))
        by_fid = {int(f): evidence[k] for k, f in enumerate(run.assets.fid.tolist())}
        slots = [fields.lookupField(n) for n, _ in EVIDENCE_FIELDS]

        def features():
            for feature in assets_source.getFeatures():
                out = QgsFeature(fields)
                out.setGeometry(feature.geometry())
                values = list(feature.attributes()) + [None] * (len(fields) - len(feature.attributes()))
                ev = by_fid.get(int(feature.id()))
                if ev is not None:
                    values[slots[0]] = ";".join(stored_path(os.path.join(folder, c), base) for c in ev.crops)
                    values[slots[1]] = stored_path(os.path.join(folder, page_name(ev.asset_id)), base)
                    values[slots[2]] = len(ev.crops)
                out.setAttributes(values)
                yield out

        add_in_batches(sink, features(), len(run.assets), feedback, (90.0, 100.0))
        style_on_load(context, dest, "assets")
        return dest


@dataclass
class Run:
    """The layers of one triangulate run, read: the assets, their sites (the rays) and the
    detections, each with its field indices by name (-1: absent)."""

    assets_source: object
    detections_source: object
    asset_fields: dict
    site_fields: dict
    detection_fields: dict
    assets: PointTable
    sites: PointTable
    detections: PointTable


@dataclass
class Images:
    """Where the images are: the panoramas of CAMERAS (pano_id → (image, width)), and image
    paths by image_key (of IMAGES and the panoramas) for detections whose paths lead to no file."""

    panoramas: dict
    paths: dict
    detections_folder: Optional[str]  # the detections file's folder, for their relative paths

    def path(self, path):
        """The file a detection's image path names (as given when nothing better is found)."""
        if path and not os.path.isfile(path) and image_key(path) in self.paths:
            return self.paths[image_key(path)]
        if path and not os.path.isabs(path) and self.detections_folder:
            candidate = os.path.join(self.detections_folder, path)
            if os.path.exists(candidate):
                return candidate
        return path


def _evidence_records(assets, a_f):
    """An AssetEvidence without supports for each asset (its id, class, views, confidence, size
    and the prior's shift)."""
    asset_ids = assets.numbers(a_f["asset_id"])
    shift = assets.numbers(a_f["prior_shift_m"] if a_f["prior_shift_m"] >= 0 else a_f["shift_m"])
    n_views, confidence = assets.numbers(a_f["n_views"]), assets.numbers(a_f["confidence"])
    sd_major = assets.numbers(a_f["sd_major_m"])
    return [AssetEvidence(
        asset_id=int(a) if np.isfinite(a) else -1, asset_class=_text(assets, a_f["class"], k),
        n_views=int(n_views[k]) if np.isfinite(n_views[k]) else None, confidence=_float(confidence[k]),
        sd_major_m=_float(sd_major[k]), shift_m=_float(shift[k])) for k, a in enumerate(asset_ids.tolist())]


def _text(table, index, k):
    """Attribute `index` of row k as text; None where the field is absent or NULL."""
    if index < 0:
        return None
    v = table.values(index)[k]
    return None if is_null(v) else str(v)

def _float(value):
    value = to_float(value)
    return value if np.isfinite(value) else None
