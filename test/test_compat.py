"""compat: one spelling that works on QGIS 3.22 (PyQt5, QVariant-typed fields) and 3.40 (QMetaType
fields from 3.38; scoped enums as PyQt6 wants them)."""
import warnings

from qgis.core import Qgis, QgsFields, QgsVectorLayer
from qgis.PyQt.QtCore import Qt
from qgis.PyQt.QtWidgets import QMessageBox

from street_asset_geotagger.algorithms.layers import make_fields
from street_asset_geotagger.compat import FIELDS_TAKE_METATYPE, FieldType, make_field, qt_enum, qt_exec


def test_field_types_without_deprecation_warnings(qgis_app):
    assert FIELDS_TAKE_METATYPE == (Qgis.versionInt() >= 33800)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        fields = make_fields((("s", FieldType.String), ("i", FieldType.Int), ("l", FieldType.LongLong),
                              ("d", FieldType.Double), ("b", FieldType.Bool)))
    assert isinstance(fields, QgsFields) and fields.count() == 5
    layer = QgsVectorLayer("Point?crs=EPSG:4326", "t", "memory")
    assert layer.dataProvider().addAttributes([make_field("name", FieldType.String),
                                               make_field("n", FieldType.LongLong)])
    layer.updateFields()
    assert [f.name() for f in layer.fields()] == ["name", "n"]
    assert layer.fields().field("name").typeName().lower() == "string"
    assert layer.fields().field("n").typeName().lower() in ("integer64", "int8", "long")


def test_scoped_enums_and_exec():
    assert qt_enum(Qt, "CursorShape", "WaitCursor") == Qt.CursorShape.WaitCursor
    assert qt_enum(QMessageBox, "StandardButton", "Yes") == QMessageBox.StandardButton.Yes

    class Flat:  # what older PyQt5 offers: no scope, exec_ only
        WaitCursor = 3

        def exec_(self, *args):
            return ("exec_", args)

    assert qt_enum(Flat, "CursorShape", "WaitCursor") == 3
    assert qt_exec(Flat(), 1) == ("exec_", (1,))
