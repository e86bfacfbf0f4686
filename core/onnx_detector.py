"""A user-supplied YOLOv8-style ONNX detection model run on images: letterbox, inference
(onnxruntime, an optional dependency), decoding and non-maximum suppression → boxes.

YOLOv8-style output: one tensor (1, 4 + C, N) (or (1, N, 4 + C)) of N candidates, each the box
centre x, y, width, height in the model's input pixels followed by C class scores. The input is
a (1, 3, S, S) float tensor, RGB in [0, 1], the image scaled to fit S×S keeping its aspect
(letterbox, grey padding 114). Everything but the inference is numpy, testable alone.
"""
from dataclasses import dataclass

import numpy as np

from ..dependencies import require


@dataclass(frozen=True)
class Letterbox:
    scale: float
    pad_x: float
    pad_y: float
    size: int

    def to_image(self, x, y):
        """Model-input pixel coordinates → original image coordinates."""
        return (np.asarray(x, float) - self.pad_x) / self.scale, (np.asarray(y, float) - self.pad_y) / self.scale


def letterbox(image_rgb, size):
    """(the (1, 3, size, size) float32 input, Letterbox) of an (H, W, 3) uint8 RGB image."""
    cv2 = require("cv2")
    h, w = image_rgb.shape[:2]
    scale = min(size / w, size / h)
    nw, nh = max(1, int(round(w * scale))), max(1, int(round(h * scale)))
    resized = cv2.resize(image_rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    canvas = np.full((size, size, 3), 114, np.uint8)
    px, py = (size - nw) // 2, (size - nh) // 2
    canvas[py:py + nh, px:px + nw] = resized
    tensor = canvas.astype(np.float32).transpose(2, 0, 1)[None] / 255.0
    return np.ascontiguousarray(tensor), Letterbox(scale, float(px), float(py), size)


def decode(output, min_score=0.25):
    """(boxes (n, 4) x0, y0, x1, y1 in input pixels, scores (n,), classes (n,)) of a YOLOv8
    output tensor, candidates below min_score dropped. The layout is Ultralytics' (4 + C, N),
    or (N, 4 + C) when the first axis is the longer one (as some exporters write it)."""
    out = np.asarray(output, np.float32)
    if out.ndim == 3:
        out = out[0]
    if out.ndim != 2 or max(out.shape) < 5:
        raise ValueError(f"expected a YOLOv8-style output (1, 4 + classes, candidates), got shape {np.shape(output)}")
    if out.shape[0] < 5 or (out.shape[1] >= 5 and out.shape[0] > out.shape[1]):  # (N, 4 + C)
        out = out.T
    cx, cy, w, h = out[:4]
    scores = out[4:]
    cls = scores.argmax(axis=0)
    best = scores[cls, np.arange(scores.shape[1])]
    keep = best >= min_score
    boxes = np.column_stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])[keep]
    return boxes, best[keep], cls[keep]


def nms(boxes, scores, classes, iou_threshold=0.45):
    """Indices kept by per-class greedy non-maximum suppression, best score first."""
    order = np.argsort(-scores, kind="stable")
    keep = []
    area = np.maximum(boxes[:, 2] - boxes[:, 0], 0) * np.maximum(boxes[:, 3] - boxes[:, 1], 0)
    suppressed = np.zeros(len(boxes), bool)
    for i in order:
        if suppressed[i]:
            continue
        keep.append(int(i))
        same = (classes == classes[i]) & ~suppressed
        x0 = np.maximum(boxes[i, 0], boxes[:, 0])
        y0 = np.maximum(boxes[i, 1], boxes[:, 1])
        x1 = np.minimum(boxes[i, 2], boxes[:, 2])
        y1 = np.minimum(boxes[i, 3], boxes[:, 3])
        inter = np.maximum(x1 - x0, 0) * np.maximum(y1 - y0, 0)
        iou = inter / np.maximum(area[i] + area - inter, 1e-12)
        suppressed |= same & (iou > iou_threshold)
    return np.array(keep, np.int64)


class OnnxDetector:
    """An ONNX detection model in an onnxruntime session (CPU)."""

    def __init__(self, model_path, input_size=None, threads=0):
        ort = require("onnxruntime")
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads)
        try:
            self.session = ort.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ValueError(f"{model_path}: not an ONNX model onnxruntime can load ({exc})") from None
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        shape = list(inp.shape)
        if len(shape) != 4 or shape[1] not in (3, "3"):
            raise ValueError(f"{model_path}: the model's input is {shape}, not (1, 3, S, S)")
        fixed = [s for s in shape[2:] if isinstance(s, int)]
        self.size = int(input_size or (fixed[0] if fixed else 640))

    def detect(self, image_rgb, min_score=0.25, iou_threshold=0.45):
        """Boxes (n, 4) x0, y0, x1, y1 in the image's pixels (clipped to it), scores, classes."""
        tensor, box = letterbox(image_rgb, self.size)
        output = self.session.run(None, {self.input_name: tensor})[0]
        boxes, scores, classes = decode(output, min_score)
        keep = nms(boxes, scores, classes, iou_threshold)
        boxes, scores, classes = boxes[keep], scores[keep], classes[keep]
        x0, y0 = box.to_image(boxes[:, 0], boxes[:, 1])
        x1, y1 = box.to_image(boxes[:, 2], boxes[:, 3])
        h, w = image_rgb.shape[:2]
        out = np.column_stack([np.clip(x0, 0, w), np.clip(y0, 0, h), np.clip(x1, 0, w), np.clip(y1, 0, h)])
        return out, scores, classes
