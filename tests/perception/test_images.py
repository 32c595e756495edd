"""Image helpers: resizing, data URLs, hashes."""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest
from PIL import Image

from fasteqa.errors import ConfigError
from fasteqa.perception.shared.images import data_url, image_hash, resize_max_side


def _rgb(h=480, w=640, seed=0):
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


def test_resize_keeps_aspect_and_never_upscales():
    small = resize_max_side(_rgb(), 320)
    assert small.shape == (240, 320, 3) and small.dtype == np.uint8
    tall = resize_max_side(_rgb(640, 100), 64)
    assert tall.shape == (64, 10, 3)
    img = _rgb(20, 30)
    assert resize_max_side(img, 512) is img or np.array_equal(resize_max_side(img, 512), img)


def test_data_url_roundtrip():
    img = _rgb(24, 32)
    url = data_url(img, "png")
    assert url.startswith("data:image/png;base64,")
    decoded = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))))
    np.testing.assert_array_equal(decoded, img)  # png is lossless
    jpeg = data_url(img)
    assert jpeg.startswith("data:image/jpeg;base64,") and jpeg == data_url(img)  # deterministic


def test_hash_depends_on_pixels_and_shape():
    a = _rgb(8, 8)
    b = a.copy()
    b[0, 0, 0] ^= 1
    assert image_hash(a) == image_hash(a.copy()) != image_hash(b)
    assert image_hash(np.zeros((2, 8, 3), np.uint8)) != image_hash(np.zeros((8, 2, 3), np.uint8))


def test_bad_images_are_rejected():
    with pytest.raises(ConfigError, match="shape"):
        image_hash(np.zeros((4, 4), np.uint8))
    with pytest.raises(ConfigError, match="uint8"):
        data_url(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ConfigError, match="image_format"):
        data_url(_rgb(4, 4), "gif")
