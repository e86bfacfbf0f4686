"""A panorama whose pixels say where they look, for tests of the view geometry."""
import numpy as np


def synthetic_panorama(width, height):
    """BGR panorama whose channels encode where each pixel looks: cos and sin of the column's
    angle (continuous across the seam, so bilinear sampling keeps it) and the row index."""
    angle = 2.0 * np.pi * np.arange(width) / width
    image = np.empty((height, width, 3), np.uint8)
    image[:, :, 0] = np.round(128 + 127 * np.cos(angle))
    image[:, :, 1] = np.round(128 + 127 * np.sin(angle))
    image[:, :, 2] = np.arange(height)[:, None]
    return image


def decoded_column(pixels, width):
    """The panorama column that produced pixel(s) of a coded panorama (float, mod width)."""
    pixels = np.asarray(pixels)
    c = pixels[..., 0].astype(float) - 128
    s = pixels[..., 1].astype(float) - 128
    return np.mod(np.arctan2(s, c) / (2 * np.pi) * width, width)
