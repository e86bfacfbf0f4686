"""Reading and writing images through memory buffers: cv2.imread and cv2.imwrite cannot open
a path with non-ASCII characters on Windows, while numpy's file I/O can."""
import os
import re

import numpy as np

from ..dependencies import require

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


def safe_name(image_id):
    """An image's id as a file-name stem: characters other than ASCII letters, digits, '.', '_'
    and '-' replaced by '_', no leading or trailing dot (the views of splitpanoramas are named
    by it, and COLMAP's images with a digest added: core.sfm_job.colmap_stem)."""
    name = _UNSAFE.sub("_", str(image_id)).strip(".")
    return name or "_"


def read_image(path):
    """The image at `path` as a BGR uint8 array, or None when it cannot be read or decoded."""
    cv2 = require("cv2")
    try:
        data = np.fromfile(path, np.uint8)
    except OSError:
        return None
    if data.size == 0:
        return None
    return cv2.imdecode(data, cv2.IMREAD_COLOR)


def write_jpeg(path, image, quality=95):
    """Write a BGR image as JPEG, under a temporary name renamed into place (never half-written)."""
    cv2 = require("cv2")
    ok, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise OSError(f"cannot encode the image for {path}")
    path = os.fspath(path)
    tmp = f"{path}.partial"  # what core.sfm.clean_partial removes after a killed worker
    try:
        encoded.tofile(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
