"""Street Asset Geotagger, a QGIS Processing plugin.

Kept free of qgis imports so that `street_asset_geotagger.core` can be imported (and unit
tested) without QGIS.
"""


def classFactory(iface):  # noqa: N802 (QGIS's name)
    from .plugin import StreetAssetGeotaggerPlugin

    return StreetAssetGeotaggerPlugin(iface)
