"""The local metric frame all geometry is computed in, and ellipsoidal distances.

Input layers arrive in any CRS; the algorithms hand longitude/latitude (WGS84) to this
module and never compute in degrees. The frame is an azimuthal equidistant projection
centred on the data: over a few kilometres its scale error stays below 1e-6 and it has no
seam, so data that straddle the antimeridian or a UTM zone boundary are handled the same
way as any other.
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pyproj import CRS, Geod, Transformer

WGS84_GEOD = Geod(ellps="WGS84")
#: Step used to find the direction of true north at a point, in degrees of latitude (~1 m).
_NORTH_STEP_DEG = 1e-5


def spherical_centre(lon, lat):
    """Centre of points on the sphere (mean of unit vectors): safe across the antimeridian."""
    lon = np.radians(np.asarray(lon, dtype=float))
    lat = np.radians(np.asarray(lat, dtype=float))
    if lon.size == 0:
        raise ValueError("no points to centre a local frame on")
    x = np.mean(np.cos(lat) * np.cos(lon))
    y = np.mean(np.cos(lat) * np.sin(lon))
    z = np.mean(np.sin(lat))
    return float(np.degrees(np.arctan2(y, x))), float(np.degrees(np.arctan2(z, np.hypot(x, y))))


@dataclass(frozen=True)
class LocalFrame:
    """A metric east/north frame (metres) tangent to the ellipsoid at (lon0, lat0)."""

    lon0: float
    lat0: float

    @classmethod
    def around(cls, lon, lat):
        return cls(*spherical_centre(lon, lat))

    @property
    def proj_string(self):
        return (f"+proj=aeqd +lat_0={self.lat0:.10f} +lon_0={self.lon0:.10f} "
                "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs")

    @cached_property
    def crs(self):
        return CRS.from_proj4(self.proj_string)

    @cached_property
    def _forward(self):
        return Transformer.from_crs(CRS.from_epsg(4326), self.crs, always_xy=True)

    @cached_property
    def _inverse(self):
        return Transformer.from_crs(self.crs, CRS.from_epsg(4326), always_xy=True)

    def to_local(self, lon, lat):
        """(lon, lat) degrees → (x, y) metres, as float arrays."""
        x, y = self._forward.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x, float), np.asarray(y, float)

    def to_lonlat(self, x, y):
        lon, lat = self._inverse.transform(np.asarray(x, float), np.asarray(y, float))
        return np.asarray(lon, float), np.asarray(lat, float)

    def north_angle(self, lon, lat):
        """Angle (radians, counter-clockwise from the frame's +y) of true north at each point.

        Away from the centre the frame's grid north turns from true north (meridian
        convergence); bearings are rotated by it so rays stay right to the centimetre.
        """
        lon = np.asarray(lon, float)
        lat = np.asarray(lat, float)
        fwd = self._forward
        x0, y0 = fwd.transform(lon, lat)
        step = np.where(lat > 89.0, -_NORTH_STEP_DEG, _NORTH_STEP_DEG)
        x1, y1 = fwd.transform(lon, lat + step)
        dx = (np.asarray(x1) - x0) * np.sign(step)
        dy = (np.asarray(y1) - y0) * np.sign(step)
        return np.arctan2(-dx, dy)

    def bearing_to_direction(self, bearing_deg, lon, lat):
        """Compass bearings (degrees clockwise from true north) at points → unit (dx, dy)."""
        theta = np.radians(np.asarray(bearing_deg, float)) - self.north_angle(lon, lat)
        return np.sin(theta), np.cos(theta)


def heading_difference(a_deg, b_deg):
    """a − b for compass angles (degrees), wrapped into [−180, 180): the one angle-wrap formula."""
    return (np.asarray(a_deg, float) - np.asarray(b_deg, float) + 180.0) % 360.0 - 180.0


def grid_from_compass(frame, lon, lat, compass_deg):
    """Compass bearings at (lon, lat) → grid bearings of `frame` (degrees clockwise from its +y)."""
    return np.mod(np.asarray(compass_deg, float) - np.degrees(frame.north_angle(lon, lat)), 360.0)


def compass_from_grid(frame, lon, lat, grid_deg):
    """Grid bearings of `frame` (from its +y) → compass bearings at (lon, lat)."""
    return np.mod(np.asarray(grid_deg, float) + np.degrees(frame.north_angle(lon, lat)), 360.0)


def ellipsoidal_distance(lon1, lat1, lon2, lat2):
    """Geodesic distance on WGS84 in metres (the exact form of the paper's Haversine error).

    Arguments broadcast against each other like numpy arrays.
    """
    args = np.broadcast_arrays(*(np.asarray(v, float) for v in (lon1, lat1, lon2, lat2)))
    shape = args[0].shape
    _, _, dist = WGS84_GEOD.inv(*(np.ascontiguousarray(a).ravel() for a in args))
    return np.asarray(dist, float).reshape(shape)


def destination(lon, lat, bearing_deg, distance_m):
    """The point reached from (lon, lat) along a geodesic of the given bearing and length."""
    lon2, lat2, _ = WGS84_GEOD.fwd(
        np.asarray(lon, float), np.asarray(lat, float),
        np.asarray(bearing_deg, float), np.asarray(distance_m, float),
    )
    return np.asarray(lon2, float), np.asarray(lat2, float)
