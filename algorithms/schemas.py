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
               ("cluster_id", QVariant.LongLong), ("weight", QVariant.Double))
DETECTION_FIELDS = (("pano_id", QVariant.String), ("view", QVariant.Int), ("image", QVariant.String),
                    ("column", QVariant.Double), ("bearing", QVariant.Double), ("class", QVariant.String),
                    ("label", QVariant.String), ("score", QVariant.Double), ("depth", QVariant.Double),
                    ("depth_source", QVariant.String), ("x_min", QVariant.Double), ("y_min", QVariant.Double),
                    ("x_max", QVariant.Double), ("y_max", QVariant.Double), ("edge_cut", QVariant.Bool),
                    ("merged", QVariant.Int))
ASSET_FIELDS = (("asset_id", QVariant.LongLong), ("n_views", QVariant.Int),
                ("n_sites", QVariant.Int), ("spread_m", QVariant.Double),
                ("shift_m", QVariant.Double), ("weight_sum", QVariant.Double),
                ("zero_weight", QVariant.Bool))
PRIOR_FIELDS = (("kind", QVariant.String), ("sigma_m", QVariant.Double))

ASSETS_HELP = ("one point per kept cluster: asset_id, n_views (distinct cameras), n_sites (rays), "
               "spread_m (RMS distance of its sites from their mean); with a map prior also "
               "shift_m (how far the prior moved it), weight_sum (Σ W of its sites) and "
               "zero_weight (true when every site had W = 0: it keeps the plain mean), else NULL")


def asset_rows(asset_id, n_views, n_sites, spread_m, refinement=None):
    """Attribute rows of ASSET_FIELDS (refinement: a core.map_prior.Refinement or None)."""
    n = len(asset_id)
    if refinement is None:
        extra = zip([None] * n, [None] * n, [None] * n)
    else:
        extra = zip(refinement.shift_m.tolist(), refinement.weight_sum.tolist(),
                    [bool(z) for z in refinement.zero_weight])
    return [(int(a), int(v), int(s), float(sp), *e) for a, v, s, sp, e in zip(
        np.asarray(asset_id).tolist(), np.asarray(n_views).tolist(), np.asarray(n_sites).tolist(),
        np.asarray(spread_m).tolist(), extra)]
