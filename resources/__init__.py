"""Where the plugin's files are: the one module the provider, the algorithms and core read
resource paths from (plain paths, no qgis import, so that provider.py and algorithms/base.py
need not import each other for an icon)."""
import os

FOLDER = os.path.dirname(os.path.abspath(__file__))
#: The provider's and every algorithm's icon.
ICON = os.path.join(FOLDER, "icons", "geotagger.svg")
#: The QML styles of the output layers (tools/make_styles.py writes them).
STYLES = os.path.join(FOLDER, "styles")
#: The report page's script and style, and the vendored Leaflet (core/report.py inlines both).
REPORT_PAGE = os.path.join(FOLDER, "report")
LEAFLET = os.path.join(FOLDER, "leaflet")
#: The chain as a Processing model (tools/make_model.py writes it).
MODELS = os.path.join(FOLDER, "models")
