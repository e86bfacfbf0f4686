"""What differs between the QGIS versions the plugin supports (3.22 LTR … 3.40 LTR and later,
PyQt5 now, PyQt6 with QGIS 4), in one place.

- Field types: QgsField(name, QVariant.Type) is deprecated from QGIS 3.38 in favour of
  QgsField(name, QMetaType.Type), and QVariant.Type does not exist in PyQt6. FieldType.String,
  FieldType.Double, … are whichever of the two this QGIS takes; make_field builds a QgsField.
- Scoped enums: PyQt6 only knows Qt.CursorShape.WaitCursor, old PyQt5 only Qt.WaitCursor;
  qt_enum(Qt, "CursorShape", "WaitCursor") gives the value on both.
- exec(): PyQt6 has no exec_(); qt_exec(dialog) calls whichever exists.
"""
from qgis.core import Qgis, QgsField
from qgis.PyQt.QtCore import QMetaType, QVariant

#: QGIS 3.38 and later take QMetaType.Type in QgsField (QVariant.Type is deprecated there).
FIELDS_TAKE_METATYPE = Qgis.versionInt() >= 33800


def qt_enum(owner, scope, name):
    """owner.scope.name (scoped, PyQt6 and recent PyQt5), else owner.name (older PyQt5)."""
    scoped = getattr(owner, scope, None)
    if scoped is not None and hasattr(scoped, name):
        return getattr(scoped, name)
    return getattr(owner, name)


def qt_exec(obj, *args):
    """obj.exec(*args): exec() in PyQt6 and PyQt5 ≥ 5.15, exec_() in older PyQt5."""
    method = getattr(obj, "exec", None) or getattr(obj, "exec_")
    return method(*args)


class FieldType:
    """The field types the plugin's layers use, as this QGIS's QgsField wants them."""
    if FIELDS_TAKE_METATYPE:
        String = qt_enum(QMetaType, "Type", "QString")
        Int = qt_enum(QMetaType, "Type", "Int")
        LongLong = qt_enum(QMetaType, "Type", "LongLong")
        Double = qt_enum(QMetaType, "Type", "Double")
        Bool = qt_enum(QMetaType, "Type", "Bool")
    else:
        String = qt_enum(QVariant, "Type", "String")
        Int = qt_enum(QVariant, "Type", "Int")
        LongLong = qt_enum(QVariant, "Type", "LongLong")
        Double = qt_enum(QVariant, "Type", "Double")
        Bool = qt_enum(QVariant, "Type", "Bool")


def make_field(name, kind):
    """QgsField(name, kind), kind a FieldType."""
    return QgsField(name, kind)
