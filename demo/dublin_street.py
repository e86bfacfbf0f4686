"""The demo's street: Moss Street, Dublin, as the DublinTL data set has it — the real
Street View panorama positions along it (2014 captures, 2 to 15 m apart) and the real traffic
lights beside it — turned into a street the project's renderer can draw.

The street is the straight corridor between START and END (200 m, nearly north–south). The
cameras are the DublinTL panoramas within CAMERA_HALF_WIDTH_M of it, driving north (June
2014 capture) or south (May 2014); the lights within LIGHT_HALF_WIDTH_M stand on poles with
a traffic-light head; façades stand FACADE_HALF_WIDTH_M either side (the junctions are not
modelled: the renderer's façades are continuous). Plain Python: no QGIS.
"""
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "testing" / "sample" / "dublin_tl"
#: The corridor's ends (WGS84 lon, lat): Moss Street from Townsend Street to City Quay.
START = (-6.2521515, 53.3456882)
END = (-6.2518767, 53.3475680)
CAMERA_HALF_WIDTH_M = 4.5
LIGHT_HALF_WIDTH_M = 13.0
FACADE_HALF_WIDTH_M = 14.5
#: Capture (year, month) → driving north (True) or south.
NORTHBOUND = {(2014, 6): True, (2014, 5): False}


@dataclass
class DemoStreet:
    frame: object  # core.geodesy.LocalFrame at the corridor's middle
    scene: object  # testing.render.StreetScene
    pano_ids: list
    camera_xy: np.ndarray  # true positions, local metres
    camera_grid_heading: np.ndarray  # degrees from the frame's y axis
    light_ids: list
    light_xy: np.ndarray
    light_lonlat: np.ndarray


def _features(name):
    return json.loads((SAMPLE / name).read_text())["features"]


def load(max_panoramas=None):
    """The street, its cameras (ordered along it; the first `max_panoramas` of them when
    given) and the lights within reach of those cameras."""
    from street_asset_geotagger.testing import render
    from street_asset_geotagger.core.geodesy import LocalFrame

    frame = LocalFrame(lon0=(START[0] + END[0]) / 2, lat0=(START[1] + END[1]) / 2)
    a = np.array(frame.to_local(*START), float)
    b = np.array(frame.to_local(*END), float)
    length = float(np.hypot(*(b - a)))
    along_unit = (b - a) / length
    right = np.array([along_unit[1], -along_unit[0]])

    def corridor(lonlat):
        xy = np.column_stack(frame.to_local(lonlat[:, 0], lonlat[:, 1]))
        return xy, (xy - a) @ along_unit, (xy - a) @ right

    panos = _features("panoramas_2015.geojson")
    pano_lonlat = np.array([f["geometry"]["coordinates"] for f in panos], float)
    pxy, along, across = corridor(pano_lonlat)
    keep = np.flatnonzero((np.abs(across) < CAMERA_HALF_WIDTH_M) & (along >= 0) & (along <= length))
    keep = keep[np.argsort(along[keep])][:max_panoramas]
    north = np.degrees(np.arctan2(along_unit[0], along_unit[1]))
    grid_heading = np.array([
        north if NORTHBOUND.get((panos[k]["properties"]["year"], panos[k]["properties"]["month"]), True)
        else north + 180.0 for k in keep]) % 360
    cam_xy = pxy[keep]

    lights = _features("traffic_lights_2015.geojson")
    light_lonlat = np.array([f["geometry"]["coordinates"] for f in lights], float)
    lxy, l_along, l_across = corridor(light_lonlat)
    near = np.min(np.hypot(lxy[:, None, 0] - cam_xy[None, :, 0], lxy[:, None, 1] - cam_xy[None, :, 1]), axis=1)
    on_street = np.flatnonzero((np.abs(l_across) < LIGHT_HALF_WIDTH_M) & (l_along > -5) & (l_along < length + 5)
                               & (near < 25.0))

    margin = 20.0  # end walls beyond the first and last camera
    scene = render.StreetScene(np.array([a - margin * along_unit, b + margin * along_unit]),
                               half_width_m=FACADE_HALF_WIDTH_M, facade_height_m=14.0,
                               objects=lxy[on_street], traffic_light_heads=True, seed=7)
    return DemoStreet(frame, scene, [panos[k]["properties"]["pano_id"] for k in keep], cam_xy, grid_heading,
                      [lights[k]["properties"]["light_id"] for k in on_street], lxy[on_street],
                      light_lonlat[on_street])


def lights_geojson(street, path):
    """The street's lights (the ground truth), as a GeoJSON file."""
    Path(path).write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"light_id": int(i)},
         "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]}}
        for i, (lon, lat) in zip(street.light_ids, street.light_lonlat)]}))
    return path
