"""What the tests, the demo and the benchmarks use and the plugin does not: a panorama renderer
(`render`), rendered street surveys with noisy camera metadata and a stand-in detector
(`survey`), a JPEG metadata writer (`metadata_writer`), reference values (`reference`),
qgis_process and QGIS driven from a script (`headless`) and the DublinTL and OpenStreetMap
sample data (`sample/`). Importable as `street_asset_geotagger.testing` from a checkout; not in
the plugin ZIP (tools/package.py)."""
