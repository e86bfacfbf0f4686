"""The fields of the layers the algorithms write, and the rows that fill them: one place, so
that triangulate and refineassets write the same assets and later steps can rely on them."""
import numpy as np

from ..compat import FieldType

NODE_FIELDS = (("node_id", FieldType.LongLong), ("ray_a", FieldType.LongLong),
               ("ray_b", FieldType.LongLong), ("dist_a", FieldType.Double),
               ("dist_b", FieldType.Double), ("label", FieldType.Int),
               ("cluster_id", FieldType.LongLong))
SITE_FIELDS = (("site_id", FieldType.LongLong), ("ray", FieldType.LongLong),
               ("camera", FieldType.String), ("n_nodes", FieldType.Int),
               ("cluster_id", FieldType.LongLong), ("weight", FieldType.Double),
               ("class", FieldType.String), ("bearing", FieldType.Double),
               ("range_m", FieldType.Double), ("depth", FieldType.Double))
DETECTION_FIELDS = (("pano_id", FieldType.String), ("view", FieldType.Int), ("image", FieldType.String),
                    ("column", FieldType.Double), ("bearing", FieldType.Double), ("class", FieldType.String),
                    ("label", FieldType.String), ("score", FieldType.Double), ("depth", FieldType.Double),
                    ("depth_source", FieldType.String), ("x_min", FieldType.Double), ("y_min", FieldType.Double),
                    ("x_max", FieldType.Double), ("y_max", FieldType.Double), ("edge_cut", FieldType.Bool),
                    ("merged", FieldType.Int))
ASSET_FIELDS = (("asset_id", FieldType.LongLong), ("n_views", FieldType.Int),
                ("n_sites", FieldType.Int), ("spread_m", FieldType.Double),
                ("shift_m", FieldType.Double), ("weight_sum", FieldType.Double),
                ("zero_weight", FieldType.Bool), ("class", FieldType.String),
                ("sd_major_m", FieldType.Double), ("sd_minor_m", FieldType.Double),
                ("orientation_deg", FieldType.Double), ("confidence", FieldType.Double),
                ("n_rays", FieldType.Int), ("residual", FieldType.Double), ("prior_shift_m", FieldType.Double))
ELLIPSE_FIELDS = (("asset_id", FieldType.LongLong), ("class", FieldType.String),
                  ("sd_major_m", FieldType.Double), ("sd_minor_m", FieldType.Double),
                  ("orientation_deg", FieldType.Double), ("probability", FieldType.Double))
PRIOR_FIELDS = (("kind", FieldType.String), ("sigma_m", FieldType.Double))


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
