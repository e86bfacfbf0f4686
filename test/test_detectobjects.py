"""geotagger:detectobjects with a tiny ONNX graph of known output (no real model): letterbox,
decoding, score filter, non-maximum suppression and the detections layer."""
import numpy as np
import processing
import pytest
from qgis.core import QgsProcessingException

from street_asset_geotagger.core import onnx_detector
from street_asset_geotagger.core.panorama import column_to_bearing
from street_asset_geotagger.dependencies import add_vendor_paths, require
from test_importdetections import HEADING, VIEW, views_layer

add_vendor_paths()
SIZE = 640
#: candidates in model-input pixels: cx, cy, w, h, score of class 0, score of class 1
CANDIDATES = np.array([
    [320.0, 300.0, 40.0, 100.0, 0.90, 0.05],  # kept
    [322.0, 302.0, 40.0, 100.0, 0.80, 0.10],  # overlaps the first (IoU ≈ 0.9): suppressed
    [100.0, 100.0, 20.0, 20.0, 0.10, 0.15],  # below the score threshold
    [500.0, 320.0, 30.0, 60.0, 0.02, 0.70],  # kept, class 1
], np.float32)


def tiny_model(path, size=SIZE):
    """An ONNX graph whose output is CANDIDATES (as (1, 6, 4)) whatever the image: the input
    is consumed (× 0) so that onnxruntime feeds it."""
    onnx = require("onnx")
    from onnx import TensorProto, helper, numpy_helper

    const = numpy_helper.from_array(CANDIDATES.T[None].copy(), "candidates")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
        helper.make_node("Add", ["candidates", "nothing"], ["output0"]),
    ]
    graph = helper.make_graph(
        nodes, "tiny", [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 6, 4])],
        initializer=[const, numpy_helper.from_array(np.zeros((), np.float32), "zero")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def test_decode_and_nms():
    boxes, scores, classes = onnx_detector.decode(CANDIDATES.T[None], min_score=0.25)
    assert len(boxes) == 3 and list(classes) == [0, 0, 1]
    keep = onnx_detector.nms(boxes, scores, classes, 0.45)
    assert sorted(keep.tolist()) == [0, 2]
    assert boxes[0].tolist() == pytest.approx([300.0, 250.0, 340.0, 350.0])
    with pytest.raises(ValueError, match="YOLOv8"):
        onnx_detector.decode(np.zeros((1, 3)))


def test_letterbox_maps_back_to_the_image():
    cv2 = require("cv2")  # noqa: F841 (letterbox resizes with OpenCV)
    tensor, box = onnx_detector.letterbox(np.zeros((512, 1024, 3), np.uint8), SIZE)
    assert tensor.shape == (1, 3, SIZE, SIZE) and box.scale == pytest.approx(0.625)
    assert box.pad_y == 160 and box.pad_x == 0
    x, y = box.to_image(320.0, 320.0)
    assert (float(x), float(y)) == pytest.approx((512.0, 256.0))


def test_detectobjects_writes_the_detections_layer(tmp_path, context):
    cv2 = require("cv2")
    cv2.imwrite(str(tmp_path / "p1_v1.jpg"), np.full((512, 512, 3), 90, np.uint8))
    model = tiny_model(tmp_path / "tiny.onnx")
    res = processing.run("geotagger:detectobjects", {
        "MODEL": str(model), "IMAGES": views_layer(tmp_path), "CLASS_MAP": "0=pole;1=traffic_sign",
        "OUTPUT": "memory:"}, context=context)
    assert res["BOXES"] == 2 and res["DETECTION_COUNT"] == 2
    rows = {f["class"]: f for f in res["OUTPUT"].getFeatures()}
    pole = rows["pole"]
    # 512 px images in a 640 input: scale 1.25, no padding
    assert [pole["x_min"], pole["y_min"], pole["x_max"], pole["y_max"]] == pytest.approx([240, 200, 272, 280])
    assert pole["score"] == pytest.approx(0.9) and pole["label"] == "0"
    centre = 256.0
    expected = (HEADING + VIEW.yaw_deg + np.degrees(np.arctan((centre - 256) / VIEW.focal_px))) % 360
    assert pole["bearing"] == pytest.approx(expected)
    assert column_to_bearing(pole["column"], VIEW.pano_width, HEADING) == pytest.approx(expected)
    assert pole["depth_source"] == "box_height" and pole["depth"] > 0
    assert rows["traffic_sign"]["score"] == pytest.approx(0.7)


def test_detectobjects_bad_model(tmp_path, context):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(QgsProcessingException, match="not an ONNX model"):
        processing.run("geotagger:detectobjects", {"MODEL": str(bad), "IMAGES": views_layer(tmp_path),
                                                    "OUTPUT": "memory:"}, context=context)
