"""Image helpers for model backends: resizing, base64 data URLs and content hashes.

Images are ``(H, W, 3) uint8`` RGB arrays (``Observation.rgb``). Hashes are taken of the image that
is actually sent to a model (after resizing), so the response cache keys what the model saw.
"""

from __future__ import annotations

import base64
import hashlib
import io

import numpy as np
from PIL import Image

from fasteqa.errors import ConfigError


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    """Return ``rgb`` as a C-contiguous (H, W, 3) uint8 array; ConfigError for anything else."""
    a = np.asarray(rgb)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ConfigError(f"expected an (H, W, 3) RGB image, got shape {a.shape}")
    if a.dtype != np.uint8:
        raise ConfigError(f"expected a uint8 RGB image, got dtype {a.dtype}")
    return np.ascontiguousarray(a)


def to_pil(rgb: np.ndarray) -> Image.Image:
    """A PIL RGB image of the (H, W, 3) uint8 array."""
    return Image.fromarray(check_rgb(rgb), mode="RGB")


def resize_max_side(rgb: np.ndarray, max_side_px: int) -> np.ndarray:
    """Downscale (never upscale) so that max(H, W) <= max_side_px, keeping the aspect ratio.

    Returns (H', W', 3) uint8; the input itself when it is already small enough."""
    a = check_rgb(rgb)
    if max_side_px <= 0:
        raise ConfigError(f"max_side_px must be > 0, got {max_side_px!r}")
    h, w = a.shape[:2]
    side = max(h, w)
    if side <= max_side_px:
        return a
    scale = max_side_px / side
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return np.asarray(to_pil(a).resize(size, Image.Resampling.BILINEAR), dtype=np.uint8)


def encode_image(rgb: np.ndarray, image_format: str = "jpeg", quality: int = 90) -> bytes:
    """The image encoded as JPEG or PNG bytes (deterministic for the same pixels)."""
    fmt = image_format.lower()
    if fmt not in ("jpeg", "png"):
        raise ConfigError(f"unknown image_format {image_format!r}; valid: jpeg, png")
    buf = io.BytesIO()
    if fmt == "jpeg":
        to_pil(rgb).save(buf, format="JPEG", quality=quality)
    else:
        to_pil(rgb).save(buf, format="PNG")
    return buf.getvalue()


def data_url(rgb: np.ndarray, image_format: str = "jpeg", quality: int = 90) -> str:
    """``data:image/<fmt>;base64,...`` URL of the image, as chat-completions servers accept."""
    fmt = image_format.lower()
    payload = base64.b64encode(encode_image(rgb, fmt, quality)).decode("ascii")
    return f"data:image/{fmt};base64,{payload}"


def image_hash(rgb: np.ndarray) -> str:
    """sha256 (hex) of the pixels and the shape; equal images give equal hashes."""
    a = check_rgb(rgb)
    h = hashlib.sha256(f"{a.shape[0]}x{a.shape[1]}:".encode())
    h.update(a.tobytes())
    return h.hexdigest()
