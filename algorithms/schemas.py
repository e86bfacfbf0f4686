"""The fields of the layers the algorithms write, and the rows that fill them: one place, so
that triangulate and refineassets write the same assets and later steps can rely on them."""
import numpy as np
from qgis.PyQt.QtCore import QVariant

NODE_FIELDS = (("node_id", QVariant.LongLong), ("ray_a", QVariant.LongLong),
               ("ray_b", QVariant.LongLong), ("dist_a", QVariant.Double),
               ("dist_b", QVariant.Double), ("label", QVariant.Int),
               ("cluster_id", QVariant.LongLong))
SITE_FIELDS = (("site_id", QVariant.LongLong), ("ray", QVariant.LongLong),
               ("camera", QVariant.String), ("n_nodes", QVariant.Int),
               ("cluster_id", QVariant.LongLong), ("weight", QVariant.Double),
               ("class", QVariant.String), ("bearing", QVariant.Double),
               ("range_m", QVariant.Double), ("depth", QVariant.Double))
DETECTION_FIELDS = (("pano_id", QVariant.String), ("view", QVariant.Int), ("image", QVariant.String),
                    ("column", QVariant.Double), ("bearing", QVariant.Double), ("class", QVariant.String),
                    ("label", QVariant.String), ("score", QVariant.Double), ("depth", QVariant.Double),
                    ("depth_source", QVariant.String), ("x_min", QVariant.Double), ("y_min", QVariant.Double),
                    ("x_max", QVariant.Double), ("y_max", QVariant.Double), ("edge_cut", QVariant.Bool),
                    ("merged", QVariant.Int))
ASSET_FIELDS = (("asset_id", QVariant.LongLong), ("n_views", QVariant.Int),
                ("n_sites", QVariant.Int), ("spread_m", QVariant.Double),
                ("shift_m", QVariant.Double), ("weight_sum", QVariant.Double),
                ("zero_weight", QVariant.Bool), ("class", QVariant.String),
                ("sd_major_m", QVariant.Double), ("sd_minor_m", QVariant.Double),
                ("orientation_deg", QVariant.Double), ("confidence", QVariant.Double),
                ("n_rays", QVariant.Int), ("residual", QVariant.Double), ("prior_shift_m", QVariant.Double))
ELLIPSE_FIELDS = (("asset_id", QVariant.LongLong), ("class", QVariant.String),
                  ("sd_major_m", QVariant.Double), ("sd_minor_m", QVariant.Double),
                  ("orientation_deg", QVariant.Double), ("probability", QVariant.Double))
PRIOR_FIELDS = (("kind", QVariant.String), ("sigma_m", QVariant.Double))

ASSETS_HELP = ("one point per kept cluster: asset_id, n_views (distinct cameras), n_sites (rays), "
               "spread_m (RMS distance of its sites from their mean); with a map prior also "
               "shift_m (how far the prior moved it), weight_sum (Σ W of its sites) and "
               "zero_weight (true when every site had W = 0: it keeps the plain mean), else NULL; "
               "class (the detections' class; NULL without a class field); sd_major_m, sd_minor_m "
               "(standard deviations along the axes of its error ellipse, from the geometry of its "
               "rays under the noise model and the spread of its sites), orientation_deg (compass "
               "bearing of the major axis, [0, 180)), confidence (a score in [0, 1]: "
               "(1 − 2^−(n_views − 1)) / (1 + sd_major_m)); n_rays (the detections placing it); residual "
               "(multiview: RMS of its rays' residuals in units of the noise model, about 1 when the model "
               "holds; NULL for paper); prior_shift_m (how far the map prior moved it; NULL without a prior)")


def asset_rows(asset_id, n_views, n_sites, spread_m, refinement=None, asset_class=None, uncertainty=None,
               orientation_deg=None, residual=None):
    """Attribute rows of ASSET_FIELDS (refinement: a core.map_prior.Refinement or None;
    uncertainty: a core.uncertainty.Uncertainty or None; orientation_deg: its major axes as
    compass bearings)."""
    n = len(asset_id)
    if refinement is None:
        extra = zip([None] * n, [None] * n, [None] * n)
    else:
        extra = zip(refinement.shift_m.tolist(), refinement.weight_sum.tolist(),
                    [bool(z) for z in refinement.zero_weight])
    if uncertainty is None:
        unc = [(None, None, None, None)] * n
    else:
        orientation = uncertainty.orientation_deg if orientation_deg is None else orientation_deg
        unc = [tuple(None if v != v or v in (float("inf"),) else float(v) for v in row) for row in zip(
            uncertainty.sd_major_m.tolist(), uncertainty.sd_minor_m.tolist(), np.asarray(orientation).tolist(),
            uncertainty.confidence.tolist())]
    classes = [asset_class] * n if asset_class is None or isinstance(asset_class, str) else list(asset_class)
    res = [None] * n if residual is None else [None if v != v else float(v) for v in np.asarray(residual).tolist()]
    shift = [None] * n if refinement is None else refinement.shift_m.tolist()
    return [(int(a), int(v), int(s), float(sp), *e, c, *u, int(s), r, sh) for a, v, s, sp, e, c, u, r, sh in zip(
        np.asarray(asset_id).tolist(), np.asarray(n_views).tolist(), np.asarray(n_sites).tolist(),
        np.asarray(spread_m).tolist(), extra, classes, unc, res, shift)]
