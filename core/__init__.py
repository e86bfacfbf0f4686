"""The science of Street Asset Geotagger: plain Python over numpy arrays, no qgis import."""
