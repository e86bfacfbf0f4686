"""geotagger:correctcameras on rendered street panoramas (real pycolmap, real files)."""
import numpy as np
import pytest
import processing
from qgis.core import QgsFeatureRequest, QgsProcessingException, QgsProcessingFeedback

from helpers import Messages, layer_points_wgs84
from sfm_scenes import FRAME, registration_floor_lsq, render_survey, shape_error_lsq
from street_asset_geotagger.testing import render
from street_asset_geotagger.testing import survey as surveys
from street_asset_geotagger.core.sfm_geometry import angle_difference


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    return render_survey(tmp_path_factory.mktemp("survey"), n=20)


def import_cameras(context, folder):
    return processing.run("geotagger:importpanoramas", {"FOLDER": str(folder), "CAMERAS": "memory:"},
                          context=context)["CAMERAS"]


def correct(context, cameras, workspace, feedback=None, **extra):
    params = {"INPUT": cameras, "GPS_SIGMA": 2.0, "MAX_FEATURES": 2000, "WORKSPACE": str(workspace),
              "CAMERAS": "memory:", "CORRECTIONS": "memory:"}
    params.update(extra)
    return processing.run("geotagger:correctcameras", params, context=context, feedback=feedback)


def corrected_xy_heading(layer):
    lon, lat, attrs = layer_points_wgs84(layer)
    x, y = FRAME.to_local(lon, lat)
    order = np.argsort([a["pano_id"] for a in attrs])
    return np.column_stack([x, y])[order], [attrs[i] for i in order]



@pytest.fixture(scope="module")
def first_run(survey, tmp_path_factory, qgis_plugin):
    from qgis.core import QgsProcessingContext

    context = QgsProcessingContext()
    workspace = tmp_path_factory.mktemp("workspace")
    cams = import_cameras(context, survey.folder)
    res = correct(context, cams, workspace)
    return cams, workspace, res, context


def test_all_register_heading_and_position_errors(survey, first_run):
    _, _, res, _ = first_run
    assert res["REGISTERED"] == res["CAMERA_COUNT"] == 20
    xy, attrs = corrected_xy_heading(res["CAMERAS"])
    assert all(a["registered"] for a in attrs)
    heading = np.array([a["heading"] for a in attrs])
    rmse_heading = np.sqrt(np.mean(angle_difference(heading, survey.true_heading) ** 2))
    raw_rmse = np.sqrt(np.mean(angle_difference(survey.gps_heading, survey.true_heading) ** 2))
    assert rmse_heading <= 1.0 < raw_rmse
    rmse_pos = np.sqrt(np.mean(np.sum((xy - survey.true_xy) ** 2, axis=1)))
    # the floor: what registering the true layout to this GPS leaves (computed by the test itself)
    floor = registration_floor_lsq(survey.true_xy, survey.gps_xy)
    assert rmse_pos <= 1.25 * floor + 0.1
    print(f"heading RMSE {rmse_heading:.2f}° (raw {raw_rmse:.2f}°), position RMSE {rmse_pos:.2f} m "
          f"(floor {floor:.2f} m)")
    for a in attrs:
        assert a["n_observations"] > 100 and 0 < a["reprojection_error_px"] < 2.0
        assert a["heading_delta_deg"] == pytest.approx(
            (a["heading"] - a["heading_raw"] + 180) % 360 - 180, abs=1e-6)
    corrections = res["CORRECTIONS"]
    assert corrections.featureCount() == 20
    shifts = sorted(f["shift_m"] for f in corrections.getFeatures())
    assert shifts == pytest.approx(sorted(a["shift_m"] for a in attrs))
    assert np.mean(shifts) > 0.5  # 2 m GPS noise was corrected


def test_cameras_off_a_line_keep_their_layout(tmp_path, context):
    """A real street's track: cameras up to 2 m either side of the centre line, some driving
    the other way. Nearly collinear cameras let a 3-D alignment turn the model about the
    street (mirroring the lateral offsets); the corrected layout must match the true one."""
    scene = render.default_scene(seed=0, length_m=50.0)
    pos, heading = render.street_cameras(scene, spacing_m=5.0)
    pos, heading = pos[:8, :2].copy(), heading[:8].copy()
    pos[:, 0] += np.array([0.0, -2.0, 1.0, -0.5, 1.8, -1.5, 0.5, 2.0])
    heading[1::3] = (heading[1::3] + 180.0) % 360.0
    survey = surveys.render_survey(tmp_path / "panoramas", scene, FRAME, pos, heading, width=1024, seed=4)
    res = correct(context, import_cameras(context, survey.folder), tmp_path / "ws")
    assert res["REGISTERED"] == 8
    xy, _ = corrected_xy_heading(res["CAMERAS"])
    truth = survey.true_xy[np.argsort(survey.pano_ids)]
    layout_rms = shape_error_lsq(xy, truth)  # the shape error, whatever the placement
    assert layout_rms < 0.15  # a mirrored model is off by metres here
    rmse_pos = np.sqrt(np.mean(np.sum((xy - truth) ** 2, axis=1)))
    # the floor: what registering the true layout to this GPS leaves (computed by the test itself)
    floor = registration_floor_lsq(survey.true_xy, survey.gps_xy)
    assert rmse_pos <= 1.25 * floor + 0.1


def test_second_run_reuses_features_and_matches(first_run):
    cams, workspace, res, context = first_run
    feedback = Messages()
    again = correct(context, cams, workspace, feedback)
    assert any("Reused the workspace's features and matches" in m for m in feedback.text)
    a, _ = corrected_xy_heading(res["CAMERAS"])
    b, _ = corrected_xy_heading(again["CAMERAS"])
    assert np.abs(a - b).max() < 0.05
    assert not list(workspace.glob("**/*.partial"))


def test_position_only_mode_keeps_raw_headings(first_run):
    cams, workspace, _, context = first_run
    res = correct(context, cams, workspace, MODE=0)
    _, attrs = corrected_xy_heading(res["CAMERAS"])
    for a in attrs:
        assert a["heading"] == pytest.approx(a["heading_raw"])
        assert a["registered"] and a["shift_m"] > 0


def test_cancel_ends_the_worker_and_leaves_the_workspace_consistent(survey, context, tmp_path):
    cams = import_cameras(context, survey.folder)
    feedback = QgsProcessingFeedback()
    feedback.progressChanged.connect(lambda p: feedback.cancel() if p > 15 else None)
    res = correct(context, cams, tmp_path, feedback)
    assert res == {} or "REGISTERED" not in res
    assert not list(tmp_path.glob("**/*.partial")) and not list(tmp_path.glob("**/*.partial.jpg"))
    assert not (tmp_path / "database.db").exists()  # the interrupted stage left nothing behind


def test_bad_input(survey, context, tmp_path):
    cams = import_cameras(context, survey.folder)
    one = cams.materialize(QgsFeatureRequest().setLimit(1))
    with pytest.raises(QgsProcessingException, match="at least two usable cameras"):
        correct(context, one, tmp_path / "one")
    # cameras too far apart to match
    with pytest.raises(QgsProcessingException, match="close enough to be matched"):
        correct(context, cams, tmp_path / "far", MAX_PAIR_DISTANCE=0.1)


def test_missing_and_non_panoramic_images_keep_raw_metadata(survey, context, tmp_path):
    from street_asset_geotagger.testing.metadata_writer import write_image_with_metadata

    folder = tmp_path / "mixed"
    folder.mkdir()
    for image in survey.images[:4]:
        (folder / image.split("/")[-1]).write_bytes(open(image, "rb").read())
    write_image_with_metadata(folder / "zz_photo.jpg", np.zeros((300, 400, 3), np.uint8),
                              -6.2603, 53.3478, projection="equirectangular")
    cams = import_cameras(context, folder)
    assert cams.featureCount() == 5, [f["pano_id"] for f in cams.getFeatures()]
    # a camera whose image disappeared after the import
    (folder / "pano_003.jpg").unlink()
    feedback = Messages()
    res = correct(context, cams, tmp_path / "ws", feedback)
    _, attrs = corrected_xy_heading(res["CAMERAS"])
    by_id = {a["pano_id"]: a for a in attrs}
    assert len(by_id) == 5, sorted(by_id)  # nothing dropped
    assert not by_id["pano_003"]["registered"] and not by_id["zz_photo"]["registered"]
    assert by_id["zz_photo"]["shift_m"] == 0
    assert any("zz_photo" in m and "not a 2:1 panorama" in m for m in feedback.text)
    assert any("pano_003" in m and "not usable" in m for m in feedback.text)
    assert sum(a["registered"] for a in attrs) == 3
