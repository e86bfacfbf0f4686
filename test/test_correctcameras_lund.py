"""geotagger:correctcameras on 29 real photos (Lund, EXIF GPS, no heading): perspective
cameras, one per device, no rig."""

import numpy as np
import pytest
import processing
from qgis.core import QgsFeature, QgsField, QgsGeometry, QgsPointXY, QgsVectorLayer

from conftest import TEST_DATA
from helpers import layer_points_wgs84
from street_asset_geotagger.compat import FieldType
from street_asset_geotagger.core.geodesy import LocalFrame

LUND = TEST_DATA / "lund"


def noisy_cameras(context, sigma, seed=0):
    """The photos' cameras (importpanoramas) with σ metres of GPS noise added per axis."""
    cams = processing.run("geotagger:importpanoramas", {"FOLDER": str(LUND), "CAMERAS": "memory:"},
                          context=context)["CAMERAS"]
    lon, lat, attrs = layer_points_wgs84(cams)
    frame = LocalFrame.around(lon, lat)
    x, y = frame.to_local(lon, lat)
    rng = np.random.default_rng(seed)
    nlon, nlat = frame.to_lonlat(x + rng.normal(0, sigma, len(x)), y + rng.normal(0, sigma, len(y)))
    layer = QgsVectorLayer("Point?crs=EPSG:4326", "noisy", "memory")
    layer.dataProvider().addAttributes([QgsField("pano_id", FieldType.String), QgsField("image", FieldType.String)])
    layer.updateFields()
    feats = []
    for a, lo, la in zip(attrs, nlon, nlat):
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(float(lo), float(la))))
        f.setAttributes([a["pano_id"], a["image"]])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    exif = {a["pano_id"]: (xx, yy) for a, xx, yy in zip(attrs, x, y)}
    noisy = {a["pano_id"]: xy for a, xy in zip(attrs, zip(*frame.to_local(nlon, nlat)))}
    return layer, frame, exif, noisy


@pytest.mark.parametrize("sigma", [6.0])
def test_all_lund_photos_register_and_move_towards_their_exif_positions(context, tmp_path, sigma):
    layer, frame, exif, noisy = noisy_cameras(context, sigma)
    res = processing.run("geotagger:correctcameras", {
        "INPUT": layer, "GPS_SIGMA": sigma, "MAX_FEATURES": 4000, "NEIGHBOURS": 6,
        "WORKSPACE": str(tmp_path), "CAMERAS": "memory:", "CORRECTIONS": "memory:"}, context=context)
    assert res["REGISTERED"] == res["CAMERA_COUNT"] == 29
    lon, lat, attrs = layer_points_wgs84(res["CAMERAS"])
    x, y = frame.to_local(lon, lat)
    ids = [a["pano_id"] for a in attrs]
    before = np.sqrt(np.mean([np.sum((np.array(noisy[i]) - exif[i]) ** 2) for i in ids]))
    after = np.sqrt(np.mean([np.sum((np.array([xx, yy]) - exif[i]) ** 2) for i, xx, yy in zip(ids, x, y)]))
    assert after < before
    # and closer than plain smoothing of the noisy GPS along the walk could get (a 5-photo moving
    # average, computed here): the correction must come from the images, not from averaging
    order = np.argsort(ids)
    track = np.array([noisy[ids[i]] for i in order])
    smoothed = np.array([track[max(0, k - 2):k + 3].mean(axis=0) for k in range(len(track))])
    truth = np.array([exif[ids[i]] for i in order])
    smoothing = np.sqrt(np.mean(np.sum((smoothed - truth) ** 2, axis=1)))
    assert after < smoothing
    # the walk is a smooth track: no step between consecutive photos is longer than 20 m
    steps = np.hypot(np.diff(x[order]), np.diff(y[order]))
    assert steps.max() < 20.0
    # a heading for every photo (none in the EXIF): the walk goes one way along the lane
    headings = np.array([a["heading"] for a in attrs])[order]
    assert np.all(np.isfinite(headings))
    along = np.degrees(np.arctan2(x[order][-1] - x[order][0], y[order][-1] - y[order][0]))
    assert np.median(np.abs((headings - along + 180) % 360 - 180)) < 45
    print(f"\nLund, σ {sigma} m: {before:.2f} m → {after:.2f} m RMS from the EXIF positions "
          f"(smoothing: {smoothing:.2f} m)")
