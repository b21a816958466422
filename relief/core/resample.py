"""Resampling float images: the one resize the project uses (Pillow's float mode, per channel)."""

from __future__ import annotations

import numpy as np
from PIL import Image

_METHODS = {"box": Image.Resampling.BOX, "bilinear": Image.Resampling.BILINEAR,
            "bicubic": Image.Resampling.BICUBIC, "lanczos": Image.Resampling.LANCZOS}


def resize_image(image: np.ndarray, size: tuple[int, int], *, method: str = "bilinear") -> np.ndarray:
    """Resize ``(H, W)`` or ``(H, W, C)`` values to ``size`` = (width, height), as float32.

    Each channel is resampled in 32-bit float (no quantisation, no clipping: ringing filters
    such as ``lanczos`` may overshoot the input's range). A same-size call returns a float32
    copy unchanged.

    Args:
        image: values of any real dtype.
        size: (width, height) of the result, pixels, each at least 1.
        method: ``box``, ``bilinear``, ``bicubic`` or ``lanczos``.
    """
    if method not in _METHODS:
        raise ValueError(f"unknown resize method {method!r}; choose from {', '.join(_METHODS)}")
    width, height = (int(v) for v in size)
    if width < 1 or height < 1:
        raise ValueError(f"size must be at least 1x1, got {size}")
    image = np.asarray(image)
    if image.ndim not in (2, 3):
        raise ValueError(f"expected an (H, W) or (H, W, C) image, got shape {image.shape}")
    if image.shape[1::-1] == (width, height):
        return image.astype(np.float32)
    if image.ndim == 3:
        return np.stack([resize_image(image[..., c], size, method=method) for c in range(image.shape[2])], axis=-1)
    resized = Image.fromarray(image.astype(np.float32), mode="F").resize((width, height), _METHODS[method])
    return np.asarray(resized, dtype=np.float32)
